//! The whole procedure measured over many pools (issue 21): experiment → study with default
//! settings → recommended PI → check on the TRUE plants.
//!
//! Each pool is drawn from canal-like ranges,
//!
//! ```text
//! G(s) = K (T_z s + 1) / ((T_1 s + 1)(T_2 s + 1)) e^{-d s},
//! K in [0.01, 0.1] per input unit (log-uniform), T_1 in [300, 3000] s, T_2 in [30 s, 0.2 T_1],
//! T_z in [0, 0.7 T_1], d in 1..=12 samples of 60 s,
//! ```
//!
//! at three flows (gain x0.7, x1, x1.3; time constants x1.25, x1, x0.75; delay +1, 0, -1
//! sample, at least 1), each sampled by an exact zero-order hold. The records are made as a
//! field experiment makes them: at rest at the operating point for 10 samples (the level at a
//! datum of 250 cm, or 2.5 m for every third pool, the gate at its working opening of 100 cm),
//! then the regime's PRBS (base interval 600 s, longest hold 3000 s): the paper's ±100 cm or a
//! small ±25 cm; level noise of sd 1-5 mm, AR(1)-coloured (pole 0.5-0.9); 7 h at 60 s.
//!
//! Each pool's study is the README's: ARX, OE and ARMAX with `na`, `nb` 1..3, `nc` 1..2, `nk`
//! over every plausible delay (1..14), default preprocessing, PM 45°, GM 2, robust. The
//! recommended PI passes when, on the three true continuous plants, the loop is stable,
//! PM >= 40° and GM >= 1.8 (5° and 0.2 of slack: the set is identified, not known), and its
//! worst settling time is at most 1.5 times that of the best PI a grid finds on the true
//! plants themselves (the same robust search, on the truths, anchored on each true plant).
//!
//! `CANALID_MC_KEEP=DIR` keeps each pool's records and study file in `DIR/AMPLITUDE-INDEX`.
//! `CANALID_MC_STUDY=FILE` replaces the study's `[identify]` and `[controller]` tables.
//! `CANALID_MC_DEBUG=1` prints each recommended PI beside the best PI on the truths.
//! `CANALID_MC_POOLS` sets the pools per regime (default 6: 12 pools in CI, fixed seeds);
//! the benchmark run of BENCHMARKS.md is
//! `CANALID_MC_POOLS=100 cargo test --release -p canalid-study --test monte_carlo -- --nocapture`.

use canalid_data::rng::Rng;
use canalid_data::{write_csv, Dataset, PrbsSpec};
use canalid_design::robust::{evaluate, robust_tune_pi, RobustTuneOptions};
use canalid_design::Tf;
use canalid_ident::continuous::{c2d_zoh, ContinuousTf};
use canalid_study::{Outcome, RunOptions, Study};
use std::path::Path;

const TS: f64 = 60.0;
const N: usize = 420;
const REST: usize = 10;

/// One pool: its continuous plant at each of three flows.
#[derive(Clone, Debug)]
struct Pool {
    flows: Vec<ContinuousTf>,
    /// Level unit: 1 (cm) or 0.01 (m per cm).
    level_scale: f64,
    noise_sd_m: f64,
    noise_pole: f64,
}

impl Pool {
    /// The middle flow's parameters, for the failure report.
    fn describe(&self) -> String {
        let c = &self.flows[1];
        let (p, q) = (c.den[1], c.den[2]);
        // Roots of s^2 + p s + q: the time constants 1/r.
        let disc = (p * p - 4.0 * q).max(0.0).sqrt();
        let (t1, t2) = (2.0 / (p - disc), 2.0 / (p + disc));
        let k = c.static_gain() / self.level_scale;
        let tz = if c.num.len() == 2 {
            c.num[0] / c.num[1]
        } else {
            0.0
        };
        format!(
            "K {k:.4}, T1 {t1:.0} s, T2 {t2:.0} s, Tz {tz:.0} s, delay {:.0} s, noise {:.1} mm pole {:.2}, level in {}",
            c.delay_s,
            1000.0 * self.noise_sd_m,
            self.noise_pole,
            if self.level_scale == 1.0 { "cm" } else { "m" }
        )
    }
}

fn log_uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    (lo.ln() + rng.uniform() * (hi.ln() - lo.ln())).exp()
}

fn draw_pool(seed: u64, index: usize) -> Pool {
    let mut rng = Rng::new(seed);
    let k = log_uniform(&mut rng, 0.01, 0.1);
    let t1 = log_uniform(&mut rng, 300.0, 3000.0);
    let t2 = log_uniform(&mut rng, 30.0, 0.2 * t1);
    let tz = rng.uniform() * 0.7 * t1;
    let d = 1 + rng.below(12) as usize;
    let level_scale = if index % 3 == 2 { 0.01 } else { 1.0 };
    let flows = [(0.7, 1.25, 1i64), (1.0, 1.0, 0), (1.3, 0.75, -1)]
        .iter()
        .map(|&(gs, tsc, dd)| {
            let (a, b, z) = (t1 * tsc, t2 * tsc, tz * tsc);
            let kk = k * gs * level_scale;
            // (a s + 1)(b s + 1) made monic: s^2 + (1/a + 1/b) s + 1/(a b).
            let ab = a * b;
            ContinuousTf {
                num: if z > 0.0 {
                    vec![kk * z / ab, kk / ab]
                } else {
                    vec![kk / ab]
                },
                den: vec![1.0, 1.0 / a + 1.0 / b, 1.0 / ab],
                delay_s: TS * (d as i64 + dd).max(1) as f64,
            }
        })
        .collect();
    Pool {
        flows,
        level_scale,
        noise_sd_m: 0.001 + rng.uniform() * 0.004,
        noise_pole: 0.5 + rng.uniform() * 0.4,
    }
}

/// The record of one flow: at rest, then the PRBS; the level from rest plus coloured noise.
fn record(pool: &Pool, flow: usize, amplitude_cm: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let prbs = PrbsSpec {
        amplitude: amplitude_cm,
        base_interval_s: 600.0,
        max_hold_s: 3000.0,
        duration_s: (N - REST) as f64 * TS,
        sample_time_s: TS,
        seed,
    }
    .generate()
    .unwrap();
    let mut du = vec![0.0; REST];
    du.extend_from_slice(&prbs[..N - REST]);
    let (b, a, nk) = c2d_zoh(&pool.flows[flow], TS).unwrap();
    let mut num = vec![0.0; nk];
    num.extend_from_slice(&b);
    let y = canalid_lti::filtered(&num, &a, &du);
    let mut rng = Rng::new(seed ^ 0x9e37_79b9_7f4a_7c15);
    // AR(1) noise started in its stationary distribution, sd in the level's unit.
    let sd = pool.noise_sd_m * 100.0 * pool.level_scale;
    let p = pool.noise_pole;
    let innov = sd * (1.0 - p * p).sqrt();
    let mut v = sd * rng.normal();
    let datum = 250.0 * pool.level_scale;
    let level: Vec<f64> = y
        .iter()
        .map(|yk| {
            let out = datum + yk + v;
            v = p * v + innov * rng.normal();
            out
        })
        .collect();
    let gate: Vec<f64> = du.iter().map(|d| 100.0 + d).collect();
    (gate, level)
}

const STUDY: &str = r#"
[identify]
structures = ["arx", "oe", "armax"]
na = "1..3"
nb = "1..3"
nc = "1..2"
nk = "1..14"
split = 300

[controller]
phase_margin_deg = 45
wc = [0.0002, 0.01]
wc_step = 0.0002
robust = true
gain_margin = 2
"#;

const FLOW_NAMES: [&str; 3] = ["low", "mid", "high"];

/// Pass rates measured on the first 6 seeds of each regime when the test was written (the
/// floors the test guards; see the module docs for the benchmark run of more pools).
const MEASURED_PAPER: f64 = 0.5;
/// Pools per regime in CI.
const DEFAULT_POOLS: usize = 6;
const MEASURED_SMALL: f64 = 1.0 / 6.0;

/// The outcome of one pool.
#[derive(Debug)]
enum Verdict {
    /// Margins and settling as required.
    Pass,
    /// Stable with the margins on every truth, but slower than 1.5 times the best PI.
    Slow(String),
    /// No PI recommended, with the study's reason (an honest refusal, not a result).
    NoController(String),
    /// A recommended PI that is unstable or misses the margins on a true plant.
    Unsafe(String),
}

fn truths(pool: &Pool) -> Vec<(String, Tf)> {
    pool.flows
        .iter()
        .zip(FLOW_NAMES)
        .map(|(c, n)| (n.to_string(), c.to_tf().unwrap()))
        .collect()
}

fn tune_options() -> RobustTuneOptions {
    RobustTuneOptions {
        phase_margin_deg: 45.0,
        gain_margin: Some(2.0),
        band: 0.05,
        wcs: (1..=50).map(|i| 0.0002 * i as f64).collect(),
        design_pms_deg: (0..=6).map(|i| 45.0 + 5.0 * i as f64).collect(),
    }
}

fn run_pool(dir: &Path, pool: &Pool, amplitude_cm: f64, seed: u64) -> Verdict {
    let mut text = String::from("name = \"monte carlo pool\"\n");
    for (f, name) in FLOW_NAMES.iter().enumerate() {
        let (gate, level) = record(pool, f, amplitude_cm, seed * 10 + f as u64);
        let ds = Dataset::new(
            TS,
            vec!["gate_cm".into(), "level".into()],
            vec![gate, level],
        )
        .unwrap();
        write_csv(&dir.join(format!("{name}.csv")), &ds, Some("time_s")).unwrap();
        text.push_str(&format!(
            "[[experiment]]\nname = \"{name}\"\ndata = \"{name}.csv\"\ninput = \"gate_cm\"\noutput = \"level\"\ntime = \"time_s\"\n\n"
        ));
    }
    // CANALID_MC_STUDY=FILE replaces the study's [identify] and [controller] tables, to
    // measure other settings on the same pools.
    match std::env::var_os("CANALID_MC_STUDY") {
        Some(f) => text.push_str(&std::fs::read_to_string(f).unwrap()),
        None => text.push_str(STUDY),
    }
    let file = dir.join("study.toml");
    std::fs::write(&file, text).unwrap();
    let study = Study::from_toml(&file).unwrap();
    let report = match study.run(&RunOptions::default(), &mut canalid_study::Quiet) {
        Ok(r) => r,
        Err(e) => return Verdict::NoController(format!("study error: {e}")),
    };
    let c = match report.controller {
        Outcome::Ok(c) => c,
        Outcome::Failed { reason } => {
            return Verdict::NoController(format!("no controller step: {reason}"))
        }
        Outcome::Skipped { reason } => {
            return Verdict::NoController(format!("controller step skipped: {reason}"))
        }
    };
    let Some(key) = c.recommended.as_deref() else {
        assert!(!c.verdict.summary.is_empty(), "a refusal says why");
        return Verdict::NoController(format!("no recommendation: {}", c.verdict.summary));
    };
    let (kp, ki) = match key {
        "nominal_pi" => match &c.nominal_pi {
            Outcome::Ok(p) => (p.kp, p.ki),
            _ => unreachable!(),
        },
        "robust_pi" => match &c.robust_pi {
            Outcome::Ok(p) => (p.kp, p.ki),
            _ => unreachable!(),
        },
        other => panic!("unknown recommendation {other}"),
    };
    let truths = truths(pool);
    let pi = canalid_design::tune::Pi { kp, ki, wc: 1.0 }.tf();
    for (name, g) in &truths {
        let l = pi.mul(g);
        if !matches!(canalid_design::stability::closed_loop_rhp_poles(&l), Ok(0)) {
            return Verdict::Unsafe(format!(
                "UNSTABLE on the true `{name}` (Kp {kp:.4} Ki {ki:.3e})"
            ));
        }
        let m = canalid_design::margins::margins(&l).unwrap();
        let pm = m.phase_margin_deg.unwrap_or(f64::INFINITY);
        let gm = m.gain_margin.unwrap_or(f64::INFINITY);
        if pm < 40.0 || gm < 1.8 {
            return Verdict::Unsafe(format!(
                "margins on the true `{name}`: PM {pm:.1}°, GM {gm:.2} (Kp {kp:.4} Ki {ki:.3e})"
            ));
        }
    }
    // The best PI on the truths: the robust grid on the three true plants, its family
    // anchored on each of them in turn (the family of PIs the grid spans depends on the
    // plant whose phase condition defines it), the least worst case of the three.
    let best = truths
        .iter()
        .filter_map(|(_, g)| robust_tune_pi(g, &truths, &tune_options()).ok())
        .min_by(|a, b| a.worst_settling_time_s.total_cmp(&b.worst_settling_time_s))
        .unwrap_or_else(|| panic!("no PI on the truths of a drawn pool"));
    if std::env::var_os("CANALID_MC_DEBUG").is_some() {
        eprintln!(
            "  recommended Kp {kp:.4} Ki {ki:.3e}; best on the truths Kp {:.4} Ki {:.3e}, settling {:.0} s",
            best.best.kp, best.best.ki, best.worst_settling_time_s
        );
    }
    let t_end = 20.0 * best.worst_settling_time_s.max(1000.0);
    let worst = evaluate(&pi, &truths, t_end, 0.05)
        .ok()
        .filter(|r| r.worst.all_settled)
        .and_then(|r| {
            r.members
                .iter()
                .map(|m| m.settling_time_s)
                .try_fold(0.0f64, |a, s| s.map(|s| a.max(s)))
        });
    match worst {
        Some(w) if w <= 1.5 * best.worst_settling_time_s => Verdict::Pass,
        Some(w) => Verdict::Slow(format!(
            "settling {w:.0} s, {:.2} times the {:.0} s of the best PI on the truths (gains Kp {:.2}x, Ki {:.2}x the best's)",
            w / best.worst_settling_time_s,
            best.worst_settling_time_s,
            kp / best.best.kp,
            ki / best.best.ki
        )),
        None => Verdict::Slow("does not settle within the horizon on a true plant".into()),
    }
}

#[test]
fn the_recommended_pi_holds_on_the_true_plants_of_many_pools() {
    let n: usize = std::env::var("CANALID_MC_POOLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(DEFAULT_POOLS);
    let mut unsafe_pis = Vec::new();
    let mut rates = Vec::new();
    for (regime, amplitude, floor) in [
        ("paper PRBS ±100 cm", 100.0, MEASURED_PAPER),
        ("small PRBS ±25 cm", 25.0, MEASURED_SMALL),
    ] {
        let (mut pass, mut slow, mut refused) = (0, 0, 0);
        for i in 0..n {
            let seed = 1000 + i as u64;
            let pool = draw_pool(seed, i);
            let dir = tempfile::tempdir().unwrap();
            // CANALID_MC_KEEP=DIR keeps each pool's records and study there.
            let keep = std::env::var_os("CANALID_MC_KEEP").map(|k| {
                let d = Path::new(&k).join(format!("{}-{i}", amplitude as i64));
                std::fs::create_dir_all(&d).unwrap();
                d
            });
            let v = run_pool(
                keep.as_deref().unwrap_or(dir.path()),
                &pool,
                amplitude,
                seed,
            );
            let what = match &v {
                Verdict::Pass => {
                    pass += 1;
                    continue;
                }
                Verdict::Slow(w) => {
                    slow += 1;
                    format!("slow: {w}")
                }
                Verdict::NoController(w) => {
                    refused += 1;
                    format!("no PI: {w}")
                }
                Verdict::Unsafe(w) => {
                    unsafe_pis.push(format!("{regime}, pool {i}: {w}"));
                    format!("UNSAFE: {w}")
                }
            };
            let what: String = what.chars().take(400).collect();
            eprintln!("{regime}, pool {i} ({}): {what}", pool.describe());
        }
        eprintln!(
            "{regime}: {pass} of {n} pools pass; {slow} slow, {refused} without a PI, {} unsafe",
            n - pass - slow - refused
        );
        rates.push((regime, pass, n, floor));
    }
    // The safety property holds on every pool: a PI the study recommends is stable with
    // PM >= 40° and GM >= 1.8 on the true plants.
    assert!(unsafe_pis.is_empty(), "{unsafe_pis:#?}");
    for (regime, pass, n, floor) in rates {
        // The goal is 95 % of pools in each regime; it is not reached yet (issue 21): this
        // guards the rates measured on the default 6 seeds when the test was written (a run
        // of more pools reports its rates; BENCHMARKS.md records them).
        if n != DEFAULT_POOLS {
            continue;
        }
        assert!(
            pass as f64 >= floor * n as f64 - 1e-9,
            "{regime}: {pass} of {n} pools pass, below the {:.0} % measured before",
            100.0 * floor
        );
    }
}
