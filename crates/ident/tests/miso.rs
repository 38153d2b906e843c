//! MISO estimation: ARX against least squares written out here, OE/ARMAX/BJ against the
//! truth and a Monte Carlo spread, delays found by the search. Run in release (the Monte
//! Carlo estimates 600 models).

use canalid_data::rng::Rng;
use canalid_ident::miso::{
    estimate_miso, identify_miso, search_miso, Inputs, MisoModel, MisoOrders, MisoRecord,
    MisoSearchSpace,
};
use canalid_ident::Structure;
use nalgebra::{DMatrix, DVector};

/// A random binary signal of +-1 held 3 to 10 samples.
fn rbs(n: usize, seed: u64) -> Vec<f64> {
    let mut r = Rng::new(seed);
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
}

fn inputs(n: usize, seed: u64) -> Inputs {
    Inputs::from_columns(vec![rbs(n, 2 * seed + 1), rbs(n, 2 * seed + 2)]).unwrap()
}

/// Output of `m` with innovations of sd `sigma`: `y = sum_i B_i/(A F_i) u_i + C/(A D) e`.
fn simulate(m: &MisoModel, u: &Inputs, sigma: f64, seed: u64) -> Vec<f64> {
    let mut r = Rng::new(seed);
    let e: Vec<f64> = (0..u.n_samples()).map(|_| sigma * r.normal()).collect();
    let noise = canalid_lti::filtered(&m.c, &canalid_lti::poly::mul(&m.a, &m.d), &e);
    m.simulate(u)
        .iter()
        .zip(&noise)
        .map(|(a, b)| a + b)
        .collect()
}

fn orders(na: usize, nc: usize, nd: usize, nf: [usize; 2]) -> MisoOrders {
    MisoOrders {
        na,
        nb: vec![2, 2],
        nc,
        nd,
        nf: nf.to_vec(),
        nk: vec![6, 2],
    }
}

/// The two-input pools of the tests: input 1 the upstream gate (delay 6), input 2 the
/// downstream outflow (delay 2, opposite sign).
fn truth(s: Structure) -> MisoModel {
    match s {
        Structure::Arx => MisoModel::from_theta(
            s,
            orders(2, 0, 0, [0, 0]),
            60.0,
            &[-1.5, 0.7, 1.0, 0.5, -0.8, -0.3],
        ),
        Structure::Armax => MisoModel::from_theta(
            s,
            orders(2, 2, 0, [0, 0]),
            60.0,
            &[-1.5, 0.7, 1.0, 0.5, -0.8, -0.3, 0.6, 0.2],
        ),
        Structure::Oe => MisoModel::from_theta(
            s,
            orders(0, 0, 0, [2, 1]),
            60.0,
            &[1.0, 0.5, -0.8, -0.3, -1.2, 0.5, -0.8],
        ),
        Structure::Bj => MisoModel::from_theta(
            s,
            orders(0, 1, 1, [2, 1]),
            60.0,
            &[1.0, 0.5, -0.8, -0.3, 0.5, -0.8, -1.2, 0.5, -0.8],
        ),
    }
}

#[test]
fn miso_arx_is_least_squares_written_out() {
    let m = truth(Structure::Arx);
    let n = 500;
    let u = inputs(n, 1);
    let y = simulate(&m, &u, 0.3, 7);
    let est = estimate_miso(Structure::Arx, &m.orders, 60.0, &y, &u, 100).unwrap();
    // Rows t = 7 .. N-1 (max(na, nk1 + nb1 - 1, nk2 + nb2 - 1) = 7), regressors
    // [-y(t-1), -y(t-2), u1(t-6), u1(t-7), u2(t-2), u2(t-3)]; normal equations by LU.
    let (u1, u2) = (u.column(0), u.column(1));
    let rows: Vec<[f64; 6]> = (7..n)
        .map(|t| {
            [
                -y[t - 1],
                -y[t - 2],
                u1[t - 6],
                u1[t - 7],
                u2[t - 2],
                u2[t - 3],
            ]
        })
        .collect();
    let phi = DMatrix::from_fn(rows.len(), 6, |i, j| rows[i][j]);
    let target = DVector::from_iterator(rows.len(), (7..n).map(|t| y[t]));
    let theta = (phi.transpose() * &phi)
        .lu()
        .solve(&(phi.transpose() * &target))
        .unwrap();
    let resid = &target - &phi * &theta;
    let s2 = resid.dot(&resid) / (rows.len() - 6) as f64;
    let cov = (phi.transpose() * &phi).try_inverse().unwrap() * s2;
    for (i, v) in est.model.theta().iter().enumerate() {
        // QR against normal equations on a well-conditioned problem (cond ~ 1e2): 1e-10.
        assert!((v - theta[i]).abs() < 1e-10, "{i}: {v} vs {}", theta[i]);
        assert!((est.covariance[(i, i)] - cov[(i, i)]).abs() < 1e-10 * cov[(i, i)].max(1e-6));
    }
    assert!((est.noise_variance - s2).abs() < 1e-12);
    // The row-major (N, m) buffer gives the same inputs.
    let flat: Vec<f64> = (0..n).flat_map(|t| [u1[t], u2[t]]).collect();
    assert_eq!(Inputs::from_row_major(&flat, 2).unwrap(), u);
}

/// Monte Carlo of `runs` records: mean reported sd against the spread of the estimates,
/// per parameter, and the first record's estimate within 3 sd of the truth.
fn monte_carlo(s: Structure, runs: u64) {
    monte_carlo_ar(s, runs, 0.0);
}

/// [`monte_carlo`] with the innovations of the output noise passed through `1/(1 - phi q^-1)`
/// as well (coloured noise that OE does not model).
fn monte_carlo_ar(s: Structure, runs: u64, phi: f64) {
    let m = truth(s);
    let n = 1000;
    let truth_theta = m.theta();
    let d = truth_theta.len();
    let mut est_all = Vec::new();
    let mut sd_all = Vec::new();
    for run in 0..runs {
        let u = inputs(n, 100 + run);
        let clean = simulate(&m, &u, 0.0, 0);
        let mut y = simulate(&m, &u, 0.5, 1000 + run);
        let mut v_prev = 0.0;
        for (yt, ct) in y.iter_mut().zip(&clean) {
            v_prev = phi * v_prev + (*yt - ct);
            *yt = ct + v_prev;
        }
        let est = estimate_miso(s, &m.orders, 60.0, &y, &u, 100).unwrap();
        if phi != 0.0 {
            assert!(est.covariance_ar_order >= 1, "{s} run {run}: colour missed");
        }
        assert!(est.convergence.stop_reason.converged(), "{s} run {run}");
        let th = est.model.theta();
        let sd = est.std();
        if run == 0 {
            for i in 0..d {
                assert!(
                    (th[i] - truth_theta[i]).abs() < 3.0 * sd[i],
                    "{s} param {i}: {} vs {} (sd {})",
                    th[i],
                    truth_theta[i],
                    sd[i]
                );
            }
        }
        est_all.push(th);
        sd_all.push(sd);
    }
    let r = runs as f64;
    for i in 0..d {
        let mean = est_all.iter().map(|t| t[i]).sum::<f64>() / r;
        let spread =
            (est_all.iter().map(|t| (t[i] - mean).powi(2)).sum::<f64>() / (r - 1.0)).sqrt();
        let reported = sd_all.iter().map(|t| t[i]).sum::<f64>() / r;
        let ratio = reported / spread;
        eprintln!("{s} phi {phi} param {i}: reported/spread {ratio:.3}");
        // 0.7 - 1.4 (the acceptance band of issue 15); with 200 runs the sample sd is known
        // to 5 %, so the band is not met by chance.
        assert!(
            (0.7..=1.4).contains(&ratio),
            "{s} param {i}: reported {reported:.4}, spread {spread:.4}, ratio {ratio:.3}"
        );
        // Unbiased: the mean within 3 standard errors of the truth.
        assert!(
            (mean - truth_theta[i]).abs() < 3.0 * spread / r.sqrt() + 1e-3 * spread,
            "{s} param {i}: mean {mean} vs truth {}",
            truth_theta[i]
        );
    }
}

#[test]
fn miso_oe_monte_carlo() {
    monte_carlo(Structure::Oe, 200);
}

/// OE's output error coloured by an AR(0.8): the white-noise formula reported 0.46–1.06 of
/// the spread here (measured before the sandwich covariance, 0.46 on f2_1); the sandwich of
/// `canalid_ident::coloured` must meet the same 0.7–1.4 band (measured 0.98–1.04).
#[test]
fn miso_oe_monte_carlo_coloured_noise() {
    monte_carlo_ar(Structure::Oe, 200, 0.8);
}

#[test]
fn miso_armax_monte_carlo() {
    monte_carlo(Structure::Armax, 200);
}

#[test]
fn miso_bj_monte_carlo() {
    monte_carlo(Structure::Bj, 200);
}

#[test]
fn search_finds_the_delay_of_each_input() {
    for s in [Structure::Armax, Structure::Oe] {
        let m = truth(s);
        let n = 1200;
        let u = inputs(n, 5);
        let y = simulate(&m, &u, 0.5, 55);
        let rec = MisoRecord {
            y: &y,
            u: &u,
            n_estimation: 800,
            sample_time_s: 60.0,
        };
        let space = MisoSearchSpace {
            structures: vec![s],
            na: m.orders.na..=m.orders.na,
            nb: vec![2..=2, 2..=2],
            nc: m.orders.nc..=m.orders.nc,
            nd: 0..=0,
            nf: vec![
                m.orders.nf[0]..=m.orders.nf[0],
                m.orders.nf[1]..=m.orders.nf[1],
            ],
            nk: vec![1..=9, 1..=9],
        };
        let names = vec!["gate_up".to_string(), "offtake_down".to_string()];
        let r = search_miso(&rec, &space, &names, 25, 100).unwrap();
        assert_eq!(r.candidates.len(), 81);
        assert_eq!(r.best.orders.nk, vec![6, 2], "{s}");
        assert_eq!(r.best.inputs, names);
        // The single model's report agrees with the search's best.
        let one = identify_miso(&rec, s, &m.orders, &names, 25, 100).unwrap();
        assert_eq!(one.parameters, r.best.parameters);
        assert!(one.residual_tests.pass, "{s}: {:?}", one.warnings);
        assert_eq!(one.residual_tests.independence.len(), 2);
        // A wrong delay on input 2 shows in its independence test.
        let mut wrong = m.orders.clone();
        wrong.nk = vec![6, 4];
        let w = identify_miso(&rec, s, &wrong, &names, 25, 100).unwrap();
        assert!(!w.residual_tests.independence[1].pass, "{s}");
    }
}
