//! Interconnections of delayed blocks on the command line: `canalid simulate` and
//! `canalid freq` with sums of differently delayed terms and `feedback(G, H)`.

mod common;

use common::canalid;
use serde_json::Value;

fn json(args: &[&str]) -> Value {
    let out = canalid().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn a_sum_of_delayed_paths_is_simulated_exactly() {
    let v = json(&[
        "simulate",
        "--model",
        "2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)",
        "--step",
        "--t-end",
        "20",
        "--dt",
        "0.5",
        "--json",
        "-",
    ]);
    let (t, y) = (f64s(&v["t"]), f64s(&v["y"]));
    assert_eq!(t.len(), 41);
    for (t, y) in t.iter().zip(&y) {
        let a = if *t > 1.0 {
            2.0 * (1.0 - (-(t - 1.0) / 3.0).exp())
        } else {
            0.0
        };
        let b = if *t > 4.0 {
            -0.5 * (1.0 - (-(t - 4.0)).exp())
        } else {
            0.0
        };
        assert!((y - a - b).abs() < 1e-12, "t {t}");
    }
    assert_eq!(v["error_estimate"].as_f64(), Some(0.0));
}

#[test]
fn feedback_in_an_expression_is_the_closed_loop_of_canalid_step() {
    // simulate feedback(C G, 1) and `canalid step` on the same loop: the same scheme, so
    // the same numbers (step reports at dt/2, simulate at dt).
    let g = "2.056/(1+4*s^0.91)*exp(-1.05*s)";
    let c = "(1.051*s+0.3175)/s";
    let v = json(&[
        "simulate",
        "--model",
        &format!("feedback({c}*{g}, 1)"),
        "--step",
        "--t-end",
        "40",
        "--dt",
        "0.04",
        "--json",
        "-",
    ]);
    let w = json(&[
        "step",
        "--plant",
        g,
        "--controller",
        c,
        "--t-end",
        "40",
        "--band",
        "0.05",
        "--dt",
        "0.04",
        "--with-response",
        "--json",
        "-",
    ]);
    let (y, ys) = (f64s(&v["y"]), f64s(&w["y"]));
    assert_eq!(2 * (y.len() - 1), ys.len() - 1);
    for k in 0..y.len() {
        assert!((y[k] - ys[2 * k]).abs() < 1e-10, "k {k}");
    }
    // The frequency response of the loop is T = L/(1+L) from `canalid freq` of L.
    let f = json(&[
        "freq",
        "--model",
        &format!("feedback({c}*{g}, 1)"),
        "--w-min",
        "0.01",
        "--w-max",
        "10",
        "--points",
        "50",
        "--json",
        "-",
    ]);
    let l = json(&[
        "freq",
        "--model",
        &format!("{c}*{g}"),
        "--w-min",
        "0.01",
        "--w-max",
        "10",
        "--points",
        "50",
        "--json",
        "-",
    ]);
    let (mt, ml, pl) = (
        f64s(&f["magnitude"]),
        f64s(&l["magnitude"]),
        f64s(&l["phase_deg"]),
    );
    let pt = f64s(&f["phase_deg"]);
    for k in 0..50 {
        let lv = num_complex::Complex64::from_polar(ml[k], pl[k].to_radians());
        let tv = lv / (1.0 + lv);
        assert!((mt[k] - tv.norm()).abs() < 1e-10 * tv.norm(), "k {k}");
        let d = (pt[k] - tv.arg().to_degrees()).rem_euclid(360.0);
        assert!(d < 1e-7 || 360.0 - d < 1e-7, "k {k}: {d}");
    }
}

#[test]
fn interconnection_errors() {
    for (args, code, needle) in [
        (
            vec!["--model", "feedback(2/s*exp(-1*s), 1)", "--step"],
            1,
            "unstable",
        ),
        (
            vec!["--model", "feedback(1/s*exp(-1*s), 1)", "--impulse"],
            2,
            "--step",
        ),
        (
            vec!["--model", "feedback(1/s*exp(-1*s), 1", "--step"],
            2,
            "missing `)`",
        ),
        (vec!["--model", "feedback(1/s, 1, 3)", "--step"], 2, "sign"),
        (
            vec!["--model", "feedback(1*exp(-1*s), 1)", "--step"],
            1,
            "neutral",
        ),
    ] {
        let out = canalid()
            .arg("simulate")
            .args(&args)
            .args(["--t-end", "10"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(code), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn step_takes_a_plant_with_several_delayed_paths() {
    // The loop of a PI around two delayed paths: y agrees with `simulate` of
    // feedback(C*G, 1) (another diagram of the same model, with another held signal) within
    // the two step-halving estimates, u ends at 1/G(0) = 1/1.5, and the margins come from
    // the quasi-rational loop (the delay margin is checked against stability in the design
    // crate's tests).
    let g = "2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)";
    let c = "(0.4*s+0.1)/s";
    let v = json(&[
        "step",
        "--plant",
        g,
        "--controller",
        c,
        "--t-end",
        "120",
        "--band",
        "0.05",
        "--with-response",
        "--json",
        "-",
    ]);
    assert_eq!(v["plant_kind"], "interconnection");
    let w = json(&[
        "simulate",
        "--model",
        &format!("feedback({c}*({g}), 1)"),
        "--step",
        "--t-end",
        "120",
        "--dt",
        "0.12",
        "--json",
        "-",
    ]);
    let (y, ys) = (f64s(&v["y"]), f64s(&w["y"]));
    let tol = v["error_estimate"].as_f64().unwrap() + w["error_estimate"].as_f64().unwrap();
    assert!(tol < 1e-3, "{tol}");
    for k in 0..ys.len() {
        assert!(
            (y[2 * k] - ys[k]).abs() <= tol,
            "k {k}: {} vs {}",
            y[2 * k],
            ys[k]
        );
    }
    let u = f64s(&v["u"]);
    assert!(
        (u.last().unwrap() - 1.0 / 1.5).abs() < 2e-3,
        "{}",
        u.last().unwrap()
    );
    assert_eq!(v["final_value"].as_f64(), Some(1.0));
    let m = &v["margins"];
    assert!(m["phase_margin_deg"].as_f64().unwrap() > 0.0);
    assert!(m["delay_margin_s"].as_f64().unwrap() > 0.0);
    let out = canalid()
        .args([
            "step",
            "--plant",
            g,
            "--controller",
            c,
            "--t-end",
            "120",
            "--band",
            "0.05",
        ])
        .args(["--pade", "2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("several delayed paths"));
}

#[test]
fn tune_pi_on_a_plant_with_several_delayed_paths() {
    // The phase-margin condition on the exact response of the two-path plant, the sweep on
    // its diagram; `canalid step` with the chosen PI reproduces the settling time, and the
    // loop's margins give back the asked phase margin.
    let g = "2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)";
    let t = json(&[
        "tune",
        "pi",
        "--plant",
        g,
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0..0.5",
        "--wc-step",
        "0.02",
        "--json",
        "-",
    ]);
    assert!((t["margins"]["phase_margin_deg"].as_f64().unwrap() - 60.0).abs() < 1e-6);
    let c = t["controller"].as_str().unwrap();
    let s = json(&[
        "step",
        "--plant",
        g,
        "--controller",
        c,
        "--t-end",
        "120",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    let (a, b) = (
        t["settling_time_s"].as_f64().unwrap(),
        s["settling_time_s"].as_f64().unwrap(),
    );
    // Different horizons and steps (the sweep's accurate run against step's defaults): both
    // within their error estimates of the converged value, so within 1 %.
    assert!((a - b).abs() < 0.01 * a, "{a} vs {b}");
    assert!(t["sweep"].as_array().unwrap().len() >= 20);
}
