//! Benchmarks of the identification core (divan). Run with
//! `cargo bench -p canalid-ident --bench ident`; results are recorded in BENCHMARKS.md.

use canalid_ident::estimate::{estimate, PemOptions};
use canalid_ident::synthetic::{bocal_experiment, paper000_eq17, simulate_with_noise, Experiment};
use canalid_ident::{search, IdentifyOptions, Orders, Record, SearchSpace, Structure};
use std::sync::OnceLock;

fn main() {
    divan::main();
}

fn bocal() -> &'static Experiment {
    static E: OnceLock<Experiment> = OnceLock::new();
    E.get_or_init(|| bocal_experiment(1).unwrap())
}

fn long_record() -> &'static Experiment {
    static E: OnceLock<Experiment> = OnceLock::new();
    E.get_or_init(|| {
        let base = bocal();
        let u: Vec<f64> = (0..1_000_000)
            .map(|k| base.u[k % base.u.len()] * if (k / 420) % 3 == 0 { 1.0 } else { -1.0 })
            .collect();
        simulate_with_noise(&paper000_eq17(), &u, 0.05, 7)
    })
}

/// ARMAX(2,2,2,6) by the prediction-error method on the 420-sample Bocal experiment.
#[divan::bench]
fn armax_2226_420_samples() -> f64 {
    let e = bocal();
    let o = Orders {
        na: 2,
        nb: 2,
        nc: 2,
        nk: 6,
        ..Default::default()
    };
    estimate(
        Structure::Armax,
        o,
        60.0,
        divan::black_box(&e.y),
        &e.u,
        &PemOptions::default(),
    )
    .unwrap()
    .loss
}

/// The whole `identify()` call of `canalid.identify(u, y, 60, structure="armax", na=2,
/// nb=2, nc=2, nk=6, split="all", detrend="none")` from Python: the estimate of
/// `armax_2226_420_samples` plus the report (FIT by simulation and prediction, residual
/// tests, information criteria). `bench/peers/py_identify.py` times the Python call.
#[divan::bench]
fn identify_armax_2226_420_samples() -> f64 {
    let e = bocal();
    let o = Orders {
        na: 2,
        nb: 2,
        nc: 2,
        nk: 6,
        ..Default::default()
    };
    let rec = Record {
        y: divan::black_box(&e.y),
        u: &e.u,
        n_estimation: e.y.len(),
        sample_time_s: 60.0,
    };
    canalid_ident::identify(&rec, Structure::Armax, o, &IdentifyOptions::default())
        .unwrap()
        .loss
}

/// OE(2,2,6) on the same data.
#[divan::bench]
fn oe_226_420_samples() -> f64 {
    let e = bocal();
    let o = Orders {
        nb: 2,
        nf: 2,
        nk: 6,
        ..Default::default()
    };
    estimate(
        Structure::Oe,
        o,
        60.0,
        divan::black_box(&e.y),
        &e.u,
        &PemOptions::default(),
    )
    .unwrap()
    .loss
}

/// ARX(2,2,6) by streamed QR on 10^6 samples.
#[divan::bench(sample_count = 20)]
fn arx_226_1e6_samples() -> f64 {
    let e = long_record();
    let o = Orders {
        na: 2,
        nb: 2,
        nk: 6,
        ..Default::default()
    };
    estimate(
        Structure::Arx,
        o,
        60.0,
        divan::black_box(&e.y),
        &e.u,
        &PemOptions::default(),
    )
    .unwrap()
    .loss
}

/// One pass of a second-order filter over the 10^6 samples: the floor of any estimator.
#[divan::bench(sample_count = 20)]
fn filter_pass_1e6_samples() -> f64 {
    let e = long_record();
    let y = canalid_lti::filtered(
        &[0.0, 0.01232, -0.01094],
        &[1.0, -1.412, 0.4464],
        divan::black_box(&e.u),
    );
    y[y.len() - 1]
}

/// Paper 000's search: ARX/OE/ARMAX x na, nb in 1..3, nc in 1..2, nk in 3..12 (360
/// candidates), estimation on 300 samples, validation on 120, on all cores.
#[divan::bench(sample_count = 20)]
fn search_paper000_360_candidates() -> usize {
    let e = bocal();
    let rec = Record {
        y: &e.y,
        u: &e.u,
        n_estimation: 300,
        sample_time_s: 60.0,
    };
    let space = SearchSpace {
        structures: vec![Structure::Arx, Structure::Oe, Structure::Armax],
        na: 1..=3,
        nb: 1..=3,
        nc: 1..=2,
        nd: 0..=0,
        nf: 1..=3,
        nk: 3..=12,
    };
    search(&rec, &space, &IdentifyOptions::default())
        .unwrap()
        .best
        .orders
        .nk
}
