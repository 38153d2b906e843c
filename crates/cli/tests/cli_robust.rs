//! `canalid robust` and `canalid tune pi --robust` end to end (issue 5): a one-member set
//! against `canalid step`, a box with an unstable corner, the model-set file of
//! `canalid modelset`, robust tuning against the nominal design, and bad input.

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

const G: &str = "2.056/(1+4.0*s^0.91)*exp(-1.05*s)";
const C: &str = "(1.051*s+0.3175)/s";

#[test]
fn a_one_member_set_gives_the_metrics_of_step() {
    let r = json_of(&[
        "robust",
        "--controller",
        C,
        "--plants",
        G,
        "--t-end",
        "40",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    // `robust` simulates at t_end/2000 (result at its half); `step` with the same dt.
    let s = json_of(&[
        "step",
        "--plant",
        G,
        "--controller",
        C,
        "--t-end",
        "40",
        "--dt",
        "0.02",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    let m = &r["members"][0];
    assert_eq!(m["stable"], Value::Bool(true));
    for (a, b) in [
        (&m["settling_time_s"], &s["settling_time_s"]),
        (&m["peak"], &s["peak"]),
        (&m["control_peak"], &s["control_peak"]),
        (&m["phase_margin_deg"], &s["margins"]["phase_margin_deg"]),
        (&m["gain_margin"], &s["margins"]["gain_margin"]),
        (&m["delay_margin_s"], &s["margins"]["delay_margin_s"]),
        (&m["ms"], &s["margins"]["ms"]),
    ] {
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
    }
    assert_eq!(r["worst"]["settling_time_s"], m["settling_time_s"]);
}

/// `k e^{-s}/(s+1)` under P = 1: stable iff k < 2.2618 (atan w + w = pi, k = sqrt(1+w^2)).
#[test]
fn a_box_with_an_unstable_corner_is_flagged_without_numbers() {
    let v = json_of(&[
        "robust",
        "--controller",
        "1",
        "--box",
        "K=0.5..3,T1=1,tau=1",
        "--t-end",
        "60",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    let members = v["members"].as_array().unwrap();
    assert_eq!(members.len(), 3);
    for m in members {
        let name = m["name"].as_str().unwrap();
        let unstable = name.starts_with("K=3,");
        assert_eq!(m["stable"], Value::Bool(!unstable), "{m}");
        if unstable {
            assert!(m["rhp_poles"].as_i64().unwrap() > 0);
            for k in [
                "settling_time_s",
                "peak",
                "gain_margin",
                "phase_margin_deg",
                "ms",
            ] {
                assert!(m[k].is_null(), "{k} of an unstable member: {m}");
            }
        }
    }
    assert_eq!(v["worst"]["all_stable"], Value::Bool(false));
    assert!(v["worst"]["settling_time_s"].is_null() && v["worst"]["peak"].is_null());
    // The table says so too.
    let out = canalid()
        .args([
            "robust",
            "--controller",
            "1",
            "--box",
            "K=0.5..3,T1=1,tau=1",
            "--t-end",
            "60",
            "--band",
            "0.05",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("unstable (") && text.contains("UNSTABLE on 1 member"),
        "{text}"
    );
}

#[test]
fn a_modelset_file_is_the_box_of_its_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("set.json");
    std::fs::write(
        &f,
        r#"{"schema_version":1,"ranges":{"gain":[0.01,0.1],"t1_s":[500,15000],"t2_s":[10,300],"delay_s":[300,360]}}"#,
    )
    .unwrap();
    let c = "(8*s+0.002)/s";
    let common = ["--t-end", "200000", "--band", "0.05", "--json", "-"];
    let mut a = vec![
        "robust",
        "--controller",
        c,
        "--modelset",
        f.to_str().unwrap(),
        "--modelset-box",
    ];
    a.extend(common);
    let from_file = json_of(&a);
    let mut b = vec![
        "robust",
        "--controller",
        c,
        "--box",
        "K=0.01..0.1,T1=500..15000,T2=10..300,tau=300..360",
    ];
    b.extend(common);
    let from_box = json_of(&b);
    assert_eq!(from_file["members"].as_array().unwrap().len(), 17);
    // The file has ranges only: its identified set is missing, and the message says how to
    // use the ranges.
    let (code, err) = status_and_stderr(&[
        "robust",
        "--controller",
        c,
        "--modelset",
        f.to_str().unwrap(),
        "--t-end",
        "1",
        "--band",
        "0.05",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no `identified` set") && err.contains("--modelset-box"),
        "{err}"
    );
    assert_eq!(from_file["members"], from_box["members"]);
    assert_eq!(from_file["worst"]["all_stable"], Value::Bool(true));
    // A plants file with the centre and one corner gives the same numbers.
    let pf = dir.path().join("plants.txt");
    std::fs::write(
        &pf,
        "# centre\n0.055/((1+7750*s)*(1+155*s))*exp(-330*s)\n\n0.1/((1+15000*s)*(1+300*s))*exp(-360*s)\n",
    )
    .unwrap();
    let mut p = vec![
        "robust",
        "--controller",
        c,
        "--plants-file",
        pf.to_str().unwrap(),
    ];
    p.extend(common);
    let v = json_of(&p);
    let ts = |x: &Value| x["settling_time_s"].as_f64().unwrap();
    assert!((ts(&v["members"][0]) - ts(&from_box["members"][0])).abs() < 1e-6);
    let corner = from_box["members"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "K=0.1,T1=15000,T2=300,tau=360")
        .unwrap();
    assert!((ts(&v["members"][1]) - ts(corner)).abs() < 1e-6);
}

#[test]
fn robust_tuning_on_one_member_is_tune_pi() {
    let g = "2.056/(1+5.041*s)*exp(-1.05*s)";
    let nominal = json_of(&[
        "tune",
        "pi",
        "--plant",
        g,
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0.3..0.8",
        "--wc-step",
        "0.01",
        "--json",
        "-",
    ]);
    let robust = json_of(&[
        "tune",
        "pi",
        "--robust",
        "--plants",
        g,
        "--design-pm",
        "60..60",
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0.3..0.8",
        "--wc-step",
        "0.01",
        "--json",
        "-",
    ]);
    for k in ["kp", "ki", "wc", "settling_time_s"] {
        let (a, b) = (robust[k].as_f64().unwrap(), nominal[k].as_f64().unwrap());
        assert!((a - b).abs() < 1e-9, "{k}: {a} vs {b}");
    }
    assert!((robust["kp"].as_f64().unwrap() - 1.401).abs() < 1e-3);
}

#[test]
fn robust_tuning_keeps_the_margins_on_every_member() {
    let set = "2.056/(1+5.041*s)*exp(-1.05*s);2.4/(1+6*s)*exp(-1.3*s);1.6/(1+4*s)*exp(-0.9*s)";
    let dir = tempfile::tempdir().unwrap();
    let plot = dir.path().join("steps.svg");
    let v = json_of(&[
        "tune",
        "pi",
        "--robust",
        "--plot",
        plot.to_str().unwrap(),
        "--plants",
        set,
        "--phase-margin",
        "55",
        "--gain-margin",
        "2.5",
        "--band",
        "0.05",
        "--wc",
        "0.1..0.8",
        "--wc-step",
        "0.02",
        "--json",
        "-",
    ]);
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
    let members = v["members"].as_array().unwrap();
    assert_eq!(members.len(), 3);
    let mut worst = 0.0f64;
    for m in members {
        assert!(
            m["phase_margin_deg"].as_f64().unwrap() >= 55.0 - 1e-6,
            "{m}"
        );
        assert!(m["gain_margin"].as_f64().is_none_or(|g| g >= 2.5), "{m}");
        worst = worst.max(m["settling_time_s"].as_f64().unwrap());
    }
    // The report's worst case (another horizon) agrees with the tuning's own.
    let ts = v["worst_settling_time_s"].as_f64().unwrap();
    assert!((worst - ts).abs() < 2e-3 * ts, "{worst} vs {ts}");
    // Independently, `canalid step` on the worst member agrees.
    let c = v["controller"].as_str().unwrap();
    let mut best = 0.0f64;
    for g in set.split(';') {
        let s = json_of(&[
            "step",
            "--plant",
            g,
            "--controller",
            c,
            "--t-end",
            "60",
            "--band",
            "0.05",
            "--json",
            "-",
        ]);
        best = best.max(s["settling_time_s"].as_f64().unwrap());
    }
    assert!((best - ts).abs() < 2e-3 * ts, "{best} vs {ts}");
}

#[test]
fn bad_model_sets_are_usage_errors_naming_the_flag() {
    let base = [
        "robust",
        "--controller",
        "1",
        "--t-end",
        "10",
        "--band",
        "0.05",
    ];
    for (extra, needle) in [
        (vec!["--box", "K=0.1..1,T1=1"], "--box"),
        (vec!["--box", "K=a..1,T1=1,tau=1"], "--box"),
        (vec!["--box", "K=0.1..1,T1=1,tau=1,Q=3"], "unknown key"),
        (vec!["--box", "K=-1..1,T1=1,tau=1"], "--box"),
        (
            vec!["--box", "K=0.1..1,T1=1,tau=1", "--grid", "1"],
            "--grid",
        ),
        (vec!["--plants", "1/(s+1;2/(s+1)"], "--plants"),
        (vec!["--modelset", "/nonexistent/set.json"], "--modelset"),
        (
            vec!["--plants", "1/(s+1)", "--box", "K=1,T1=1,tau=1"],
            "one model set",
        ),
        (vec![], "give the model set"),
        (vec!["--plants", "1/(s+1)", "--grid", "3"], "--grid"),
    ] {
        let mut args: Vec<&str> = base.to_vec();
        args.extend(extra.iter().copied());
        let (code, err) = status_and_stderr(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    let (code, err) = status_and_stderr(&[
        "tune",
        "pi",
        "--plant",
        "1/(s+1)",
        "--plants",
        "1/(s+1)",
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0.1..1",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--robust"), "{err}");
    let (code, err) = status_and_stderr(&[
        "tune",
        "pi",
        "--robust",
        "--phase-margin",
        "60",
        "--band",
        "0.05",
        "--wc",
        "0.1..1",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("model set"), "{err}");
}

/// The file `canalid modelset` writes (three demo experiments of paper 000's eq. 17) is read
/// as a box; a PI tuned on the truth keeps every member stable; figures are written.
#[test]
fn robust_reads_the_output_of_canalid_modelset() {
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = canalid();
    cmd.arg("modelset");
    for seed in 1..=3 {
        let out = dir.path().join(format!("demo{seed}"));
        let st = canalid()
            .args(["demo", "--no-study", "--seed", &seed.to_string(), "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(st.status.success());
        cmd.arg("--data").arg(out.join("bocal-prbs.csv"));
    }
    let set = dir.path().join("set.json");
    let st = cmd
        .args([
            "--input",
            "gate_cm",
            "--output",
            "level",
            "--time",
            "time_s",
            "--structure",
            "armax",
            "--na",
            "2",
            "--nb",
            "2",
            "--nc",
            "2",
            "--nk",
            "6",
            "--detrend",
            "none",
            "--json",
        ])
        .arg(&set)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let plot = dir.path().join("members.svg");
    let v = json_of(&[
        "robust",
        "--controller",
        "(35.3379*s+0.0329)/s",
        "--modelset",
        set.to_str().unwrap(),
        "--modelset-box",
        "--t-end",
        "8000",
        "--band",
        "0.05",
        "--json",
        "-",
        "--plot",
        plot.to_str().unwrap(),
    ]);
    let ranges: Value = serde_json::from_str(&std::fs::read_to_string(&set).unwrap()).unwrap();
    let members = v["members"].as_array().unwrap();
    assert_eq!(members.len(), 17);
    assert_eq!(v["worst"]["all_stable"], Value::Bool(true));
    assert!(v["worst"]["settling_time_s"].as_f64().is_some());
    // The corner of highest gain and delay is the least damped.
    let r = &ranges["ranges"];
    let k_hi = r["gain"][1].as_f64().unwrap();
    let corner = members
        .iter()
        .filter(|m| m["name"].as_str().unwrap().ends_with("tau=360"))
        .max_by(|a, b| {
            a["peak"]
                .as_f64()
                .unwrap()
                .total_cmp(&b["peak"].as_f64().unwrap())
        })
        .unwrap();
    assert!(corner["name"]
        .as_str()
        .unwrap()
        .starts_with(&format!("K={:.4}", k_hi)[..8]));
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
    // Without --modelset-box: the identified set of the file (the three identified models
    // and 20 boundary samples of each ellipsoid), in the file's order, the excluded ones
    // named.
    let v = json_of(&[
        "robust",
        "--controller",
        "(35.3379*s+0.0329)/s",
        "--modelset",
        set.to_str().unwrap(),
        "--t-end",
        "8000",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    let id = &ranges["identified"];
    let models = id["models"].as_array().unwrap();
    assert_eq!(models.len(), 3 * 21);
    let ok: Vec<&Value> = models.iter().filter(|m| m["status"] == "ok").collect();
    let members = v["members"].as_array().unwrap();
    assert_eq!(members.len(), ok.len());
    assert_eq!(
        v["modelset"]["evaluated"].as_u64().unwrap() as usize,
        ok.len()
    );
    assert_eq!(
        v["modelset"]["excluded"].as_u64().unwrap() as usize,
        models.len() - ok.len()
    );
    for (m, o) in members.iter().zip(&ok) {
        assert_eq!(m["name"], o["name"]);
    }
    // No --label: each point is named by its file's stem.
    assert_eq!(members[0]["name"], "bocal-prbs");
    assert_eq!(members[1]["name"], "bocal-prbs sample 1");
    // The members are the identified models in continuous time: the first is the exact
    // equivalent of the first point's model, whose delay is (nk - 1) Ts.
    let nk = ranges["members"][0]["model"]["orders"]["nk"]
        .as_f64()
        .unwrap();
    assert_eq!(
        ok[0]["transfer_function"]["delay_s"].as_f64().unwrap(),
        (nk - 1.0) * 60.0
    );
}
