//! Data taken under control: a PI closes the loop on a known ARMAX plant with coloured
//! noise. The feedback test fires, OE is biased, ARMAX (direct PEM) and the two-stage method
//! are not; on open-loop data the test keeps its level.

use canalid_data::rng::Rng;
use canalid_ident::feedback::{feedback_test, feedback_test_from, project_on_reference};
use canalid_ident::{identify, IdentifyOptions, ModelReport, Orders, Record, Structure};

/// Plant: A = 1 - 1.5 q^-1 + 0.7 q^-2, B = 0.5 + 0.3 q^-1 (nk = 1), C = 1 - 0.5 q^-1 + 0.2 q^-2.
const A: [f64; 3] = [1.0, -1.5, 0.7];
const B: [f64; 2] = [0.5, 0.3];
const C: [f64; 3] = [1.0, -0.5, 0.2];

/// A random binary signal of +-1 held 5 to 24 samples.
fn rbs(n: usize, seed: u64) -> Vec<f64> {
    let mut r = Rng::new(seed);
    let mut v = Vec::with_capacity(n);
    let mut level = 1.0;
    while v.len() < n {
        for _ in 0..5 + r.below(20) {
            v.push(level);
        }
        level = -level;
    }
    v.truncate(n);
    v
}

/// One record: `(y, u, r)`. With `closed`, the velocity-form PI
/// `u(t) = u(t-1) + kp (er(t) - er(t-1)) + ki er(t)`, `er = r - y`, drives the plant;
/// otherwise `u = r` (open loop).
fn record(n: usize, sigma: f64, seed: u64, closed: bool) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (kp, ki) = (0.15, 0.08);
    let r = rbs(n, 2 * seed + 1);
    let mut g = Rng::new(2 * seed + 2);
    let e: Vec<f64> = (0..n).map(|_| sigma * g.normal()).collect();
    let (mut y, mut u) = (vec![0.0; n], vec![0.0; n]);
    let at = |v: &[f64], t: usize, k: usize| if t >= k { v[t - k] } else { 0.0 };
    let mut er_prev = 0.0;
    for t in 0..n {
        y[t] = -A[1] * at(&y, t, 1) - A[2] * at(&y, t, 2)
            + B[0] * at(&u, t, 1)
            + B[1] * at(&u, t, 2)
            + e[t]
            + C[1] * at(&e, t, 1)
            + C[2] * at(&e, t, 2);
        u[t] = if closed {
            let er = r[t] - y[t];
            let v = at(&u, t, 1) + kp * (er - er_prev) + ki * er;
            er_prev = er;
            v
        } else {
            r[t]
        };
    }
    (y, u, r)
}

fn fit(y: &[f64], u: &[f64], s: Structure, o: Orders) -> ModelReport {
    let rec = Record {
        y,
        u,
        n_estimation: 1500,
        sample_time_s: 60.0,
    };
    identify(&rec, s, o, &IdentifyOptions::default()).unwrap()
}

const ARMAX: Orders = Orders {
    na: 2,
    nb: 2,
    nc: 2,
    nd: 0,
    nf: 0,
    nk: 1,
};
const OE: Orders = Orders {
    na: 0,
    nb: 2,
    nc: 0,
    nd: 0,
    nf: 2,
    nk: 1,
};

/// Largest |estimate - truth| / sd over the parameters, and the values.
fn worst_z(r: &ModelReport, truth: &[f64]) -> f64 {
    r.parameters
        .iter()
        .zip(truth)
        .map(|(p, t)| (p.value - t).abs() / p.std)
        .fold(0.0, f64::max)
}

#[test]
fn closed_loop_feedback_is_flagged_oe_biased_armax_and_two_stage_not() {
    let (y, u, r) = record(2000, 0.3, 5, true);
    assert!(y.iter().all(|v| v.abs() < 1e3), "the loop is stable");
    let armax = fit(&y, &u, Structure::Armax, ARMAX);
    let oe = fit(&y, &u, Structure::Oe, OE);
    for m in [&armax, &oe] {
        let f = m.feedback.as_ref().unwrap();
        assert!(f.feedback_detected, "{f:?}");
        assert!(m
            .warnings
            .iter()
            .any(|w| w.starts_with("feedback in the data")));
    }
    // ARMAX: a1 a2 b1 b2 c1 c2.
    let z_armax = worst_z(&armax, &[A[1], A[2], B[0], B[1], C[1], C[2]]);
    // OE: b1 b2 f1 f2 (F = A for this plant's deterministic part).
    let z_oe = worst_z(&oe, &[B[0], B[1], A[1], A[2]]);
    // Two-stage: u projected on r by a 60-tap FIR (the PI loop's sensitivity has settled
    // after 60 samples: its slowest closed-loop pole is about 0.9), then OE from the projection.
    let (ur, fit_ur) = project_on_reference(&u, &r, 1500, 60).unwrap();
    let two = fit(&y, &ur, Structure::Oe, OE);
    let z_two = worst_z(&two, &[B[0], B[1], A[1], A[2]]);
    eprintln!(
        "worst |z|: armax {z_armax:.2}, oe {z_oe:.2}, two-stage {z_two:.2} (projection FIT {fit_ur:.1} %)\n\
         oe {:?}\ntwo-stage {:?}",
        oe.parameters, two.parameters
    );
    // 3 sd: the acceptance bound of issue 15 for a consistent estimator (each of 6
    // parameters inside with probability 0.997).
    assert!(z_armax < 3.0, "ARMAX worst z {z_armax}");
    assert!(z_two < 3.0, "two-stage worst z {z_two}");
    // OE under feedback with this noise level is biased by many of its sd.
    assert!(z_oe > 5.0, "OE worst z {z_oe}: expected a bias");
}

#[test]
fn open_loop_data_keep_the_level_of_the_test() {
    // 40 records at 99 %: 0.4 false alarms expected; 4 or more has probability 8e-4.
    // Lag 0 is part of the test (nk = 1): it must keep the level too, also for a model
    // too small for the plant, whose residuals carry the model error (through u(t-1),
    // u(t-2), ..., never u(t)).
    const SMALL: Orders = Orders {
        na: 0,
        nb: 1,
        nc: 0,
        nd: 0,
        nf: 1,
        nk: 1,
    };
    for orders in [OE, SMALL] {
        let mut alarms = 0;
        for seed in 100..140 {
            let (y, u, _) = record(1500, 0.3, seed, false);
            let m = fit(&y, &u, Structure::Oe, orders);
            let f = m.feedback.as_ref().unwrap();
            assert_eq!(f.first_lag, 0);
            if f.feedback_detected {
                alarms += 1;
            }
        }
        eprintln!("{alarms} false alarms in 40 open-loop records (OE {orders:?})");
        assert!(alarms <= 3, "{alarms} false alarms in 40 open-loop records");
    }
}

#[test]
fn statistic_is_chi_square_under_independence() {
    // Independent white input and AR(1) residuals: the mean of S over records is M (a
    // chi-square's mean); its sd over 200 records is sqrt(2 M / 200) = 0.5 for M = 25, so
    // within 2 of 25 is 4 sd.
    let mut total = 0.0;
    let runs = 200;
    for seed in 0..runs {
        let mut g = Rng::new(1000 + seed);
        let u: Vec<f64> = (0..800).map(|_| g.normal()).collect();
        let mut eps = vec![0.0; 800];
        for t in 1..800 {
            eps[t] = 0.8 * eps[t - 1] + g.normal();
        }
        total += feedback_test(&u, &eps, 25, 0.99).unwrap().statistic;
    }
    let mean = total / runs as f64;
    assert!((mean - 25.0).abs() < 2.0, "mean S {mean}");
    // From lag 0: 26 degrees of freedom, the same 4-sd allowance.
    let mut total = 0.0;
    for seed in 0..runs {
        let mut g = Rng::new(5000 + seed);
        let u: Vec<f64> = (0..800).map(|_| g.normal()).collect();
        let mut eps = vec![0.0; 800];
        for t in 1..800 {
            eps[t] = 0.8 * eps[t - 1] + g.normal();
        }
        let f = feedback_test_from(&u, &eps, 0, 25, 0.99).unwrap();
        assert_eq!(f.first_lag, 0);
        total += f.statistic;
    }
    let mean = total / runs as f64;
    assert!((mean - 26.0).abs() < 2.0, "mean S from lag 0 {mean}");
    // A residual that moves the input within the sample: seen at lag 0 only.
    let mut g = Rng::new(8);
    let eps: Vec<f64> = (0..800).map(|_| g.normal()).collect();
    let u: Vec<f64> = eps.iter().map(|e| 0.3 * e + g.normal()).collect();
    let f = feedback_test_from(&u, &eps, 0, 25, 0.99).unwrap();
    assert!(f.feedback_detected && f.max_lag == 0, "{f:?}");
    assert!(!feedback_test(&u, &eps, 25, 0.99).unwrap().feedback_detected);
    // And the statistic sees a residual that leads the input by 3 samples.
    let mut g = Rng::new(7);
    let eps: Vec<f64> = (0..800).map(|_| g.normal()).collect();
    let u: Vec<f64> = (0..800)
        .map(|t| if t >= 3 { 0.3 * eps[t - 3] } else { 0.0 } + g.normal())
        .collect();
    let f = feedback_test(&u, &eps, 25, 0.99).unwrap();
    assert!(f.feedback_detected && f.max_lag == 3, "{f:?}");
}

/// The loop of [`record`] on an OE pool, `y = B/A u + v` with AR(1) noise
/// `v(t) = 0.9 v(t-1) + e(t)`, `e ~ N(0, sigma^2)`: `(y, u)`.
fn oe_ar_record(n: usize, sigma: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let (y, u, _) = oe_ar_loop(n, sigma, seed);
    (y, u)
}

/// [`oe_ar_record`] with its reference: `(y, u, r)`.
fn oe_ar_loop(n: usize, sigma: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (kp, ki) = (0.15, 0.08);
    let r = rbs(n, 2 * seed + 1);
    let mut g = Rng::new(2 * seed + 2);
    let mut v = vec![0.0; n];
    for t in 0..n {
        v[t] = sigma * g.normal() + if t > 0 { 0.9 * v[t - 1] } else { 0.0 };
    }
    let (mut x, mut y, mut u) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let at = |v: &[f64], t: usize, k: usize| if t >= k { v[t - k] } else { 0.0 };
    let mut er_prev = 0.0;
    for t in 0..n {
        x[t] =
            -A[1] * at(&x, t, 1) - A[2] * at(&x, t, 2) + B[0] * at(&u, t, 1) + B[1] * at(&u, t, 2);
        y[t] = x[t] + v[t];
        let er = r[t] - y[t];
        u[t] = at(&u, t, 1) + kp * (er - er_prev) + ki * er;
        er_prev = er;
    }
    (y, u, r)
}

/// The two-stage method's reported sd ignores the error of the projection (stage 1): a
/// Monte Carlo over 200 loops shows how much that matters. On the PI loop of
/// [`oe_ar_record`] with AR(0.9) noise of innovation sd 0.3 (1500 estimation samples), the
/// two-stage OE from the input projected on the reference (150 taps) reports sd within
/// 0.82–1.14 of the spread of its estimates (the band of issue 15 is 0.7–1.4).
///
/// Its mean is biased, though, by a finite-sample effect the sd does not carry: the FIR is
/// fitted on the same record, so about `taps / N` of the noise the loop fed into the input
/// stays in its projection. Measured, the largest bias (on b1) is 0.38 of one estimate's sd
/// with 60 taps, 0.79 with 150 and 1.5 with 300: choose the taps to cover the loop's
/// settling and no more. The test holds the 150-tap bias below one sd.

#[test]
fn two_stage_sd_matches_the_monte_carlo_spread() {
    let runs = 200;
    let truth = [B[0], B[1], A[1], A[2]];
    let (mut est, mut sds) = (Vec::new(), Vec::new());
    for seed in 0..runs {
        let (y, u, r) = oe_ar_loop(2000, 0.3, 100 + seed);
        let (ur, _) = project_on_reference(&u, &r, 1500, 150).unwrap();
        let m = fit(&y, &ur, Structure::Oe, OE);
        est.push(m.parameters.iter().map(|p| p.value).collect::<Vec<_>>());
        sds.push(m.parameters.iter().map(|p| p.std).collect::<Vec<_>>());
    }
    let n = runs as f64;
    for i in 0..4 {
        let mean = est.iter().map(|e| e[i]).sum::<f64>() / n;
        let spread = (est.iter().map(|e| (e[i] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let reported = (sds.iter().map(|s| s[i] * s[i]).sum::<f64>() / n).sqrt();
        let ratio = reported / spread;
        let z = (mean - truth[i]) / (spread / n.sqrt());
        eprintln!("param {i}: reported/spread {ratio:.3}, bias {z:+.2} standard errors");
        assert!((0.7..=1.4).contains(&ratio), "param {i}: ratio {ratio:.3}");
        assert!(
            (mean - truth[i]).abs() < spread,
            "param {i}: bias {} against sd {spread}",
            mean - truth[i]
        );
    }
}

#[test]
fn a_pi_acting_within_the_sample_is_flagged_at_lag_0() {
    // The PI reads y(t) and sets u(t): its trace in the data is at lag 0, which lags 1..25
    // alone miss (before lag 0 was tested, S was 19 to 49 against the 99 % quantile 44.3
    // on these ten records, 2 of 10 flagged, while OE was biased by up to 12 sd). With lag
    // 0, S is 64 to 92 at sigma 0.1 and 370 to 410 at sigma 0.3 against 45.6 (26 dof).
    let mut biased = 0;
    for sigma in [0.1, 0.3] {
        for seed in 1..=5 {
            let (y, u) = oe_ar_record(2000, sigma, seed);
            let oe = fit(&y, &u, Structure::Oe, OE);
            let f = oe.feedback.as_ref().unwrap();
            assert_eq!((f.first_lag, f.lags), (0, 25));
            assert!(
                f.feedback_detected,
                "sigma {sigma}, seed {seed}: S {} <= {}",
                f.statistic, f.threshold
            );
            assert!(oe
                .warnings
                .iter()
                .any(|w| w.starts_with("feedback in the data") && w.contains("lags 0..25")));
            let z = worst_z(&oe, &[B[0], B[1], A[1], A[2]]);
            eprintln!(
                "sigma {sigma} seed {seed}: worst z {z:.2}, AR order {}",
                oe.estimation.covariance_ar_order
            );
            if z > 3.0 {
                biased += 1;
            }
        }
    }
    // The warning is not a false alarm: OE is biased beyond 3 of its sd on every record at
    // sigma 0.3 (6.5 to 8.0 sd) and on one at sigma 0.1 (1.7 to 3.3 sd). Its sd accounts
    // for the colour of the output error (canalid_ident::coloured); with the white-noise
    // sd, 7 of 10 records were beyond 3 sd.
    assert!(
        biased >= 6,
        "OE biased beyond 3 sd on {biased} of 10 records"
    );
}

#[test]
fn an_overestimated_delay_is_not_taken_for_feedback() {
    // Open loop: y = B/A u(t - 3) + AR(1) noise, the input a binary signal with holds of 10
    // to 50 samples (not an AR process: its whitening leaves the residual's input content
    // correlated with w(t)). An OE of the right orders but nk = 6 misses the input's effect
    // at lags 3..5. The residual then follows the input inside the model's delay: the test
    // says so and concludes no feedback; the same model with nk = 3 gets neither verdict.
    let n = 2000;
    let mut over = 0;
    for seed in 1..=5u64 {
        // Paper 000's kind of PRBS: holds of 10 to 50 samples in steps of 10.
        let mut r = Rng::new(100 + seed);
        let mut u = Vec::with_capacity(n);
        let mut level = 1.0;
        while u.len() < n {
            for _ in 0..10 * (1 + r.below(5)) {
                u.push(level);
            }
            level = -level;
        }
        u.truncate(n);
        let mut g = Rng::new(200 + seed);
        let mut y = vec![0.0; n];
        let mut v = 0.0;
        let mut x = vec![0.0; n];
        for t in 0..n {
            let at = |s: &[f64], k: usize| if t >= k { s[t - k] } else { 0.0 };
            x[t] = -A[1] * at(&x, 1) - A[2] * at(&x, 2) + B[0] * at(&u, 3) + B[1] * at(&u, 4);
            v = 0.9 * v + 0.1 * g.normal();
            y[t] = x[t] + v;
        }
        let wrong = fit(&y, &u, Structure::Oe, Orders { nk: 6, ..OE });
        let f = wrong.feedback.as_ref().unwrap();
        let ie = f.input_effect.as_ref().unwrap();
        eprintln!(
            "seed {seed}: nk 6: S {:.1} (threshold {:.1}), S_u {:.1} over lags 1..{} (threshold {:.1}), max at lag {}",
            f.statistic, f.threshold, ie.statistic, ie.last_lag, ie.threshold, ie.max_lag
        );
        assert_eq!(ie.last_lag, 5);
        assert!(f.delay_overestimated && !f.feedback_detected, "{f:?}");
        // The input acts at lag 3: the residual's strongest trace is at k = 3, 4 or 5.
        assert!((3..=5).contains(&ie.max_lag), "{f:?}");
        assert!(wrong
            .warnings
            .iter()
            .any(|w| w.starts_with("the delay is overestimated")));
        assert!(!wrong.warnings.iter().any(|w| w.starts_with("feedback")));
        if f.statistic > f.threshold {
            over += 1;
        }
        let right = fit(&y, &u, Structure::Oe, Orders { nk: 3, ..OE });
        let f = right.feedback.as_ref().unwrap();
        assert!(!f.delay_overestimated && !f.feedback_detected, "{f:?}");
    }
    // The feedback side alone fires on these open-loop records (S 133 to 190 against the
    // 99 % quantile 45.6 when written): the false alarm the other side now explains.
    eprintln!("{over} of 5 records where the feedback side alone would have fired");
    assert!(over >= 4, "{over}");
}
