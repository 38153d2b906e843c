//! `canalid controller export`: the three kinds of input (a tune result, a study's report, a
//! controllers TOML of `canal control`), the three formats, and the bad inputs, each refused
//! with a message that names the file and the key.

mod common;

use common::*;
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("canalid-cli-export-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn export(controller: &Path, format: &str, out: &Path, extra: &[&str]) -> assert_cmd::Command {
    let mut c = canalid();
    c.env("SOURCE_DATE_EPOCH", "1767225600")
        .args(["controller", "export", "--controller"])
        .arg(controller)
        .args(["--format", format, "--out"])
        .arg(out)
        .args(extra);
    c
}

/// The keys of a study's report.json that the export reads, as `canalid run` writes them.
fn report(recommended: Option<&str>) -> String {
    let rec = recommended
        .map(|r| format!("\"{r}\""))
        .unwrap_or_else(|| "null".into());
    format!(
        r#"{{
  "schema_version": 1,
  "canalid_version": "0.1.0",
  "study": {{"name": "bocal"}},
  "experiments": [{{"name": "nominal", "input": "gate_cm", "output": "level"}}],
  "controller": {{
    "status": "ok",
    "phase_margin_deg": 60.0,
    "nominal_plant": {{"expression": "0.0021/(1+1800*s)*exp(-600*s)"}},
    "nominal_pi": {{"status": "ok", "kp": 310.5, "ki": 0.25, "wc": 0.0011,
                   "margins": {{"gain_margin": 2.8, "phase_margin_deg": 60.0,
                               "delay_margin_s": 900.0, "ms": 1.7}}}},
    "robust_pi": {{"status": "skipped", "reason": "robust = false"}},
    "recommended": {rec}
  }}
}}
"#
    )
}

const POOLS: &str = "[[pool]]\nkp = 2.0\nki = 0.001\nts_s = 60.0\nopening_max_m = 1.5\n\
rate_max_m_per_s = 0.002\nmin_move_m = 0.005\n\n[[pool]]\nkp = 1.2\nki = 0.0004\nts_s = 120.0\n";

#[test]
fn a_tune_result_becomes_c_that_compiles() {
    let dir = scratch("tune");
    let (tuned, _) = expect_success(canalid().args([
        "tune",
        "pi",
        "--plant",
        "2.056/(1+5.041*s)*exp(-1.05*s)",
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0.05..1",
        "--wc-step",
        "0.05",
        "--json",
        "-",
    ]));
    let v: serde_json::Value = serde_json::from_str(&tuned).unwrap();
    let file = dir.join("tuned.json");
    std::fs::write(&file, &tuned).unwrap();
    let out = dir.join("plc");
    let (_, err) = expect_success(&mut export(
        &file,
        "c",
        &out,
        &[
            "--ts-s",
            "0.1",
            "--u-min",
            "0",
            "--u-max",
            "10",
            "--rate-max",
            "2",
        ],
    ));
    assert!(
        err.contains("canalid_pi.h") && err.contains("canalid_pi.c"),
        "{err}"
    );
    let h = std::fs::read_to_string(out.join("canalid_pi.h")).unwrap();
    let c = std::fs::read_to_string(out.join("canalid_pi.c")).unwrap();
    assert!(
        h.contains("2026-01-01 00:00:00 UTC") && h.contains("tune result"),
        "{h}"
    );
    assert!(
        h.contains(&format!("kp {}", v["kp"].as_f64().unwrap())),
        "{h}"
    );
    assert!(c.contains("/* ts_s */") && c.contains("0.1,"), "{c}");
    // The system C compiler takes it as the interface says.
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let r = std::process::Command::new(&cc)
        .current_dir(&out)
        .args([
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-c",
            "canalid_pi.c",
        ])
        .output()
        .unwrap_or_else(|e| panic!("no C compiler `{cc}` ({e}): this test needs one"));
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_study_report_becomes_structured_text() {
    let dir = scratch("report");
    let file = dir.join("report.json");
    std::fs::write(&file, report(Some("nominal_pi"))).unwrap();
    let out = dir.join("st");
    expect_success(&mut export(
        &file,
        "st",
        &out,
        &["--ts-s", "60", "--u-min", "0", "--u-max", "80"],
    ));
    let st = std::fs::read_to_string(out.join("canalid_pi.st")).unwrap();
    assert!(st.contains("FUNCTION_BLOCK CANALID_PI"));
    assert!(
        st.contains("CANALID_CONTROLLER_KP : LREAL := 310.5;"),
        "{st}"
    );
    assert!(
        st.contains("CANALID_CONTROLLER_U_MAX : LREAL := 80.0;"),
        "{st}"
    );
    assert!(st.contains("0.0021/(1+1800*s)*exp(-600*s)") && st.contains("study report"));
    // Without the sample time: refused, naming the file and the key.
    expect_failure(
        &mut export(&file, "st", &out, &[]),
        2,
        &["report.json", "ts_s", "--ts-s"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn canal_controllers_become_json_and_c_per_pool() {
    let dir = scratch("toml");
    let file = dir.join("pi.toml");
    std::fs::write(&file, POOLS).unwrap();
    let out = dir.join("new/folder");
    expect_success(&mut export(&file, "json", &out, &[]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("canalid_pi.json")).unwrap())
            .unwrap();
    assert_eq!(v["schema_version"], 1);
    assert_eq!(v["source_kind"], "canal controllers");
    let c = v["controllers"].as_array().unwrap();
    assert_eq!(c.len(), 2);
    assert_eq!(c[0]["params"]["kp"], 2.0);
    assert_eq!(c[0]["params"]["u_min"], 0.0);
    assert_eq!(c[1]["params"]["ts_s"], 120.0);
    let notes = c[0]["design"]["notes"].to_string();
    assert!(
        notes.contains("1.5 m") && notes.contains("0.002 m/s"),
        "{notes}"
    );
    assert!(v["fields"].as_array().unwrap().len() > 20);
    expect_success(&mut export(&file, "c", &out, &[]));
    let h = std::fs::read_to_string(out.join("canalid_pi.h")).unwrap();
    assert!(h.contains("#define CANALID_PI_N_POOLS 2"));
    // --ts-s against the file's: refused.
    expect_failure(
        &mut export(&file, "c", &out, &["--ts-s", "30"]),
        2,
        &["pi.toml", "ts_s"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_inputs_name_the_file_and_the_key() {
    let dir = scratch("bad");
    let out = dir.join("out");
    let put = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    // None of the three kinds.
    let csv = put("data.csv", "time_s,gate,level\n0,1,2\n");
    expect_failure(
        &mut export(&csv, "c", &out, &[]),
        2,
        &["data.csv", "[[pool]]", "report.json"],
    );
    let other = put("other.json", "{\"schema_version\": 1, \"y\": [1, 2]}");
    expect_failure(
        &mut export(&other, "c", &out, &[]),
        2,
        &["other.json", "kp"],
    );
    // A report without a recommended controller.
    let none = put("report.json", &report(None));
    expect_failure(
        &mut export(&none, "c", &out, &["--ts-s", "60"]),
        2,
        &["report.json", "controller.recommended"],
    );
    // A recommended key whose step did not give a result.
    let skipped = put("skipped.json", &report(Some("robust_pi")));
    expect_failure(
        &mut export(&skipped, "c", &out, &["--ts-s", "60"]),
        2,
        &["skipped.json", "controller.robust_pi.status"],
    );
    // Negative and non-finite gains.
    let neg = put("neg.json", "{\"kp\": -1.0, \"ki\": 0.1}");
    expect_failure(
        &mut export(&neg, "c", &out, &["--ts-s", "1"]),
        2,
        &["neg.json", "`kp`"],
    );
    let nan = put("nan.json", "{\"kp\": 1.0, \"ki\": null}");
    expect_failure(
        &mut export(&nan, "c", &out, &["--ts-s", "1"]),
        2,
        &["nan.json", "`ki`"],
    );
    // A tune result without a sample time.
    let cont = put("cont.json", "{\"kp\": 1.0, \"ki\": 0.1, \"wc\": 0.5}");
    expect_failure(
        &mut export(&cont, "c", &out, &[]),
        2,
        &["cont.json", "ts_s", "--ts-s"],
    );
    // A controllers TOML with a missing sample time, and one with a zero integral gain.
    let no_ts = put("no_ts.toml", "[[pool]]\nkp = 1.0\nki = 0.1\n");
    expect_failure(
        &mut export(&no_ts, "c", &out, &[]),
        2,
        &["no_ts.toml", "ts_s"],
    );
    let zero = put("zero.toml", "[[pool]]\nkp = 1.0\nki = 0.0\nts_s = 60.0\n");
    expect_failure(
        &mut export(&zero, "c", &out, &[]),
        2,
        &["zero.toml", "`ki`"],
    );
    // Limits out of order after the flags.
    let ok = put("ok.json", "{\"kp\": 1.0, \"ki\": 0.1}");
    expect_failure(
        &mut export(
            &ok,
            "c",
            &out,
            &["--ts-s", "1", "--u-min", "5", "--u-max", "1"],
        ),
        2,
        &["ok.json", "u_min"],
    );
    expect_failure(
        &mut export(&ok, "c", &out, &["--ts-s", "nan"]),
        2,
        &["--ts-s"],
    );
    // The output folder is a file: refused before any work.
    let file_out = put("taken", "x");
    expect_failure(
        &mut export(&ok, "c", &file_out, &["--ts-s", "1"]),
        2,
        &["--out", "taken"],
    );
    assert!(!out.join("canalid_pi.c").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
