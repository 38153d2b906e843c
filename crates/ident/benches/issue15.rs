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

fn two_input_pool() -> &'static (Vec<f64>, canalid_ident::miso::Inputs) {
    use canalid_data::rng::Rng;
    use canalid_ident::miso::{Inputs, MisoModel, MisoOrders};
    static E: OnceLock<(Vec<f64>, Inputs)> = OnceLock::new();
    E.get_or_init(|| {
        let o = MisoOrders {
            na: 2,
            nb: vec![2, 2],
            nc: 2,
            nd: 0,
            nf: vec![0, 0],
            nk: vec![6, 2],
        };
        let m = MisoModel::from_theta(
            canalid_ident::Structure::Armax,
            o,
            60.0,
            &[-1.5, 0.7, 1.0, 0.5, -0.8, -0.3, 0.6, 0.2],
        );
        let n = 420;
        let mut r = Rng::new(3);
        let rbs = |r: &mut Rng| {
            let mut u = Vec::with_capacity(n);
            let mut level = 1.0;
            while u.len() < n {
                for _ in 0..3 + r.below(8) {
                    u.push(level);
                }
                level = -level;
            }
            u.truncate(n);
            u
        };
        let u = Inputs::from_columns(vec![rbs(&mut r), rbs(&mut r)]).unwrap();
        let e: Vec<f64> = (0..n).map(|_| 0.3 * r.normal()).collect();
        let noise = canalid_lti::filtered(&m.c, &m.a, &e);
        let y = m
            .simulate(&u)
            .iter()
            .zip(&noise)
            .map(|(a, b)| a + b)
            .collect();
        (y, u)
    })
}

/// MISO ARMAX(2, [2, 2], 2, [6, 2]) by the prediction-error method on 420 samples.
#[divan::bench]
fn miso_armax_2_22_2_62_420_samples() -> f64 {
    use canalid_ident::miso::{estimate_miso, MisoOrders};
    let (y, u) = two_input_pool();
    let o = MisoOrders {
        na: 2,
        nb: vec![2, 2],
        nc: 2,
        nd: 0,
        nf: vec![0, 0],
        nk: vec![6, 2],
    };
    estimate_miso(
        canalid_ident::Structure::Armax,
        &o,
        60.0,
        divan::black_box(y),
        u,
        100,
    )
    .unwrap()
    .loss
}

/// 10^4 samples of a 4th-order two-input two-output system (two coupled modes) with
/// measurement noise.
/// Outputs and inputs, one vector per channel.
type Channels = (Vec<Vec<f64>>, Vec<Vec<f64>>);

fn mimo_record() -> &'static Channels {
    use canalid_ident::subspace::SsModel;
    use nalgebra::{DMatrix, DVector};
    static R: OnceLock<Channels> = OnceLock::new();
    R.get_or_init(|| {
        let (r1, t1, r2, t2) = (0.95f64, 0.15f64, 0.85f64, 0.6f64);
        let mut a = DMatrix::zeros(4, 4);
        a[(0, 0)] = r1 * t1.cos();
        a[(0, 1)] = -r1 * t1.sin();
        a[(1, 0)] = r1 * t1.sin();
        a[(1, 1)] = r1 * t1.cos();
        a[(2, 2)] = r2 * t2.cos();
        a[(2, 3)] = -r2 * t2.sin();
        a[(3, 2)] = r2 * t2.sin();
        a[(3, 3)] = r2 * t2.cos();
        let m = SsModel {
            a,
            b: DMatrix::from_row_slice(4, 2, &[0.1, 0.05, 0.02, -0.04, 0.3, 0.2, -0.1, 0.25]),
            c: DMatrix::from_row_slice(2, 4, &[1.0, 0.3, 0.5, -0.2, 0.4, -0.6, 1.0, 0.3]),
            d: DMatrix::zeros(2, 2),
            k: DMatrix::zeros(4, 2),
            x0: DVector::zeros(4),
            nk: vec![1, 1],
            sample_time_s: 60.0,
        };
        let mut g = canalid_data::rng::Rng::new(3);
        let u: Vec<Vec<f64>> = (0..2)
            .map(|_| {
                (0..10_000)
                    .map(|_| if g.uniform() < 0.5 { -1.0 } else { 1.0 })
                    .collect()
            })
            .collect();
        let y = m
            .simulate(&u)
            .into_iter()
            .map(|c| c.into_iter().map(|v| v + 0.02 * g.normal()).collect())
            .collect();
        (y, u)
    })
}

/// N4SID of order 4 on 10^4 samples, two inputs and two outputs (default 10 block rows),
/// with the validation FIT and the frequency response of the report.
#[divan::bench(sample_count = 10)]
fn n4sid_order4_2x2_1e4_samples() -> usize {
    use canalid_ident::subspace::{identify_ss, SsRecord, SubspaceOptions};
    let (y, u) = mimo_record();
    let rec = SsRecord {
        y: divan::black_box(y),
        u,
        n_estimation: 7000,
        sample_time_s: 60.0,
    };
    let opts = SubspaceOptions {
        nx: 4..=4,
        nk: vec![1, 1],
        block_rows: None,
        weighting: Default::default(),
        refine: Default::default(),
    };
    let names = ["a".to_string(), "b".to_string()];
    identify_ss(&rec, &opts, &names, &names).unwrap().nx
}

/// The same N4SID estimate refined by the prediction-error method (Levenberg–Marquardt with
/// the sensitivity Jacobian in data-driven local coordinates, 44 parameters of which 28
/// free), on the 7000 estimation samples.
#[divan::bench(sample_count = 10)]
fn n4sid_pem_order4_2x2_1e4_samples() -> usize {
    use canalid_ident::subspace::{identify_ss, Refinement, SsRecord, SubspaceOptions};
    let (y, u) = mimo_record();
    let rec = SsRecord {
        y: divan::black_box(y),
        u,
        n_estimation: 7000,
        sample_time_s: 60.0,
    };
    let opts = SubspaceOptions {
        nx: 4..=4,
        nk: vec![1, 1],
        block_rows: None,
        weighting: Default::default(),
        refine: Refinement::Pem,
    };
    let names = ["a".to_string(), "b".to_string()];
    let r = identify_ss(&rec, &opts, &names, &names).unwrap();
    r.refinement.map_or(0, |f| f.iterations)
}
