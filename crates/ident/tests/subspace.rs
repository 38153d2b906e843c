//! N4SID, PO-MOESP and CVA against a known 4th-order two-input two-output system: two coupled, lightly damped
//! second-order modes (two pools' long-wave resonances seen at two level gauges).
//! Compared state-basis free, by Markov parameters and frequency responses.

use canalid_data::rng::Rng;
use canalid_ident::error::IdentError;
use canalid_ident::subspace::{
    identify_ss, refine_pem, Refinement, SsModel, SsRecord, SubspaceOptions, Weighting,
};
use nalgebra::{DMatrix, DVector};

/// Two modes: poles 0.95 e^(+-0.15 j) and 0.85 e^(+-0.6 j), coupled through B and C so
/// that every input reaches every output through both modes.
fn truth(nk: Vec<usize>, d: bool) -> SsModel {
    let rot = |r: f64, th: f64| [r * th.cos(), -r * th.sin(), r * th.sin(), r * th.cos()];
    let (m1, m2) = (rot(0.95, 0.15), rot(0.85, 0.6));
    let mut a = DMatrix::zeros(4, 4);
    a[(0, 0)] = m1[0];
    a[(0, 1)] = m1[1];
    a[(1, 0)] = m1[2];
    a[(1, 1)] = m1[3];
    a[(2, 2)] = m2[0];
    a[(2, 3)] = m2[1];
    a[(3, 2)] = m2[2];
    a[(3, 3)] = m2[3];
    let b = DMatrix::from_row_slice(4, 2, &[0.10, 0.05, 0.02, -0.04, 0.30, 0.20, -0.10, 0.25]);
    let c = DMatrix::from_row_slice(2, 4, &[1.0, 0.3, 0.5, -0.2, 0.4, -0.6, 1.0, 0.3]);
    let k = DMatrix::from_row_slice(4, 2, &[0.3, 0.1, 0.0, 0.2, 0.1, 0.4, -0.1, 0.0]);
    // A direct term only for the inputs with nk = 0 (the convention of the model).
    let dm = DMatrix::from_fn(2, 2, |o, i| {
        let v = [[0.2, 0.1], [-0.1, 0.3]][o][i];
        if d && nk[i] == 0 {
            v
        } else {
            0.0
        }
    });
    SsModel {
        a,
        b,
        c,
        d: dm,
        k,
        x0: DVector::zeros(4),
        nk,
        sample_time_s: 60.0,
    }
}

/// Independent +-1 inputs switching at random (white binary): excites the whole band.
fn inputs(n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut r = Rng::new(seed);
    (0..2)
        .map(|_| {
            (0..n)
                .map(|_| if r.uniform() < 0.5 { -1.0 } else { 1.0 })
                .collect()
        })
        .collect()
}

/// Output of the innovation model with innovations of sd `sigma`.
fn outputs(m: &SsModel, u: &[Vec<f64>], sigma: f64, seed: u64) -> Vec<Vec<f64>> {
    let mut r = Rng::new(seed);
    let n = u[0].len();
    let e: Vec<Vec<f64>> = (0..2)
        .map(|_| (0..n).map(|_| sigma * r.normal()).collect())
        .collect();
    // Simulate x+ = A x + B ud + K e, y = C x + D ud + e by hand (independent of SsModel's
    // own simulation).
    let mut x = DVector::<f64>::zeros(4);
    let mut y = vec![vec![0.0; n]; 2];
    for t in 0..n {
        let ud = DVector::from_fn(2, |i, _| {
            let s = m.nk[i].saturating_sub(1);
            if t >= s {
                u[i][t - s]
            } else {
                0.0
            }
        });
        let ev = DVector::from_fn(2, |o, _| e[o][t]);
        let yt = &m.c * &x + &m.d * &ud + &ev;
        y[0][t] = yt[0];
        y[1][t] = yt[1];
        x = &m.a * &x + &m.b * &ud + &m.k * &ev;
    }
    y
}

fn sd(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt()
}

fn names(p: &str) -> Vec<String> {
    vec![format!("{p}1"), format!("{p}2")]
}

#[test]
fn noise_free_recovers_the_markov_parameters() {
    for weighting in [Weighting::N4sid, Weighting::Moesp] {
        noise_free_case(weighting);
    }
    // CVA inverts the covariance of the future outputs given the future inputs: zero here.
    let t = truth(vec![1, 1], false);
    let u = inputs(1500, 7);
    let y = outputs(&t, &u, 0.0, 1);
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: 1000,
        sample_time_s: 60.0,
    };
    let opts = SubspaceOptions {
        nx: 4..=4,
        nk: vec![1, 1],
        block_rows: None,
        weighting: Weighting::Cva,
        refine: Default::default(),
    };
    assert!(matches!(
        identify_ss(&rec, &opts, &names("u"), &names("y")),
        Err(IdentError::SingularWeighting { .. })
    ));
}

fn noise_free_case(weighting: Weighting) {
    for (nk, d) in [(vec![1, 1], false), (vec![1, 4], false), (vec![0, 2], true)] {
        let t = truth(nk.clone(), d);
        let u = inputs(1500, 7);
        let y = outputs(&t, &u, 0.0, 1);
        let rec = SsRecord {
            y: &y,
            u: &u,
            n_estimation: 1000,
            sample_time_s: 60.0,
        };
        let opts = SubspaceOptions {
            nx: 4..=4,
            nk: nk.clone(),
            block_rows: None,
            weighting,
            refine: Default::default(),
        };
        let r = identify_ss(&rec, &opts, &names("u"), &names("y")).unwrap();
        assert_eq!(r.method, weighting.name());
        let m = r.model();
        let scale = (0..40).map(|k| t.markov(k).amax()).fold(0.0, f64::max);
        for k in 0..40 {
            // Noise-free data: the only error is round-off through an SVD, a pseudo-inverse
            // and a least-squares solve of well-scaled matrices (about 1e-12 relative);
            // 1e-8 leaves margin for the conditioning of the shift-invariance step.
            let err = (m.markov(k) - t.markov(k)).amax() / scale;
            assert!(
                err < 1e-8,
                "{weighting:?}, nk {nk:?}: Markov parameter {k}: error {err:e}"
            );
        }
        for w in [1e-4, 1e-3, 1e-2, 0.05] {
            let err = (m.frequency_response(w) - t.frequency_response(w))
                .map(|z| z.norm())
                .max()
                / t.frequency_response(w).map(|z| z.norm()).max();
            assert!(err < 1e-8, "nk {nk:?}: frequency {w}: error {err:e}");
        }
        // The simulation reproduces the validation part exactly.
        for f in r.fit_percent.validation.unwrap() {
            assert!(f > 99.9999, "FIT {f}");
        }
    }
}

#[test]
fn noisy_four_mode_system_frequency_response_and_order_choice() {
    for weighting in [Weighting::N4sid, Weighting::Moesp, Weighting::Cva] {
        noisy_case(weighting);
    }
}

fn noisy_case(weighting: Weighting) {
    eprintln!("--- {weighting:?}");
    let t = truth(vec![1, 1], false);
    let u = inputs(5000, 11);
    // Innovations of sd 0.025 (the outputs have sd 0.47 and 0.71). The frequency-response error
    // is variance, not bias: on five seeds its worst value over the band scales with the
    // noise (1.4-3.8 % at sd 0.025, 2.8-7.6 % at sd 0.05).
    let sigma = 0.025;
    let y = outputs(&t, &u, sigma, 12);
    eprintln!("output sd {:.3} {:.3}", sd(&y[0]), sd(&y[1]));
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: 3500,
        sample_time_s: 60.0,
    };
    let opts = SubspaceOptions {
        nx: 1..=8,
        nk: vec![1, 1],
        block_rows: None,
        weighting,
        refine: Default::default(),
    };
    let r = identify_ss(&rec, &opts, &names("u"), &names("y")).unwrap();
    let oc = r.order_choice.as_ref().unwrap();
    eprintln!(
        "order choice: {oc:?}\nsingular values {:?}",
        r.singular_values
    );
    assert_eq!(oc.chosen, 4, "{oc:?}");
    assert_eq!(r.nx, 4);
    let m = r.model();
    // Excited band: the white binary inputs excite every frequency up to Nyquist; from
    // 1/100 of Nyquist (the record's resolution is 2/N of it) up to Nyquist.
    let mut worst = 0.0f64;
    for k in 0..50 {
        let w = (std::f64::consts::PI / 60.0) * 10f64.powf(-2.0 + 2.0 * k as f64 / 49.0);
        let (ge, gt) = (m.frequency_response(w), t.frequency_response(w));
        for o in 0..2 {
            for i in 0..2 {
                let rel = (ge[(o, i)] - gt[(o, i)]).norm() / gt[(o, i)].norm();
                worst = worst.max(rel);
            }
        }
    }
    eprintln!("worst relative frequency-response error {worst:.4}");
    // The acceptance bound of issue 15 (5 %); the estimate's own spread at this SNR and
    // length is about 1 % (sd of a frequency-response estimate ~ noise/signal / sqrt(N)).
    assert!(worst < 0.05, "worst relative error {worst}");
    // The innovation variance the predictor leaves is the truth's: within 15 %, the
    // sampling spread of a variance from 3500 samples (2.4 %) plus the error of K.
    for o in 0..2 {
        let v = r.noise_covariance[o][o];
        eprintln!(
            "innovation variance {o}: {v:.4e} (truth {:.4e})",
            sigma * sigma
        );
        assert!(
            (v / (sigma * sigma) - 1.0).abs() < 0.15,
            "output {o}: variance {v}"
        );
    }
}

#[test]
fn order_choice_without_validation_uses_the_singular_value_gap() {
    let t = truth(vec![1, 1], false);
    let u = inputs(3000, 21);
    let y = outputs(&t, &u, 0.02, 22);
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: 3000,
        sample_time_s: 60.0,
    };
    let opts = SubspaceOptions {
        nx: 1..=8,
        nk: vec![1, 1],
        block_rows: None,
        weighting: Default::default(),
        refine: Default::default(),
    };
    let r = identify_ss(&rec, &opts, &names("u"), &names("y")).unwrap();
    let oc = r.order_choice.unwrap();
    assert_eq!(oc.gap_order, 4, "{oc:?}");
    assert_eq!(oc.chosen, 4, "{oc:?}");
    assert!(r.fit_percent.validation.is_none());
}

#[test]
fn degenerate_data_are_errors() {
    let t = truth(vec![1, 1], false);
    let u = inputs(1000, 3);
    let y = outputs(&t, &u, 0.0, 1);
    let opts = |nx| SubspaceOptions {
        nx,
        nk: vec![1, 1],
        block_rows: None,
        weighting: Default::default(),
        refine: Default::default(),
    };
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: 800,
        sample_time_s: 60.0,
    };
    // Noise-free 4th-order data carry four state directions, not six.
    match identify_ss(&rec, &opts(6..=6), &names("u"), &names("y")) {
        Err(IdentError::OrderNotSupported {
            order: 6,
            max_order: 4,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    // A constant input.
    let uc = vec![u[0].clone(), vec![0.5; 1000]];
    let rec_c = SsRecord { u: &uc, ..rec };
    assert!(matches!(
        identify_ss(&rec_c, &opts(4..=4), &names("u"), &names("y")),
        Err(IdentError::NoExcitation { input: 2 })
    ));
    // Two copies of one input: the Hankel matrix of the inputs is rank deficient.
    let ud = vec![u[0].clone(), u[0].clone()];
    let rec_d = SsRecord { u: &ud, ..rec };
    assert!(matches!(
        identify_ss(&rec_d, &opts(4..=4), &names("u"), &names("y")),
        Err(IdentError::DegenerateHankel { .. })
    ));
    // A record too short for the block rows of order 8.
    let rec_s = SsRecord {
        n_estimation: 60,
        ..rec
    };
    assert!(matches!(
        identify_ss(&rec_s, &opts(8..=8), &names("u"), &names("y")),
        Err(IdentError::TooFewSamples { .. })
    ));
}

/// The weightings against an independent computation in the ordering of Verhaegen's
/// PO-MOESP: the LQ factorisation of `[U_f; W_p; Y_f]` (Verhaegen 1994; Van Overschee & De
/// Moor 1996, sec. 4.3.2), with `Y_f = L31 Q1 + L32 Q2 + L33 Q3`. Then
/// `O_i Pi^perp = L32 Q2`, so the MOESP singular values are those of `L32`; and the CVA
/// ones, divided by `sqrt(j)`, are the canonical correlations of `Y_f Pi^perp` and
/// `W_p Pi^perp`, the singular values of `(L32 L32^T + L33 L33^T)^(-1/2) L32`. Same scaled
/// data (unit variance per channel on the estimation part), same `i` and `j`; equal to
/// 1e-8 relative (two QR/SVD paths of well-conditioned matrices; round-off ~1e-13).
#[test]
fn moesp_and_cva_singular_values_match_an_independent_lq() {
    let t = truth(vec![1, 1], false);
    let u = inputs(3000, 31);
    let y = outputs(&t, &u, 0.05, 32);
    let ne = 2000;
    let i = 10;
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: ne,
        sample_time_s: 60.0,
    };
    let sv = |weighting| {
        let opts = SubspaceOptions {
            nx: 4..=4,
            nk: vec![1, 1],
            block_rows: Some(i),
            weighting,
            refine: Default::default(),
        };
        identify_ss(&rec, &opts, &names("u"), &names("y"))
            .unwrap()
            .singular_values
    };
    let (m, l) = (2, 2);
    let j = ne + 1 - 2 * i;
    let scaled = |c: &[f64]| -> Vec<f64> {
        let s = sd(&c[..ne]);
        c.iter().map(|v| v / s).collect()
    };
    let us: Vec<Vec<f64>> = u.iter().map(|c| scaled(c)).collect();
    let ys: Vec<Vec<f64>> = y.iter().map(|c| scaled(c)).collect();
    // Columns of H^T: [U_f | U_p | Y_p | Y_f], block row by block row.
    let width = 2 * m * i + 2 * l * i;
    let mut h = DMatrix::<f64>::zeros(j, width);
    for c in 0..j {
        let mut col = 0;
        let mut put = |sig: &[Vec<f64>], rows: std::ops::Range<usize>| {
            for r in rows {
                for x in sig {
                    h[(c, col)] = x[c + r];
                    col += 1;
                }
            }
        };
        put(&us, i..2 * i);
        put(&us, 0..i);
        put(&ys, 0..i);
        put(&ys, i..2 * i);
    }
    let r = h.qr().r();
    let (wp0, nwp, yf0, nyf) = (m * i, (m + l) * i, 2 * m * i + l * i, l * i);
    let l32 = r.view((wp0, yf0), (nwp, nyf)).transpose();
    let l33 = r.view((yf0, yf0), (nyf, nyf)).transpose();
    let moesp_ref = l32.clone().svd(false, false).singular_values;
    let cov = &l32 * l32.transpose() + &l33 * l33.transpose();
    let e = cov.symmetric_eigen();
    let inv_sqrt = &e.eigenvectors
        * DMatrix::from_diagonal(&e.eigenvalues.map(|v| 1.0 / v.sqrt()))
        * e.eigenvectors.transpose();
    let cva_ref = (inv_sqrt * &l32).svd(false, false).singular_values;
    let (moesp, cva, n4sid) = (
        sv(Weighting::Moesp),
        sv(Weighting::Cva),
        sv(Weighting::N4sid),
    );
    for k in 0..8 {
        let a = moesp[k];
        let b = moesp_ref[k];
        assert!((a - b).abs() <= 1e-8 * b, "MOESP s{k}: {a} vs {b}");
        let a = cva[k] / (j as f64).sqrt();
        let b = cva_ref[k];
        assert!((a - b).abs() <= 1e-8 * b, "CVA s{k}: {a} vs {b}");
        assert!(a <= 1.0, "a canonical correlation is at most 1");
    }
    // The weightings are not N4SID's (its singular values are those of O_i itself).
    assert!((n4sid[0] - moesp[0]).abs() > 1e-3 * n4sid[0]);
    eprintln!(
        "first five: n4sid {:?}\nmoesp {:?}\ncva/sqrt(j) {:?}",
        &n4sid[..5],
        &moesp[..5],
        cva[..5]
            .iter()
            .map(|v| v / (j as f64).sqrt())
            .collect::<Vec<_>>()
    );
}

/// Closed loop: `u(t) = r(t) - F y(t)` with white binary references `r` and the
/// proportional controller `F = f I` (no algebraic loop: `nk = 1`, `D = 0`). The input then
/// carries the past innovations through the feedback.
fn closed_loop(
    m: &SsModel,
    n: usize,
    f: f64,
    sigma: f64,
    seed: u64,
) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let r = inputs(n, seed);
    let mut g = Rng::new(seed + 1000);
    let mut x = DVector::<f64>::zeros(4);
    let mut y = vec![vec![0.0; n]; 2];
    let mut u = vec![vec![0.0; n]; 2];
    for t in 0..n {
        let ev = DVector::from_fn(2, |_, _| sigma * g.normal());
        let yt = &m.c * &x + &ev;
        let ut = DVector::from_fn(2, |i, _| r[i][t] - f * yt[i]);
        for o in 0..2 {
            y[o][t] = yt[o];
            u[o][t] = ut[o];
        }
        x = &m.a * &x + &m.b * &ut + &m.k * &ev;
    }
    (y, u)
}

/// RMS and worst relative error of the frequency response over the excited band (1/100 of
/// Nyquist to Nyquist, 50 log-spaced frequencies, every channel).
fn response_error(est: &SsModel, truth: &SsModel) -> (f64, f64) {
    let (mut sum, mut worst, mut count) = (0.0, 0.0f64, 0);
    for k in 0..50 {
        let w = (std::f64::consts::PI / 60.0) * 10f64.powf(-2.0 + 2.0 * k as f64 / 49.0);
        let (ge, gt) = (est.frequency_response(w), truth.frequency_response(w));
        for o in 0..2 {
            for i in 0..2 {
                let rel = (ge[(o, i)] - gt[(o, i)]).norm() / gt[(o, i)].norm();
                sum += rel * rel;
                worst = worst.max(rel);
                count += 1;
            }
        }
    }
    ((sum / count as f64).sqrt(), worst)
}

/// Issue 15, PEM refinement (c): under feedback the subspace step is biased (the future
/// inputs are correlated with the past innovations, Van Overschee & De Moor 1996 sec. 1.4;
/// Ljung 1999 sec. 13.4), while the prediction-error estimate with the innovation model is
/// consistent (the direct method, Ljung 1999 sec. 13.4). Closed loop `u = r - y` with
/// innovations of sd 0.3, 6000 samples: on four seeds the N4SID frequency response is off by
/// 0.27-0.31 (RMS relative over the band), the refined one by 0.06-0.10.
#[test]
fn pem_refinement_removes_the_closed_loop_bias() {
    let t = truth(vec![1, 1], false);
    for seed in [1u64, 2, 3, 4] {
        let (y, u) = closed_loop(&t, 6000, 1.0, 0.3, seed);
        let rec = SsRecord {
            y: &y,
            u: &u,
            n_estimation: 6000,
            sample_time_s: 60.0,
        };
        let mut opts = SubspaceOptions {
            nx: 4..=4,
            nk: vec![1, 1],
            block_rows: None,
            weighting: Weighting::N4sid,
            refine: Refinement::None,
        };
        let r0 = identify_ss(&rec, &opts, &names("u"), &names("y")).unwrap();
        assert!(r0.refinement.is_none());
        opts.refine = Refinement::Pem;
        let r1 = identify_ss(&rec, &opts, &names("u"), &names("y")).unwrap();
        let rf = r1.refinement.as_ref().unwrap();
        assert_eq!(rf.method, "pem");
        assert_eq!(r1.method, "n4sid");
        assert!(rf.converged, "{rf:?}");
        let (c0, c1) = (rf.cost_initial.unwrap(), rf.cost_final.unwrap());
        assert!(c1 <= c0, "{rf:?}");
        // The weight is the inverse of the subspace innovation covariance: V = trace(I) = 2
        // at the start (up to the 1e-12 ridge).
        assert!((c0 - 2.0).abs() < 1e-9, "{c0}");
        let (e0, _) = response_error(&r0.model(), &t);
        let (e1, w1) = response_error(&r1.model(), &t);
        eprintln!(
            "seed {seed}: RMS relative error n4sid {e0:.4}, pem {e1:.4} (worst {w1:.4}); {rf:?}"
        );
        assert!(e1 < 0.5 * e0, "seed {seed}: n4sid {e0}, pem {e1}");
        assert!(e1 < 0.15, "seed {seed}: pem {e1}");
        // The report describes the refined model: its innovation covariance is the refined
        // predictor's, smaller in the metric W than the subspace one.
        let m1 = r1.model();
        assert_eq!(m1.a, DMatrix::from_fn(4, 4, |i, j| r1.ss.A[i][j]));
        assert!(r1.noise_covariance[0][0] <= r0.noise_covariance[0][0] * 1.01);
        assert!(r1.stable);
    }
}

/// Issue 15, PEM refinement (b): started at the true model of open-loop noisy data, the
/// refinement lowers the cost (or keeps it) and the frequency response moves by the
/// estimate's own spread only (about sqrt(p/N) noise/signal = sqrt(28/3000) 0.05/0.5 = 1 %
/// RMS with the 28 free parameters; measured 1.4 %, bound 3 %). And from every weighting's
/// subspace estimate, the refined cost is at most the subspace one.
#[test]
fn pem_refinement_from_the_truth_and_never_worse() {
    let t = truth(vec![1, 1], false);
    let u = inputs(3000, 41);
    let y = outputs(&t, &u, 0.05, 42);
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: 3000,
        sample_time_s: 60.0,
    };
    let (m, rep, warnings) = refine_pem(&t, &rec).unwrap();
    eprintln!("from the truth: {rep:?} {warnings:?}");
    assert!(warnings.is_empty(), "{warnings:?}");
    assert!(rep.converged);
    assert!(rep.cost_final.unwrap() <= rep.cost_initial.unwrap());
    let (moved, worst) = response_error(&m, &t);
    eprintln!("frequency response moved by {moved:.4} RMS, {worst:.4} worst");
    assert!(moved < 0.03, "{moved}");
    for weighting in [Weighting::N4sid, Weighting::Moesp, Weighting::Cva] {
        for seed in [43u64, 44] {
            let y = outputs(&t, &u, 0.05, seed);
            let rec = SsRecord {
                y: &y,
                u: &u,
                n_estimation: 2000,
                sample_time_s: 60.0,
            };
            let opts = SubspaceOptions {
                nx: 3..=5,
                nk: vec![1, 1],
                block_rows: None,
                weighting,
                refine: Refinement::Pem,
            };
            let r = identify_ss(&rec, &opts, &names("u"), &names("y")).unwrap();
            let rf = r.refinement.as_ref().unwrap();
            assert_eq!(r.order_choice.as_ref().unwrap().chosen, 4);
            assert!(rf.cost_final.unwrap() <= rf.cost_initial.unwrap(), "{rf:?}");
            assert!(rf.converged, "{weighting:?} {seed}: {rf:?}");
            assert_eq!(rf.free_parameters, rf.parameters - 16);
            let (e, _) = response_error(&r.model(), &t);
            assert!(e < 0.03, "{weighting:?} {seed}: {e}");
        }
    }
}

/// Degenerate starts: noise-free data (the residuals are round-off; the refinement must not
/// spoil the exact model), and a start whose predictor is unstable (it falls back to the
/// start with a warning).
#[test]
fn pem_refinement_degenerate_starts() {
    let t = truth(vec![0, 2], true);
    let u = inputs(1500, 7);
    let y = outputs(&t, &u, 0.0, 1);
    let rec = SsRecord {
        y: &y,
        u: &u,
        n_estimation: 1000,
        sample_time_s: 60.0,
    };
    let opts = SubspaceOptions {
        nx: 4..=4,
        nk: vec![0, 2],
        block_rows: None,
        weighting: Weighting::N4sid,
        refine: Refinement::Pem,
    };
    let r = identify_ss(&rec, &opts, &names("u"), &names("y")).unwrap();
    let rf = r.refinement.as_ref().unwrap();
    assert!(rf.cost_final.unwrap() <= rf.cost_initial.unwrap());
    let m = r.model();
    let scale = (0..40).map(|k| t.markov(k).amax()).fold(0.0, f64::max);
    for k in 0..40 {
        let err = (m.markov(k) - t.markov(k)).amax() / scale;
        assert!(err < 1e-8, "Markov parameter {k}: error {err:e}");
    }
    // An unstable A with K = 0: the predictor is the simulation, unstable.
    let mut bad = t.clone();
    bad.a *= 1.1;
    bad.k.fill(0.0);
    let y = outputs(&t, &u, 0.05, 2);
    let rec = SsRecord { y: &y, ..rec };
    let (m, rep, warnings) = refine_pem(&bad, &rec).unwrap();
    assert_eq!(m, bad);
    assert_eq!(rep.iterations, 0);
    assert!(!rep.converged);
    assert!(
        rep.stop_reason.contains("not stable"),
        "{}",
        rep.stop_reason
    );
    assert!(
        warnings[0].contains("PEM refinement not done"),
        "{warnings:?}"
    );
    // Mismatched record.
    let y1 = vec![y[0].clone()];
    let rec1 = SsRecord { y: &y1, ..rec };
    assert!(matches!(
        refine_pem(&t, &rec1),
        Err(IdentError::InvalidOrders { .. })
    ));
}
