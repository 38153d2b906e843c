//! `canalid run STUDY.toml` end to end: a study of three synthetic operating points, its
//! report against the subcommands run separately on the same files, the honest report of a
//! failed step, and bad study files.

mod common;

use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// One synthetic experiment: eq. (17) of paper 000 moved to another operating point, driven
/// by the paper's PRBS with innovations N(0, 0.05^2), as `time_s,gate_cm,level`.
fn experiment_csv(dir: &Path, name: &str, scales: (f64, f64, usize), seed: u64) -> PathBuf {
    use canalid_ident::synthetic::{paper000_operating_point, paper000_prbs, simulate_with_noise};
    let model = paper000_operating_point(scales.0, scales.1, scales.2);
    let u = paper000_prbs(seed).generate().expect("the PRBS");
    let e = simulate_with_noise(&model, &u, 0.05, seed + 100);
    let mut text = String::from("time_s,gate_cm,level\n");
    for (k, (u, y)) in e.u.iter().zip(&e.y).enumerate() {
        text.push_str(&format!("{},{u},{y}\n", 60 * k));
    }
    let path = dir.join(format!("{name}.csv"));
    std::fs::write(&path, text).expect("write the data");
    path
}

const POINTS: [(&str, (f64, f64, usize)); 3] = [
    ("nominal", (1.0, 1.0, 6)),
    ("slower", (1.3, 1.25, 7)),
    ("faster", (0.8, 0.8, 5)),
];

fn experiments_toml(names: &[&str]) -> String {
    names
        .iter()
        .map(|n| {
            format!(
                "[[experiment]]\nname = \"{n}\"\ndata = \"data/{n}.csv\"\ninput = \"gate_cm\"\noutput = \"level\"\ntime = \"time_s\"\noperating_point = \"{n} flow\"\n"
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// A small search (9 candidates) and coarse controller grids: the test stays fast.
const REST: &str = r#"
[identify]
structures = ["arx", "armax"]
na = 2
nb = 2
nc = "1..2"
nk = "5..7"
split = 300
detrend = "none"
rank_by = "mdl"

[uncertainty]
confidence = 0.95
samples = 200

[controller]
phase_margin_deg = 45
band = 0.05
wc = [0.0004, 0.004]
wc_step = 0.0004
robust = true
gain_margin = 1.5
design_pm = [65, 85]
design_pm_step = 10
"#;

/// A folder with `data/NAME.csv` for the three points and `study.toml`.
fn study_dir(rest: &str) -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().expect("a temporary folder");
    let data = d.path().join("data");
    std::fs::create_dir(&data).unwrap();
    for (k, (name, scales)) in POINTS.iter().enumerate() {
        experiment_csv(&data, name, *scales, k as u64 + 1);
    }
    let names: Vec<&str> = POINTS.iter().map(|p| p.0).collect();
    let text = format!(
        "name = \"test pool\"\n\n{}\n{rest}",
        experiments_toml(&names)
    );
    let study = d.path().join("study.toml");
    std::fs::write(&study, text).unwrap();
    (d, study)
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

/// A command line of the report (single quotes as the report writes them) as arguments.
fn words(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted, mut any) = (Vec::new(), String::new(), false, false);
    for c in line.chars() {
        match c {
            '\'' => {
                quoted = !quoted;
                any = true;
            }
            ' ' if !quoted => {
                if any {
                    out.push(std::mem::take(&mut cur));
                    any = false;
                }
            }
            c => {
                cur.push(c);
                any = true;
            }
        }
    }
    if any {
        out.push(cur);
    }
    out
}

/// Runs a command of the report with `--json -` and returns its JSON.
fn run_command(line: &str) -> Value {
    let args = words(line);
    assert_eq!(args[0], "canalid", "{line}");
    let (stdout, _) = expect_success(canalid().args(&args[1..]).args(["--json", "-"]));
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{line}: not JSON ({e})"))
}

fn close(a: &Value, b: &Value, rel: f64) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= rel * x.abs().max(y.abs()).max(1e-300)
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| close(a, b, rel))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| close(v, w, rel)))
        }
        _ => a == b,
    }
}

#[test]
fn a_study_runs_end_to_end_and_agrees_with_its_subcommands() {
    let (d, study) = study_dir(REST);
    let out = d.path().join("report");
    let (stdout, _) = expect_success(
        canalid()
            .arg("run")
            .arg(&study)
            .arg("--out")
            .arg(&out)
            .args(["--json", "-"]),
    );
    let r: Value = serde_json::from_str(&stdout).expect("report.json on stdout");
    assert_eq!(
        r,
        read_json(&out.join("report.json")),
        "--json - is report.json"
    );
    assert_eq!(r["schema_version"], 1);
    assert_eq!(
        r["failures"].as_array().unwrap().len(),
        0,
        "{}",
        r["failures"]
    );
    let exps = r["experiments"].as_array().unwrap();
    assert_eq!(exps.len(), 3);
    for e in exps {
        assert_eq!(e["search"]["status"], "ok");
        assert_eq!(e["search"]["n_candidates"], 9);
        assert_eq!(e["continuous"]["status"], "ok");
        assert_eq!(e["uncertainty"]["status"], "ok");
        assert!(e["model"]["continuous"]["sopdt"].is_object());
        assert_eq!(e["summary"]["samples"], 420);
        assert_eq!(e["summary"]["n_validation"], 120);
    }
    // The search finds the delay of each operating point.
    let nks: Vec<u64> = exps
        .iter()
        .map(|e| e["model"]["orders"]["nk"].as_u64().unwrap())
        .collect();
    assert_eq!(nks, [6, 7, 5]);

    // Every figure is an SVG file in the report folder and inline in the page.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let figures = r["files"]["figures"].as_array().unwrap();
    // Per experiment: data, compare, residuals, step band, Bode band; then the steps
    // overlaid, the closed loops, the tuning sweep, and the recommended PI's control
    // signal, loop Bode and Nyquist diagrams.
    assert_eq!(figures.len(), 3 * 5 + 6, "{figures:?}");
    for f in figures {
        let svg = std::fs::read_to_string(out.join(f.as_str().unwrap())).unwrap();
        assert!(svg.contains("<svg"), "{f}");
    }
    assert_eq!(html.matches("<svg").count(), figures.len());
    for section in [
        "id=\"summary\"",
        "id=\"experiments\"",
        "id=\"search\"",
        "id=\"models\"",
        "Residual tests",
        "id=\"continuous\"",
        "id=\"uncertainty\"",
        "id=\"model-set\"",
        "id=\"controller\"",
        "Robust PI over the model set",
        "id=\"commands\"",
    ] {
        assert!(html.contains(section), "the report lacks {section}");
    }
    // Self-contained: no script, no external style sheet, image or link.
    for external in ["<script", "<link", "<img", "src=", "href=\"http"] {
        assert!(!html.contains(external), "the report has {external}");
    }

    // Unstable members are reported as such, without numbers, in the JSON and the page.
    let ctrl = &r["controller"];
    assert_eq!(ctrl["status"], "ok");
    assert_eq!(ctrl["nominal_pi"]["status"], "ok");
    assert_eq!(ctrl["robust_pi"]["status"], "ok");
    let evals = ctrl["evaluations"].as_array().unwrap();
    assert_eq!(evals.len(), 4, "two controllers on two sets");
    let mut unstable = 0;
    for ev in evals {
        for m in ev["result"]["members"].as_array().unwrap() {
            if m["stable"] == false {
                unstable += 1;
                assert!(m["settling_time_s"].is_null() && m["peak"].is_null(), "{m}");
                assert!(m["rhp_poles"].as_i64().unwrap() > 0);
            }
        }
    }
    assert_eq!(html.contains("UNSTABLE"), unstable > 0);
    let robust_on_set = evals
        .iter()
        .find(|e| e["controller_name"] == "robust PI" && e["set"] == "model set")
        .unwrap();
    // The identified set: 3 models and 20 samples of each ellipsoid, the excluded named.
    let set = &ctrl["check_set"];
    assert_eq!(set["kind"], "identified");
    assert_eq!(set["n_models"], 3 * 21);
    assert_eq!(
        set["n_evaluated"].as_u64().unwrap() as usize + set["excluded"].as_array().unwrap().len(),
        63
    );
    assert_eq!(
        robust_on_set["result"]["members"].as_array().unwrap().len() as u64,
        set["n_evaluated"].as_u64().unwrap()
    );
    // Every step succeeded, so a PI is recommended, by its key.
    let key = ctrl["recommended"].as_str().expect("a recommendation");
    assert!(ctrl[key]["kp"].is_number() && ctrl[key]["ki"].is_number());
    assert_eq!(robust_on_set["result"]["worst"]["all_stable"], true);
    // The recommended PI exports as the PLC block with the report's gains.
    let plc = d.path().join("plc");
    expect_success(
        canalid()
            .args(["controller", "export", "--controller"])
            .arg(out.join("report.json"))
            .args(["--ts-s", "60", "--format", "json", "--out"])
            .arg(&plc),
    );
    let x = read_json(&plc.join("canalid_pi.json"));
    assert_eq!(x["source_kind"], "study report");
    assert_eq!(x["controllers"][0]["params"]["kp"], ctrl[key]["kp"]);
    assert_eq!(x["controllers"][0]["params"]["ki"], ctrl[key]["ki"]);
    assert_eq!(x["controllers"][0]["params"]["ts_s"], 60.0);

    // The subcommand lines of the report give the report's numbers.
    let commands = r["commands"].as_array().unwrap();
    let steps: Vec<&str> = commands
        .iter()
        .map(|c| c["step"].as_str().unwrap())
        .collect();
    assert_eq!(
        steps,
        [
            "identify `nominal`",
            "uncertainty `nominal`",
            "identify `slower`",
            "uncertainty `slower`",
            "identify `faster`",
            "uncertainty `faster`",
            "model set",
            "nominal PI",
            "robust PI",
            "nominal PI on the model set",
            "nominal PI on the operating points",
            "robust PI on the model set",
            "robust PI on the operating points",
        ]
    );
    for c in commands {
        let (step, line) = (c["step"].as_str().unwrap(), c["command"].as_str().unwrap());
        let v = run_command(line);
        let exp = |name: &str| exps.iter().find(|e| e["name"] == name).unwrap();
        if let Some(name) = step.strip_prefix("identify `") {
            let e = exp(name.trim_end_matches('`'));
            assert_eq!(v["best"], e["model"], "{step}: the chosen model");
            assert_eq!(
                v["candidates"], e["search"]["candidates"],
                "{step}: the table"
            );
        } else if let Some(name) = step.strip_prefix("uncertainty `") {
            let u = &exp(name.trim_end_matches('`'))["uncertainty"];
            assert_eq!(v["rho"], u["rho"], "{step}");
            assert!(close(&v["step"], &u["step"], 1e-9), "{step}: the step band");
        } else if step == "model set" {
            assert_eq!(v["ranges"], r["model_set"]["ranges"], "{step}");
            assert_eq!(
                read_json(&out.join("models/modelset.json"))["ranges"],
                v["ranges"]
            );
        } else if step == "nominal PI" {
            for k in ["kp", "ki", "wc", "settling_time_s"] {
                assert_eq!(v[k], ctrl["nominal_pi"][k], "{step}: {k}");
            }
        } else if step == "robust PI" {
            // The model set read back from its file: equal to rounding.
            for k in ["kp", "ki", "wc", "design_pm_deg", "worst_settling_time_s"] {
                assert!(close(&v[k], &ctrl["robust_pi"][k], 1e-9), "{step}: {k}");
            }
        } else {
            let ev = evals
                .iter()
                .find(|e| {
                    step == format!(
                        "{} on the {}",
                        e["controller_name"].as_str().unwrap(),
                        e["set"].as_str().unwrap()
                    )
                })
                .unwrap_or_else(|| panic!("no evaluation for {step}"));
            // `--plants` names its members by their expressions, the report by experiment.
            let unnamed = |v: &Value| {
                let mut v = v.clone();
                for m in v.as_array_mut().unwrap() {
                    m.as_object_mut().unwrap().remove("name");
                }
                v
            };
            if ev["set"] == "model set" {
                assert_eq!(
                    v["members"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|m| &m["name"])
                        .collect::<Vec<_>>(),
                    ev["names"].as_array().unwrap().iter().collect::<Vec<_>>()
                );
            }
            assert!(
                close(
                    &unnamed(&v["members"]),
                    &unnamed(&ev["result"]["members"]),
                    1e-6
                ),
                "{step}: members\n{}\n{}",
                v["members"],
                ev["result"]["members"]
            );
        }
    }
}

#[test]
fn a_failed_step_is_reported_as_such_and_exits_1() {
    // ARX with nb > na: no continuous model of that order samples to it.
    let rest = r#"
[identify]
structures = ["arx"]
na = 1
nb = 3
nk = 6
split = 300
detrend = "none"

[controller]
phase_margin_deg = 45
wc = "0.0005..0.004"
robust = true
"#;
    let (d, study) = study_dir(rest);
    let out = d.path().join("report");
    let o = canalid()
        .arg("run")
        .arg(&study)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(stderr.contains("step(s) failed"), "{stderr}");
    let r = read_json(&out.join("report.json"));
    let e = &r["experiments"][0];
    assert_eq!(e["search"]["status"], "ok");
    assert_eq!(e["continuous"]["status"], "failed");
    assert!(
        e["continuous"]["reason"]
            .as_str()
            .unwrap()
            .contains("exceed"),
        "{e}"
    );
    assert!(
        e["model"]["continuous"].is_null(),
        "no numbers for the failed reading"
    );
    assert_eq!(r["model_set"]["status"], "skipped");
    assert!(r["model_set"]["ranges"].is_null());
    assert_eq!(r["controller"]["status"], "failed");
    assert!(r["controller"]["nominal_pi"].is_null());
    assert!(
        r["failures"].as_array().unwrap().len() >= 3,
        "{}",
        r["failures"]
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("no continuous reading"), "the page says so");
    assert!(html.contains("The model set was not done"));
    assert!(html.contains("The controller design failed"));
}

/// The study folder's files, the report folder absent: nothing was written.
#[track_caller]
fn assert_nothing_written(d: &Path, out: &Path) {
    assert!(!out.exists(), "{} was created", out.display());
    let mut names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["data", "study.toml"]);
}

#[test]
fn bad_study_files_exit_2_naming_the_file_and_the_key() {
    let (d, study) = study_dir(REST);
    let good = std::fs::read_to_string(&study).unwrap();
    let out = d.path().join("report");
    let line_of = |text: &str, needle: &str| {
        let k = text.lines().position(|l| l.starts_with(needle)).unwrap();
        format!("study.toml line {}:", k + 1)
    };
    let with_nx = good.replace("nc = \"1..2\"", "nc = \"1..2\"\nnx = 3");
    let nx_line = line_of(&with_nx, "nx = ");
    let time_line = line_of(&good, "time = ");
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            with_nx.clone(),
            vec![nx_line.as_str(), "[identify]", "unknown key `nx`"],
        ),
        (
            good.replace("[controller]", "[controler]"),
            vec!["unknown key `controler`"],
        ),
        (
            good.replacen("data/nominal.csv", "data/missing.csv", 1),
            vec![
                "[[experiment]] `nominal`",
                "key `data`",
                "missing.csv",
                "does not exist",
            ],
        ),
        (
            good.replacen("time = \"time_s\"", "time = 60", 1),
            vec![
                time_line.as_str(),
                "key `time`",
                "expected a string, found an integer",
            ],
        ),
        (
            good.replace("split = 300", "split = true"),
            vec!["key `split`", "found a boolean"],
        ),
        (
            good.replacen("output = \"level\"", "output = \"lvl\"", 2),
            vec![
                "[[experiment]] `nominal`",
                "key `output`",
                "`lvl` not found",
            ],
        ),
        (
            good.replace("time = \"time_s\"", "time = \"t\""),
            vec!["key `time`", "`t` not found"],
        ),
        (
            good.replace("split = 300", "split = 500"),
            vec!["[identify] key `split`", "420 samples"],
        ),
        (
            good.replace("robust = true\n", ""),
            vec!["[controller]", "gain_margin", "robust = true"],
        ),
        (
            good.replace("nb = 2\n", ""),
            vec!["[identify]", "`nb` is required"],
        ),
        (
            good.replace("name = \"test pool\"\n", ""),
            vec!["`name` is missing"],
        ),
        (
            good.replace("name = \"slower\"", "name = \"nominal\""),
            vec!["`nominal` is already used"],
        ),
        (
            good.replace("phase_margin_deg = 45", "phase_margin_deg = 200"),
            vec!["phase_margin_deg = 200", "between 0 and 180"],
        ),
        (
            good.replace("[identify]", "[identify"),
            vec!["not valid TOML"],
        ),
    ];
    for (text, needles) in cases {
        std::fs::write(&study, &text).unwrap();
        let mut all = vec!["study.toml"];
        all.extend(needles);
        expect_failure(
            canalid().arg("run").arg(&study).arg("--out").arg(&out),
            2,
            &all,
        );
        assert_nothing_written(d.path(), &out);
    }
    // A missing study file, and a report folder that is a file.
    std::fs::write(&study, &good).unwrap();
    expect_failure(
        canalid()
            .arg("run")
            .arg(d.path().join("nope.toml"))
            .arg("--out")
            .arg(&out),
        2,
        &["nope.toml", "cannot read the study"],
    );
    let file = d.path().join("data").join("nominal.csv");
    expect_failure(
        canalid().arg("run").arg(&study).arg("--out").arg(&file),
        2,
        &["--out", "is a file"],
    );
    assert_nothing_written(d.path(), &out);
}
