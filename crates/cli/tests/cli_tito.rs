//! `canalid tito fit` and TITO model files: three parameters of the closed-loop model
//! recovered from a simulated gate step (paper 001, sec. 4), bad input named.

mod common;

use canalid_data::rng::Rng;
use canalid_design::tito::{paper_pid, pump_loop_response};
use canalid_lti::continuous::builtin;
use common::canalid;
use serde_json::Value;
use std::path::Path;

/// A 5 mm gate step at t = 10 s, 120 s at 0.2 s, through Table 2's model with
/// K22, TA22, tau22 changed to `truth`, levels around 60 mm plus noise of std `sigma`.
fn experiment(dir: &Path, truth: [f64; 3], sigma: f64, seed: u64) -> std::path::PathBuf {
    let m = builtin("paper001-table2")
        .unwrap()
        .with_parameter("K22", truth[0])
        .unwrap()
        .with_parameter("TA22", truth[1])
        .unwrap()
        .with_parameter("tau22", truth[2])
        .unwrap();
    let dt = 0.2;
    let n = 600;
    let du: Vec<f64> = (0..=n).map(|k| if k >= 50 { 5.0 } else { 0.0 }).collect();
    let y = pump_loop_response(&m, &paper_pid(), &du, dt, None).unwrap();
    let mut rng = Rng::new(seed);
    let mut text = String::from("t,gate_mm,level_mm\n");
    for k in 0..=n {
        text.push_str(&format!(
            "{},{},{}\n",
            k as f64 * dt,
            35.0 + du[k],
            60.0 + y[k] + sigma * rng.normal()
        ));
    }
    let p = dir.join("step.csv");
    std::fs::write(&p, text).unwrap();
    p
}

fn fit_json(data: &Path, extra: &[&str]) -> Value {
    let out = canalid()
        .args(["tito", "fit", "--model", "paper001-table2", "--data"])
        .arg(data)
        .args(["--time", "t", "--input", "gate_mm", "--output", "level_mm"])
        .args(["--free", "K22,TA22,tau22", "--json", "-"])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn three_parameters_of_the_closed_loop_model_are_recovered() {
    // The start is Table 2 (0.291, 1.5, 4.05); the truth moves all three. With noise of
    // 1 % of the final change (0.75 mm) the estimates must fall within 4 std of the truth
    // and E must drop well below its value at the start.
    let dir = tempfile::tempdir().unwrap();
    let truth = [0.4, 2.2, 3.7];
    let data = experiment(dir.path(), truth, 0.0075, 3);
    let model_file = dir.path().join("fitted.toml");
    let plot = dir.path().join("fit.svg");
    let v = fit_json(
        &data,
        &[
            "--write-model",
            model_file.to_str().unwrap(),
            "--plot",
            plot.to_str().unwrap(),
        ],
    );
    let free = v["free"].as_array().unwrap();
    assert_eq!(free.len(), 3);
    for (p, want) in free.iter().zip(truth) {
        let (x, sd) = (p["value"].as_f64().unwrap(), p["std"].as_f64().unwrap());
        assert!(
            (x - want).abs() < 4.0 * sd,
            "{}: {x} +/- {sd}, truth {want}",
            p["name"]
        );
    }
    assert!(v["E"].as_f64().unwrap() < 0.3 * v["e_start"].as_f64().unwrap());
    assert!(v["simulation_error_estimate"].as_f64().unwrap() < 1e-3);
    // The 17 others are reported as fixed, at Table 2's values.
    let fixed = v["fixed"].as_object().unwrap();
    assert_eq!(fixed["K11"].as_f64(), Some(2.056));
    assert!(!fixed.contains_key("K22"));
    assert!(plot.is_file());
    // The written model reads back and reproduces the fitted parameters.
    let again = canalid()
        .args(["tito", "fit", "--model"])
        .arg(&model_file)
        .arg("--data")
        .arg(&data)
        .args(["--time", "t", "--input", "gate_mm", "--output", "level_mm"])
        .args(["--free", "K22", "--json", "-"])
        .output()
        .unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let w: Value = serde_json::from_slice(&again.stdout).unwrap();
    let k_start = w["free"][0]["start"].as_f64().unwrap();
    assert!((k_start - free[0]["value"].as_f64().unwrap()).abs() < 1e-12);
}

#[test]
fn bad_fit_requests_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let data = experiment(dir.path(), [0.291, 1.5, 4.05], 0.0, 1);
    for (args, needle) in [
        (vec!["--free", "Q22"], "Q22"),
        (vec!["--free", "K22,K22"], "twice"),
        (
            vec!["--free", "K22", "--bounds", "tau22=1..2"],
            "--bounds `tau22`",
        ),
        (vec!["--free", "K22", "--bounds", "K22=2..1"], "lower bound"),
        (
            vec!["--free", "K22", "--bounds", "K22=1..2"],
            "outside the bounds",
        ),
        (
            vec!["--free", "K22", "--bounds", "K22=x..2"],
            "not a number",
        ),
    ] {
        let out = canalid()
            .args(["tito", "fit", "--model", "paper001-table2", "--data"])
            .arg(&data)
            .args(["--time", "t", "--input", "gate_mm", "--output", "level_mm"])
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // A model file with a mistake names the file and the key.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[g11]\nk = 2\nt = 1\nalfa = 0.9\n").unwrap();
    let out = canalid()
        .args(["tito", "fit", "--model"])
        .arg(&bad)
        .arg("--data")
        .arg(&data)
        .args([
            "--time", "t", "--input", "gate_mm", "--output", "level_mm", "--free", "K22",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("g11.alfa"),
        "{err}"
    );
}

#[test]
fn model_files_drive_tito_step_and_freq_like_the_built_in() {
    // Table 2 written as a model file (parameters and one expression element) gives the
    // same step as the built-in name; eq. (14) with --pade 1 shows its error.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("t2.toml");
    std::fs::write(
        &file,
        "name = \"table 2 as a file\"\n\
         [g11]\nk = 2.056\nt = 4.0\nalpha = 0.91\ntau = 1.05\n\
         [g12]\nexpression = \"-0.3563/(1+2.7*s^1.03)*exp(-0.45*s)\"\n\
         [g21]\nk = 0.8653\nt = 3.7\nalpha = 0.89\ntau = 5.4\n\
         [g22]\nk = 0.291\nt = 1.5\nalpha = 1.1\nbeta = 0.88\ntau = 4.05\n",
    )
    .unwrap();
    let run = |model: &str, extra: &[&str]| -> Value {
        let out = canalid()
            .args([
                "tito", "step", "--model", model, "--input", "u2", "--output", "y2",
            ])
            .args([
                "--close-pump-loop",
                "--t-end",
                "60",
                "--band",
                "0.05",
                "--json",
                "-",
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let a = run("paper001-table2", &["--pade", "1"]);
    let b = run(file.to_str().unwrap(), &[]);
    for k in ["settling_time_s", "peak", "iae"] {
        assert_eq!(a[k], b[k], "{k}");
    }
    assert_eq!(b["model"], "table 2 as a file");
    // Eq. (14): a real but small error (1.3e-3 on a peak of 0.157), far above the
    // simulation's own estimate.
    let p = &a["pade"];
    let d = p["max_abs_difference"].as_f64().unwrap();
    assert!(d > 1e-3 && d < 2e-3, "{d}");
    assert!(p["error_estimate"].as_f64().unwrap() < 1e-4);
    assert_eq!(p["order"], 1);
    // Frequency response from the file too.
    let out = canalid()
        .args(["tito", "freq", "--model"])
        .arg(&file)
        .args(["--points", "5", "--json", "-"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Bad requests.
    for (args, needle) in [
        (vec!["--model", "missing.toml"], "no such model file"),
        (
            vec!["--model", "paper001-table2", "--pade", "0"],
            "--pade 0",
        ),
    ] {
        let out = canalid()
            .args([
                "tito",
                "step",
                "--input",
                "u2",
                "--output",
                "y2",
                "--close-pump-loop",
            ])
            .args(["--t-end", "60", "--band", "0.05"])
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{args:?}"
        );
    }
}
