//! `canalid identify --input a,b`: several inputs, the MISO JSON and the search of delays.

mod common;

use canalid_data::rng::Rng;
use canalid_ident::miso::{Inputs, MisoModel, MisoOrders};
use canalid_ident::Structure;
use common::*;
use serde_json::Value;
use std::path::PathBuf;

/// A two-input ARMAX pool (gate upstream, delay 6; outflow downstream, delay 2), 900
/// samples at 60 s, written as `time_s,gate_up,offtake_down,level`.
#[allow(clippy::needless_range_loop)]
fn two_input_csv(dir: &std::path::Path) -> PathBuf {
    let o = MisoOrders {
        na: 2,
        nb: vec![2, 2],
        nc: 2,
        nd: 0,
        nf: vec![0, 0],
        nk: vec![6, 2],
    };
    let m = MisoModel::from_theta(
        Structure::Armax,
        o,
        60.0,
        &[-1.5, 0.7, 1.0, 0.5, -0.8, -0.3, 0.6, 0.2],
    );
    let n = 900;
    let mut r = Rng::new(3);
    let rbs = |r: &mut Rng| {
        let mut u = Vec::with_capacity(n);
        let mut level = 1.0;
        while u.len() < n {
            for _ in 0..3 + r.below(8) {
                u.push(level);
            }
            level = -level;
        }
        u.truncate(n);
        u
    };
    let u = Inputs::from_columns(vec![rbs(&mut r), rbs(&mut r)]).unwrap();
    let e: Vec<f64> = (0..n).map(|_| 0.3 * r.normal()).collect();
    let noise = canalid_lti::filtered(&m.c, &m.a, &e);
    let y: Vec<f64> = m
        .simulate(&u)
        .iter()
        .zip(&noise)
        .map(|(a, b)| a + b)
        .collect();
    let mut lines = vec!["time_s,gate_up,offtake_down,level".to_string()];
    for t in 0..n {
        lines.push(format!(
            "{},{},{},{}",
            t * 60,
            u.column(0)[t] + 10.0,
            u.column(1)[t],
            y[t] + 3.0
        ));
    }
    write_lines(dir, "two.csv", &lines)
}

#[test]
fn miso_armax_json_has_lists_per_input() {
    let dir = tempfile::tempdir().unwrap();
    let data = two_input_csv(dir.path());
    let mut cmd = identify_channels(&data, "gate_up,offtake_down", "level");
    cmd.args([
        "--structure",
        "armax",
        "--na",
        "2",
        "--nb",
        "2",
        "--nc",
        "2",
        "--nk",
        "6,2",
        "--json",
        "-",
        "--continuous",
    ]);
    let (out, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["inputs"], serde_json::json!(["gate_up", "offtake_down"]));
    assert_eq!(v["orders"]["nb"], serde_json::json!([2, 2]));
    assert_eq!(v["orders"]["nk"], serde_json::json!([6, 2]));
    assert_eq!(v["orders"]["nf"], serde_json::json!([0, 0]));
    assert_eq!(v["B"].as_array().unwrap().len(), 2);
    assert_eq!(v["F"], serde_json::json!([[1.0], [1.0]]));
    let b2 = v["B"][1][0].as_f64().unwrap();
    assert!((b2 + 0.8).abs() < 0.05, "{b2}");
    assert_eq!(
        v["residual_tests"]["independence"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    assert_eq!(v["continuous"].as_array().unwrap().len(), 2);
    assert!(v["fit_percent"]["validation"].as_f64().unwrap() > 80.0);
    assert_eq!(v["parameters"][4]["name"], "b1_u2");
}

#[test]
fn miso_search_finds_both_delays() {
    let dir = tempfile::tempdir().unwrap();
    let data = two_input_csv(dir.path());
    let mut cmd = identify_channels(&data, "gate_up,offtake_down", "level");
    cmd.args([
        "--structure",
        "armax",
        "--na",
        "2",
        "--nb",
        "2",
        "--nc",
        "2",
        "--nk",
        "4..8,1..4",
        "--search",
        "--json",
        "-",
    ]);
    let (out, _) = expect_success(&mut cmd);
    let v: Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["candidates"].as_array().unwrap().len(), 20);
    assert_eq!(v["best"]["orders"]["nk"], serde_json::json!([6, 2]));
}

#[test]
fn miso_flag_errors() {
    let dir = tempfile::tempdir().unwrap();
    let data = two_input_csv(dir.path());
    let mut cmd = identify_channels(&data, "gate_up,offtake_down", "level");
    cmd.args([
        "--structure",
        "arx",
        "--na",
        "2",
        "--nb",
        "2,2,2",
        "--nk",
        "6,2",
    ]);
    expect_failure(&mut cmd, 2, &["--nb 2,2,2", "3 values for 2 inputs"]);
    let mut cmd = identify_channels(&data, "gate_up,nope", "level");
    cmd.args([
        "--structure",
        "arx",
        "--na",
        "2",
        "--nb",
        "2",
        "--nk",
        "6,2",
    ]);
    expect_failure(&mut cmd, 2, &["nope"]);
}

/// A pool under control with a measured offtake: `y = B1/F u1(t-1) + B2/F u2(t-2) + v`,
/// `F = 1 - 1.5 q^-1 + 0.7 q^-2`, `B1 = 0.5 + 0.3 q^-1`, `B2 = -0.4 - 0.2 q^-1`, AR(0.9)
/// noise of innovation sd `sigma`; the gate `u1` moved by the velocity PI
/// `u1(t) = u1(t-1) + 0.15 (er(t) - er(t-1)) + 0.08 er(t)`, `er = r - y`, the offtake `u2` a
/// random binary signal no controller moves. `time_s,r,gate,offtake,level`.
#[allow(clippy::needless_range_loop)]
fn loop_with_offtake_csv(dir: &std::path::Path, sigma: f64, seed: u64) -> PathBuf {
    let n = 3000;
    let mut g = Rng::new(seed);
    let rbs = |g: &mut Rng, lo: u64, spread: u64| {
        let mut v = Vec::with_capacity(n);
        let mut level = 1.0;
        while v.len() < n {
            for _ in 0..lo + g.below(spread) {
                v.push(level);
            }
            level = -level;
        }
        v.truncate(n);
        v
    };
    let r = rbs(&mut g, 5, 20);
    let u2 = rbs(&mut g, 3, 8);
    let at = |v: &[f64], t: usize, k: usize| if t >= k { v[t - k] } else { 0.0 };
    let (mut x1, mut x2, mut v) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut y, mut u1) = (vec![0.0; n], vec![0.0; n]);
    let mut er_prev = 0.0;
    for t in 0..n {
        x1[t] =
            1.5 * at(&x1, t, 1) - 0.7 * at(&x1, t, 2) + 0.5 * at(&u1, t, 1) + 0.3 * at(&u1, t, 2);
        x2[t] =
            1.5 * at(&x2, t, 1) - 0.7 * at(&x2, t, 2) - 0.4 * at(&u2, t, 2) - 0.2 * at(&u2, t, 3);
        v[t] = 0.9 * at(&v, t, 1) + sigma * g.normal();
        y[t] = x1[t] + x2[t] + v[t];
        let er = r[t] - y[t];
        u1[t] = at(&u1, t, 1) + 0.15 * (er - er_prev) + 0.08 * er;
        er_prev = er;
    }
    let mut lines = vec!["time_s,r,gate,offtake,level".to_string()];
    for t in 0..n {
        lines.push(format!("{},{},{},{},{}", t * 60, r[t], u1[t], u2[t], y[t]));
    }
    let p = dir.join("loop.csv");
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

#[test]
fn two_stage_with_a_measured_offtake_removes_the_feedback_bias() {
    let dir = tempfile::tempdir().unwrap();
    // Innovations of sd 0.3 (the level moves by about 1), AR(0.9): strongly coloured. OE's
    // sd accounts for the colour (canalid_ident::coloured); with the white-noise sd the
    // two-stage OE was 3.5 of its sd from the truth here, and the test used sd 0.1.
    let data = loop_with_offtake_csv(dir.path(), 0.3, 17);
    // Truth in the JSON's order: b1_u1 b2_u1 b1_u2 b2_u2 f1_u1 f2_u1 f1_u2 f2_u2.
    let truth = [0.5, 0.3, -0.4, -0.2, -1.5, 0.7, -1.5, 0.7];
    let worst_z = |v: &Value| {
        v["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .zip(truth)
            .map(|(p, t)| (p["value"].as_f64().unwrap() - t).abs() / p["std"].as_f64().unwrap())
            .fold(0.0, f64::max)
    };
    // The MISO OE of the test on these data, without the output flags.
    let oe = || {
        let mut cmd = identify_channels(&data, "gate,offtake", "level");
        cmd.args([
            "--structure",
            "oe",
            "--nb",
            "2,2",
            "--nf",
            "2,2",
            "--nk",
            "1,2",
        ]);
        cmd
    };
    let run = |extra: &[&str]| -> Value {
        let mut cmd = oe();
        cmd.args(["--split", "2000", "--detrend", "none", "--json", "-"])
            .args(extra);
        let (out, _) = expect_success(&mut cmd);
        serde_json::from_str(&out).unwrap()
    };
    let direct = run(&[]);
    // The loop's slowest closed-loop pole is 0.957 (of (1 - q^-1) F + C B1): 150 taps
    // cover its sensitivity to 0.957^150 = 1.4e-3; 60 taps (0.07) left a bias of 5 sd
    // (measured at innovation sd 0.1).
    let two = run(&["--reference", "r", "--reference-taps", "150"]);
    let (zd, zt) = (worst_z(&direct), worst_z(&two));
    // Measured: direct OE 8.40 sd, two-stage OE 1.90 sd.
    eprintln!("worst |z|: direct OE {zd:.2}, two-stage OE {zt:.2}");
    // Under feedback with this noise OE is biased by many sd; the projection of the gate
    // on the reference and the offtake removes the noise the loop fed back: every
    // parameter within 3 sd (issue 15's bound for a consistent estimator).
    assert!(zd > 5.0, "direct OE worst z {zd}: expected a bias");
    assert!(zt < 3.0, "two-stage worst z {zt}");
    let w = two["warnings"][0].as_str().unwrap();
    assert!(
        w.starts_with("two-stage method") && w.contains("`offtake`") && w.contains("`gate`"),
        "{w}"
    );
    // Naming the inputs under control, and errors.
    let same = run(&[
        "--reference",
        "r",
        "--reference-taps",
        "150",
        "--reference-inputs",
        "gate",
    ]);
    assert_eq!(same["parameters"], two["parameters"]);
    let mut cmd = oe();
    cmd.args(["--reference", "r", "--reference-inputs", "valve"]);
    expect_failure(
        &mut cmd,
        2,
        &["--reference-inputs valve", "not one of --input"],
    );
    let mut cmd = oe();
    cmd.args(["--reference", "offtake"]);
    expect_failure(&mut cmd, 2, &["other than the input and the output"]);
}
