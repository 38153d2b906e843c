//! The sampled PI (issue 11, item 3) against z-domain computations written out here: the
//! loop of paper 000's eq. (17) (`A = 1 - 1.412 q^-1 + 0.4464 q^-2`, `B = 0.01232 -
//! 0.01094 q^-1`, `nk = 6`, `Ts = 60 s`) under a velocity-form PI.
#![allow(clippy::needless_range_loop)]

use canalid_design::digital::{
    characteristic, digital_margins, digital_pi_at_crossover, digital_stable, digital_step,
    pi_coefficients, tune_digital_pi, DiscretePlant, Discretization, Limits,
};
use canalid_design::tune::Pi;
use canalid_lti::poly::roots;
use num_complex::Complex64;
use std::f64::consts::PI as PI_;

fn plant() -> DiscretePlant {
    DiscretePlant::new(vec![0.01232, -0.01094], vec![1.0, -1.412, 0.4464], 6, 60.0).unwrap()
}

/// `L(e^{j theta})` as a product of factors, and its phase as the sum of their principal
/// arguments: every factor `1 - p e^{-j theta}` with `|p| < 1` (the roots of A and B, and
/// `c0 + c1 e^{-j theta}` with `|c1/c0| < 1`) keeps `Re > 0`, so its principal argument is
/// continuous; `1 - e^{-j theta}` has the argument `(pi - theta)/2`; the delay `-nk theta`.
fn loop_by_factors(c: [f64; 2], theta: f64) -> (f64, f64) {
    let q = Complex64::from_polar(1.0, -theta);
    let a_roots = roots(&[1.0, -1.412, 0.4464]);
    let b_root = 0.01094 / 0.01232;
    assert!(a_roots.iter().all(|p| p.norm() < 1.0) && b_root < 1.0 && (c[1] / c[0]).abs() < 1.0);
    let mut mag = 0.01232 * (1.0 - b_root * q).norm() * c[0].abs() * (1.0 + c[1] / c[0] * q).norm()
        / (1.0 - q).norm();
    let mut ph = (1.0 - b_root * q).arg() + (1.0 + c[1] / c[0] * q).arg()
        - (PI_ - theta) / 2.0
        - 6.0 * theta;
    for p in &a_roots {
        mag /= (1.0 - p * q).norm();
        ph -= (1.0 - p * q).arg();
    }
    (mag, ph)
}

fn bisect(mut a: f64, mut b: f64, f: impl Fn(f64) -> f64) -> f64 {
    let fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[test]
fn margins_of_the_sampled_loop_match_the_z_domain_computation() {
    let g = plant();
    let pi = Pi {
        kp: 20.0,
        ki: 0.05,
        wc: 0.0,
    };
    for method in [Discretization::Zoh, Discretization::Tustin] {
        let c = pi_coefficients(&pi, 60.0, method);
        // Stability: Schur–Cohn against the companion-matrix roots of the characteristic
        // polynomial (in z: the same coefficients).
        let ch = characteristic(&g, c);
        let inside = roots(&ch).iter().all(|z| z.norm() < 1.0);
        assert_eq!(digital_stable(&g, c), inside, "{method:?}");
        assert!(inside);
        let m = digital_margins(&g, c);
        // The gain crossover: |L| = 1, scanned on 2000 points of (0, pi) then bisected.
        let scan: Vec<f64> = (1..2000).map(|k| PI_ * k as f64 / 2000.0).collect();
        let k = scan
            .windows(2)
            .position(|w| {
                (loop_by_factors(c, w[0]).0 - 1.0) * (loop_by_factors(c, w[1]).0 - 1.0) < 0.0
            })
            .expect("a gain crossover");
        let th_gc = bisect(scan[k], scan[k + 1], |t| loop_by_factors(c, t).0 - 1.0);
        let pm = 180.0 + loop_by_factors(c, th_gc).1.to_degrees();
        assert!(
            (m.w_gc.unwrap() - th_gc / 60.0).abs() < 1e-9 * th_gc / 60.0,
            "{method:?}"
        );
        assert!(
            (m.phase_margin_deg.unwrap() - pm).abs() < 1e-6,
            "{method:?} {pm}"
        );
        // The phase crossover: the phase through -180°.
        let k = scan
            .windows(2)
            .position(|w| {
                (loop_by_factors(c, w[0]).1 + PI_) * (loop_by_factors(c, w[1]).1 + PI_) < 0.0
            })
            .expect("a phase crossover");
        let th_pc = bisect(scan[k], scan[k + 1], |t| loop_by_factors(c, t).1 + PI_);
        let gm = 1.0 / loop_by_factors(c, th_pc).0;
        assert!(
            (m.gain_margin.unwrap() - gm).abs() < 1e-8 * gm,
            "{method:?} {gm}"
        );
        // Ms: the largest 1/|1 + L| on a dense grid, which the refined value may only exceed
        // by the grid's miss (1e-6 relative at 200 000 points).
        let ms = (1..200_000)
            .map(|k| {
                let t = PI_ * k as f64 / 200_000.0;
                let (r, p) = loop_by_factors(c, t);
                1.0 / (1.0 + Complex64::from_polar(r, p)).norm()
            })
            .fold(0.0, f64::max);
        assert!(
            m.ms >= ms * (1.0 - 1e-12) && m.ms <= ms * (1.0 + 1e-6),
            "{} {ms}",
            m.ms
        );
    }
}

#[test]
fn the_sampled_step_is_the_closed_loop_transfer_function() {
    // T(q) = q^-nk B (c0 + c1 q^-1)/char(q): its unit step by the difference equation of the
    // characteristic polynomial (not the loop's equations).
    let g = plant();
    let c = pi_coefficients(
        &Pi {
            kp: 20.0,
            ki: 0.05,
            wc: 0.0,
        },
        60.0,
        Discretization::Tustin,
    );
    let ch = characteristic(&g, c);
    let mut num = vec![0.0; 6];
    num.extend(canalid_lti::poly::mul(&g.b, &c));
    let n = 400;
    let mut y = vec![0.0; n + 1];
    for k in 0..=n {
        let mut v: f64 = (0..num.len()).filter(|&j| j <= k).map(|j| num[j]).sum();
        for j in 1..ch.len() {
            if k >= j {
                v -= ch[j] * y[k - j];
            }
        }
        y[k] = v / ch[0];
    }
    let r = digital_step(&g, c, n, &Limits::default()).unwrap();
    for k in 0..=n {
        assert!(
            (r.y[k] - y[k]).abs() < 1e-10,
            "k {k}: {} vs {}",
            r.y[k],
            y[k]
        );
    }
    assert!((r.y[n] - 1.0).abs() < 1e-6, "integral action: {}", r.y[n]);
    assert_eq!(r.limited_samples, 0);
}

#[test]
fn anti_windup_bounds_the_overshoot_after_a_saturating_step() {
    // A fast PI on eq. (17) with the gate limited to [-30, 30] cm (the unlimited loop asks
    // for 60 cm at once) and 1 cm/s: the velocity form with the limit (written out here
    // again) against a position-form PI whose integrator keeps integrating (windup).
    let g = plant();
    let pi = Pi {
        kp: 40.0,
        ki: 0.1,
        wc: 0.0,
    };
    let c = pi_coefficients(&pi, 60.0, Discretization::Zoh);
    let lim = Limits {
        u_min: Some(-30.0),
        u_max: Some(30.0),
        rate_max_per_s: Some(1.0),
    };
    let n = 600;
    let r = digital_step(&g, c, n, &lim).unwrap();
    let sim = |windup: bool| {
        let (mut y, mut u) = (vec![0.0; n + 1], vec![0.0f64; n + 1]);
        let mut integ = 0.0;
        let mut e_prev = 0.0;
        for k in 0..=n {
            let mut v = 0.0;
            for (j, bj) in g.b.iter().enumerate() {
                if k >= 6 + j {
                    v += bj * u[k - 6 - j];
                }
            }
            for (j, aj) in g.a.iter().enumerate().skip(1) {
                if k >= j {
                    v -= aj * y[k - j];
                }
            }
            y[k] = v;
            let e = 1.0 - y[k];
            let u_prev = if k == 0 { 0.0 } else { u[k - 1] };
            let want = if windup {
                // Position form: u = Kp e + Ki Ts sum_{i<k} e_i, the sum never stopped.
                let w = pi.kp * e + integ;
                integ += pi.ki * 60.0 * e;
                w
            } else {
                u_prev + pi.kp * (e - e_prev) + pi.ki * 60.0 * e_prev
            };
            u[k] = want.clamp(u_prev - 60.0, u_prev + 60.0).clamp(-30.0, 30.0);
            e_prev = e;
        }
        y
    };
    let aw = sim(false);
    for k in 0..=n {
        assert!((r.y[k] - aw[k]).abs() < 1e-12, "k {k}");
    }
    assert!(r.limited_samples > 0, "the limits must be reached");
    let over = |y: &[f64]| y.iter().fold(0.0f64, |m, v| m.max(v - 1.0));
    // Measured: 0.074 with the anti-windup, 0.179 with windup (10 limited samples).
    let (o_aw, o_wu) = (over(&r.y), over(&sim(true)));
    assert!(o_aw < 0.5 * o_wu, "anti-windup {o_aw} vs windup {o_wu}");
    assert!(o_aw < 0.3, "{o_aw}");
    assert!((r.y[n] - 1.0).abs() < 1e-3);
}

#[test]
fn the_tuned_digital_pi_meets_the_phase_margin_at_its_crossover() {
    let g = plant();
    let wcs: Vec<f64> = (1..=40).map(|k| 1e-4 * k as f64).collect();
    let t = tune_digital_pi(&g, 45.0, 0.05, &wcs, Discretization::Zoh, None).unwrap();
    let c = pi_coefficients(&t.best, 60.0, Discretization::Zoh);
    let (mag, ph) = loop_by_factors(c, t.best.wc * 60.0);
    assert!((mag - 1.0).abs() < 1e-9, "{mag}");
    assert!((180.0 + ph.to_degrees() - 45.0).abs() < 1e-7);
    assert!(digital_stable(&g, c));
    assert!(t.metrics.settling_time_s.is_some());
    // With an Ms ceiling below the unconstrained optimum's Ms, the optimum moves (measured:
    // Ms 2.353 at w_c 0.0027 rad/s, settling 1286 s -> Ms 2.133 at 0.0025 rad/s, 1504 s).
    let ms0 = t.margins.ms;
    let t2 = tune_digital_pi(&g, 45.0, 0.05, &wcs, Discretization::Zoh, Some(0.95 * ms0));
    let t2 = t2.expect("a grid point with the lower Ms");
    assert!(t2.margins.ms <= 0.95 * ms0 + 1e-12);
    assert!(t2.best.wc != t.best.wc);
    // Above the Nyquist frequency: not a candidate.
    assert!(digital_pi_at_crossover(&g, PI_ / 60.0 + 1e-6, 45.0, Discretization::Zoh).is_err());
}
