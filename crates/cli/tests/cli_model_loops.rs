//! `--model MODEL.json` on `tune pi`, `step`, `loop` and `robust` (issue 11, item 1): the loop
//! tools on an identified model's exact zero-order-hold continuous equivalent, zero and delay
//! kept, checked here against the discrete model itself and a phase margin computed in the
//! test.

mod common;

use common::*;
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

fn run_json(args: &[&str]) -> Value {
    let out = canalid().args(args).output().expect("run canalid");
    assert!(
        out.status.success(),
        "{args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// `p(s)` by Horner, coefficients in decreasing powers.
fn horner(p: &[f64], s: (f64, f64)) -> (f64, f64) {
    p.iter().fold((0.0, 0.0), |(re, im), &c| {
        (re * s.0 - im * s.1 + c, re * s.1 + im * s.0)
    })
}

#[test]
fn tune_pi_on_the_identified_model_gives_the_requested_phase_margin() {
    let file = report().to_str().unwrap();
    // The continuous equivalent as `convert d2c` writes it.
    let d2c = run_json(&["convert", "d2c", "--model", file, "--json", "-"]);
    let tf = &d2c["continuous"]["transfer_function"];
    let (num, den, tau) = (
        floats(&tf["num"]),
        floats(&tf["den"]),
        tf["delay_s"].as_f64().unwrap(),
    );
    // 1. It is the exact ZOH equivalent: its step response at the samples is the discrete
    // model's, A y = B u(k - nk) with u = 1 from k = 0 (difference equation here), shifted
    // by the hold's one sample. The continuous step by residues (2 real poles, written out).
    let id: Value = serde_json::from_str(&std::fs::read_to_string(report()).unwrap()).unwrap();
    let (a, b) = (floats(&id["A"]), floats(&id["B"]));
    let nk = id["orders"]["nk"].as_u64().unwrap() as usize;
    let ts = id["sample_time_s"].as_f64().unwrap();
    assert_eq!(den.len(), 3, "{den:?}");
    let disc = (den[1] * den[1] - 4.0 * den[2]).sqrt();
    let poles = [(-den[1] + disc) / 2.0, (-den[1] - disc) / 2.0];
    let n_at = |s: f64| num.iter().fold(0.0, |acc, c| acc * s + c);
    let step_c = |t: f64| {
        if t <= 0.0 {
            return 0.0;
        }
        let mut y = n_at(0.0) / den[2];
        for (i, &p) in poles.iter().enumerate() {
            let other = poles[1 - i];
            y += n_at(p) / (p * (p - other)) * (p * t).exp();
        }
        y
    };
    let mut yd = vec![0.0f64; 200];
    for k in 0..200 {
        let mut v = 0.0;
        for (j, bj) in b.iter().enumerate() {
            if k >= nk + j {
                v += bj;
            }
        }
        for (j, aj) in a.iter().enumerate().skip(1) {
            if k >= j {
                v -= aj * yd[k - j];
            }
        }
        yd[k] = v;
    }
    let gain = yd[199].abs();
    for (k, y) in yd.iter().enumerate() {
        let t = (k as f64 - nk as f64 + 1.0) * ts;
        assert!((step_c(t) - y).abs() < 1e-9 * gain, "k {k}");
    }
    assert!((tau - (nk as f64 - 1.0) * ts).abs() < 1e-9);
    // 2. The PI tuned on it: its phase margin computed here, at the gain crossover found by
    // bisection on |C G| = 1 around the w_c asked for, equals the requested 45° within 1°.
    let v = run_json(&[
        "tune",
        "pi",
        "--model",
        file,
        "--phase-margin",
        "45",
        "--band",
        "0.05",
        "--wc",
        "0.0002..0.004",
        "--wc-step",
        "0.0002",
        "--json",
        "-",
    ]);
    let (kp, ki, wc) = (
        v["kp"].as_f64().unwrap(),
        v["ki"].as_f64().unwrap(),
        v["wc"].as_f64().unwrap(),
    );
    assert!(v["settling_time_s"].as_f64().unwrap() > 0.0);
    assert!(v["sweep"].as_array().unwrap().len() == 20);
    let l = |w: f64| {
        let (nr, ni) = horner(&num, (0.0, w));
        let (dr, di) = horner(&den, (0.0, w));
        let g = num_div((nr, ni), (dr, di));
        // C = kp + ki/(jw) = kp - j ki/w; the delay's phase -w tau added separately.
        let c = (kp, -ki / w);
        (c.0 * g.0 - c.1 * g.1, c.0 * g.1 + c.1 * g.0)
    };
    let mag = |w: f64| {
        let z = l(w);
        (z.0 * z.0 + z.1 * z.1).sqrt()
    };
    let (mut lo, mut hi) = (0.5 * wc, 2.0 * wc);
    assert!(mag(lo) > 1.0 && mag(hi) < 1.0);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if mag(m) > 1.0 {
            lo = m;
        } else {
            hi = m;
        }
    }
    let wgc = 0.5 * (lo + hi);
    let z = l(wgc);
    // The rational part's phase lies in (-180°, 0°) here (two stable poles, an integrator
    // and a minimum-phase zero), so atan2 is already on the right branch.
    let phase = z.1.atan2(z.0).to_degrees() - (wgc * tau).to_degrees();
    let pm = 180.0 + phase;
    assert!((pm - 45.0).abs() < 1.0, "PM {pm} at {wgc} rad/s");
    assert!((v["margins"]["phase_margin_deg"].as_f64().unwrap() - pm).abs() < 1e-6);
    // 3. The closest SOPDT is a reading, flagged when degenerate, never the plant.
    let m = &v["model"];
    assert_eq!(m["sample_time_s"].as_f64().unwrap(), ts);
    assert!(m["plant"].as_str().unwrap().contains("exp(-300*s)"));
    let sopdt = &m["closest_sopdt"];
    let t2 = floats(&sopdt["time_constants_s"])[1];
    assert_eq!(sopdt["degenerate"].as_bool().unwrap(), t2 < 0.1 * ts);
    // 4. step and loop on the same model agree with tune's numbers.
    let c = format!("({kp}*s+{ki})/s");
    let s = run_json(&[
        "step",
        "--model",
        file,
        "--controller",
        &c,
        "--t-end",
        &format!("{}", 3.0 * v["settling_time_s"].as_f64().unwrap()),
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    assert!((s["margins"]["phase_margin_deg"].as_f64().unwrap() - pm).abs() < 1e-6);
    assert_eq!(s["model"]["file"].as_str().unwrap(), file);
    let lp = run_json(&["loop", "--model", file, "--controller", &c, "--json", "-"]);
    assert!((lp["margins"]["phase_margin_deg"].as_f64().unwrap() - pm).abs() < 1e-6);
    let r = run_json(&[
        "robust",
        "--model",
        file,
        "--controller",
        &c,
        "--t-end",
        "20000",
        "--band",
        "0.05",
        "--json",
        "-",
    ]);
    assert!(r.to_string().contains("identified model"));
}

fn num_div(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}

#[test]
fn model_and_plant_together_is_a_usage_error() {
    let out = canalid()
        .args(["step", "--plant", "1/(s+1)", "--model"])
        .arg(report())
        .args(["--controller", "1", "--t-end", "10", "--band", "0.05"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let missing = canalid()
        .args(["tune", "pi", "--model", "/nonexistent/model.json"])
        .args([
            "--phase-margin",
            "45",
            "--band",
            "0.05",
            "--wc",
            "0.001..0.002",
        ])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("model.json"));
}

#[test]
fn tune_pi_discrete_meets_the_phase_margin_on_the_sampled_loop() {
    // The sampled PI tuned on the discrete model itself: at its w_c, |C G| = 1 and
    // arg C G = -135° (PM 45°) by the z-domain product written out here,
    // C = (c0 + c1 q)/(1 - q), G = q^nk B(q)/A(q), q = e^{-j w_c Ts}.
    let file = report().to_str().unwrap();
    let v = run_json(&[
        "tune",
        "pi",
        "--model",
        file,
        "--discrete",
        "--discretize",
        "tustin",
        "--phase-margin",
        "45",
        "--band",
        "0.05",
        "--wc",
        "0.0002..0.004",
        "--wc-step",
        "0.0002",
        "--u-min",
        "-30",
        "--u-max",
        "30",
        "--rate-max",
        "0.5",
        "--json",
        "-",
    ]);
    let id: Value = serde_json::from_str(&std::fs::read_to_string(report()).unwrap()).unwrap();
    let (a, b) = (floats(&id["A"]), floats(&id["B"]));
    let nk = id["orders"]["nk"].as_u64().unwrap() as i32;
    let ts = id["sample_time_s"].as_f64().unwrap();
    let (kp, ki, wc) = (
        v["kp"].as_f64().unwrap(),
        v["ki"].as_f64().unwrap(),
        v["wc"].as_f64().unwrap(),
    );
    // Tustin: c0 = Kp + Ki Ts/2, c1 = Ki Ts/2 - Kp.
    let (c0, c1) = (kp + 0.5 * ki * ts, 0.5 * ki * ts - kp);
    assert!((v["discrete"]["c0"].as_f64().unwrap() - c0).abs() < 1e-9 * c0.abs());
    let th = wc * ts;
    let q = |k: i32| (-(k as f64) * th).cos_sin();
    let poly = |p: &[f64]| {
        p.iter().enumerate().fold((0.0, 0.0), |acc, (k, c)| {
            let (re, im) = q(k as i32);
            (acc.0 + c * re, acc.1 + c * im)
        })
    };
    let mul = |x: (f64, f64), y: (f64, f64)| (x.0 * y.0 - x.1 * y.1, x.0 * y.1 + x.1 * y.0);
    let num = mul(mul(poly(&b), q(nk)), poly(&[c0, c1]));
    let den = mul(poly(&a), poly(&[1.0, -1.0]));
    let l = num_div(num, den);
    let mag = (l.0 * l.0 + l.1 * l.1).sqrt();
    let arg = l.1.atan2(l.0).to_degrees();
    assert!((mag - 1.0).abs() < 1e-9, "{mag}");
    assert!((arg + 135.0).abs() < 1e-6, "{arg}");
    assert!((v["margins"]["phase_margin_deg"].as_f64().unwrap() - 45.0).abs() < 1e-6);
    let lim = &v["limited_step"];
    assert!(lim["anti_windup"]
        .as_str()
        .unwrap()
        .contains("conditional integration"));
    assert!(lim["metrics"]["control_peak"].as_f64().unwrap() <= 30.0 + 1e-12);
    // Another sample time than the model's is refused, naming the flag.
    let out = canalid()
        .args(["tune", "pi", "--model", file, "--discrete", "--ts", "30"])
        .args([
            "--phase-margin",
            "45",
            "--band",
            "0.05",
            "--wc",
            "0.0002..0.004",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--ts"));
}

trait CosSin {
    fn cos_sin(self) -> (f64, f64);
}

impl CosSin for f64 {
    fn cos_sin(self) -> (f64, f64) {
        (self.cos(), self.sin())
    }
}
