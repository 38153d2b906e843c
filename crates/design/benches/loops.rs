//! Benchmarks of the loop tools (divan). Run with `cargo bench -p canalid-design --bench
//! loops`; the medians are recorded in `crates/design/LOOPS.md`.

use canalid_design::closed_loop::closed_loop_metrics;
use canalid_design::tune::{pi_tf, tune_pi};
use canalid_lti::continuous::{parse, Tf};

fn main() {
    divan::main();
}

fn fractional() -> Tf {
    parse("2.056/(1+4.0*s^0.91)*exp(-1.05*s)").unwrap()
}

fn integer() -> Tf {
    parse("2.056/(1+5.041*s)*exp(-1.05*s)").unwrap()
}

/// One `canalid step` computation at the defaults: eq. (18) on the fractional G11, 40 s,
/// dt = t_end/1000 = 0.04 s (and dt/2, the step of the result), metrics included.
#[divan::bench]
fn step_metrics_eq18_fractional_40s() -> f64 {
    let (_, m) = closed_loop_metrics(
        &fractional(),
        &pi_tf(1.051, 0.3175).unwrap(),
        divan::black_box(40.0),
        0.04,
        0.05,
    )
    .unwrap();
    m.settling_time_s.unwrap()
}

/// Fig. 10: 500 crossover points on (0, 1] rad/s for both models (1000 closed-loop
/// simulations to the settling time, plus the re-simulated optimum of each).
#[divan::bench(sample_count = 5)]
fn fig10_sweep_500_points_both_models() -> f64 {
    let wcs: Vec<f64> = (1..=500).map(|k| k as f64 * 0.002).collect();
    let a = tune_pi(&integer(), 60.0, 0.05, &wcs).unwrap();
    let b = tune_pi(&fractional(), 60.0, 0.05, &wcs).unwrap();
    a.best.wc + b.best.wc
}

/// The gate step of paper 001's pump loop (Table 2, the paper's PID) as a block diagram,
/// 60 s at dt 0.06 (and dt/2), the stability count of the diagram included.
#[divan::bench]
fn pump_loop_diagram_step_table2_60s() -> f64 {
    use canalid_design::tito::{paper_pid, pump_loop_system};
    let m = canalid_lti::continuous::builtin("paper001-table2").unwrap();
    let s = pump_loop_system(&m, &paper_pid());
    let r = s.step(divan::black_box(60.0), 0.06).unwrap();
    r.y[r.y.len() - 1]
}

/// One simulation inside `canalid tito fit` (600 samples at 0.2 s, G22 changed, the other
/// blocks from the cache), stability count included.
#[divan::bench]
fn tito_fit_one_simulation_600_samples() -> f64 {
    use canalid_design::interconnect::BlockCache;
    use canalid_design::tito::{paper_pid, pump_loop_response};
    use std::sync::OnceLock;
    static CACHE: OnceLock<BlockCache> = OnceLock::new();
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let cache = CACHE.get_or_init(BlockCache::new);
    let m = canalid_lti::continuous::builtin("paper001-table2").unwrap();
    // A new K22 at every call, as in a fit: G22's kernel and what it feeds are simulated
    // again, the rest comes from the cache.
    let k = 0.3 + 1e-6 * CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) as f64;
    let m = m.with_parameter("K22", k).unwrap();
    let du: Vec<f64> = (0..=600).map(|j| if j >= 50 { 5.0 } else { 0.0 }).collect();
    let y = pump_loop_response(&m, &paper_pid(), &du, 0.2, Some(cache)).unwrap();
    y[600]
}

/// As `pump_loop_diagram_step_table2_60s` on Table 1's integer model: the case of the
/// python-control peer `bench/peers/pump_loop_control.py` (which needs Padé delays).
#[divan::bench]
fn pump_loop_diagram_step_table1_60s() -> f64 {
    use canalid_design::tito::{paper_pid, pump_loop_system};
    let m = canalid_lti::continuous::builtin("paper001-table1").unwrap();
    let s = pump_loop_system(&m, &paper_pid());
    let r = s.step(divan::black_box(60.0), 0.06).unwrap();
    r.y[r.y.len() - 1]
}

/// One simulation inside `canalid tito fit` on a lab record of 10 050 samples at 0.2 s (the
/// length of paper 001's records at a fraction of a second over tens of minutes): G22
/// changed, the rest of the diagram from the cache, stability included.
#[divan::bench]
fn tito_fit_one_simulation_10050_samples() -> f64 {
    use canalid_design::interconnect::BlockCache;
    use canalid_design::tito::{paper_pid, pump_loop_response};
    use std::sync::OnceLock;
    static CACHE: OnceLock<BlockCache> = OnceLock::new();
    static CALLS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let cache = CACHE.get_or_init(BlockCache::new);
    let m = canalid_lti::continuous::builtin("paper001-table2").unwrap();
    // A new K22 at every call, as in a fit: G22's kernel and what it feeds are simulated
    // again, the rest comes from the cache.
    let k = 0.3 + 1e-6 * CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed) as f64;
    let m = m.with_parameter("K22", k).unwrap();
    let du: Vec<f64> = (0..10_050)
        .map(|j| match j {
            0..50 => 0.0,
            _ if (j / 1500) % 2 == 0 => 5.0,
            _ => -5.0,
        })
        .collect();
    let y = pump_loop_response(&m, &paper_pid(), &du, 0.2, Some(cache)).unwrap();
    y[10_049]
}

/// The same simulation with nothing cached (every block's kernel, the loop stepped).
#[divan::bench(sample_count = 10)]
fn pump_loop_response_10050_samples_uncached() -> f64 {
    use canalid_design::tito::{paper_pid, pump_loop_response};
    let m = canalid_lti::continuous::builtin("paper001-table2").unwrap();
    let du: Vec<f64> = (0..10_050)
        .map(|j| if j >= 50 { 5.0 } else { 0.0 })
        .collect();
    let y = pump_loop_response(&m, &paper_pid(), divan::black_box(&du), 0.2, None).unwrap();
    y[10_049]
}
