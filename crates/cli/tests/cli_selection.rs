//! Issue 10 on the command line: admissible choices, honest FIT and preprocessing, and the
//! refusals (exit 2, the message naming the flag and the fix). Fixed seeds.

mod common;

use canalid_data::PrbsSpec;
use canalid_ident::synthetic::{paper000_eq17, simulate_with_noise};
use common::*;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("a temporary folder")
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Writes `time_s,gate_cm,level` at 60 s.
fn write_record(dir: &Path, name: &str, u: &[f64], y: &[f64]) -> PathBuf {
    let mut lines = vec!["time_s,gate_cm,level".to_string()];
    for (k, (a, b)) in u.iter().zip(y).enumerate() {
        lines.push(format!("{},{a},{b}", 60 * k));
    }
    write_lines(dir, name, &lines)
}

fn prbs(hours: f64, seed: u64) -> Vec<f64> {
    PrbsSpec {
        amplitude: 100.0,
        base_interval_s: 600.0,
        max_hold_s: 3000.0,
        duration_s: hours * 3600.0,
        sample_time_s: 60.0,
        seed,
    }
    .generate()
    .unwrap()
}

/// FIT % as MATLAB's compare defines it, written out here.
fn fit(y: &[f64], yhat: &[f64]) -> f64 {
    let m = y.iter().sum::<f64>() / y.len() as f64;
    let e: f64 = y.iter().zip(yhat).map(|(a, b)| (a - b) * (a - b)).sum();
    let d: f64 = y.iter().map(|a| (a - m) * (a - m)).sum();
    100.0 * (1.0 - (e / d).sqrt())
}

fn oe226(cmd: &mut assert_cmd::Command) -> &mut assert_cmd::Command {
    cmd.args(["--structure", "oe", "--nb", "2", "--nf", "2", "--nk", "6"])
}

#[test]
fn a_short_validation_part_is_refused_naming_the_fixes() {
    // 420 samples, 0.97 estimates: 13 validation samples, below max(20, 4 x 6).
    let mut cmd = armax(demo_csv());
    cmd.args(["--split", "0.97"]);
    expect_failure(
        &mut cmd,
        2,
        &[
            "--split",
            "13 samples",
            "at least 24",
            "--validation-data FILE",
            "--split all",
        ],
    );
    // A separate validation record that is too short names that flag.
    let d = tmp();
    let lines = demo_lines();
    let mut short = vec![lines[0].clone()];
    for k in 0..10 {
        short.push(format!("{},{},0.1", 60 * k, [100, -100][k % 2]));
    }
    let short = write_lines(d.path(), "short_val.csv", &short);
    let mut cmd = armax(demo_csv());
    cmd.arg("--validation-data").arg(&short);
    expect_failure(
        &mut cmd,
        2,
        &["--validation-data", "10 samples", "--split all"],
    );
}

#[test]
fn split_all_and_a_separate_validation_record() {
    let d = tmp();
    let out = d.path().join("all.json");
    let mut cmd = armax(demo_csv());
    cmd.args(["--split", "all", "--json"]).arg(&out);
    expect_success(&mut cmd);
    let v = read_json(&out);
    assert_eq!(v["n_estimation"], 420);
    assert_eq!(v["n_validation"], 0);
    assert!(v["fit_percent"]["validation"].is_null());
    // Estimate on the first 300 rows' file, validate on the last 120 rows as another file.
    let lines = demo_lines();
    let est = write_lines(d.path(), "est.csv", &lines[..301]);
    let mut val_lines = vec![lines[0].clone()];
    val_lines.extend_from_slice(&lines[301..]);
    let val = write_lines(d.path(), "val.csv", &val_lines);
    let out = d.path().join("sep.json");
    let mut cmd = armax(&est);
    cmd.arg("--validation-data")
        .arg(&val)
        .arg("--json")
        .arg(&out);
    expect_success(&mut cmd);
    let v = read_json(&out);
    assert_eq!(v["n_estimation"], 300);
    assert_eq!(v["n_validation"], 120);
    let f = &v["fit_percent"];
    assert_eq!(f["initial_condition"], "estimate");
    assert_eq!(f["separate_validation"], true);
    let sep = f["validation"].as_f64().unwrap();
    // The same split inside one file, state carried: the estimate is the same model (same
    // 300 samples, same means), and the two FITs differ only by the validation part's own
    // operating point and initial state: a few points at most.
    let out = d.path().join("split.json");
    let mut cmd = armax(demo_csv());
    cmd.args(["--split", "300", "--json"]).arg(&out);
    expect_success(&mut cmd);
    let w = read_json(&out);
    assert_eq!(w["A"], v["A"]);
    assert_eq!(w["fit_percent"]["initial_condition"], "carry");
    let carried = w["fit_percent"]["validation"].as_f64().unwrap();
    assert!((sep - carried).abs() < 3.0, "{sep} vs {carried}");
    // --split and --validation-data together: clap refuses (exit 2, both flags named).
    let mut cmd = armax(&est);
    cmd.args(["--split", "0.5", "--validation-data"]).arg(&val);
    let o = cmd.output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--validation-data") && err.contains("--split"),
        "{err}"
    );
}

#[test]
fn an_integrating_pool_needs_allow_unstable_and_is_then_simulated_honestly() {
    // y(t) = y(t-1) + 0.002 u(t-3): an integrator, noise-free so that ARX finds it exactly.
    let u = prbs(7.0, 5);
    let mut y = vec![0.0; u.len()];
    for t in 1..u.len() {
        y[t] = y[t - 1] + if t >= 3 { 0.002 * u[t - 3] } else { 0.0 };
    }
    let d = tmp();
    let file = write_record(d.path(), "integrator.csv", &u, &y);
    let search = |cmd: &mut assert_cmd::Command| {
        cmd.args([
            "--search",
            "--structure",
            "arx",
            "--na",
            "1",
            "--nb",
            "1",
            "--nk",
            "3",
            "--detrend",
            "none",
        ]);
    };
    let mut cmd = identify(&file);
    search(&mut cmd);
    expect_failure(
        &mut cmd,
        2,
        &["is admissible", "none of the 1", "A F", "--allow-unstable"],
    );
    let out = d.path().join("int.json");
    let mut cmd = identify(&file);
    search(&mut cmd);
    cmd.args(["--allow-unstable", "--json"]).arg(&out);
    let (stdout, _) = expect_success(&mut cmd);
    assert!(
        stdout.contains("ranked with the others (--allow-unstable)"),
        "{stdout}"
    );
    let v = read_json(&out);
    assert_eq!(v["allow_unstable"], true);
    let b = &v["best"];
    assert_eq!(b["admissible"], false);
    assert!((b["A"][1].as_f64().unwrap() + 1.0).abs() < 1e-9);
    // Carried on from the record start, the integrator reproduces the record.
    assert!(b["fit_percent"]["validation"].as_f64().unwrap() > 99.9);
}

#[test]
fn resampling_over_an_outage_warns_with_the_span() {
    // The demo record without 30 rows (a 30 min outage, 7 % of the record).
    let lines = demo_lines();
    let mut cut = lines[..150].to_vec();
    cut.extend_from_slice(&lines[180..]);
    let d = tmp();
    let file = write_lines(d.path(), "outage.csv", &cut);
    let out = d.path().join("r.json");
    let mut cmd = armax(&file);
    cmd.args(["--resample", "--json"]).arg(&out);
    let (stdout, _) = expect_success(&mut cmd);
    assert!(stdout.contains("warning: --resample"), "{stdout}");
    let v = read_json(&out);
    let w: Vec<&str> = v["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    // File lines 151..180 (samples 149..178, 8940 s .. 10680 s) are missing: 30 filled.
    assert!(
        w.iter()
            .any(|m| m.contains("30 samples in a row were interpolated at 8940 s to 10680 s")),
        "{w:?}"
    );
    assert!(w.iter().any(|m| m.contains("more than 2 %")), "{w:?}");
    // Without an outage, no such warning.
    let out = d.path().join("ok.json");
    let mut cmd = armax(demo_csv());
    cmd.args(["--resample", "--json"]).arg(&out);
    expect_success(&mut cmd);
    let v = read_json(&out);
    assert!(!v["warnings"].to_string().contains("--resample"));
}

#[test]
fn linear_detrend_on_a_drifting_level_scores_like_the_truth_and_the_figure_agrees() {
    // Eq. (17)'s plant as OE(2,2,6) in cm, the level drifting 0.5 cm/h over 8 h, a PRBS
    // gate, white noise of 0.05 cm, on a 200 cm operating point.
    let truth = paper000_eq17();
    let u = prbs(8.0, 4);
    let n = u.len();
    let clean = truth.simulate(&u);
    let noise = simulate_with_noise(&truth, &vec![0.0; n], 0.05, 9).e;
    let drift: Vec<f64> = (0..n).map(|k| 0.5 * k as f64 / 60.0).collect();
    let gate: Vec<f64> = u.iter().map(|v| 150.0 + v).collect();
    let level: Vec<f64> = (0..n)
        .map(|k| 200.0 + clean[k] + drift[k] + noise[k])
        .collect();
    let d = tmp();
    let file = write_record(d.path(), "drift.csv", &gate, &level);
    let out = d.path().join("drift.json");
    let svg = d.path().join("drift.svg");
    let mut cmd = identify(&file);
    oe226(&mut cmd)
        .args(["--detrend", "linear", "--json"])
        .arg(&out)
        .arg("--plot")
        .arg(&svg);
    expect_success(&mut cmd);
    let v = read_json(&out);
    let ne = v["n_estimation"].as_u64().unwrap() as usize;
    let reported = v["fit_percent"]["validation"].as_f64().unwrap();
    // The true model's FIT: its simulation against the level with the true drift and
    // operating point removed.
    let y_true: Vec<f64> = (ne..n).map(|k| level[k] - 200.0 - drift[k]).collect();
    let f_truth = fit(&y_true, &clean[ne..]);
    eprintln!("--detrend linear: FIT {reported:.2} %, truth {f_truth:.2} %");
    assert!((reported - f_truth).abs() < 5.0, "{reported} vs {f_truth}");
    // The figure's legend shows exactly the reported FIT.
    let text = std::fs::read_to_string(&svg).unwrap();
    let legend = format!("(fit {reported:.2} %)");
    assert!(text.contains(&legend), "no {legend} in the figure");
}

#[test]
fn aicc_ranking_and_the_table_columns() {
    let d = tmp();
    let out = d.path().join("aicc.json");
    let mut cmd = identify(demo_csv());
    cmd.args([
        "--search",
        "--structure",
        "arx,armax",
        "--na",
        "1..3",
        "--nb",
        "1..2",
        "--nc",
        "1..2",
        "--nk",
        "5..7",
        "--split",
        "300",
        "--rank-by",
        "aicc",
        "--json",
    ])
    .arg(&out);
    let (stdout, _) = expect_success(&mut cmd);
    assert!(stdout.contains("ranked by aicc"), "{stdout}");
    let v = read_json(&out);
    assert_eq!(v["ranked_by"], "aicc");
    let b = &v["best"];
    assert_eq!(b["residual_tests"]["pass"], true);
    assert_eq!(b["admissible"], true);
    let ic = &b["information_criteria"];
    // AICc = AIC + 2d(d+1)/(N(N-d-1)) with d counting the initial state too.
    let (dd, nn) = (
        ic["n_coefficients"].as_f64().unwrap(),
        ic["n_samples"].as_f64().unwrap(),
    );
    assert!(dd > b["parameters"].as_array().unwrap().len() as f64);
    let want = ic["aic"].as_f64().unwrap() + 2.0 * dd * (dd + 1.0) / (nn * (nn - dd - 1.0));
    assert!((ic["aicc"].as_f64().unwrap() - want).abs() < 1e-12);
}
