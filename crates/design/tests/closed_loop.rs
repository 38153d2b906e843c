//! Closed-loop simulation against exact oracles (method of steps), convergence by halving,
//! and paper 001's Table 4 loops.

use canalid_design::closed_loop::{closed_loop_metrics, closed_loop_step};
use canalid_design::tune::pi_tf;
use canalid_design::DesignError;
use canalid_lti::continuous::parse;

/// Regularised lower incomplete gamma `P(n, x)` for whole `n`.
fn gamma_p(n: u32, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let (mut term, mut sum) = (1.0, 1.0);
    for j in 1..n {
        term *= x / j as f64;
        sum += term;
    }
    1.0 - (-x).exp() * sum
}

/// Exact unit step of `k e^{-tau s}/(1 + T s)` under unity feedback: the series
/// `sum_n (-1)^{n+1} L^n / s`, finite on any horizon (method of steps in closed form).
fn fopdt_p_exact(k: f64, t_c: f64, tau: f64, t: f64) -> f64 {
    let mut y = 0.0;
    let mut n = 1u32;
    while (n as f64) * tau < t {
        let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
        y += sign * k.powi(n as i32) * gamma_p(n, (t - n as f64 * tau) / t_c);
        n += 1;
    }
    y
}

/// Exact unit step of `k e^{-tau s}/s` under unity feedback.
fn integrator_p_exact(k: f64, tau: f64, t: f64) -> f64 {
    let mut y = 0.0;
    let mut n = 1u32;
    let mut fact = 1.0;
    while (n as f64) * tau < t {
        fact *= n as f64;
        let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
        y += sign * (k * (t - n as f64 * tau)).powi(n as i32) / fact;
        n += 1;
    }
    y
}

#[test]
fn fopdt_under_p_control_matches_the_method_of_steps() {
    // 0.8 e^{-1.3 s}/(1 + 2 s), P gain 1: delay not a multiple of the step.
    let g = parse("0.8/(1+2*s)*exp(-1.3*s)").unwrap();
    let c = parse("1").unwrap();
    let mut prev = f64::NAN;
    for dt in [0.04, 0.02, 0.01] {
        let r = closed_loop_step(&g, &c, 20.0, dt).unwrap();
        let err =
            r.t.iter()
                .zip(&r.y)
                .map(|(t, y)| (y - fopdt_p_exact(0.8, 2.0, 1.3, *t)).abs())
                .fold(0.0f64, f64::max);
        println!(
            "fopdt P: h = {}: max error {err:.3e}, estimate {:.3e}",
            r.dt, r.error_estimate
        );
        // The estimate bounds the true error of the returned (h/2) result.
        assert!(err <= r.error_estimate, "{err} > {}", r.error_estimate);
        assert!(err < 2e-4 * (dt / 0.04).powi(2), "h = {dt}: {err}");
        if prev.is_finite() {
            // Second order: the error falls by about 4 when h halves.
            assert!(prev / err > 3.0 && prev / err < 5.0, "{prev} / {err}");
        }
        prev = err;
        assert!((r.final_value - 0.8 / 1.8).abs() < 1e-15);
    }
}

#[test]
fn integrator_with_delay_under_p_control_matches_the_series() {
    let g = parse("exp(-s)/s").unwrap();
    let c = parse("0.5").unwrap();
    let r = closed_loop_step(&g, &c, 30.0, 0.01).unwrap();
    let err =
        r.t.iter()
            .zip(&r.y)
            .map(|(t, y)| (y - integrator_p_exact(0.5, 1.0, *t)).abs())
            .fold(0.0f64, f64::max);
    println!(
        "integrator P: max error {err:.3e}, estimate {:.3e}",
        r.error_estimate
    );
    assert!(err < 1e-5, "{err}");
    assert_eq!(r.final_value, 1.0);
    // The control signal is 0.5 (1 - y).
    for (u, y) in r.u.iter().zip(&r.y) {
        assert!((u - 0.5 * (1.0 - y)).abs() < 1e-12);
    }
}

#[test]
fn unstable_loops_are_reported_as_unstable() {
    let g = parse("exp(-s)/s").unwrap();
    let e = closed_loop_step(&g, &parse("1.6").unwrap(), 30.0, 0.01).unwrap_err();
    assert!(matches!(e, DesignError::Unstable { rhp_poles: 2 }), "{e:?}");
    let g = parse("2.056/(1+4*s^0.91)*exp(-1.05*s)").unwrap();
    let e = closed_loop_step(&g, &pi_tf(5.0, 2.0).unwrap(), 30.0, 0.01).unwrap_err();
    assert!(matches!(e, DesignError::Unstable { .. }), "{e:?}");
}

#[test]
fn paper001_table4_loops_converge() {
    // Table 4: eq. (17) and eq. (18) on the fractional G11 of Table 2.
    let g = parse("2.056/(1+4.0*s^0.91)*exp(-1.05*s)").unwrap();
    for (label, kp, ki) in [("eq17", 1.401, 0.2223), ("eq18", 1.051, 0.3175)] {
        let c = pi_tf(kp, ki).unwrap();
        let mut rows = Vec::new();
        for dt in [0.04, 0.02, 0.01, 0.005] {
            let (r, m) = closed_loop_metrics(&g, &c, 40.0, dt, 0.05).unwrap();
            println!(
                "{label}: h = {:.4}: settling {:.5} s, peak {:.6}, control peak {:.5}, estimate {:.2e}",
                r.dt,
                m.settling_time_s.unwrap(),
                m.peak,
                m.control_peak.unwrap(),
                r.error_estimate
            );
            rows.push((m.settling_time_s.unwrap(), m.peak, r.error_estimate));
        }
        let (ts, pk, _) = rows[rows.len() - 1];
        for (t, p, _) in &rows[1..] {
            assert!((t - ts).abs() < 5e-3, "{label}: settling {t} vs {ts}");
            assert!((p - pk).abs() < 5e-4, "{label}: peak {p} vs {pk}");
        }
    }
}

/// Second, independent method for the fractional loop: Grünwald–Letnikov time stepping of
/// `y + T D^alpha y = K u(t - tau)`, `u = Kp e + Ki int e` (trapezoidal), with the step a
/// whole fraction of the delay, first order in `h`, Richardson-extrapolated from `h` and
/// `h/2`. No contour, no kernel, no hold: shares nothing with `closed_loop_step` but the
/// model.
fn grunwald_letnikov_loop(kp: f64, ki: f64, per_delay: usize, t_end: f64) -> (Vec<f64>, Vec<f64>) {
    let (k, tc, alpha, tau) = (2.056, 4.0, 0.91, 1.05);
    let h = tau / per_delay as f64;
    let n = (t_end / h).round() as usize;
    let mut w = vec![1.0; n + 1];
    for j in 1..=n {
        w[j] = w[j - 1] * (1.0 - (alpha + 1.0) / j as f64);
    }
    let c = tc / h.powf(alpha);
    let (mut y, mut u) = (vec![0.0; n + 1], vec![0.0; n + 1]);
    let mut integral = 0.0;
    let mut e_prev = 1.0;
    u[0] = kp;
    for i in 1..=n {
        let ud = if i >= per_delay {
            u[i - per_delay]
        } else {
            0.0
        };
        let hist: f64 = (1..=i).map(|j| w[j] * y[i - j]).sum();
        // y_i (1 + c) + c hist = K u(t_i - tau)
        y[i] = (k * ud - c * hist) / (1.0 + c);
        let e = 1.0 - y[i];
        integral += 0.5 * h * (e + e_prev);
        e_prev = e;
        u[i] = kp * e + ki * integral;
    }
    ((0..=n).map(|i| i as f64 * h).collect(), y)
}

#[test]
fn table4_by_grunwald_letnikov_agrees() {
    use canalid_design::metrics::step_metrics;
    let g = parse("2.056/(1+4.0*s^0.91)*exp(-1.05*s)").unwrap();
    for (kp, ki) in [(1.401, 0.2223), (1.051, 0.3175)] {
        let (_, m) = closed_loop_metrics(&g, &pi_tf(kp, ki).unwrap(), 40.0, 0.005, 0.05).unwrap();
        let (t1, y1) = grunwald_letnikov_loop(kp, ki, 250, 20.0);
        let (t2, y2) = grunwald_letnikov_loop(kp, ki, 500, 20.0);
        let yr: Vec<f64> = (0..t1.len()).map(|i| 2.0 * y2[2 * i] - y1[i]).collect();
        let mg = step_metrics(&t1, &yr, 0.0, 1.0, 0.05, None).unwrap();
        let m2 = step_metrics(&t2, &y2, 0.0, 1.0, 0.05, None).unwrap();
        println!(
            "PI ({kp}, {ki}): exact {:.4} s / {:.5}; GL h=1.05/500 {:.4} s / {:.5}; GL Richardson {:.4} s / {:.5}",
            m.settling_time_s.unwrap(),
            m.peak,
            m2.settling_time_s.unwrap(),
            m2.peak,
            mg.settling_time_s.unwrap(),
            mg.peak
        );
        assert!((mg.settling_time_s.unwrap() - m.settling_time_s.unwrap()).abs() < 5e-3);
        assert!((mg.peak - m.peak).abs() < 5e-4);
    }
}

/// Table 4 with the fractional power replaced by Oustaloup approximations (FOMCON's
/// default band and narrower ones): how far an approximate simulation moves the figures.
/// Printed for the documentation; the exact values are asserted elsewhere.
#[test]
fn table4_with_oustaloup_approximations() {
    use canalid_design::closed_loop::closed_loop_step_with;
    use canalid_design::metrics::step_metrics;
    use canalid_lti::continuous::oustaloup::OustaloupSpec;
    use canalid_lti::continuous::Method;
    let g = parse("2.056/(1+4.0*s^0.91)*exp(-1.05*s)").unwrap();
    for (kp, ki) in [(1.401, 0.2223), (1.051, 0.3175)] {
        for (lo, hi, n) in [
            (1e-3, 1e3, 5),
            (1e-2, 1e2, 4),
            (0.1, 10.0, 2),
            (1e-5, 1e5, 12),
        ] {
            let spec = OustaloupSpec {
                w_low: lo,
                w_high: hi,
                order: n,
            };
            let r = closed_loop_step_with(
                &g,
                &pi_tf(kp, ki).unwrap(),
                40.0,
                0.01,
                Method::Oustaloup(spec),
            )
            .unwrap();
            let m = step_metrics(&r.t, &r.y, 0.0, 1.0, 0.05, None).unwrap();
            println!(
                "PI ({kp}, {ki}) Oustaloup [{lo}, {hi}] N = {n}: settling {:.4} s, peak {:.5}",
                m.settling_time_s.unwrap(),
                m.peak
            );
            if lo <= 1e-5 {
                for order in [1, 2] {
                    let gp = canalid_design::pade::with_pade(&g, order).unwrap();
                    let (_, m) =
                        closed_loop_metrics(&gp, &pi_tf(kp, ki).unwrap(), 40.0, 0.01, 0.05)
                            .unwrap();
                    println!(
                        "PI ({kp}, {ki}) exact s^0.91, Pade-{order} delay: settling {:.4} s, peak {:.5}",
                        m.settling_time_s.unwrap(),
                        m.peak
                    );
                }
                let (_, e) =
                    closed_loop_metrics(&g, &pi_tf(kp, ki).unwrap(), 40.0, 0.01, 0.05).unwrap();
                assert!((m.peak - e.peak).abs() < 1e-3);
            }
        }
    }
}
