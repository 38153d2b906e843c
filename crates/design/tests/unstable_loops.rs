//! Issue 11, item 6: loops the tools used to get wrong or refuse. Open-loop-unstable plants
//! simulated as one system over any horizon, poles on the imaginary axis passed by the
//! indentation, biproper loops, and the margins of unstable closed loops, each against an
//! independent computation written out here (closed forms, a Runge–Kutta simulation with a
//! delay line, the roots of the characteristic polynomial).

use canalid_design::closed_loop::{closed_loop_metrics, closed_loop_step};
use canalid_design::margins::margins;
use canalid_design::stability::{closed_loop_rhp_poles, imaginary_axis_poles, rhp_zeros};
use canalid_lti::continuous::parse;
use canalid_lti::poly::roots;

#[test]
fn unstable_first_order_settles_at_the_closed_form_for_every_horizon() {
    // 1/(s - 1) under C = 3: T = 3/(s + 2), y = 1.5 (1 - e^{-2t}); the 5 % band is reached
    // at ln(20)/2 = 1.49787 s. The old scheme drifted (1.1 % overshoot, peak at 29.9 s).
    let g = parse("1/(s-1)").unwrap();
    let c = parse("3").unwrap();
    let want = 20f64.ln() / 2.0;
    for t_end in [2.0, 5.0, 40.0, 100.0, 400.0] {
        let dt = (t_end / 1000.0f64).min(0.05);
        let (r, m) = closed_loop_metrics(&g, &c, t_end, dt, 0.05).unwrap();
        // Linear interpolation between samples 0.025 s apart: the settling time to 2e-3.
        let ts = m.settling_time_s.unwrap();
        assert!((ts - want).abs() < 2e-3, "t_end {t_end}: {ts}");
        assert!(m.overshoot_percent == 0.0, "t_end {t_end}");
        for (t, y) in r.t.iter().zip(&r.y) {
            let exact = 1.5 * (1.0 - (-2.0 * t).exp());
            assert!((y - exact).abs() < 1e-9, "t {t}: {y} vs {exact}");
        }
        // u = 3 (1 - y) = 3 - 4.5 (1 - e^{-2t}).
        let k = r.t.len() / 2;
        assert!((r.u[k] - (3.0 - 3.0 * 1.5 * (1.0 - (-2.0 * r.t[k]).exp()))).abs() < 1e-9);
        assert!(r.error_estimate < 1e-9, "{}", r.error_estimate);
    }
}

#[test]
fn unstable_fourth_order_plant_under_a_lead_reaches_its_final_value() {
    // G = 1/((s - 1)(s + 2)(s + 3)(s + 4)), C = 60 (s + 0.5)/(0.01 s + 1): the closed loop is
    // stable (checked on the roots of its characteristic polynomial here) with the final
    // value L(0)/(1 + L(0)) = -1.25/(-0.25) = 5, reached to 1e-8 long after the transient
    // (the old scheme failed past t_end = 50 s).
    let g = parse("1/((s-1)*(s+2)*(s+3)*(s+4))").unwrap();
    let c = parse("60*(s+0.5)/(0.01*s+1)").unwrap();
    // (0.01 s + 1)(s^4 + 8 s^3 + 17 s^2 - 2 s - 24) + 60 s + 30.
    let d = [1.0, 8.0, 17.0, -2.0, -24.0];
    let mut p = vec![0.0; 6];
    for (i, v) in d.iter().enumerate() {
        p[i] += 0.01 * v;
        p[i + 1] += v;
    }
    p[4] += 60.0;
    p[5] += 30.0;
    let r = roots(&p);
    assert!(r.iter().all(|z| z.re < 0.0), "{r:?}");
    let s = closed_loop_step(&g, &c, 200.0, 0.05).unwrap();
    let last = *s.y.last().unwrap();
    // 1e-8: the exact simulation of a 5th-order system carries ~1e-9 of rounding.
    assert!((last - 5.0).abs() < 1e-8, "{last}");
    assert!(s.error_estimate < 1e-3, "{}", s.error_estimate);
}

/// The unit step of `e^{-tau s}/(s - 1)` under `kp + ki/s` by classical RK4 with a delay line
/// (step `h = tau/100`, the delayed input interpolated linearly at the half steps), sampled
/// every `every` steps.
fn rk4_delayed_unstable(kp: f64, ki: f64, tau: f64, t_end: f64, every: usize) -> Vec<f64> {
    let h = tau / 100.0;
    let n = (t_end / h).round() as usize;
    let lag = 100usize;
    // States: x (plant output), q (integral of the error); u_k stored on the grid.
    let (mut x, mut q) = (0.0f64, 0.0f64);
    let mut u_hist = vec![0.0f64; n + 2];
    let mut out = vec![0.0];
    let u_of = |x: f64, q: f64| kp * (1.0 - x) + ki * q;
    u_hist[0] = u_of(x, q);
    let delayed = |hist: &[f64], k: usize, frac: f64| -> f64 {
        // u at (k + frac) h - tau, on the step [t_k, t_k+1]: zero on every step before
        // t = tau (the input starts there, at a grid point).
        if k < lag {
            return 0.0;
        }
        let i = k - lag;
        hist[i] + frac * (hist[i + 1] - hist[i])
    };
    for k in 0..n {
        // The delayed input at t_k, t_k + h/2, t_k + h (the latter two need u_{k-lag+1}).
        let (d0, d1, d2) = (
            delayed(&u_hist, k, 0.0),
            delayed(&u_hist, k, 0.5),
            delayed(&u_hist, k, 1.0),
        );
        let f = |x: f64, _q: f64, d: f64| (x + d, 1.0 - x);
        let (a1, b1) = f(x, q, d0);
        let (a2, b2) = f(x + 0.5 * h * a1, q + 0.5 * h * b1, d1);
        let (a3, b3) = f(x + 0.5 * h * a2, q + 0.5 * h * b2, d1);
        let (a4, b4) = f(x + h * a3, q + h * b3, d2);
        x += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        q += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        u_hist[k + 1] = u_of(x, q);
        if (k + 1) % every == 0 {
            out.push(x);
        }
    }
    out
}

#[test]
fn delayed_unstable_plant_matches_a_delay_line_simulation_and_its_error_does_not_grow() {
    // e^{-0.1 s}/(s - 1) under (3 s + 1)/s: stable (checked by the count), the scheme on
    // the stable factorisation against RK4 with a delay line (error ~1e-7 at h = 1e-3).
    let g = parse("1/(s-1)*exp(-0.1*s)").unwrap();
    let c = parse("(3*s+1)/s").unwrap();
    assert_eq!(closed_loop_rhp_poles(&c.mul(&g)).unwrap(), 0);
    let short = closed_loop_step(&g, &c, 10.0, 0.01).unwrap();
    let long = closed_loop_step(&g, &c, 40.0, 0.01).unwrap();
    // Returned at h = 0.005; the RK4 samples every 0.005 s (5 steps of 1e-3).
    let rk = rk4_delayed_unstable(3.0, 1.0, 0.1, 40.0, 5);
    let worst = long
        .y
        .iter()
        .zip(&rk)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < long.error_estimate.max(1e-5),
        "worst {worst} vs estimate {}",
        long.error_estimate
    );
    // The estimate is set by the transient: four times the horizon, the same estimate
    // (a growing error, as the old scheme's, would show here), and the late response sits
    // at the final value 1.
    assert!(
        long.error_estimate <= 1.05 * short.error_estimate,
        "{} vs {}",
        long.error_estimate,
        short.error_estimate
    );
    assert!((long.y.last().unwrap() - 1.0).abs() < 1e-6);
}

/// Closed-loop RHP roots of `den + num` (polynomials in decreasing powers).
fn rhp_roots(den: &[f64], num: &[f64]) -> i64 {
    let n = den.len().max(num.len());
    let mut p = vec![0.0; n];
    for (i, v) in den.iter().enumerate() {
        p[n - den.len() + i] += v;
    }
    for (i, v) in num.iter().enumerate() {
        p[n - num.len() + i] += v;
    }
    roots(&p).iter().filter(|z| z.re > 1e-9).count() as i64
}

#[test]
fn poles_on_the_imaginary_axis_are_passed_by_the_indentation() {
    // (expression, den, num) in decreasing powers; the truth from the roots of D + N.
    let cases: [(&str, &[f64], &[f64]); 5] = [
        ("(s+1)/(s^2+1)", &[1.0, 0.0, 1.0], &[1.0, 1.0]),
        ("-0.5*(s+1)/(s^2+1)", &[1.0, 0.0, 1.0], &[-0.5, -0.5]),
        ("2*(s+1)/(s*(s^2+4))", &[1.0, 0.0, 4.0, 0.0], &[2.0, 2.0]),
        (
            "(3*s^2+2*s+1)/(s*(s^2+4))",
            &[1.0, 0.0, 4.0, 0.0],
            &[3.0, 2.0, 1.0],
        ),
        (
            "(s+2)/((s^2+1)*(s^2+9))",
            &[1.0, 0.0, 10.0, 0.0, 9.0],
            &[1.0, 2.0],
        ),
    ];
    for (e, d, n) in cases {
        let l = parse(e).unwrap();
        assert!(!imaginary_axis_poles(&l).is_empty(), "{e}");
        assert_eq!(rhp_zeros(&l.den).unwrap(), 0, "{e}: open loop");
        assert_eq!(closed_loop_rhp_poles(&l).unwrap(), rhp_roots(d, n), "{e}");
    }
    // An axis pole and an unstable one: P = 1.
    let l = parse("(s+3)/((s^2+1)*(s-1))").unwrap();
    assert_eq!(rhp_zeros(&l.den).unwrap(), 1);
    assert_eq!(
        closed_loop_rhp_poles(&l).unwrap(),
        rhp_roots(&[1.0, -1.0, 1.0, -1.0], &[1.0, 3.0])
    );
    // (s + 1)/(s^2 + 1): |L| = 1 at w = sqrt(3), arg L = 60° - 180°: PM 60° exactly; the
    // phase falls through -180° only at the pole (w = 1), which is no gain margin.
    let m = margins(&parse("(s+1)/(s^2+1)").unwrap()).unwrap();
    assert!((m.w_gc.unwrap() - 3f64.sqrt()).abs() < 1e-9);
    assert!((m.phase_margin_deg.unwrap() - 60.0).abs() < 1e-7);
    assert_eq!(m.gain_margin, None, "{:?}", m.phase_crossovers);
}

#[test]
fn biproper_loops_are_counted() {
    // Without delay, against the roots of D + N.
    let cases: [(&str, &[f64], &[f64]); 4] = [
        ("2*(s+1)/(s+3)", &[1.0, 3.0], &[2.0, 2.0]),
        ("-2*(s-1)/(s+3)", &[1.0, 3.0], &[-2.0, 2.0]),
        ("(-3*s+1)/(s+2)", &[1.0, 2.0], &[-3.0, 1.0]),
        (
            "(5*s^2+s+1)/((s-1)*(s+2))",
            &[1.0, 1.0, -2.0],
            &[5.0, 1.0, 1.0],
        ),
    ];
    for (e, d, n) in cases {
        let l = parse(e).unwrap();
        assert_eq!(closed_loop_rhp_poles(&l).unwrap(), rhp_roots(d, n), "{e}");
    }
    // With a delay and |L(inf)| = 0.95 < 1: c e^{-s} alone has its poles at Re s = ln 0.95;
    // a biproper (0.95 s + g)/(s + 1) e^{-s} is counted as the same loop with a far extra
    // pole 1/(1 + s/1e5) (strictly proper, counted by the old rule) is.
    assert_eq!(
        closed_loop_rhp_poles(&parse("0.95*exp(-s)").unwrap()).unwrap(),
        0
    );
    for gain in [0.5, 3.0] {
        let b = parse(&format!("(0.95*s+{gain})/(s+1)*exp(-s)")).unwrap();
        let sp = parse(&format!("(0.95*s+{gain})/((s+1)*(1+1e-5*s))*exp(-s)")).unwrap();
        assert_eq!(
            closed_loop_rhp_poles(&b).unwrap(),
            closed_loop_rhp_poles(&sp).unwrap(),
            "gain {gain}"
        );
    }
    // |c| >= 1 with a delay: a neutral loop, undecided rather than a wrong count.
    assert!(closed_loop_rhp_poles(&parse("(1.2*s+1)/(s+1)*exp(-s)").unwrap()).is_err());
}

#[test]
fn margins_of_an_unstable_closed_loop_are_those_of_the_open_loop() {
    // 3 e^{-s}/(s + 1): unstable (2 RHP poles); phase crossover where atan w + w = pi
    // (bisection here), GM = sqrt(1 + w^2)/3 < 1; gain crossover at w = sqrt 8,
    // PM = 180° - atan(sqrt 8) - sqrt 8 rad (python-control's convention, negative).
    let l = parse("3/(s+1)*exp(-s)").unwrap();
    assert_eq!(closed_loop_rhp_poles(&l).unwrap(), 2);
    let (mut a, mut b) = (1.0f64, 3.0f64);
    for _ in 0..100 {
        let m = 0.5 * (a + b);
        if m.atan() + m < std::f64::consts::PI {
            a = m;
        } else {
            b = m;
        }
    }
    let wpc = 0.5 * (a + b);
    let m = margins(&l).unwrap();
    assert!((m.w_pc.unwrap() - wpc).abs() < 1e-9);
    assert!((m.gain_margin.unwrap() - (1.0 + wpc * wpc).sqrt() / 3.0).abs() < 1e-9);
    let wgc = 8f64.sqrt();
    let pm = 180.0 - wgc.atan().to_degrees() - wgc.to_degrees();
    assert!((m.phase_margin_deg.unwrap() - pm).abs() < 1e-7, "{:?}", m);
}

#[test]
fn input_disturbance_response_matches_closed_forms_and_a_delay_line() {
    use canalid_design::closed_loop::input_disturbance_step;
    use canalid_design::metrics::disturbance_metrics;
    // 1/(s + 1) under 1 + 1/s: Y = 1/(s + 1)^2 for a unit step at the plant input, y = t e^-t
    // (peak 1/e at t = 1, IAE 1); u = -C y -> -1 (the controller cancels the disturbance).
    let g = parse("1/(s+1)").unwrap();
    let c = parse("(s+1)/s").unwrap();
    let r = input_disturbance_step(&g, &c, 30.0, 0.01).unwrap();
    // The hold of y is the only approximation: the error stays below the estimate.
    for (t, y) in r.t.iter().zip(&r.y) {
        let err = (y - t * (-t).exp()).abs();
        assert!(
            err < r.error_estimate && err < 1e-4,
            "t {t}: {err} vs {}",
            r.error_estimate
        );
    }
    assert_eq!(r.final_value, 0.0);
    assert!((r.u.last().unwrap() + 1.0).abs() < 1e-4);
    let m = disturbance_metrics(&r.t, &r.y, r.final_value, 0.05).unwrap();
    assert!((m.peak - (-1f64).exp()).abs() < 1e-4 && (m.peak_time_s - 1.0).abs() < 0.01);
    assert!((m.iae - 1.0).abs() < 1e-4);
    // Unstable plant without delay: 1/(s - 1) under 3 + 1/s, Y = 1/(s^2 + 2 s + 1) again.
    let r = input_disturbance_step(
        &parse("1/(s-1)").unwrap(),
        &parse("(3*s+1)/s").unwrap(),
        30.0,
        0.01,
    )
    .unwrap();
    for (t, y) in r.t.iter().zip(&r.y) {
        assert!((y - t * (-t).exp()).abs() < 1e-9, "t {t}");
    }
    // With a delay: e^{-s}/(s + 1) under (0.5 s + 0.3)/s against RK4 with a delay line on
    // the plant input v = 1 + u (h = 1e-3, delayed v interpolated on the grid).
    let g = parse("1/(s+1)*exp(-s)").unwrap();
    let c = parse("(0.5*s+0.3)/s").unwrap();
    let r = input_disturbance_step(&g, &c, 40.0, 0.02).unwrap();
    let h = 1e-3;
    let n = 40_000usize;
    let lag = 1000usize;
    let (mut x, mut q) = (0.0f64, 0.0f64);
    let mut v = vec![0.0f64; n + 2];
    v[0] = 1.0;
    let mut out = vec![0.0];
    let dl = |v: &[f64], k: usize, frac: f64| {
        if k < lag {
            0.0
        } else {
            v[k - lag] + frac * (v[k - lag + 1] - v[k - lag])
        }
    };
    for k in 0..n {
        let (d0, d1, d2) = (dl(&v, k, 0.0), dl(&v, k, 0.5), dl(&v, k, 1.0));
        let f = |x: f64, d: f64| (-x + d, -x);
        let (a1, b1) = f(x, d0);
        let (a2, b2) = f(x + 0.5 * h * a1, d1);
        let (a3, b3) = f(x + 0.5 * h * a2, d1);
        let (a4, b4) = f(x + h * a3, d2);
        x += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        q += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
        v[k + 1] = 1.0 - 0.5 * x + 0.3 * q;
        if (k + 1) % 10 == 0 {
            out.push(x);
        }
    }
    let worst =
        r.y.iter()
            .zip(&out)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    assert!(
        worst < r.error_estimate.max(1e-5),
        "{worst} vs {}",
        r.error_estimate
    );
    assert!(r.y.last().unwrap().abs() < 1e-3);
}

#[test]
fn disturbance_tuning_minimises_the_iae_bounded_by_one_over_ki() {
    use canalid_design::tune::tune_pi_disturbance;
    // Paper 001's integer G11. With integral action int y = 1/Ki for a unit step at the plant
    // input (the final control is -1 = -Ki int y), so IAE >= 1/Ki at every point, equal when
    // y keeps its sign; the optimum is the least IAE of the sweep and keeps PM = 60°.
    let g = parse("2.056/(1+5.041*s)*exp(-1.05*s)").unwrap();
    let wcs: Vec<f64> = (1..=24).map(|k| 0.05 * k as f64).collect();
    let t = tune_pi_disturbance(&g, 60.0, 0.05, &wcs).unwrap();
    let mut n_ok = 0;
    for p in &t.sweep {
        if let Some(iae) = p.iae {
            n_ok += 1;
            // 1e-3: the record ends once |y| < 1e-3 of the peak (the IAE tail left out).
            assert!(
                iae >= (1.0 / p.ki) * (1.0 - 1e-3),
                "wc {}: {iae} vs {}",
                p.wc,
                1.0 / p.ki
            );
            assert!(iae >= t.point.iae.unwrap());
        }
    }
    assert!(n_ok >= 5, "{n_ok}");
    let best_iae = t.point.iae.unwrap();
    assert!((best_iae - 1.0 / t.best.ki).abs() < 1e-2 * best_iae);
    let m = margins(&t.best.tf().mul(&g)).unwrap();
    assert!((m.phase_margin_deg.unwrap() - 60.0).abs() < 1e-6);
}
