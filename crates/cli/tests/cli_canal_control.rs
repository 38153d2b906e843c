//! `canalid canal control` (issue 12): the acceptance runs on both ASCE canals, with the
//! indicators recomputed here from the run CSV by an independent coding of Clemmens et al.
//! (1998)'s definitions (`canalid_study::canal_loop` docs), the interface (CSV columns, JSON
//! keys) and bad input.

mod common;

use common::*;
use std::collections::BTreeSet;

struct Csv {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Csv {
    fn read(path: &std::path::Path) -> Csv {
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        let names = lines
            .next()
            .unwrap()
            .split(',')
            .map(|s| s.to_string())
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
            .collect();
        Csv { names, rows }
    }
    fn col(&self, name: &str) -> Vec<f64> {
        let i = self
            .names
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[i]).collect()
    }
}

fn keys(v: &serde_json::Value) -> BTreeSet<String> {
    v.as_object().unwrap().keys().cloned().collect()
}

fn set(k: &[&str]) -> BTreeSet<String> {
    k.iter().map(|s| s.to_string()).collect()
}

/// Relative agreement within 2 % (the acceptance tolerance), or 1e-9 absolute for values that
/// are zero to rounding.
fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 0.02 * b.abs().max(a.abs()) + 1e-9,
        "{what}: recomputed {a}, JSON {b}"
    );
}

fn acceptance(scenario: &str) -> f64 {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("run.csv");
    let (out, _) = expect_success(
        canalid()
            .args([
                "canal",
                "control",
                "--scenario",
                scenario,
                "--test",
                "unscheduled",
                "--tune",
                "identified",
                "--json",
                "-",
                "--out",
            ])
            .arg(&csv),
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    // The JSON keys of the issue, exactly.
    assert_eq!(
        keys(&v),
        set(&[
            "schema_version",
            "scenario",
            "test",
            "controllers",
            "indicators",
            "balance",
            "saturation"
        ])
    );
    assert_eq!(keys(&v["indicators"]), set(&["pools", "max", "mean"]));
    let pools = v["indicators"]["pools"].as_array().unwrap();
    assert_eq!(pools.len(), 8);
    for p in pools {
        assert_eq!(
            keys(p),
            set(&[
                "pool",
                "mae_percent",
                "iae_percent",
                "ste_percent",
                "iaw",
                "iaq"
            ])
        );
    }
    for c in v["controllers"].as_array().unwrap() {
        for k in ["kp", "ki", "ts_s"] {
            assert!(c[k].as_f64().unwrap() > 0.0, "{c}");
        }
        assert!(c["how"].as_str().unwrap().starts_with("identified"));
    }
    assert!(v["test"]["description"]
        .as_str()
        .unwrap()
        .contains("canalid's schedule"));
    // The CSV columns of the issue, exactly, in order.
    let data = Csv::read(&csv);
    let mut want = vec!["time_s".to_string(), "head_flow_m3s".to_string()];
    for k in 1..=8 {
        for c in [
            "level_{}_m",
            "target_{}_m",
            "gate_{}_opening_m",
            "gate_{}_flow_m3s",
            "offtake_{}_m3s",
        ] {
            want.push(c.replace("{}", &k.to_string()));
        }
    }
    assert_eq!(data.names, want);
    // Independent recomputation. The target depths: the built-in ASCE targets (WM: 0.9, 0.9,
    // 0.8, 0.9, 0.9, 0.8, 0.8, 0.8 m; Corning: 2.1, 2.1, 2.1, 1.9, 1.9, 1.7, 1.7, 1.7 m;
    // reference tables of Clemmens et al. 1998 via Litrico and Fromion 2004).
    let depth: [f64; 8] = if scenario == "asce1" {
        [0.9, 0.9, 0.8, 0.9, 0.9, 0.8, 0.8, 0.8]
    } else {
        [2.1, 2.1, 2.1, 1.9, 1.9, 1.7, 1.7, 1.7]
    };
    let t = data.col("time_s");
    let n = t.len();
    assert_eq!(n, 1440, "24 h at 60 s");
    let dt = t[1] - t[0];
    let span = n as f64 * dt;
    let schedule = v["test"]["schedule"].as_array().unwrap();
    let mut mae_max: f64 = 0.0;
    for k in 1..=8 {
        let y = data.col(&format!("level_{k}_m"));
        let r = data.col(&format!("target_{k}_m"));
        let q = data.col(&format!("gate_{k}_flow_m3s"));
        let off = data.col(&format!("offtake_{k}_m3s"));
        let e: Vec<f64> = (0..n)
            .map(|i| (y[i] - r[i]).abs() / depth[k - 1] * 100.0)
            .collect();
        let mae = e.iter().cloned().fold(0.0, f64::max);
        let iae = e.iter().sum::<f64>() * dt / span;
        let last: Vec<f64> = (0..n)
            .filter(|&i| t[i] >= t[n - 1] + dt - 7200.0 - 1e-6)
            .map(|i| e[i])
            .collect();
        assert_eq!(last.len(), 120);
        let ste = last.iter().sum::<f64>() / last.len() as f64;
        let mut iaw = 0.0;
        for i in 1..n {
            iaw += (q[i] - q[i - 1]).abs();
        }
        iaw -= (q[n - 1] - q[0]).abs();
        // The demand: the offtake's flow at rest at t = 0, then the schedule's values.
        let mut iaq = 0.0;
        for i in 0..n {
            let mut demand = off[0];
            for c in schedule {
                if c["pool"].as_u64().unwrap() as usize == k
                    && c["time_s"].as_f64().unwrap() <= t[i] + 1e-9
                {
                    demand = c["flow_m3s"].as_f64().unwrap();
                }
            }
            iaq += (off[i] - demand).abs() * dt / span;
        }
        let j = &pools[k - 1];
        assert_eq!(j["pool"], k);
        close(
            mae,
            j["mae_percent"].as_f64().unwrap(),
            &format!("pool {k} MAE"),
        );
        close(
            iae,
            j["iae_percent"].as_f64().unwrap(),
            &format!("pool {k} IAE"),
        );
        close(
            ste,
            j["ste_percent"].as_f64().unwrap(),
            &format!("pool {k} StE"),
        );
        close(iaw, j["iaw"].as_f64().unwrap(), &format!("pool {k} IAW"));
        close(iaq, j["iaq"].as_f64().unwrap(), &format!("pool {k} IAQ"));
        // StE <= 1 % on every pool.
        assert!(ste <= 1.0, "pool {k}: StE {ste} %");
        // Back within 1 % of the target after each unscheduled change: every sample of the
        // last 2 h (the changes are at 12 h).
        for c in schedule
            .iter()
            .filter(|c| !c["scheduled"].as_bool().unwrap())
        {
            assert!(c["time_s"].as_f64().unwrap() <= t[n - 1] - 7200.0);
        }
        assert!(last.iter().all(|v| *v <= 1.0), "pool {k}: {last:?}");
        mae_max = mae_max.max(mae);
    }
    close(
        mae_max,
        v["indicators"]["max"]["mae_percent"].as_f64().unwrap(),
        "MAE max",
    );
    let imbalance = v["balance"]["relative_imbalance"].as_f64().unwrap();
    assert!(imbalance.abs() <= 1e-5, "mass balance {imbalance}");
    let unscheduled = schedule
        .iter()
        .filter(|c| !c["scheduled"].as_bool().unwrap())
        .count();
    assert_eq!(unscheduled, 4);
    println!(
        "{scenario}: MAE max {mae_max:.2} %, StE max {:.3} %",
        v["indicators"]["max"]["ste_percent"]
    );
    mae_max
}

#[test]
fn asce2_unscheduled_identified_meets_the_acceptance() {
    let mae = acceptance("asce2");
    // The goal of the issue: MAE max <= 20 %.
    assert!(mae <= 20.0, "{mae}");
}

#[test]
fn asce1_unscheduled_identified_meets_the_acceptance() {
    let mae = acceptance("asce1");
    assert!(mae <= 20.0, "{mae}");
}

#[test]
fn controllers_and_tests_from_toml_and_bad_input() {
    let d = tempfile::tempdir().unwrap();
    // Eight identical PIs with a minimum gate movement of 5 mm, a 6 h test with one
    // unscheduled change.
    let mut pis = String::new();
    for _ in 0..8 {
        pis.push_str("[[pool]]\nkp = 0.5\nki = 0.0002\nts_s = 60.0\nmin_move_m = 0.005\n");
    }
    let pis_path = d.path().join("pi.toml");
    std::fs::write(&pis_path, &pis).unwrap();
    let test_path = d.path().join("test.toml");
    std::fs::write(
        &test_path,
        "name = \"one\"\nduration_s = 21600\n[[change]]\ntime_s = 3600\npool = 3\nflow_m3s = 2.0\nscheduled = false\n",
    )
    .unwrap();
    let (out, _) = expect_success(
        canalid()
            .args(["canal", "control", "--scenario", "asce2", "--test"])
            .arg(&test_path)
            .arg("--controllers")
            .arg(&pis_path)
            .args(["--json", "-"]),
    );
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["test"]["name"], "one");
    assert_eq!(v["controllers"][0]["min_move_m"], 0.005);
    assert_eq!(v["controllers"][7]["kp"], 0.5);
    // A typo in the controllers names the key and the file; exit 2.
    std::fs::write(&pis_path, pis.replace("ki =", "kj =")).unwrap();
    expect_failure(
        canalid()
            .args([
                "canal",
                "control",
                "--scenario",
                "asce2",
                "--test",
                "unscheduled",
                "--controllers",
            ])
            .arg(&pis_path),
        2,
        &["--controllers", "kj", "pi.toml"],
    );
    // Seven tables for eight pools.
    std::fs::write(
        &pis_path,
        pis.replacen(
            "[[pool]]\nkp = 0.5\nki = 0.0002\nts_s = 60.0\nmin_move_m = 0.005\n",
            "",
            1,
        ),
    )
    .unwrap();
    expect_failure(
        canalid()
            .args([
                "canal",
                "control",
                "--scenario",
                "asce2",
                "--test",
                "unscheduled",
                "--controllers",
            ])
            .arg(&pis_path),
        2,
        &["7 [[pool]]", "8 pools"],
    );
    // A test pool out of range.
    std::fs::write(
        &test_path,
        "duration_s = 3600\n[[change]]\ntime_s = 60\npool = 9\nflow_m3s = 1.0\nscheduled = true\n",
    )
    .unwrap();
    expect_failure(
        canalid()
            .args([
                "canal",
                "control",
                "--scenario",
                "asce2",
                "--tune",
                "idz",
                "--test",
            ])
            .arg(&test_path),
        2,
        &["--test", "pool = 9", "1 to 8"],
    );
    // The built-in tests are the ASCE canals'.
    expect_failure(
        canalid().args([
            "canal",
            "control",
            "--scenario",
            "bocal",
            "--tune",
            "idz",
            "--test",
            "unscheduled",
        ]),
        2,
        &["--test unscheduled", "asce1 and asce2"],
    );
}
