//! Benchmarks of issue 15 (divan): recursive least squares, MISO ARMAX, N4SID. Run with
//! `cargo bench -p canalid-ident --bench issue15`; medians are recorded in BENCHMARKS.md.

use canalid_ident::recursive::{recursive, Adaptation, RecursiveMethod, RecursiveOptions};
use canalid_ident::synthetic::{bocal_experiment, paper000_eq17, simulate_with_noise, Experiment};
use canalid_ident::Orders;
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn long_record() -> &'static Experiment {
    static E: OnceLock<Experiment> = OnceLock::new();
    E.get_or_init(|| {
        let base = bocal_experiment(1).unwrap();
        let u: Vec<f64> = (0..1_000_000)
            .map(|k| base.u[k % base.u.len()] * if (k / 420) % 3 == 0 { 1.0 } else { -1.0 })
            .collect();
        simulate_with_noise(&paper000_eq17(), &u, 0.05, 7)
    })
}

/// RLS of ARX(2,2,6) with forgetting 0.995 over 10^6 samples, trajectories and their
/// standard deviations (the sandwich covariance) stored at every sample.
#[divan::bench(sample_count = 10)]
fn rls_arx_226_1e6_samples() -> f64 {
    let e = long_record();
    let o = Orders {
        na: 2,
        nb: 2,
        nk: 6,
        ..Default::default()
    };
    let tr = recursive(
        o,
        60.0,
        divan::black_box(&e.y),
        &e.u,
        &RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::Forgetting(0.995)),
    )
    .unwrap();
    tr.last.loss
}

/// The same with forgetting 1 (no sandwich: the covariance is `sigma^2 P`).
#[divan::bench(sample_count = 10)]
fn rls_arx_226_1e6_samples_lambda_1() -> f64 {
    let e = long_record();
    let o = Orders {
        na: 2,
        nb: 2,
        nk: 6,
        ..Default::default()
    };
    let tr = recursive(
        o,
        60.0,
        divan::black_box(&e.y),
        &e.u,
        &RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::Forgetting(1.0)),
    )
    .unwrap();
    tr.last.loss
}

/// RLS of ARX(2,2,6), forgetting 0.995, 10^6 samples, every 100th row kept.
#[divan::bench(sample_count = 10)]
fn rls_arx_226_1e6_samples_every_100th_row() -> f64 {
    let e = long_record();
    let o = Orders {
        na: 2,
        nb: 2,
        nk: 6,
        ..Default::default()
    };
    let mut opts = RecursiveOptions::new(RecursiveMethod::Rls, Adaptation::Forgetting(0.995));
    opts.record_every = 100;
    let tr = recursive(o, 60.0, divan::black_box(&e.y), &e.u, &opts).unwrap();
    tr.last.loss
}
