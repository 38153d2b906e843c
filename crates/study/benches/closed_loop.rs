//! Benchmarks of the closed loop on the virtual canal (divan):
//! `cargo bench -p canalid-study --bench closed_loop`. Targets (issue 12): ASCE canal 2, 24 h
//! closed loop at 60 s control steps in at most 0.5 s; the whole `--tune identified` procedure
//! (16 virtual experiments, identification and design) on its 8 pools in at most 10 s.

use canalid_study::canal_loop::{self, ControlCanal, LoopOptions, PoolController, TestSpec};

fn main() {
    divan::main();
}

fn asce2() -> (ControlCanal, TestSpec) {
    let sc = canalid_canal::scenario::builtin("asce2").unwrap();
    let h = canal_loop::asce_gate_heights(&canalid_canal::asce::CORNING);
    let cc = canal_loop::control_canal(&sc, Some(&h)).unwrap();
    let t = canal_loop::builtin_test("unscheduled", &cc.initial_demand_m3s).unwrap();
    (cc, t)
}

/// ASCE canal 2, canalid's unscheduled test, 24 h at 60 s (1440 control steps), the
/// IDZ-tuned PIs (tuned once, outside the timing).
#[divan::bench(sample_count = 10)]
fn asce2_24h_closed_loop_60s(b: divan::Bencher) {
    let (cc, t) = asce2();
    let pis: Vec<PoolController> = canal_loop::tune_idz(&cc, &t, 60.0).unwrap();
    b.bench(|| {
        canal_loop::run_closed_loop(&cc, &pis, &t, LoopOptions::default(), &mut |_| {})
            .unwrap()
            .indicators
            .max
            .mae_percent
    });
}

/// The `--tune identified` procedure on ASCE canal 2's 8 pools at 60 s.
#[divan::bench(sample_count = 3)]
fn asce2_tune_identified_8_pools(b: divan::Bencher) {
    let (cc, t) = asce2();
    b.bench(|| {
        canal_loop::tune_identified(&cc, &t, 60.0, &mut |_| {})
            .unwrap()
            .0
            .len()
    });
}
