//! `canalid identify --recursive`: the trajectory CSV and the final model JSON.

mod common;

use common::*;
use serde_json::Value;

#[test]
fn rls_trajectory_csv_and_model_json() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("params.csv");
    let json = dir.path().join("model.json");
    let mut cmd = identify(eq17_experiment());
    cmd.args([
        "--structure",
        "arx",
        "--na",
        "2",
        "--nb",
        "2",
        "--nk",
        "6",
        "--recursive",
        "rls",
        "--forgetting",
        "1",
        "--split",
        "all",
        "--detrend",
        "mean",
        "--out",
    ])
    .arg(&csv)
    .arg("--json")
    .arg(&json);
    expect_success(&mut cmd);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time_s,a1,a1_std,a2,a2_std,b1,b1_std,b2,b2_std"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    // 420 samples, rows t >= 7, the first 20 rows the initial block: one row for its end
    // and one per later sample.
    assert_eq!(rows.len(), 420 - 7 - 20 + 1);
    assert_eq!(rows.last().unwrap()[0], 419.0 * 60.0);
    // With forgetting 1 the last row is the batch ARX of the same data.
    let mut batch = identify(eq17_experiment());
    batch.args([
        "--structure",
        "arx",
        "--na",
        "2",
        "--nb",
        "2",
        "--nk",
        "6",
        "--split",
        "all",
        "--detrend",
        "mean",
        "--json",
        "-",
    ]);
    let (out, _) = expect_success(&mut batch);
    let b: Value = serde_json::from_str(&out).unwrap();
    let m: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let last = rows.last().unwrap();
    for (i, p) in b["parameters"].as_array().unwrap().iter().enumerate() {
        let v = p["value"].as_f64().unwrap();
        let sd = p["std"].as_f64().unwrap();
        // CSV values are printed with 17 significant digits ({:e}); 1e-8 relative.
        assert!(
            (last[1 + 2 * i] - v).abs() < 1e-8 * v.abs().max(1e-3),
            "{i}"
        );
        assert!((last[2 + 2 * i] - sd).abs() < 1e-8 * sd, "{i}");
        let mv = m["parameters"][i]["value"].as_f64().unwrap();
        assert!((mv - v).abs() < 1e-8 * v.abs().max(1e-3));
    }
    assert!(m["estimation"]["method"]
        .as_str()
        .unwrap()
        .contains("recursive rls"));
}

#[test]
fn recursive_flag_errors() {
    let mut cmd = identify(eq17_experiment());
    cmd.args([
        "--structure",
        "armax",
        "--na",
        "2",
        "--nb",
        "2",
        "--nc",
        "1",
        "--nk",
        "6",
        "--recursive",
        "rls",
        "--forgetting",
        "0.99",
    ]);
    expect_failure(&mut cmd, 2, &["--recursive rls", "--structure arx"]);
    let mut cmd = identify(eq17_experiment());
    cmd.args([
        "--structure",
        "arx",
        "--na",
        "2",
        "--nb",
        "2",
        "--nk",
        "6",
        "--recursive",
        "rls",
        "--forgetting",
        "1.5",
    ]);
    expect_failure(&mut cmd, 2, &["--forgetting 1.5", "(0, 1]"]);
    let mut cmd = identify(eq17_experiment());
    cmd.args([
        "--structure",
        "arx",
        "--na",
        "2",
        "--nb",
        "2",
        "--nk",
        "6",
        "--recursive",
        "rls",
    ]);
    expect_failure(&mut cmd, 2, &["--forgetting"]);
}
