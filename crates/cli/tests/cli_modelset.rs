//! `canalid design`, `steptest` and `modelset` from the command line.

mod common;

use assert_cmd::Command;
use std::path::Path;

fn canalid() -> Command {
    Command::cargo_bin("canalid").unwrap()
}

fn demo(dir: &Path, seed: u64) -> std::path::PathBuf {
    let out = dir.join(format!("demo{seed}"));
    let st = canalid()
        .args(["demo", "--no-study", "--seed", &seed.to_string(), "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(st.status.success());
    out.join("bocal-prbs.csv")
}

#[test]
fn modelset_ranges_contain_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let files: Vec<_> = (1..=3).map(|s| demo(dir.path(), s)).collect();
    let json = dir.path().join("set.json");
    let mut cmd = canalid();
    cmd.arg("modelset");
    for f in &files {
        cmd.arg("--data").arg(f);
    }
    let out = cmd
        .args([
            "--label", "a,b,c", "--input", "gate_cm", "--output", "level", "--time", "time_s",
        ])
        .args([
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
            "--detrend",
            "none",
            "--json",
        ])
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["members"].as_array().unwrap().len(), 3);
    // Truth of eq. (17): K = 0.04012, T1 = 880.3 s, T2 = 81.26 s, delay in [300, 360) s.
    let r = &v["ranges"];
    let inside =
        |key: &str, x: f64| r[key][0].as_f64().unwrap() <= x && x <= r[key][1].as_f64().unwrap();
    assert!(inside("gain", 0.04012), "{r}");
    assert!(inside("t1_s", 880.3), "{r}");
    assert!(inside("t2_s", 81.26), "{r}");
    assert_eq!(r["delay_s"][0].as_f64(), Some(300.0));
    assert_eq!(r["delay_s"][1].as_f64(), Some(360.0));
    // Mismatched labels are bad input.
    let out = canalid()
        .arg("modelset")
        .arg("--data")
        .arg(&files[0])
        .args([
            "--label",
            "a,b",
            "--input",
            "gate_cm",
            "--output",
            "level",
            "--ts",
            "60",
            "--structure",
            "arx",
            "--na",
            "2",
            "--nb",
            "2",
            "--nk",
            "6",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--label names 2 operating points"));
}

#[test]
fn design_prbs_follows_the_rules_and_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("prbs.csv");
    let out = canalid()
        .args([
            "design",
            "prbs",
            "--amplitude",
            "100",
            "--base-interval",
            "600",
            "--max-hold",
            "3000",
            "--duration",
            "25200",
            "--ts",
            "60",
            "--seed",
            "3",
            "--json",
            "-",
            "--out",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["samples"].as_u64(), Some(420));
    for h in v["holds_s"].as_array().unwrap() {
        let h = h.as_f64().unwrap();
        assert!(
            h <= 3000.0 && (h / 600.0).fract() == 0.0 || h < 600.0,
            "hold {h}"
        );
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("time_s,u\n"));
    assert_eq!(text.lines().count(), 421);
    // A base interval that is not a multiple of the sample time is refused.
    let out = canalid()
        .args([
            "design",
            "prbs",
            "--amplitude",
            "100",
            "--base-interval",
            "90",
            "--max-hold",
            "900",
            "--duration",
            "3600",
            "--ts",
            "60",
            "--out",
        ])
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn design_with_target_bandwidth_and_steptest() {
    let dir = tempfile::tempdir().unwrap();
    let data = demo(dir.path(), 1);
    let model = dir.path().join("m.json");
    let st = common::armax(&data)
        .arg("--json")
        .arg(&model)
        .output()
        .unwrap();
    assert!(st.status.success());
    let step = dir.path().join("step.csv");
    let out = canalid()
        .args([
            "design",
            "step",
            "--amplitude",
            "100",
            "--step-time",
            "600",
            "--duration",
            "14400",
            "--ts",
            "60",
            "--json",
            "-",
            "--target-model",
        ])
        .arg(&model)
        .arg("--out")
        .arg(&step)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let wb = v["target"]["bandwidth_rad_s"].as_f64().unwrap();
    // The Bocal model's -3 dB bandwidth: between 1/T1 and 1/T2-ish, about 2e-3 rad/s.
    assert!(wb > 5e-4 && wb < 1e-2, "{wb}");
    // A step test simulated by a Python-free route: a step CSV with a known FOPDT response.
    let st_csv = dir.path().join("steptest.csv");
    let mut text = String::from("time_s,gate,level\n");
    for k in 0..200 {
        let t = k as f64 * 60.0;
        let u = if t >= 600.0 { 100.0 } else { 0.0 };
        let s = t - 600.0 - 300.0;
        let y = 1.0
            + if s > 0.0 {
                0.04 * 100.0 * (1.0 - (-s / 500.0f64).exp())
            } else {
                0.0
            };
        text.push_str(&format!("{t},{u},{y}\n"));
    }
    std::fs::write(&st_csv, text).unwrap();
    let out = canalid()
        .args(["steptest", "--data"])
        .arg(&st_csv)
        .args([
            "--input", "gate", "--output", "level", "--time", "time_s", "--json", "-",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = v["fits"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["model"] == "fopdt")
        .unwrap()
        .clone();
    assert!((f["gain"].as_f64().unwrap() - 0.04).abs() < 1e-6, "{f}");
    assert!(
        (f["time_constants_s"][0].as_f64().unwrap() - 500.0).abs() < 0.1,
        "{f}"
    );
    assert!((f["delay_s"].as_f64().unwrap() - 300.0).abs() < 0.1, "{f}");
    // A record that is not a step is bad input naming the file.
    let out = canalid()
        .args(["steptest", "--data"])
        .arg(&data)
        .args([
            "--input", "gate_cm", "--output", "level", "--time", "time_s",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not a step test") && err.contains("bocal-prbs.csv"),
        "{err}"
    );
}

#[test]
fn uncertainty_bands_and_ellipses() {
    let dir = tempfile::tempdir().unwrap();
    let data = demo(dir.path(), 2);
    let model = dir.path().join("m.json");
    let st = common::armax(&data)
        .arg("--json")
        .arg(&model)
        .output()
        .unwrap();
    assert!(st.status.success());
    let ell = dir.path().join("e.svg");
    let out = canalid()
        .args(["uncertainty", "--model"])
        .arg(&model)
        .args([
            "--pair",
            "a1,a2",
            "--samples",
            "300",
            "--json",
            "-",
            "--plot-ellipses",
        ])
        .arg(&ell)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["dof"].as_u64(), Some(6));
    // chi2_6(0.95) = 12.5916
    assert!((v["rho"].as_f64().unwrap() - 12.5916).abs() < 1e-3);
    let lo = v["step"]["lower"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .as_f64()
        .unwrap();
    let hi = v["step"]["upper"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .as_f64()
        .unwrap();
    assert!(
        lo < 0.04012 && 0.04012 < hi,
        "the true gain lies in the band: [{lo}, {hi}]"
    );
    assert!(ell.exists());
    let out = canalid()
        .args(["uncertainty", "--model"])
        .arg(&model)
        .args(["--pair", "a1,zz"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("a1, a2, b1, b2, c1, c2"));
}
