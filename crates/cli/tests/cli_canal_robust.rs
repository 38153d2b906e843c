//! The solver keeps going (issue 12, item 5): every `canal simulate` command that used to stop
//! when a structure's head drop neared zero now runs to the end, the summary's IDZ is the
//! measured pool's at its own flow, and a physically impossible run stops with the samples
//! done written and a message that says so.

mod common;

use common::*;

fn simulate(args: &[&str], csv: &std::path::Path) -> serde_json::Value {
    let (out, _) = expect_success(
        canalid()
            .args(["canal", "simulate"])
            .args(args)
            .args(["--json", "-", "--out"])
            .arg(csv),
    );
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("not JSON ({e}):\n{out}"))
}

fn rows(csv: &std::path::Path) -> usize {
    std::fs::read_to_string(csv).unwrap().lines().count() - 1
}

/// Runs to the end: all samples written, the volume balance to the Newton tolerance (the
/// balance is the scheme's own telescoped sum, so only the iteration error remains: 1e-9 of
/// the stored volume is far above it and far below any real leak).
fn runs_to_the_end(args: &[&str], samples: usize) {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("run.csv");
    let v = simulate(args, &csv);
    assert_eq!(v["samples"], samples, "{args:?}");
    assert_eq!(rows(&csv), samples, "{args:?}");
    let imbalance = v["relative_volume_imbalance"].as_f64().unwrap();
    assert!(imbalance.abs() < 1e-9, "{args:?}: {imbalance}");
}

#[test]
fn the_head_gate_closing_on_the_bocal_runs_to_the_end() {
    // Used to fail at 15 360 s: the pool seiches against the tail level through the end gate.
    runs_to_the_end(
        &[
            "--scenario",
            "bocal",
            "--step",
            "-0.6",
            "--duration",
            "36000",
        ],
        600,
    );
}

#[test]
fn a_large_prbs_on_the_bocal_runs_to_the_end() {
    // Used to fail at 5 100 s.
    runs_to_the_end(
        &[
            "--scenario",
            "bocal",
            "--prbs",
            "0.45",
            "--duration",
            "36000",
        ],
        600,
    );
}

#[test]
fn the_lab_pump_stop_runs_to_the_end() {
    // Used to fail at 950 s with the last update 1.05e-10 against 1e-10 (the rounding floor).
    runs_to_the_end(
        &[
            "--scenario",
            "lab",
            "--step",
            "-0.0013888",
            "--ts",
            "1",
            "--duration",
            "2000",
        ],
        2000,
    );
}

#[test]
fn a_large_offtake_change_runs_with_any_substeps() {
    // Used to fail with --substeps 1 and 60 (and run with 10).
    for sub in ["1", "10", "60"] {
        runs_to_the_end(
            &[
                "--scenario",
                "bocal",
                "--offtake-change",
                "600:0:30",
                "--substeps",
                sub,
                "--duration",
                "7200",
            ],
            120,
        );
    }
}

#[test]
fn the_summary_idz_is_at_the_pools_own_flow() {
    // ASCE canal 1 pool 2 carries 0.7 m3/s (0.6 after its downstream offtake): the IDZ of
    // `canal idz` at 0.7 m3/s and 0.9 m gives tau = 427.6 s (at 0.6: 444.1 s).
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("a.csv");
    let v = simulate(&["--scenario", "asce1", "--duration", "600"], &csv);
    let m = &v["sensor_pool_idz"];
    let tau = m["delay_s"].as_f64().unwrap();
    assert!((tau - 427.6).abs() < 0.06, "{tau}");
    let (out, _) = expect_success(canalid().args([
        "canal",
        "idz",
        "--length",
        "1200",
        "--bottom-width",
        "1",
        "--side-slope",
        "1.5",
        "--manning",
        "0.014",
        "--bed-slope",
        "0.002",
        "--downstream-depth",
        "0.9",
        "--flow",
        "0.7",
        "--json",
        "-",
    ]));
    let want: serde_json::Value = serde_json::from_str(&out).unwrap();
    for k in ["delay_s", "area_m2", "p21", "p22"] {
        let (a, b) = (m[k].as_f64().unwrap(), want[k].as_f64().unwrap());
        // The steady state of the scheme is the O(dx^2) profile, the same depth at the end.
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{k}: {a} vs {b}");
    }
}

#[test]
fn an_impossible_withdrawal_stops_with_the_samples_done_written() {
    // 30 m3/s out of a 0.8 m3/s lateral: the first pool empties. The run stops, the CSV holds
    // the samples done, and the message says where and that they were written.
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("dry.csv");
    let err = expect_failure(
        canalid()
            .args([
                "canal",
                "simulate",
                "--scenario",
                "asce1",
                "--offtake-change",
                "600:0:30",
                "--duration",
                "7200",
                "--out",
            ])
            .arg(&csv),
        1,
        &["stopped after", "samples done are written", "pool 1"],
    );
    let n = rows(&csv);
    assert!((10..120).contains(&n), "{n} rows\n{err}");
}
