//! `canalid robust --ellipsoid` and `canalid tune pi --robust --ellipsoid` (issue 5): a model
//! set drawn on the boundary of the uncertainty ellipsoid of paper 000's eq. (2), from the
//! JSON of `canalid identify`, checked against the covariance, `canalid convert d2c` and
//! `canalid step`; excluded samples; bad input.

mod common;

use common::*;
use nalgebra::{DMatrix, DVector};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Paper 000's eq. (17) experiment ([`eq17_experiment`]).
fn experiment() -> &'static Path {
    eq17_experiment()
}

/// The ARMAX(2,2,2,6) identified on [`experiment`], written once per test binary.
fn report() -> &'static Path {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| {
        let path = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("{}-armax.json", env!("CARGO_CRATE_NAME")));
        let out = armax(experiment())
            .arg("--json")
            .arg(&path)
            .output()
            .expect("run canalid identify");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        path
    })
}

const C: &str = "(35.3379*s+0.0329)/s";

fn run_json(args: &[&str]) -> (Value, String) {
    let out = canalid().args(args).output().expect("run canalid");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?} failed:\n{stderr}");
    (
        serde_json::from_slice(&out.stdout).expect("JSON on stdout"),
        stderr,
    )
}

fn robust(file: &Path, extra: &[&str]) -> (Value, String) {
    let mut args = vec![
        "robust",
        "--controller",
        C,
        "--ellipsoid",
        file.to_str().unwrap(),
        "--t-end",
        "8000",
        "--band",
        "0.05",
        "--json",
        "-",
    ];
    args.extend_from_slice(extra);
    run_json(&args)
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

#[test]
fn samples_lie_on_the_ellipsoid_and_the_centre_is_the_d2c_of_the_model() {
    let (v, _) = robust(report(), &["--samples", "8", "--seed", "3"]);
    let e = &v["ellipsoid"];
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(report()).unwrap()).unwrap();
    let d = rep["parameters"].as_array().unwrap().len();
    assert_eq!(d, 6);
    // rho = chi2_6(0.95) = 12.5916 (tables), as `canalid uncertainty` reports.
    let rho = e["rho"].as_f64().unwrap();
    assert!((rho - 12.5916).abs() < 1e-4, "{rho}");
    // The quadratic forms by an LU inverse of the report's covariance (the code uses a
    // Cholesky solve); 1e-9 relative allows for the covariance's condition number.
    let rows: Vec<f64> = rep["covariance"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(floats)
        .collect();
    let p = DMatrix::from_row_slice(d, d, &rows);
    let pinv = p.clone().try_inverse().unwrap();
    let theta0: Vec<f64> = rep["parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|q| q["value"].as_f64().unwrap())
        .collect();
    let members = e["members"].as_array().unwrap();
    assert_eq!(members.len(), 9);
    // The plant parameters a1, a2, b1, b2 (C is noise): their own quadratic form is rho too,
    // so each sample is on the boundary of the set of plants, not inside it.
    let pi = [0usize, 1, 2, 3];
    let ppp = DMatrix::from_fn(4, 4, |i, j| p[(pi[i], pi[j])]);
    let ppp_inv = ppp.try_inverse().unwrap();
    for (k, m) in members.iter().enumerate() {
        let name = m["name"].as_str().unwrap();
        assert_eq!(
            name,
            if k == 0 {
                "centre".to_string()
            } else {
                format!("sample {k}")
            }
        );
        let th = floats(&m["theta"]);
        let dx = DVector::from_fn(d, |i, _| th[i] - theta0[i]);
        let q = (dx.transpose() * &pinv * &dx)[(0, 0)];
        let dp = DVector::from_fn(4, |i, _| dx[pi[i]]);
        let qp = (dp.transpose() * &ppp_inv * &dp)[(0, 0)];
        if k == 0 {
            assert!(q == 0.0 && qp == 0.0);
        } else {
            assert!((q - rho).abs() < 1e-9 * rho, "{name}: {q} vs {rho}");
            assert!((qp - rho).abs() < 1e-9 * rho, "{name}: {qp} vs {rho}");
            let reported = m["quadratic_form"].as_f64().unwrap();
            assert!((reported - rho).abs() < 1e-9 * rho);
        }
    }
    // The centre is `canalid convert d2c` of the report, delay included.
    let (c, _) = run_json(&[
        "convert",
        "d2c",
        "--model",
        report().to_str().unwrap(),
        "--json",
        "-",
    ]);
    let tf = &c["continuous"]["transfer_function"];
    assert_eq!(members[0]["continuous"], *tf);
    assert_eq!(tf["delay_s"].as_f64(), Some(300.0));
    // Deterministic with the seed; another seed draws other samples.
    let (again, _) = robust(report(), &["--samples", "8", "--seed", "3"]);
    assert_eq!(again["ellipsoid"], *e);
    assert_eq!(again["members"], v["members"]);
    let (other, _) = robust(report(), &["--samples", "8", "--seed", "4"]);
    assert_ne!(
        other["ellipsoid"]["members"][1]["theta"],
        members[1]["theta"]
    );
    assert_eq!(other["ellipsoid"]["members"][0], members[0]);
}

#[test]
fn robust_over_the_ellipsoid_gives_every_member_and_the_worst_case() {
    let (v, _) = robust(report(), &["--samples", "6"]);
    let e = &v["ellipsoid"];
    assert_eq!(e["samples"].as_u64(), Some(6));
    assert_eq!(e["seed"].as_u64(), Some(1));
    assert_eq!(e["confidence"].as_f64(), Some(0.95));
    let members = v["members"].as_array().unwrap();
    assert_eq!(
        members.len() as u64,
        e["evaluated"].as_u64().unwrap(),
        "{e}"
    );
    assert_eq!(e["excluded"].as_u64(), Some(0));
    assert_eq!(members.len(), 7);
    let mut worst_ts = 0.0f64;
    let mut worst_pm = f64::INFINITY;
    for m in members {
        assert_eq!(m["stable"], Value::Bool(true), "{m}");
        worst_ts = worst_ts.max(m["settling_time_s"].as_f64().unwrap());
        worst_pm = worst_pm.min(m["phase_margin_deg"].as_f64().unwrap());
    }
    assert_eq!(v["worst"]["settling_time_s"].as_f64(), Some(worst_ts));
    assert_eq!(v["worst"]["phase_margin_deg"].as_f64(), Some(worst_pm));
    // The members differ: the boundary spreads the settling times.
    let ts: Vec<f64> = members
        .iter()
        .map(|m| m["settling_time_s"].as_f64().unwrap())
        .collect();
    assert!(ts.iter().any(|t| (t - ts[0]).abs() > 1.0), "{ts:?}");
    // The centre's numbers are those of `canalid step` on the d2c model typed as an
    // expression (t_end/2000, as `robust` simulates).
    let plant = v["plants"][0].as_str().unwrap();
    let (s, _) = run_json(&[
        "step",
        "--plant",
        plant,
        "--controller",
        C,
        "--t-end",
        "8000",
        "--dt",
        "4",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    for (a, b) in [
        (&members[0]["settling_time_s"], &s["settling_time_s"]),
        (&members[0]["peak"], &s["peak"]),
        (
            &members[0]["phase_margin_deg"],
            &s["margins"]["phase_margin_deg"],
        ),
    ] {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{a} vs {b}");
    }
    // Text output: the member table and the ellipsoid line.
    let out = canalid()
        .args(["robust", "--controller", C, "--ellipsoid"])
        .arg(report())
        .args(["--samples", "2", "--t-end", "8000", "--band", "0.05"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(text.contains("sample 2") && text.contains("centre and 2 boundary samples"));
}

#[test]
fn samples_without_a_continuous_model_or_unstable_are_listed_not_dropped() {
    // The report with its covariance scaled by 2000 (45 times the standard deviations):
    // boundary samples then have poles on the negative real axis or outside the unit circle.
    let dir = tempfile::tempdir().unwrap();
    let mut rep: Value = serde_json::from_str(&std::fs::read_to_string(report()).unwrap()).unwrap();
    for row in rep["covariance"].as_array_mut().unwrap() {
        for x in row.as_array_mut().unwrap() {
            *x = Value::from(x.as_f64().unwrap() * 2000.0);
        }
    }
    let wide = dir.path().join("wide.json");
    std::fs::write(&wide, rep.to_string()).unwrap();
    let (v, stderr) = robust(&wide, &["--samples", "12"]);
    let e = &v["ellipsoid"];
    let all = e["members"].as_array().unwrap();
    assert_eq!(all.len(), 13);
    let excluded: Vec<&Value> = all.iter().filter(|m| m["status"] != "ok").collect();
    let kinds: Vec<&str> = excluded
        .iter()
        .map(|m| m["status"].as_str().unwrap())
        .collect();
    println!("{kinds:?}");
    assert!(kinds.contains(&"no-continuous-equivalent") && kinds.contains(&"open-loop-unstable"));
    assert_eq!(e["excluded"].as_u64(), Some(excluded.len() as u64));
    assert_eq!(e["evaluated"].as_u64().unwrap() + excluded.len() as u64, 13);
    assert_eq!(
        v["members"].as_array().unwrap().len() as u64,
        e["evaluated"].as_u64().unwrap()
    );
    for m in &excluded {
        let name = m["name"].as_str().unwrap();
        assert!(m["reason"].as_str().is_some_and(|r| !r.is_empty()));
        assert!(m["plant"].is_null());
        assert!(
            e["excluded_members"]
                .as_array()
                .unwrap()
                .iter()
                .any(|n| n == name),
            "{name}"
        );
        assert!(stderr.contains(&format!("{name} (")), "{stderr}");
        // No evaluated member carries its name.
        assert!(v["members"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x["name"] != name));
    }
    assert!(stderr.contains("excluded from the evaluation"));
}

#[test]
fn robust_tuning_over_the_ellipsoid_keeps_the_margins() {
    let (v, _) = run_json(&[
        "tune",
        "pi",
        "--robust",
        "--ellipsoid",
        report().to_str().unwrap(),
        "--samples",
        "3",
        "--phase-margin",
        "50",
        "--band",
        "0.05",
        "--wc",
        "0.0012..0.0028",
        "--wc-step",
        "0.0008",
        "--design-pm",
        "50..55",
        "--json",
        "-",
    ]);
    let members = v["members"].as_array().unwrap();
    assert_eq!(members.len(), 4);
    assert_eq!(members[0]["name"], "centre");
    assert_eq!(v["nominal"], v["ellipsoid"]["members"][0]["plant"]);
    for m in members {
        assert!(
            m["phase_margin_deg"].as_f64().unwrap() >= 50.0 - 1e-6,
            "{m}"
        );
    }
    assert!(v["worst_settling_time_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_ellipsoid_input_is_a_usage_error_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let base = |file: &Path| {
        let mut cmd = canalid();
        cmd.args(["robust", "--controller", C, "--ellipsoid"])
            .arg(file)
            .args(["--t-end", "8000", "--band", "0.05"]);
        cmd
    };
    // Not a report: the data file, a JSON without the model's keys.
    expect_failure(
        &mut base(experiment()),
        2,
        &["--ellipsoid", "not valid JSON", "canalid identify --json"],
    );
    let other = dir.path().join("other.json");
    std::fs::write(&other, "{\"kp\": 1}").unwrap();
    expect_failure(
        &mut base(&other),
        2,
        &["--ellipsoid", "structure", "canalid identify --json"],
    );
    // No covariance.
    let mut rep: Value = serde_json::from_str(&std::fs::read_to_string(report()).unwrap()).unwrap();
    rep.as_object_mut().unwrap().remove("covariance");
    let bare = dir.path().join("bare.json");
    std::fs::write(&bare, rep.to_string()).unwrap();
    expect_failure(
        &mut base(&bare),
        2,
        &[
            "--ellipsoid",
            "no finite covariance",
            "canalid identify --json",
        ],
    );
    expect_failure(
        base(report()).args(["--samples", "0"]),
        2,
        &["--samples 0", "between 1 and 5000"],
    );
    for p in ["0", "1", "1.5", "-0.2"] {
        expect_failure(
            base(report()).arg(format!("--confidence={p}")),
            2,
            &[&format!("--confidence {p}"), "strictly between 0 and 1"],
        );
    }
    expect_failure(
        base(report()).args(["--grid", "3"]),
        2,
        &["--grid applies to --box or --modelset"],
    );
    expect_failure(
        base(report()).args(["--plants", "1/(s+1)"]),
        2,
        &["give one model set"],
    );
    // The sampling flags without --ellipsoid.
    let mut cmd = canalid();
    cmd.args([
        "robust",
        "--controller",
        C,
        "--plants",
        "1/(s+1)",
        "--samples",
        "5",
        "--t-end",
        "10",
        "--band",
        "0.05",
    ]);
    expect_failure(&mut cmd, 2, &["--ellipsoid"]);
}

#[test]
fn uncertainty_counts_over_the_budget_are_refused() {
    // Issue 22: --horizon and --samples near 2^64 panicked, --samples 1000000 ran without
    // bound; each is now refused at once, naming the flag.
    let m = report().to_str().unwrap();
    for (extra, needles) in [
        (
            vec!["--horizon", "18446744073709551615"],
            vec!["--samples, --horizon", "values", "over the limit"],
        ),
        (vec!["--horizon", "0"], vec!["--horizon 0", "positive"]),
        (
            vec!["--samples", "18446744073709551615"],
            vec!["--samples", "at most 100000"],
        ),
        (
            vec!["--samples", "1000000"],
            vec!["--samples 1000000", "at most 100000"],
        ),
    ] {
        let mut c = canalid();
        c.args(["uncertainty", "--model", m]).args(&extra);
        expect_failure(&mut c, 2, &needles);
    }
}
