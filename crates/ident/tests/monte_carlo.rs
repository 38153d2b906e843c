//! Statistical acceptance of the estimators on paper 000's Bocal model (eq. 17).
//!
//! One PRBS input (the paper's design, seed 1) and `M` independent noise realisations
//! `e ~ N(0, 0.05^2)`, 420 samples at 60 s. Theory (Ljung 1999, ch. 9): the prediction-error
//! estimate of a correctly parameterised ARMAX model is consistent and asymptotically normal
//! with covariance `lambda (psi^T psi)^-1`, which is what `estimate` reports; ARX on the same
//! data is biased because its equation error `C e` is coloured.
//!
//! Tolerances: plant parameters (a, b) within 2 standard errors of the mean (`sd/sqrt(M)`),
//! the criterion of the acceptance; reported sd within 20 % of the Monte Carlo spread, whose
//! own sampling error at M = 400 is about 3.5 % (sd of a sample sd is `sd/sqrt(2M)`).
//!
//! The noise parameters (c) carry the O(1/N) finite-sample bias every maximum-likelihood MA
//! estimate has (c1: -0.014 at N = 420, i.e. 0.3 of its sd; pysib shows -0.010 on the same
//! case, measured with pysib's ARMAX on the same simulated records). At M = 400 that is 5.7 standard errors of the mean, so a
//! 2-standard-error test on c would fail a correct estimator. The test therefore checks what
//! theory says of it: the bias is small against the spread, and it shrinks like 1/N (four
//! times the data, at most half the bias).
//!
//! Seeds are fixed, so the test is deterministic.

// Index loops over parameter vectors read like the statistics they compute.
#![allow(clippy::needless_range_loop)]

use canalid_ident::estimate::{estimate, PemOptions};
use canalid_ident::synthetic::{paper000_eq17, paper000_prbs, simulate_with_noise};
use canalid_ident::{Orders, Structure};

const M: usize = 400;

struct Stats {
    mean: Vec<f64>,
    sd: Vec<f64>,
    reported_sd: Vec<f64>,
}

fn run(structure: Structure, orders: Orders) -> Stats {
    run_n(structure, orders, 1)
}

/// `repeat` copies of the 7-hour PRBS back to back.
fn run_n(structure: Structure, orders: Orders, repeat: usize) -> Stats {
    let truth = paper000_eq17();
    let u1 = paper000_prbs(1).generate().unwrap();
    let u: Vec<f64> = (0..repeat).flat_map(|_| u1.iter().copied()).collect();
    let mut thetas = Vec::with_capacity(M);
    let mut reported = Vec::with_capacity(M);
    for k in 0..M {
        let exp = simulate_with_noise(&truth, &u, 0.05, 10_000 + k as u64);
        let est = estimate(
            structure,
            orders,
            60.0,
            &exp.y,
            &exp.u,
            &PemOptions::default(),
        )
        .unwrap();
        assert!(
            est.convergence.stop_reason.converged(),
            "seed {k}: {:?}",
            est.convergence
        );
        thetas.push(est.model.theta());
        reported.push(est.std());
    }
    let p = thetas[0].len();
    let mean: Vec<f64> = (0..p)
        .map(|i| thetas.iter().map(|t| t[i]).sum::<f64>() / M as f64)
        .collect();
    let sd: Vec<f64> = (0..p)
        .map(|i| {
            (thetas.iter().map(|t| (t[i] - mean[i]).powi(2)).sum::<f64>() / (M - 1) as f64).sqrt()
        })
        .collect();
    // Root-mean-square of the reported sd: the quantity comparable with the spread.
    let reported_sd: Vec<f64> = (0..p)
        .map(|i| (reported.iter().map(|s| s[i] * s[i]).sum::<f64>() / M as f64).sqrt())
        .collect();
    Stats {
        mean,
        sd,
        reported_sd,
    }
}

#[test]
fn armax_is_unbiased_and_its_covariance_matches_the_spread() {
    let o = Orders {
        na: 2,
        nb: 2,
        nc: 2,
        nk: 6,
        ..Default::default()
    };
    let s = run(Structure::Armax, o);
    let truth = paper000_eq17().theta();
    let names = ["a1", "a2", "b1", "b2", "c1", "c2"];
    for i in 0..6 {
        let se = s.sd[i] / (M as f64).sqrt();
        let plant = i < 4;
        let z = (s.mean[i] - truth[i]) / se;
        let ratio = s.reported_sd[i] / s.sd[i];
        eprintln!(
            "{}: truth {:+.5} mean {:+.5} sd {:.2e} reported {:.2e} bias/se {:+.2} sd ratio {:.3}",
            names[i], truth[i], s.mean[i], s.sd[i], s.reported_sd[i], z, ratio
        );
        if plant {
            assert!(
                z.abs() < 2.0,
                "{}: mean {} is {z:.2} standard errors from {}",
                names[i],
                s.mean[i],
                truth[i]
            );
        } else {
            let rel = (s.mean[i] - truth[i]).abs() / s.sd[i];
            assert!(rel < 0.4, "{}: bias is {rel:.2} of the spread", names[i]);
        }
        assert!(
            (0.8..1.2).contains(&ratio),
            "{}: reported sd / spread = {ratio:.3}",
            names[i]
        );
    }
}

#[test]
fn armax_noise_parameter_bias_shrinks_like_one_over_n() {
    let o = Orders {
        na: 2,
        nb: 2,
        nc: 2,
        nk: 6,
        ..Default::default()
    };
    let truth = paper000_eq17().theta();
    let short = run_n(Structure::Armax, o, 1);
    let long = run_n(Structure::Armax, o, 4);
    let b_short = short.mean[4] - truth[4];
    let b_long = long.mean[4] - truth[4];
    let se_long = long.sd[4] / (M as f64).sqrt();
    eprintln!("c1 bias: N = 420 {b_short:+.5}, N = 1680 {b_long:+.5} (se {se_long:.1e})");
    assert!(
        b_long.abs() < 0.5 * b_short.abs(),
        "c1 bias {b_short} -> {b_long}"
    );
}

#[test]
fn arx_is_biased_on_armax_data() {
    let o = Orders {
        na: 2,
        nb: 2,
        nk: 6,
        ..Default::default()
    };
    let s = run(Structure::Arx, o);
    let truth = paper000_eq17().theta();
    // Equation error C e is coloured: a1 and a2 are pulled towards a faster pole (the
    // reference reports a1 +0.0745, a2 -0.054 on the same case, sec. 10.5).
    for i in 0..2 {
        let se = s.sd[i] / (M as f64).sqrt();
        let z = (s.mean[i] - truth[i]) / se;
        eprintln!(
            "arx {}: mean {:+.5} truth {:+.5} bias {:+.4} ({z:.1} se)",
            i,
            s.mean[i],
            truth[i],
            s.mean[i] - truth[i]
        );
        assert!(z.abs() > 10.0, "ARX should be biased: z = {z}");
    }
    assert!(
        s.mean[0] - truth[0] > 0.03,
        "a1 bias has the expected sign and size"
    );
}

/// OE on the ARMAX records: the plant `B/A` is estimated consistently, but the output error
/// `C/A e` is strongly coloured (a pole at 0.95), which the white-noise covariance ignores.
/// The covariance of `canalid_ident::coloured` accounts for it: reported sd within
/// 0.8–1.25 of the spread (sampling error of the spread 3.5 % at M = 400; the AR model of
/// the residuals adds a few per cent). Measured 0.94–1.01; the white-noise formula gave
/// 0.57–0.77 on this case.
#[test]
fn oe_covariance_follows_a_coloured_output_error() {
    let o = Orders {
        nb: 2,
        nf: 2,
        nk: 6,
        ..Default::default()
    };
    let s = run_n(Structure::Oe, o, 2);
    let t = paper000_eq17();
    // OE's parameters [b1, b2, f1, f2] are eq. (17)'s [b1, b2, a1, a2].
    let truth = [t.b[0], t.b[1], t.a[1], t.a[2]];
    let mut ratios = Vec::new();
    for i in 0..4 {
        let ratio = s.reported_sd[i] / s.sd[i];
        ratios.push(ratio);
        let z = (s.mean[i] - truth[i]) / (s.sd[i] / (M as f64).sqrt());
        eprintln!(
            "oe {i}: truth {:+.5} mean {:+.5} sd {:.2e} reported {:.2e} ratio {ratio:.3} bias/se {z:+.2}",
            truth[i], s.mean[i], s.sd[i], s.reported_sd[i]
        );
    }
    for (i, ratio) in ratios.iter().enumerate() {
        assert!((0.8..1.25).contains(ratio), "oe {i}: ratio {ratio:.3}");
    }
}
