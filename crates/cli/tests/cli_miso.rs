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
