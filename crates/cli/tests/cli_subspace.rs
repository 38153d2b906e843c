//! `canalid identify --structure ss` (N4SID, two inputs and two outputs) and the closed-loop
//! flags (`feedback` test and warning, `--reference`).

mod common;

use canalid_data::rng::Rng;
use canalid_ident::subspace::SsModel;
use common::*;
use nalgebra::{DMatrix, DVector};
use serde_json::Value;
use std::path::PathBuf;

/// Two coupled modes (poles 0.95 e^(+-0.15j), 0.85 e^(+-0.6j)), two inputs, two outputs.
fn truth() -> SsModel {
    let (r1, t1, r2, t2) = (0.95f64, 0.15f64, 0.85f64, 0.6f64);
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            r1 * t1.cos(),
            -r1 * t1.sin(),
            0.0,
            0.0,
            r1 * t1.sin(),
            r1 * t1.cos(),
            0.0,
            0.0,
            0.0,
            0.0,
            r2 * t2.cos(),
            -r2 * t2.sin(),
            0.0,
            0.0,
            r2 * t2.sin(),
            r2 * t2.cos(),
        ],
    );
    SsModel {
        a,
        b: DMatrix::from_row_slice(4, 2, &[0.10, 0.05, 0.02, -0.04, 0.30, 0.20, -0.10, 0.25]),
        c: DMatrix::from_row_slice(2, 4, &[1.0, 0.3, 0.5, -0.2, 0.4, -0.6, 1.0, 0.3]),
        d: DMatrix::zeros(2, 2),
        k: DMatrix::zeros(4, 2),
        x0: DVector::zeros(4),
        nk: vec![1, 1],
        sample_time_s: 60.0,
    }
}

/// `time_s,u1,u2,y1,y2`: white binary inputs, outputs with white noise of sd `sigma`.
fn mimo_csv(dir: &std::path::Path, sigma: f64) -> PathBuf {
    let n = 2000;
    let mut r = Rng::new(17);
    let u: Vec<Vec<f64>> = (0..2)
        .map(|_| {
            (0..n)
                .map(|_| if r.uniform() < 0.5 { -1.0 } else { 1.0 })
                .collect()
        })
        .collect();
    let y = truth().simulate(&u);
    let mut lines = vec!["time_s,u1,u2,y1,y2".to_string()];
    for t in 0..n {
        lines.push(format!(
            "{},{},{},{},{}",
            t * 60,
            u[0][t] + 5.0,
            u[1][t],
            y[0][t] + sigma * r.normal() + 2.0,
            y[1][t] + sigma * r.normal()
        ));
    }
    write_lines(dir, "mimo.csv", &lines)
}

#[test]
fn ss_chooses_order_four_and_prints_the_matrices() {
    let dir = tempfile::tempdir().unwrap();
    let data = mimo_csv(dir.path(), 0.02);
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args([
        "--structure",
        "ss",
        "--nx",
        "1..6",
        "--split",
        "1400",
        "--json",
        "-",
    ]);
    let (out, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["structure"], "ss");
    assert_eq!(v["nx"], 4);
    assert_eq!(v["order_choice"]["chosen"], 4);
    assert_eq!(v["outputs"], serde_json::json!(["y1", "y2"]));
    let shape = |k: &str| {
        let m = v["ss"][k].as_array().unwrap();
        (m.len(), m[0].as_array().map_or(0, Vec::len))
    };
    assert_eq!(shape("A"), (4, 4));
    assert_eq!(shape("B"), (4, 2));
    assert_eq!(shape("C"), (2, 4));
    assert_eq!(shape("D"), (2, 2));
    assert_eq!(shape("K"), (4, 2));
    assert_eq!(v["ss"]["x0"].as_array().unwrap().len(), 4);
    assert_eq!(
        v["frequency_response"]["channels"]
            .as_array()
            .unwrap()
            .len(),
        4
    );
    for f in v["fit_percent"]["validation"].as_array().unwrap() {
        // Noise sd 0.02 on outputs of sd about 0.5: FIT about 96 %.
        assert!(f.as_f64().unwrap() > 90.0, "{f}");
    }
    assert_eq!(v["method"], "n4sid");
    // The text form.
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "4"]);
    let (text, _) = expect_success(&mut cmd);
    assert!(
        text.contains("SS nx=4  (N4SID") && text.contains("singular values"),
        "{text}"
    );
    // The other weightings choose the same order on these data and say which they are.
    for w in ["moesp", "cva"] {
        let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
        cmd.args(["--structure", "ss", "--nx", "1..6", "--split", "1400"])
            .args(["--weighting", w, "--json", "-"]);
        let (out, _) = expect_success(&mut cmd);
        let v: Value = serde_json::from_str(&out).unwrap();
        assert_eq!(v["method"], w);
        assert_eq!(v["order_choice"]["chosen"], 4, "{w}");
        assert!(
            v["weighting"]
                .as_str()
                .unwrap()
                .contains(if w == "cva" { "CVA" } else { "MOESP" }),
            "{}",
            v["weighting"]
        );
    }
}

#[test]
fn ss_usage_errors() {
    let dir = tempfile::tempdir().unwrap();
    let data = mimo_csv(dir.path(), 0.0);
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss"]);
    expect_failure(&mut cmd, 2, &["--nx"]);
    // Noise-free 4th-order data do not carry 7 states.
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "7"]);
    expect_failure(&mut cmd, 2, &["not supported by the data", "--nx"]);
    let mut cmd = identify_channels(&data, "u1", "y1,y2");
    cmd.args(["--structure", "arx", "--na", "2", "--nb", "2", "--nk", "1"]);
    expect_failure(&mut cmd, 2, &["several outputs need --structure ss"]);
    let mut cmd = identify_channels(&data, "u1,u2", "y1");
    cmd.args(["--structure", "ss", "--nx", "2", "--na", "2"]);
    expect_failure(&mut cmd, 2, &["--na does not apply to --structure ss"]);
    let mut cmd = identify_channels(&data, "u1,u2", "y1");
    cmd.args(["--structure", "ss", "--nx", "2", "--nk", "1,2,3"]);
    expect_failure(&mut cmd, 2, &["--nk 1,2,3: 3 values for 2 inputs"]);
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "4", "--weighting", "pca"]);
    expect_failure(&mut cmd, 2, &["--weighting pca", "n4sid, moesp, cva"]);
    // CVA inverts the noise covariance: noise-free data are refused with the way out.
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "4", "--weighting", "cva"]);
    expect_failure(&mut cmd, 2, &["CVA weighting needs noise", "moesp"]);
    let mut cmd = identify_channels(&data, "u1", "y1");
    cmd.args(["--structure", "arx", "--na", "2", "--nb", "2", "--nk", "1"])
        .args(["--weighting", "moesp"]);
    expect_failure(
        &mut cmd,
        2,
        &["--weighting is the state order of --structure ss"],
    );
}

#[test]
fn ss_refine_pem() {
    let dir = tempfile::tempdir().unwrap();
    let data = mimo_csv(dir.path(), 0.05);
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "4", "--split", "1400"])
        .args(["--refine", "pem", "--json", "-"]);
    let (out, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&out).unwrap();
    let rf = &v["refinement"];
    assert_eq!(rf["method"], "pem");
    assert_eq!(rf["converged"], true, "{rf}");
    let (c0, c1) = (
        rf["cost_initial"].as_f64().unwrap(),
        rf["cost_final"].as_f64().unwrap(),
    );
    assert!(c1 <= c0, "{rf}");
    assert!(rf["iterations"].as_u64().unwrap() >= 1);
    assert_eq!(v["method"], "n4sid");
    for f in v["fit_percent"]["validation"].as_array().unwrap() {
        // White noise of sd 0.05 on outputs of sd about 0.5: FIT about 90 %.
        assert!(f.as_f64().unwrap() > 80.0, "{f}");
    }
    // Without --refine the key is null.
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "4", "--json", "-"]);
    let (out, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!(v["refinement"].is_null());
    // The text form says what the refinement did.
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "4", "--refine", "pem"]);
    let (text, _) = expect_success(&mut cmd);
    assert!(
        text.contains("refinement: PEM (") && text.contains("converged"),
        "{text}"
    );
    let mut cmd = identify_channels(&data, "u1,u2", "y1,y2");
    cmd.args(["--structure", "ss", "--nx", "4", "--refine", "foo"]);
    expect_failure(&mut cmd, 2, &["--refine foo", "pem"]);
    let mut cmd = identify_channels(&data, "u1", "y1");
    cmd.args(["--structure", "oe", "--nb", "2", "--nf", "2", "--nk", "1"])
        .args(["--refine", "pem"]);
    expect_failure(
        &mut cmd,
        2,
        &["--refine pem refines a --structure ss model"],
    );
}

/// `time_s,r,u,y`: a velocity PI closing the loop on an ARMAX plant with coloured noise.
fn closed_loop_csv(dir: &std::path::Path) -> PathBuf {
    let n = 2000;
    let mut g = Rng::new(9);
    let mut r = Vec::with_capacity(n);
    let mut level = 1.0;
    while r.len() < n {
        for _ in 0..5 + g.below(20) {
            r.push(level);
        }
        level = -level;
    }
    r.truncate(n);
    let e: Vec<f64> = (0..n).map(|_| 0.3 * g.normal()).collect();
    let (mut y, mut u) = (vec![0.0; n], vec![0.0; n]);
    let at = |v: &[f64], t: usize, k: usize| if t >= k { v[t - k] } else { 0.0 };
    let mut er_prev = 0.0;
    for t in 0..n {
        y[t] = 1.5 * at(&y, t, 1) - 0.7 * at(&y, t, 2)
            + 0.5 * at(&u, t, 1)
            + 0.3 * at(&u, t, 2)
            + e[t]
            - 0.5 * at(&e, t, 1)
            + 0.2 * at(&e, t, 2);
        let er = r[t] - y[t];
        u[t] = at(&u, t, 1) + 0.15 * (er - er_prev) + 0.08 * er;
        er_prev = er;
    }
    let mut lines = vec!["time_s,r,u,y".to_string()];
    for t in 0..n {
        lines.push(format!("{},{},{},{}", t * 60, r[t], u[t], y[t]));
    }
    write_lines(dir, "loop.csv", &lines)
}

#[test]
fn feedback_is_flagged_and_reference_gives_the_two_stage_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let data = closed_loop_csv(dir.path());
    let oe = [
        "--structure",
        "oe",
        "--nb",
        "2",
        "--nf",
        "2",
        "--nk",
        "1",
        "--split",
        "1500",
    ];
    let mut cmd = identify_channels(&data, "u", "y");
    cmd.args(oe).args(["--json", "-"]);
    let (out, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v["feedback"]["feedback_detected"], true,
        "{}",
        v["feedback"]
    );
    assert!(v["warnings"].to_string().contains("feedback in the data"));
    let mut cmd = identify_channels(&data, "u", "y");
    cmd.args(oe)
        .args(["--reference", "r", "--reference-taps", "60", "--json", "-"]);
    let (out, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert!(
        v["warnings"].to_string().contains("two-stage method"),
        "{}",
        v["warnings"]
    );
    assert_eq!(
        v["feedback"]["feedback_detected"], false,
        "{}",
        v["feedback"]
    );
    // F = A of the plant: f1 = -1.5 (within 3 reported sd, as the library test checks).
    let f1 = &v["parameters"][2];
    let z = (f1["value"].as_f64().unwrap() + 1.5).abs() / f1["std"].as_f64().unwrap();
    assert!(z < 3.0, "{f1}");
    let mut cmd = identify_channels(&data, "u", "y");
    cmd.args(oe).args(["--reference", "u"]);
    expect_failure(
        &mut cmd,
        2,
        &["--reference u: the reference must be a column other"],
    );
}
