//! `canalid step` and `canalid tune pi` end to end (issue 5): the JSON keys scripts rely on,
//! paper 001's eq. (17) from the sweep, unstable loops and bad input.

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

fn status_and_stderr(args: &[&str]) -> (i32, String) {
    let out = canalid().args(args).output().expect("run canalid");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn step_json_has_the_issue_keys_and_table4_values() {
    let v = json_of(&[
        "step",
        "--plant",
        "2.056/(1+4.0*s^0.91)*exp(-1.05*s)",
        "--controller",
        "(1.051*s+0.3175)/s",
        "--t-end",
        "40",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    for key in [
        "final_value",
        "peak",
        "peak_time_s",
        "overshoot_percent",
        "settling_time_s",
        "rise_time_s",
        "iae",
        "ise",
        "control_peak",
        "margins",
    ] {
        assert!(v.get(key).is_some(), "missing {key}: {v}");
    }
    assert_eq!(v["final_value"].as_f64(), Some(1.0));
    // Converged values (two methods, tests of canalid-design): 5.6134 s and 1.06110.
    assert!((v["settling_time_s"].as_f64().unwrap() - 5.6134).abs() < 1e-3);
    assert!((v["peak"].as_f64().unwrap() - 1.06110).abs() < 1e-4);
    // The control peak is Kp + Ki tau (u ramps during the delay, before y moves), sampled
    // on the result's grid of 0.02 s: within Ki * 0.02.
    let up = v["control_peak"].as_f64().unwrap();
    assert!((up - (1.051 + 0.3175 * 1.05)).abs() < 0.3175 * 0.02, "{up}");
    assert_eq!(v["dt"].as_f64(), Some(0.02));
}

#[test]
fn tune_pi_reproduces_eq17_from_the_sweep() {
    let v = json_of(&[
        "tune",
        "pi",
        "--plant",
        "2.056/(1+5.041*s)*exp(-1.05*s)",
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
    ]);
    assert!(
        (v["wc"].as_f64().unwrap() - 0.56).abs() < 1e-12,
        "{}",
        v["wc"]
    );
    assert!((v["kp"].as_f64().unwrap() - 1.401).abs() < 5e-4);
    assert!((v["ki"].as_f64().unwrap() - 0.2223).abs() < 5e-5);
    for key in ["settling_time_s", "peak", "sweep"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    let sweep = v["sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), 100);
    assert!(sweep.iter().any(|p| p["status"] == "infeasible"));
}

#[test]
fn unstable_loops_and_bad_input() {
    let (code, err) = status_and_stderr(&[
        "step",
        "--plant",
        "exp(-s)/s",
        "--controller",
        "1.6",
        "--t-end",
        "30",
        "--band",
        "0.05",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("unstable"), "{err}");
    let (code, err) = status_and_stderr(&[
        "step",
        "--plant",
        "1/(1+s",
        "--controller",
        "1",
        "--t-end",
        "30",
        "--band",
        "0.05",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--plant") && err.contains('^'), "{err}");
    let (code, err) = status_and_stderr(&[
        "step",
        "--plant",
        "1/(1+s)",
        "--controller",
        "1",
        "--t-end",
        "30",
        "--band",
        "2",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--band"), "{err}");
    let (code, err) = status_and_stderr(&[
        "tune",
        "pi",
        "--plant",
        "1/(1+s)",
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "1..x",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--wc"), "{err}");
    let (code, err) = status_and_stderr(&[
        "step",
        "--plant",
        "1/(1+s)*exp(-s)",
        "--controller",
        "0.5",
        "--t-end",
        "2",
        "--band",
        "0.05",
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("--t-end"), "{err}");
}

#[test]
fn tito_step_with_the_pump_loop() {
    let v = json_of(&[
        "tito",
        "step",
        "--model",
        "paper001-table1",
        "--input",
        "u2",
        "--output",
        "y2",
        "--close-pump-loop",
        "--t-end",
        "150",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    // Analytic final value G22(0) - G12(0) G21(0)/G11(0) (the PID integrates).
    let f = 0.5 + 0.3563 * 0.8653 / 2.056;
    assert!((v["final_value"].as_f64().unwrap() - f).abs() < 1e-12);
    assert_eq!(v["metric_kind"], "step");
    for key in [
        "peak",
        "peak_time_s",
        "overshoot_percent",
        "settling_time_s",
        "control_peak",
    ] {
        assert!(v[key].is_number(), "{key}: {v}");
    }
    // y1 under the loop returns to 0: measured as a disturbance.
    let v = json_of(&[
        "tito",
        "step",
        "--model",
        "paper001-table2",
        "--input",
        "u2",
        "--output",
        "y1",
        "--close-pump-loop",
        "--t-end",
        "150",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    assert_eq!(v["metric_kind"], "disturbance");
    assert!(v["peak"].as_f64().unwrap() < 0.0);
    let (code, err) = status_and_stderr(&[
        "tito",
        "step",
        "--model",
        "paper001-table1",
        "--input",
        "u1",
        "--output",
        "y2",
        "--close-pump-loop",
        "--t-end",
        "60",
        "--band",
        "0.05",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--input"), "{err}");
    let (code, err) = status_and_stderr(&[
        "tito",
        "step",
        "--model",
        "paper001-table3-step6",
        "--input",
        "u2",
        "--output",
        "y2",
        "--t-end",
        "60",
        "--band",
        "0.05",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("improper"), "{err}");
}

#[test]
fn tito_freq_starts_at_the_static_gain() {
    let v = json_of(&[
        "tito",
        "freq",
        "--model",
        "paper001-table2",
        "--controller",
        "(1.051*s+0.3175)/s",
        "--w-min",
        "1e-5",
        "--w-max",
        "10",
        "--points",
        "300",
        "--json",
        "-",
    ]);
    let mag = v["magnitude"].as_array().unwrap();
    let ph = v["phase_deg"].as_array().unwrap();
    assert_eq!(mag.len(), 300);
    // |H(j 1e-5)| -> G22(0) - G12(0) G21(0)/G11(0) = 0.149954 with integral action.
    assert!((mag[0].as_f64().unwrap() - 0.3563 * 0.8653 / 2.056).abs() < 1e-4);
    assert!(ph[0].as_f64().unwrap().abs() < 0.1);
    // The delay tau_22 = 4.05 s makes the phase fall without wrapping: below -1000° at 10 rad/s.
    assert!(ph[299].as_f64().unwrap() < -1000.0);
}

/// `--pade N`: the Padé loop is the rational loop written by hand (Padé 1 of e^{-1.05 s} is
/// (1 - 0.525 s)/(1 + 0.525 s)), its error is Padé - exact, and it shrinks with the order.
#[test]
fn step_pade_option_shows_the_error_against_the_exact_delay() {
    let g = "2.056/(1+5.041*s)*exp(-1.05*s)";
    let c = "(1.401*s+0.2223)/s";
    let run = |n: &str| {
        json_of(&[
            "step",
            "--plant",
            g,
            "--controller",
            c,
            "--t-end",
            "40",
            "--band",
            "0.05",
            "--pade",
            n,
            "--json",
            "-",
        ])
    };
    let v1 = run("1");
    let by_hand = json_of(&[
        "step",
        "--plant",
        "2.056/(1+5.041*s)*(1-0.525*s)/(1+0.525*s)",
        "--controller",
        c,
        "--t-end",
        "40",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    let p = &v1["pade"];
    for k in ["peak", "settling_time_s", "iae", "overshoot_percent"] {
        let (a, b) = (p[k].as_f64().unwrap(), by_hand[k].as_f64().unwrap());
        assert!((a - b).abs() < 1e-9 * b.abs().max(1.0), "{k}: {a} vs {b}");
        let e = p["error"][k].as_f64().unwrap();
        assert!((e - (a - v1[k].as_f64().unwrap())).abs() < 1e-12, "{k}");
    }
    // The exact metrics are unchanged by the option (eq. 17 on the integer G11: 4.465 s).
    assert!((v1["settling_time_s"].as_f64().unwrap() - 4.4638).abs() < 1e-3);
    let err = |v: &Value, k: &str| v["pade"]["error"][k].as_f64().unwrap().abs();
    let v6 = run("6");
    assert!(err(&v1, "peak") > 0.03 && err(&v6, "peak") < 1e-3, "{v6}");
    assert!(err(&v6, "settling_time_s") < 0.02, "{v6}");
    let (code, e) = status_and_stderr(&[
        "step",
        "--plant",
        g,
        "--controller",
        c,
        "--t-end",
        "40",
        "--band",
        "0.05",
        "--pade",
        "0",
    ]);
    assert_eq!(code, 2);
    assert!(e.contains("--pade"), "{e}");
}

#[test]
fn step_of_an_open_loop_unstable_plant_is_right_for_every_horizon() {
    // Issue 11: 1/(s - 1) under C = 3 is T = 3/(s + 2): no overshoot, the 5 % band reached
    // at ln(20)/2 = 1.4979 s whatever --t-end (the old scheme reported 1.1 % overshoot and
    // a peak at 29.9 s, and failed from --t-end 40 on). Default dt = t_end/1000: at
    // --t-end 100 the samples are 0.05 s apart, the interpolated band crossing within 1e-3.
    for t_end in ["2", "10", "40", "100"] {
        let out = canalid()
            .args([
                "step",
                "--plant",
                "1/(s-1)",
                "--controller",
                "3",
                "--t-end",
                t_end,
                "--band",
                "0.05",
                "--json",
                "-",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        let ts = v["settling_time_s"].as_f64().unwrap();
        assert!((ts - 20f64.ln() / 2.0).abs() < 1e-3, "t_end {t_end}: {ts}");
        assert_eq!(v["overshoot_percent"].as_f64().unwrap(), 0.0);
        assert!((v["final_value"].as_f64().unwrap() - 1.5).abs() < 1e-12);
        assert!(v["error_estimate"].as_f64().unwrap() < 1e-9);
    }
}

#[test]
fn step_input_disturbance_reports_the_closed_form_metrics() {
    // 1/(s + 1) under (s + 1)/s: a unit step at the plant input gives y = t e^{-t} (peak 1/e
    // at 1 s, IAE 1 = 1/Ki, recovery where t e^{-t} = 0.05/e), and the gate ends at -1.
    let out = canalid()
        .args([
            "step",
            "--plant",
            "1/(s+1)",
            "--controller",
            "(s+1)/s",
            "--disturbance",
            "input",
            "--t-end",
            "30",
            "--band",
            "0.05",
            "--json",
            "-",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let e1 = (-1f64).exp();
    assert!((v["peak_deviation"].as_f64().unwrap() - e1).abs() < 1e-4);
    assert!((v["peak_time_s"].as_f64().unwrap() - 1.0).abs() < 0.02);
    assert!((v["iae"].as_f64().unwrap() - 1.0).abs() < 1e-4);
    let rec = v["recovery_time_s"].as_f64().unwrap();
    assert!(
        (rec * (-rec).exp() - 0.05 * e1).abs() < 1e-4 && rec > 1.0,
        "{rec}"
    );
    assert!((v["final_control"].as_f64().unwrap() + 1.0).abs() < 1e-4);
    assert_eq!(v["disturbance"], "input");
}

/// `tune pid` (issue 11, item 3): the PID's phase margin, computed here from its gains by
/// complex arithmetic on the loop written out (crossover by bisection of |L(jw)| = 1), is
/// the one asked for; Ti = 4 Td and Tf = Td/10 by default; bad shapes are usage errors.
#[test]
fn tune_pid_gives_the_requested_phase_margin() {
    let v = json_of(&[
        "tune",
        "pid",
        "--plant",
        "2.056/(1+5.041*s)*exp(-1.05*s)",
        "--phase-margin",
        "50",
        "--band",
        "0.05",
        "--wc",
        "0.02..1.2",
        "--wc-step",
        "0.02",
        "--json",
        "-",
    ]);
    let f = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    let (kp, ki, kd, tf) = (f("kp"), f("ki"), f("kd"), f("tf_s"));
    let l = |w: f64| {
        // (re, im) of C(jw) G(jw), C = kp + ki/(jw) + kd jw/(1 + tf jw),
        // G = 2.056 e^{-1.05 jw}/(1 + 5.041 jw).
        let (dr, di) = (1.0, tf * w);
        let d2 = dr * dr + di * di;
        // kd jw/(1 + j tf w) = kd w (j (1 - j tf w))/d2 = kd w (tf w + j)/d2
        let c = (kp + kd * w * tf * w / d2, -ki / w + kd * w / d2);
        let (gr, gi) = (1.0, 5.041 * w);
        let g2 = gr * gr + gi * gi;
        let ph = -1.05 * w;
        let e = (ph.cos(), ph.sin());
        // 2.056 e / (1 + j 5.041 w)
        let q = (
            2.056 * (e.0 * gr + e.1 * gi) / g2,
            2.056 * (e.1 * gr - e.0 * gi) / g2,
        );
        (c.0 * q.0 - c.1 * q.1, c.0 * q.1 + c.1 * q.0)
    };
    let mag = |w: f64| {
        let (a, b) = l(w);
        (a * a + b * b).sqrt()
    };
    let wc = f("wc");
    let (mut lo, mut hi) = (wc / 3.0, wc * 3.0);
    assert!(mag(lo) > 1.0 && mag(hi) < 1.0);
    for _ in 0..100 {
        let mid = (lo * hi).sqrt();
        if mag(mid) > 1.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let (a, b) = l(lo);
    let pm = 180.0 + b.atan2(a).to_degrees();
    // The closed form meets the condition at the grid's w_c to the bisection's 1e-9.
    assert!((pm - 50.0).abs() < 1e-6, "PM {pm}");
    assert!((lo - wc).abs() < 1e-9 * wc);
    assert!(((kp / ki) / (kd / kp) - 4.0).abs() < 1e-9);
    assert!(((kd / kp) / tf - 10.0).abs() < 1e-6);
    // The margins the command reports agree (0.05°: the frequency grid of the routine).
    let m = v["margins"]["phase_margin_deg"].as_f64().unwrap();
    assert!((m - 50.0).abs() < 0.05, "{m}");
    assert!(v["settling_time_s"].as_f64().unwrap() > 0.0);
    let (code, err) = status_and_stderr(&[
        "tune",
        "pid",
        "--plant",
        "1/(1+s)",
        "--phase-margin",
        "50",
        "--band",
        "0.05",
        "--wc",
        "0.1..1",
        "--ti-td",
        "0",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--ti-td"), "{err}");
}
