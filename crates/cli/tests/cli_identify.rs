//! Successful runs of `canalid identify` and `canalid demo`: the JSON result, the search table,
//! the figures, atomic output files, ISO 8601 time stamps and files without a time column.

mod common;

use common::*;
use serde_json::Value;
use std::path::Path;

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("a temporary folder")
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

/// Names of the files in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn paper_search(cmd: &mut assert_cmd::Command) -> &mut assert_cmd::Command {
    cmd.args([
        "--search",
        "--structure",
        "arx,oe,armax",
        "--na",
        "1..3",
        "--nb",
        "1..3",
        "--nc",
        "1..2",
        "--nk",
        "3..12",
        "--split",
        "300",
    ])
}

/// Checks the single-model JSON of ARMAX(2,2,2,6) at 60 s.
fn check_armax_model(v: &Value) {
    for key in [
        "schema_version",
        "structure",
        "sample_time_s",
        "orders",
        "A",
        "B",
        "C",
        "D",
        "F",
        "parameters",
        "covariance",
        "noise_variance",
        "fit_percent",
        "residual_tests",
    ] {
        assert!(v.get(key).is_some(), "no key {key} in {v}");
    }
    assert!(v["schema_version"].as_u64().is_some());
    assert_eq!(v["structure"], "armax");
    assert_eq!(v["sample_time_s"], 60.0);
    let o = &v["orders"];
    for (k, want) in [
        ("na", 2),
        ("nb", 2),
        ("nc", 2),
        ("nd", 0),
        ("nf", 0),
        ("nk", 6),
    ] {
        assert_eq!(o[k].as_u64(), Some(want), "orders.{k} in {o}");
    }
    let a = numbers(&v["A"]);
    assert_eq!(a.len(), 3, "A = {a:?}");
    assert_eq!(a[0], 1.0, "A is monic: {a:?}");
    let b = numbers(&v["B"]);
    assert_eq!(
        b.len(),
        2,
        "B has nb entries, without the delay's zeros: {b:?}"
    );
    assert!(b[0] != 0.0, "no leading zero in B: {b:?}");
    let c = numbers(&v["C"]);
    assert_eq!(c.len(), 3);
    assert_eq!(c[0], 1.0);
    assert_eq!(numbers(&v["D"]), vec![1.0]);
    assert_eq!(numbers(&v["F"]), vec![1.0]);

    let params = v["parameters"].as_array().expect("parameters");
    let names: Vec<&str> = params.iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["a1", "a2", "b1", "b2", "c1", "c2"]);
    for p in params {
        let (value, std) = (p["value"].as_f64().unwrap(), p["std"].as_f64().unwrap());
        assert!(value.is_finite(), "{p}");
        assert!(std.is_finite() && std > 0.0, "{p}");
    }
    let a1 = params[0]["value"].as_f64().unwrap();
    assert!((a1 - -1.412).abs() < 0.1, "a1 = {a1}, paper 000: -1.412");
    assert_eq!(a1, a[1], "a1 is A[1]");
    assert_eq!(params[2]["value"].as_f64().unwrap(), b[0], "b1 is B[0]");

    let cov = v["covariance"].as_array().expect("covariance");
    assert_eq!(cov.len(), 6);
    let cov: Vec<Vec<f64>> = cov.iter().map(numbers).collect();
    for (i, row) in cov.iter().enumerate() {
        assert_eq!(row.len(), 6);
        assert!(row[i] > 0.0, "positive variance on the diagonal: {row:?}");
        for (j, x) in row.iter().enumerate() {
            assert!(
                (x - cov[j][i]).abs() <= 1e-12 * (1.0 + x.abs()),
                "symmetric"
            );
        }
        let std = params[i]["std"].as_f64().unwrap();
        assert!(
            (row[i].sqrt() - std).abs() <= 1e-9 * std.max(1e-300),
            "std of {} is the root of the covariance diagonal",
            names[i]
        );
    }
    let nv = v["noise_variance"].as_f64().unwrap();
    assert!(nv.is_finite() && nv > 0.0);
    let fit = &v["fit_percent"];
    for part in ["estimation", "validation"] {
        let f = fit[part]
            .as_f64()
            .unwrap_or_else(|| panic!("fit_percent.{part}"));
        assert!(f > 80.0 && f <= 100.0, "FIT {part} = {f}");
    }
    assert!(v["residual_tests"].is_object());
}

#[test]
fn armax_json_to_stdout() {
    let mut cmd = armax(demo_csv());
    cmd.args(["--split", "300", "--json", "-"]);
    let (stdout, stderr) = expect_success(&mut cmd);
    // Only the JSON: serde_json refuses anything after the value but whitespace.
    let v: Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("stdout is not just JSON ({e}):\n{stdout}"));
    assert!(stdout.trim_start().starts_with('{'));
    assert!(stderr.trim().is_empty(), "stderr: {stderr}");
    check_armax_model(&v);
    assert_eq!(v["n_estimation"], 300);
    assert_eq!(v["n_validation"], 120);
}

#[test]
fn armax_text_report() {
    let (stdout, _) = expect_success(armax(demo_csv()).args(["--split", "300"]));
    for needle in [
        "ARMAX na=2 nb=2 nc=2 nk=6",
        "Ts = 60 s, delay 360 s",
        "a1",
        "c2",
        "FIT (simulation",
        "residuals",
    ] {
        assert!(stdout.contains(needle), "no {needle:?} in\n{stdout}");
    }
}

#[test]
fn search_json_file() {
    let d = tmp();
    let out = d.path().join("search.json");
    let mut cmd = identify(demo_csv());
    paper_search(&mut cmd).arg("--json").arg(&out);
    let (stdout, _) = expect_success(&mut cmd);
    assert!(stdout.contains("360 candidates"), "{stdout}");
    assert!(stdout.contains("Best model (rank 1):"), "{stdout}");
    // Issue 10: the table has convergence and admissibility columns.
    assert!(stdout.contains("conv  admissible  resid"), "{stdout}");

    let v = read_json(&out);
    assert!(v["schema_version"].as_u64().is_some());
    let cands = v["candidates"].as_array().expect("candidates");
    assert_eq!(
        cands.len(),
        360,
        "3 ARX x 3 x 10 + 3 OE x 3 x 10 + 3 x 3 x 2 ARMAX x 10"
    );
    for (i, c) in cands.iter().enumerate() {
        assert_eq!(
            c["rank"].as_u64(),
            Some(i as u64 + 1),
            "ranked in order: {c}"
        );
    }
    // Ranked by validation FIT, best first, among the admissible candidates; those that
    // are not admissible follow, with their reason and no AIC rank (issue 10).
    let n_adm = cands.iter().take_while(|c| c["admissible"] == true).count();
    assert!(n_adm > 200, "{n_adm} admissible");
    for c in &cands[n_adm..] {
        assert_eq!(c["admissible"], false, "{c}");
        assert!(
            c["inadmissible_reason"].is_string() && c["rank_aic"].is_null(),
            "{c}"
        );
    }
    for c in &cands[..n_adm] {
        assert!(c["converged"].is_boolean() && c["aicc"].is_number(), "{c}");
    }
    // By FIT, except the moves of the selection rules (issue 21), each one listed in
    // `selection.passed_over`: non-converged after converged, an over-parameterised
    // candidate just below a simpler one within one point.
    for w in cands[..n_adm].windows(2) {
        let (f0, f1) = (
            w[0]["fit_validation"].as_f64().unwrap(),
            w[1]["fit_validation"].as_f64().unwrap(),
        );
        assert!(
            f0 >= f1
                || (w[0]["converged"] == true && w[1]["converged"] == false)
                || (w[1]["overparameterised"] == true && f1 - f0 <= 1.0),
            "ranked by validation FIT, best first: {} above {}",
            w[0],
            w[1]
        );
    }
    assert_eq!(v["selection"]["ranked_by"], "fit_validation");
    assert!(v["selection"]["passed_over"].is_array());
    assert_eq!(v["best_rank"], 1);
    assert_eq!(v["best"]["fit_percent"]["initial_condition"], "carry");
    assert!(v["warnings"].as_array().is_some());
    for s in ["arx", "oe", "armax"] {
        assert!(cands.iter().any(|c| c["structure"] == s), "no {s} row");
    }
    let best = &v["best"];
    assert_eq!(
        best["orders"]["nk"].as_u64(),
        Some(6),
        "best: {}",
        best["orders"]
    );
    assert_eq!(best["structure"], cands[0]["structure"]);
    assert_eq!(best["orders"], cands[0]["orders"]);
    assert_eq!(best["sample_time_s"], 60.0);
}

#[test]
fn search_json_to_stdout_is_only_json() {
    let mut cmd = identify(demo_csv());
    paper_search(&mut cmd).args(["--json", "-"]);
    let (stdout, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("stdout is not just JSON ({e}):\n{stdout}"));
    assert_eq!(v["candidates"].as_array().map(Vec::len), Some(360));
}

#[test]
fn svg_figures() {
    let d = tmp();
    let plot = d.path().join("out.svg");
    let (_, stderr) = expect_success(armax(demo_csv()).arg("--plot").arg(&plot));
    for f in ["out.svg", "out-residuals.svg"] {
        let text = std::fs::read_to_string(d.path().join(f)).expect(f);
        assert!(text.contains("<svg"), "{f} is not SVG");
        assert!(text.trim_end().ends_with("</svg>"), "{f} is complete");
    }
    assert!(stderr.contains("out-residuals.svg"), "{stderr}");
    assert_eq!(listing(d.path()), ["out-residuals.svg", "out.svg"]);
}

#[test]
fn png_figures() {
    let d = tmp();
    let plot = d.path().join("out.png");
    expect_success(armax(demo_csv()).arg("--plot").arg(&plot));
    for f in ["out.png", "out-residuals.png"] {
        let bytes = std::fs::read(d.path().join(f)).expect(f);
        assert!(bytes.starts_with(PNG_SIGNATURE), "{f} has no PNG signature");
        assert!(bytes.len() > 1000, "{f} is {} bytes", bytes.len());
    }
    assert_eq!(listing(d.path()), ["out-residuals.png", "out.png"]);
}

#[test]
fn search_with_figures() {
    let d = tmp();
    let mut cmd = identify(demo_csv());
    paper_search(&mut cmd)
        .arg("--plot")
        .arg(d.path().join("compare.svg"));
    expect_success(&mut cmd);
    assert_eq!(listing(d.path()), ["compare-residuals.svg", "compare.svg"]);
    let text = std::fs::read_to_string(d.path().join("compare.svg")).unwrap();
    for s in ["ARX", "OE", "ARMAX"] {
        assert!(text.contains(s), "the comparison shows the best {s}");
    }
}

#[test]
fn json_file_is_written_atomically() {
    let d = tmp();
    let out = d.path().join("result.json");
    std::fs::write(&out, "old content").unwrap();
    expect_success(armax(demo_csv()).arg("--json").arg(&out));
    // Replaced whole, and no temporary or probe file is left beside it.
    check_armax_model(&read_json(&out));
    assert!(std::fs::read_to_string(&out).unwrap().ends_with("}\n"));
    assert_eq!(listing(d.path()), ["result.json"]);

    let mut cmd = identify(demo_csv());
    paper_search(&mut cmd).arg("--json").arg(&out);
    expect_success(&mut cmd);
    assert_eq!(read_json(&out)["candidates"].as_array().unwrap().len(), 360);
    assert_eq!(listing(d.path()), ["result.json"]);
}

#[test]
fn json_file_in_the_current_folder() {
    let d = tmp();
    let mut cmd = armax(demo_csv());
    cmd.current_dir(d.path()).args(["--json", "r.json"]);
    expect_success(&mut cmd);
    check_armax_model(&read_json(&d.path().join("r.json")));
    assert_eq!(listing(d.path()), ["r.json"]);
}

#[test]
fn demo_writes_its_files() {
    let d = tmp();
    let dir = d.path().join("new").join("demo");
    let (stdout, _) = expect_success(canalid().args(["demo", "--out"]).arg(&dir));
    // The manifest records what the demo wrote, so that a later run into the folder can
    // tell its own files from a user's (see canalid_report::folder).
    assert_eq!(
        listing(&dir),
        [
            ".canalid-manifest",
            "bocal-faster.csv",
            "bocal-prbs.csv",
            "bocal-slower.csv",
            "compare-residuals.png",
            "compare-residuals.svg",
            "compare.png",
            "compare.svg",
            "figures",
            "models",
            "report.html",
            "report.json",
            "search.json",
            "study.toml"
        ]
    );
    // The embedded study ran: its report has every step.
    let report = read_json(&dir.join("report.json"));
    assert!(
        report["failures"].as_array().unwrap().is_empty(),
        "{report}"
    );
    assert_eq!(report["experiments"].as_array().unwrap().len(), 3);
    assert_eq!(report["controller"]["robust_pi"]["status"], "ok");
    assert!(stdout.contains("Chosen delay: nk = 6"), "{stdout}");
    assert!(stdout.contains("canalid identify --data"), "{stdout}");

    let csv = std::fs::read_to_string(dir.join("bocal-prbs.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "time_s,gate_cm,level");
    assert_eq!(lines.len(), 421, "a header and 420 samples");
    assert!(lines[1].starts_with("0,"));
    assert!(lines[420].starts_with("25140,"), "{}", lines[420]);

    let v = read_json(&dir.join("search.json"));
    assert_eq!(v["candidates"].as_array().unwrap().len(), 360);
    assert_eq!(v["best"]["orders"]["nk"].as_u64(), Some(6));
    for f in ["compare.png", "compare-residuals.png"] {
        assert!(std::fs::read(dir.join(f))
            .unwrap()
            .starts_with(PNG_SIGNATURE));
    }
    for f in ["compare.svg", "compare-residuals.svg"] {
        assert!(std::fs::read_to_string(dir.join(f))
            .unwrap()
            .contains("<svg"));
    }
}

#[test]
fn demo_is_reproducible() {
    let d = tmp();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    expect_success(
        canalid()
            .args(["demo", "--no-study", "--seed", "7", "--out"])
            .arg(&a),
    );
    expect_success(
        canalid()
            .args(["demo", "--no-study", "--seed", "7", "--out"])
            .arg(&b),
    );
    let read = |p: &Path| std::fs::read(p.join("bocal-prbs.csv")).unwrap();
    assert_eq!(read(&a), read(&b));
    assert_ne!(
        read(&a),
        std::fs::read(demo_csv()).unwrap(),
        "seed 7 is not seed 1"
    );
}

#[test]
fn sample_time_without_time_column() {
    let d = tmp();
    let lines: Vec<String> = demo_lines()
        .iter()
        .map(|l| l.split_once(',').unwrap().1.to_owned())
        .collect();
    let f = write_lines(d.path(), "notime.csv", &lines);
    let mut cmd = canalid();
    cmd.arg("identify")
        .arg("--data")
        .arg(&f)
        .args(["--input", "gate_cm", "--output", "level", "--ts", "60"])
        .args([
            "--structure",
            "armax",
            "--na",
            "2",
            "--nb",
            "2",
            "--nc",
            "2",
        ])
        .args(["--nk", "6", "--split", "300", "--json", "-"]);
    let (stdout, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&stdout).unwrap();
    check_armax_model(&v);

    // The same numbers as with the time column.
    let (with_time, _) = expect_success(armax(demo_csv()).args(["--split", "300", "--json", "-"]));
    let w: Value = serde_json::from_str(&with_time).unwrap();
    assert_eq!(v["A"], w["A"]);
    assert_eq!(v["B"], w["B"]);
}

#[test]
fn iso_8601_time_column() {
    let d = tmp();
    let mut lines = vec!["stamp,gate_cm,level".to_owned()];
    for (k, l) in demo_lines().iter().skip(1).enumerate() {
        let rest = l.split_once(',').unwrap().1;
        // 2021-03-04 from 23:00 UTC: the record crosses midnight.
        let minutes = 23 * 60 + k;
        let (day, h, m) = (4 + minutes / 1440, (minutes / 60) % 24, minutes % 60);
        lines.push(format!("2021-03-{day:02}T{h:02}:{m:02}:00Z,{rest}"));
    }
    assert!(lines[60].starts_with("2021-03-04T23:59:00Z,"));
    assert!(lines[61].starts_with("2021-03-05T00:00:00Z,"));
    let f = write_lines(d.path(), "iso.csv", &lines);
    let mut cmd = canalid();
    cmd.arg("identify")
        .arg("--data")
        .arg(&f)
        .args(["--input", "gate_cm", "--output", "level", "--time", "stamp"])
        .args([
            "--structure",
            "armax",
            "--na",
            "2",
            "--nb",
            "2",
            "--nc",
            "2",
        ])
        .args(["--nk", "6", "--split", "300", "--json", "-"]);
    let (stdout, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&stdout).unwrap();
    check_armax_model(&v);
    assert_eq!(
        v["n_estimation"].as_u64().unwrap() + v["n_validation"].as_u64().unwrap(),
        420
    );
}

#[test]
fn split_as_fraction_and_percentage() {
    for split in ["0.7", "70%"] {
        let (stdout, _) = expect_success(armax(demo_csv()).args(["--split", split, "--json", "-"]));
        let v: Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["n_estimation"], 294, "--split {split}");
        assert_eq!(v["n_validation"], 126, "--split {split}");
    }
}

#[test]
fn negative_operating_points_are_accepted() {
    let (stdout, _) =
        expect_success(armax(demo_csv()).args(["--u0", "-100", "--y0", "-0.5", "--json", "-"]));
    let v: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["structure"], "armax");
}

#[test]
fn demo_command_line_reproduces_the_demo() {
    let d = tmp();
    let dir = d.path().join("demo");
    let (stdout, _) = expect_success(canalid().args(["demo", "--no-study", "--out"]).arg(&dir));
    let line = stdout
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("canalid identify "))
        .unwrap_or_else(|| panic!("no command line in\n{stdout}"));
    let args: Vec<&str> = line.split_whitespace().skip(1).collect();
    let (json, _) = expect_success(canalid().args(&args).args(["--json", "-"]));
    let cli: Value = serde_json::from_str(&json).unwrap();
    let demo = read_json(&dir.join("search.json"));
    assert_eq!(cli["candidates"], demo["candidates"], "the same table");
    assert_eq!(cli["best"]["structure"], demo["best"]["structure"]);
    assert_eq!(cli["best"]["orders"], demo["best"]["orders"]);
}

#[test]
fn continuous_reading_and_convert_d2c() {
    let dir = tempfile::tempdir().unwrap();
    let demo = dir.path().join("demo");
    let st = assert_cmd::Command::cargo_bin("canalid")
        .unwrap()
        .args(["demo", "--no-study", "--out"])
        .arg(&demo)
        .output()
        .unwrap();
    assert!(st.status.success());
    let data = demo.join("bocal-prbs.csv");
    let model = dir.path().join("m.json");
    let out = assert_cmd::Command::cargo_bin("canalid")
        .unwrap()
        .args(["identify", "--data"])
        .arg(&data)
        .args([
            "--input",
            "gate_cm",
            "--output",
            "level",
            "--time",
            "time_s",
            "--structure",
            "armax",
            "--na",
            "2",
            "--nb",
            "2",
            "--nc",
            "2",
            "--nk",
            "6",
            "--split",
            "300",
            "--continuous",
            "--json",
        ])
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let c = &v["continuous"];
    for key in [
        "gain",
        "pole_time_constants_s",
        "zero_time_constants_s",
        "delay_s",
        "poles",
        "zeros",
        "sopdt",
        "std",
    ] {
        assert!(!c[key].is_null(), "continuous.{key} missing: {c}");
    }
    for key in ["gain", "time_constants_s", "delay_s", "fit_error"] {
        assert!(!c["sopdt"][key].is_null(), "sopdt.{key}");
    }
    for key in ["gain", "pole_time_constants_s", "zero_time_constants_s"] {
        assert!(!c["std"][key].is_null(), "std.{key}");
    }
    assert_eq!(c["delay_s"].as_f64(), Some(300.0));
    let t1 = c["pole_time_constants_s"][0].as_f64().unwrap();
    assert!((700.0..1100.0).contains(&t1), "T1 = {t1}");
    // convert d2c on the saved model gives the same reading.
    let out = assert_cmd::Command::cargo_bin("canalid")
        .unwrap()
        .args(["convert", "d2c", "--model"])
        .arg(&model)
        .args(["--json", "-"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let w: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Same numbers to rounding (the order of floating-point operations may differ).
    let close = |a: &serde_json::Value, b: &serde_json::Value| {
        (a.as_f64().unwrap() - b.as_f64().unwrap()).abs() <= 1e-12 * b.as_f64().unwrap().abs()
    };
    assert!(close(&w["continuous"]["gain"], &c["gain"]));
    for i in 0..2 {
        let key = "pole_time_constants_s";
        assert!(close(&w["continuous"][key][i], &c[key][i]));
    }
}

#[test]
fn convert_d2c_errors() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"structure\": \"armax\", \"sample_time_s\": 60}").unwrap();
    let out = assert_cmd::Command::cargo_bin("canalid")
        .unwrap()
        .args(["convert", "d2c", "--model"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.json") && err.contains("orders.na"),
        "{err}"
    );
    std::fs::write(&bad, "{not json").unwrap();
    let out = assert_cmd::Command::cargo_bin("canalid")
        .unwrap()
        .args(["convert", "d2c", "--model"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 1"));
    // A pole on the negative real axis has no continuous equivalent: a clear message.
    let neg = dir.path().join("neg.json");
    std::fs::write(&neg, r#"{"structure":"oe","sample_time_s":1,"orders":{"na":0,"nb":1,"nc":0,"nd":0,"nf":1,"nk":1},"A":[1],"B":[1],"C":[1],"D":[1],"F":[1,0.5]}"#).unwrap();
    let out = assert_cmd::Command::cargo_bin("canalid")
        .unwrap()
        .args(["convert", "d2c", "--model"])
        .arg(&neg)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("negative real axis"));
}
