//! `canalid tune pi --refine` and `canalid tune pi --robust --refine` end to end (issue 5):
//! the grid's answer kept under `grid_optimum`, the refined one checked with `canalid step`.

mod common;

use common::*;
use serde_json::Value;

fn json_of(args: &[&str]) -> Value {
    let out = canalid().args(args).output().expect("run canalid");
    assert!(
        out.status.success(),
        "{args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

const G: &str = "2.056/(1+5.041*s)*exp(-1.05*s)";

fn tune(extra: &[&str]) -> Value {
    let mut args = vec![
        "tune",
        "pi",
        "--plant",
        G,
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0..1",
        "--wc-step",
        "0.01",
        "--json",
        "-",
    ];
    args.extend_from_slice(extra);
    json_of(&args)
}

/// Settling time of `canalid step` with the refinement's horizon and step.
fn step_ts(controller: &str, t_end: f64, dt: f64) -> f64 {
    let s = json_of(&[
        "step",
        "--plant",
        G,
        "--controller",
        controller,
        "--t-end",
        &t_end.to_string(),
        "--dt",
        &dt.to_string(),
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    s["settling_time_s"].as_f64().unwrap()
}

#[test]
fn refine_keeps_the_grid_answer_and_finds_a_faster_pi_at_the_jump() {
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("fig10.svg");
    let plain = tune(&[]);
    let v = tune(&["--refine", "--plot", plot.to_str().unwrap()]);
    assert!(plain.get("grid_optimum").is_none() && plain.get("refinement").is_none());
    // The grid's answer, unchanged, under grid_optimum; the sweep is the grid's.
    for k in ["kp", "ki", "wc", "settling_time_s", "peak", "control_peak"] {
        assert_eq!(v["grid_optimum"][k], plain[k], "{k}");
    }
    assert_eq!(v["sweep"], plain["sweep"]);
    assert_eq!(plain["wc"].as_f64(), Some(0.56));
    let r = &v["refinement"];
    let (ts, grid_ts) = (
        v["settling_time_s"].as_f64().unwrap(),
        plain["settling_time_s"].as_f64().unwrap(),
    );
    let wc = v["wc"].as_f64().unwrap();
    println!(
        "refined w_c {wc}: {ts} s (grid {grid_ts} s), {} evaluations",
        r["evaluations"]
    );
    assert!(ts < grid_ts && r["improved"] == Value::Bool(true));
    let iv: Vec<f64> = r["interval"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((iv[0] - 0.55).abs() < 1e-12 && (iv[1] - 0.57).abs() < 1e-12);
    assert!(wc > iv[0] && wc < iv[1]);
    assert!((r["wc_tolerance"].as_f64().unwrap() - 0.56e-6).abs() < 1e-15);
    assert!(r["evaluations"].as_u64().unwrap() > 10);
    // `canalid step` with the same horizon and step reproduces the refined settling time;
    // the first point past the located jump (in `points`) settles more than 1 s later.
    let (h, dt) = (
        r["horizon_s"].as_f64().unwrap(),
        r["horizon_s"].as_f64().unwrap() / 2000.0,
    );
    let again = step_ts(v["controller"].as_str().unwrap(), h, dt);
    assert!((again - ts).abs() < 1e-9, "{again} vs {ts}");
    let after = r["jump"]["wc_after"].as_f64().unwrap();
    assert!(after > wc && after - wc <= r["wc_tolerance"].as_f64().unwrap());
    let p = r["points"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["wc"].as_f64() == Some(after))
        .unwrap();
    let c = format!(
        "({}*s+{})/s",
        p["kp"].as_f64().unwrap(),
        p["ki"].as_f64().unwrap()
    );
    let past = step_ts(&c, h, dt);
    assert!(past > ts + 1.0, "{past} vs {ts}");
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
}

#[test]
fn refine_flags_are_checked() {
    let base = [
        "tune",
        "pi",
        "--plant",
        G,
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0.5..0.6",
    ];
    let mut cmd = canalid();
    cmd.args(base).args(["--refine", "--refine-tol", "0.5"]);
    expect_failure(&mut cmd, 2, &["--refine-tol 0.5", "between 1e-12 and 1e-2"]);
    let mut cmd = canalid();
    cmd.args(base).args(["--refine-tol", "1e-6"]);
    expect_failure(&mut cmd, 2, &["--refine"]);
}

#[test]
fn robust_refine_keeps_the_margins_on_every_member() {
    let set = "2.056/(1+5.041*s)*exp(-1.05*s);2.4/(1+6*s)*exp(-1.3*s)";
    let args = [
        "tune",
        "pi",
        "--robust",
        "--plants",
        set,
        "--phase-margin",
        "55",
        "--gain-margin",
        "2.5",
        "--band",
        "0.05",
        "--wc",
        "0.3..0.5",
        "--wc-step",
        "0.04",
        "--design-pm",
        "60..70",
        "--json",
        "-",
    ];
    let plain = json_of(&args);
    let mut with = args.to_vec();
    // A coarse tolerance keeps the test short (every point is 2 accurate simulations).
    with.extend_from_slice(&["--refine", "--refine-tol", "1e-3"]);
    let v = json_of(&with);
    for k in ["kp", "ki", "wc", "design_pm_deg", "worst_settling_time_s"] {
        assert_eq!(v["grid_optimum"][k], plain[k], "{k}");
    }
    let (ts, grid_ts) = (
        v["worst_settling_time_s"].as_f64().unwrap(),
        plain["worst_settling_time_s"].as_f64().unwrap(),
    );
    let r = &v["refinement"];
    println!(
        "robust: grid {grid_ts} s, refined {ts} s at w_c {} PM {} ({} points, boundary {})",
        v["wc"], v["design_pm_deg"], r["evaluations"], r["boundary"]
    );
    assert!(ts <= grid_ts);
    for m in v["members"].as_array().unwrap() {
        assert!(
            m["phase_margin_deg"].as_f64().unwrap() >= 55.0 - 1e-6,
            "{m}"
        );
        assert!(m["gain_margin"].as_f64().is_none_or(|g| g >= 2.5), "{m}");
    }
    // The report (on the longest member horizon) agrees with the refinement's worst case.
    let worst = v["worst"]["settling_time_s"].as_f64().unwrap();
    assert!((worst - ts).abs() < 2e-3 * ts, "{worst} vs {ts}");
    // The refined point lies in the grid cell of the grid optimum.
    let cell = |k: &str| -> Vec<f64> {
        r[k].as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (w, p) = (cell("wc_interval"), cell("design_pm_interval"));
    let (wc, pm) = (
        v["wc"].as_f64().unwrap(),
        v["design_pm_deg"].as_f64().unwrap(),
    );
    assert!(
        w[0] <= wc && wc <= w[1] && p[0] <= pm && pm <= p[1],
        "{w:?} {p:?}"
    );
}
