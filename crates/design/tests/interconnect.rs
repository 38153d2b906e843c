//! Interconnections of delayed blocks: step responses against closed forms and against the
//! loop and pump-loop solvers, stability counts against known boundaries and the Nyquist
//! count of `stability`, frequency response by the diagram against the algebra.

use canalid_design::closed_loop::closed_loop_step;
use canalid_design::interconnect::System;
use canalid_design::stability::{closed_loop_rhp_poles, quasi_rhp_zeros};
use canalid_design::tito::{paper_pid, pump_loop_response, pump_loop_step, pump_loop_system};
use canalid_design::DesignError;
use canalid_lti::continuous::{builtin, parse, parse_quasi, QuasiTf};

fn b(e: &str) -> System {
    System::block(parse(e).unwrap())
}

/// The step of `K e^{-tau s}/(1 + T s)`.
fn fopdt_step(k: f64, t: f64, tau: f64, x: f64) -> f64 {
    if x <= tau {
        0.0
    } else {
        k * (1.0 - (-(x - tau) / t).exp())
    }
}

#[test]
fn parallel_paths_are_exact() {
    // Two first-order paths with different delays: no loop, so no hold error at all; the
    // only error is the exact simulation's (1e-12 on these integer-order blocks).
    let g = System::parallel(vec![b("2/(1+3*s)*exp(-1*s)"), b("-0.5/(1+s)*exp(-4*s)")]);
    let r = g.step(20.0, 0.01).unwrap();
    assert_eq!(r.error_estimate, 0.0);
    assert!((r.final_value - 1.5).abs() < 1e-15);
    for (t, y) in r.t.iter().zip(&r.y) {
        let want = fopdt_step(2.0, 3.0, 1.0, *t) + fopdt_step(-0.5, 1.0, 4.0, *t);
        assert!((y - want).abs() < 1e-12, "t {t}: {y} vs {want}");
    }
    // The same model from text goes through the canonical diagram and is exact too.
    let q = parse_quasi("2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)").unwrap();
    let s = System::from_quasi(&q).unwrap();
    assert!(!s.has_loop());
    let r2 = s.step(20.0, 0.01).unwrap();
    let worst =
        r.y.iter()
            .zip(&r2.y)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(worst < 1e-12, "{worst}");
}

/// The step response of `1/(s + k e^{-s})` (the delay-differential equation
/// `y' = 1 - k y(t - 1)`) by the method of steps: `sum_n (-k)^n (t - n)^{n+1}/(n+1)!`.
fn dde_step(k: f64, t: f64) -> f64 {
    let mut y = 0.0;
    let mut n = 0;
    while (n as f64) < t {
        let x = t - n as f64;
        let mut term = (-k).powi(n) * x.powi(n + 1);
        for i in 1..=(n + 1) {
            term /= i as f64;
        }
        y += term;
        n += 1;
    }
    y
}

#[test]
fn delayed_return_path_against_the_method_of_steps() {
    // y = 1/s (u - e^{-s} y): two constructions (the diagram, and the text 1/(s+exp(-s))
    // through the canonical diagram) against the series. The hold of the loop signal is
    // O(h^2): at h = 0.01 the error must be below the step-halving estimate and 1e-4.
    let k = 1.0;
    let diagram = System::feedback(b("1/s"), b("1*exp(-1*s)"));
    let text = System::from_quasi(&parse_quasi("1/(s+exp(-1*s))").unwrap()).unwrap();
    for sys in [diagram, text] {
        assert_eq!(sys.rhp_poles().unwrap(), 0);
        let r = sys.step(10.0, 0.02).unwrap();
        assert!((r.final_value - 1.0 / k).abs() < 1e-15);
        let err =
            r.t.iter()
                .zip(&r.y)
                .fold(0.0f64, |m, (t, y)| m.max((y - dde_step(k, *t)).abs()));
        assert!(
            err < 1e-4 && err <= r.error_estimate,
            "{err} vs {}",
            r.error_estimate
        );
    }
}

#[test]
fn standard_loop_is_the_closed_loop_solver() {
    // The unity loop of C G as a diagram is the same scheme as closed_loop_step (same holds,
    // same weights), so the two agree to rounding; the text form feedback(C*G, 1) goes
    // through the canonical diagram, whose held signal is the same error e = r - y.
    let g = parse("2.056/(1+4*s^0.91)*exp(-1.05*s)").unwrap();
    let c = parse("(1.051*s+0.3175)/s").unwrap();
    let want = closed_loop_step(&g, &c, 40.0, 0.04).unwrap();
    let diagram = System::feedback(
        System::series(vec![System::block(c.clone()), System::block(g.clone())]),
        System::gain(1.0),
    );
    let text = System::from_quasi(
        &parse_quasi("feedback((1.051*s+0.3175)/s * 2.056/(1+4*s^0.91)*exp(-1.05*s), 1)").unwrap(),
    )
    .unwrap();
    for sys in [diagram, text] {
        let r = sys.step(40.0, 0.04).unwrap();
        assert_eq!(r.y.len(), want.y.len());
        let d =
            r.y.iter()
                .zip(&want.y)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(d < 1e-10, "{d}");
        assert!((r.error_estimate - want.error_estimate).abs() < 1e-10);
        assert_eq!(r.final_value, 1.0);
    }
}

#[test]
fn pump_loop_as_a_diagram_is_the_tito_solver() {
    // The gate-to-y_dwe transfer of paper 001 (corrected eq. 10) as a diagram agrees with
    // the dedicated solver of `tito` (same holds: on y1 inside the loop and on its output
    // into G21 R), and its frequency response with eq. (12) evaluated directly.
    for name in ["paper001-table1", "paper001-table2"] {
        let m = builtin(name).unwrap();
        let r = paper_pid();
        let sys = pump_loop_system(&m, &r);
        let a = sys.step(60.0, 0.06).unwrap();
        let want = pump_loop_step(&m, &r, 60.0, 0.06).unwrap();
        let d =
            a.y.iter()
                .zip(&want.y2)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(d < 1e-10, "{name}: {d}");
        assert!((a.final_value - want.final_y2).abs() < 1e-12, "{name}");
        let (mag, ph) =
            canalid_design::tito::pump_loop_freq(&m, &r, &[0.05, 0.3, 1.0, 3.0]).unwrap();
        for (i, w) in [0.05, 0.3, 1.0, 3.0].iter().enumerate() {
            let h = sys.eval_jw(*w);
            assert!((h.norm() - mag[i]).abs() < 1e-12 * mag[i].max(1.0));
            let dp = (h.arg().to_degrees() - ph[i]).rem_euclid(360.0);
            assert!(dp < 1e-9 || 360.0 - dp < 1e-9, "{name} w {w}: {dp}");
        }
        // The multiplied-out model evaluates to the same values.
        let q = sys.quasi().unwrap();
        for w in [0.05, 0.3, 1.0, 3.0] {
            let (x, y) = (q.eval_jw(w), sys.eval_jw(w));
            assert!((x - y).norm() < 1e-10 * y.norm().max(1.0), "{name} w {w}");
        }
        assert_eq!(sys.rhp_poles().unwrap(), 0, "{name}");
    }
}

#[test]
fn stability_boundaries_of_delayed_loops() {
    // s + k e^{-s}: stable iff k < pi/2 (the roots cross at s = +-j pi/2).
    for (k, want) in [(1.5, 0), (1.6, 2)] {
        let q = parse_quasi(&format!("1/(s+{k}*exp(-1*s))")).unwrap();
        assert_eq!(quasi_rhp_zeros(&q.den).unwrap(), want, "k {k}");
    }
    // The characteristic quasi-polynomial of a unity loop D + N e^{-tau s} against the
    // Nyquist count of 1 + L on the same loops (fractional, integer, unstable open loop).
    for (l, k) in [
        ("2.056/(1+4*s^0.91)*exp(-1.05*s)*(1.051*s+0.3175)/s", 1.0),
        ("2.056/(1+4*s^0.91)*exp(-1.05*s)*(1.051*s+0.3175)/s", 2.5),
        ("1/(s^3+2*s^2+3*s+4)*exp(-0.3*s)", 1.5),
        ("1/(s^3+2*s^2+3*s+4)*exp(-0.3*s)", 3.0),
        ("2/(s-1)*exp(-0.1*s)", 1.0),
        ("2/(s-1)*exp(-0.1*s)", 0.4),
        (
            "0.8/((600*s+1)*(120*s+1))*exp(-300*s)*1.2*(1+1/(600*s))",
            1.0,
        ),
        (
            "0.8/((600*s+1)*(120*s+1))*exp(-300*s)*1.2*(1+1/(600*s))",
            3.0,
        ),
    ] {
        let lt = parse(&format!("{k}*{l}")).unwrap();
        let want = closed_loop_rhp_poles(&lt).unwrap();
        let q = QuasiTf::from_tf(&lt)
            .feedback(&QuasiTf::gain(1.0), false)
            .unwrap();
        assert_eq!(quasi_rhp_zeros(&q.den).unwrap(), want, "{k} * {l}");
    }
}

#[test]
fn internal_stability_sees_cancelled_modes() {
    // An unstable pole cancelled by a zero of the next block is still a mode of the diagram.
    let hidden = System::series(vec![b("(s-1)/(s+1)"), b("1/(s-1)")]);
    assert_eq!(hidden.rhp_poles().unwrap(), 1);
    assert!(matches!(
        hidden.step(5.0, 0.01),
        Err(DesignError::Unstable { rhp_poles: 1 })
    ));
    // A loop that stabilises its unstable block: 2/(s-1) closes to 2/(s+1).
    let fb = System::feedback(b("2/(s-1)"), System::gain(1.0));
    assert_eq!(fb.rhp_poles().unwrap(), 0);
    let r = fb.step(10.0, 0.01).unwrap();
    let want = |t: f64| 2.0 * (1.0 - (-t).exp());
    // O(h^2) hold error of a loop with unstable open-loop kernel: still below the estimate.
    let err =
        r.t.iter()
            .zip(&r.y)
            .fold(0.0f64, |m, (t, y)| m.max((y - want(*t)).abs()));
    assert!(err <= r.error_estimate && err < 1e-4, "{err}");
    // Parallel with an unstable block is unstable.
    let par = System::parallel(vec![b("1/(s+1)"), b("1/(s-0.5)")]);
    assert_eq!(par.rhp_poles().unwrap(), 1);
}

#[test]
fn neutral_loops() {
    // y = 0.5 e^{-s} (u - y): formally stable (0.5 < 0.9), the response is piecewise
    // constant, sum_{n=1}^{floor t} 0.5^n (-1)^{n+1}. The hold smears each jump over one
    // step, so the check is at the midpoints between jumps, where it is exact.
    let fb = System::feedback(b("0.5*exp(-1*s)"), System::gain(1.0));
    assert_eq!(fb.rhp_poles().unwrap(), 0);
    let r = fb.step(6.0, 0.05).unwrap();
    for m in 0..6 {
        let t = m as f64 + 0.5;
        let k = (t / r.dt).round() as usize;
        let want: f64 = (1..=m)
            .map(|n| 0.5f64.powi(n) * if n % 2 == 1 { 1.0 } else { -1.0 })
            .sum();
        assert!((r.y[k] - want).abs() < 1e-12, "t {t}: {} vs {want}", r.y[k]);
    }
    assert!((r.final_value - 1.0 / 3.0).abs() < 1e-15);
    // A unit loop gain at infinite frequency: poles accumulate at the axis, no count.
    let critical = System::feedback(b("1*exp(-1*s)"), System::gain(1.0));
    assert!(matches!(
        critical.rhp_poles(),
        Err(DesignError::Undecided { .. })
    ));
}

#[test]
fn frequency_response_by_the_diagram_matches_the_algebra() {
    let g = System::parallel(vec![
        b("2.056/(1+4*s^0.91)*exp(-1.05*s)"),
        System::feedback(b("0.3/(1+2.7*s^1.03)*exp(-0.45*s)"), b("0.5*exp(-2*s)")),
    ]);
    let q = g.quasi().unwrap();
    for w in [1e-3, 0.1, 0.7, 5.0, 40.0] {
        let (x, y) = (q.eval_jw(w), g.eval_jw(w));
        assert!((x - y).norm() < 1e-12 * y.norm().max(1e-3), "w {w}");
    }
}

#[test]
fn pump_loop_response_to_a_sampled_gate_input() {
    // A gate step of 3 mm at sample 50 and back down by 1 mm at sample 400: superposition of
    // the diagram's unit step, which pump_loop_step gives independently (its own solver).
    let m = builtin("paper001-table2").unwrap();
    let r = paper_pid();
    let dt = 0.1;
    let n = 800;
    let du: Vec<f64> = (0..=n)
        .map(|k| {
            if k >= 400 {
                2.0
            } else if k >= 50 {
                3.0
            } else {
                0.0
            }
        })
        .collect();
    let y = pump_loop_response(&m, &r, &du, dt, None).unwrap();
    // The block cache changes nothing but the time: twice through it, bit for bit.
    let cache = canalid_design::interconnect::BlockCache::new();
    for _ in 0..2 {
        assert_eq!(
            pump_loop_response(&m, &r, &du, dt, Some(&cache)).unwrap(),
            y
        );
    }
    let s = pump_loop_step(&m, &r, n as f64 * dt, dt).unwrap();
    // s is at dt/2 = 0.05: sample 2k is t = k dt.
    for (k, yk) in y.iter().enumerate() {
        let mut want = 0.0;
        if k >= 50 {
            want += 3.0 * s.y2[2 * (k - 50)];
        }
        if k >= 400 {
            want -= s.y2[2 * (k - 400)];
        }
        assert!((yk - want).abs() < 1e-10, "k {k}: {yk} vs {want}");
    }
}

#[test]
fn eq14_pade_approximation_and_its_error() {
    // Eq. (14) at s = jw against its formula evaluated directly (with the Padé factors as
    // printed in eq. 13), and its step error against the exact diagram: large at order 1
    // (the paper's), shrinking fast with the order.
    let m = builtin("paper001-table2").unwrap();
    let r = paper_pid();
    let h1 = canalid_design::tito::pump_loop_pade(&m, &r, 1).unwrap();
    let [[g11, g12], [g21, g22]] = &m.g;
    for w in [0.05, 0.4, 2.0] {
        let s = num_complex::Complex64::new(0.0, w);
        let p = |tau: f64| (-s + 2.0 / tau) / (s + 2.0 / tau);
        let (a, b, c, d) = (
            g11.without_delay().eval(s),
            g12.without_delay().eval(s),
            g21.without_delay().eval(s),
            g22.without_delay().eval(s),
        );
        let rr = r.eval(s);
        let tx = 0.45 + 5.4 - 4.05;
        let want = (-s * 4.05).exp() * (d + (a * d * p(1.05) - b * c * p(tx)) * rr)
            / (1.0 + a * rr * p(1.05));
        assert!((h1.eval_jw(w) - want).norm() < 1e-12 * want.norm(), "w {w}");
    }
    let exact = pump_loop_system(&m, &r).step(60.0, 0.06).unwrap();
    let mut last = f64::INFINITY;
    for order in [1, 2, 4] {
        let h = canalid_design::tito::pump_loop_pade(&m, &r, order).unwrap();
        let a = h.step(60.0, 0.06).unwrap();
        let err =
            a.y.iter()
                .zip(&exact.y)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        // A real approximation error, far above both simulations' own (1e-6 to 5e-6 here).
        if order <= 2 {
            assert!(
                err > 20.0 * (a.error_estimate + exact.error_estimate),
                "order {order}"
            );
        }
        assert!(err < last, "order {order}: {err}");
        if order == 1 {
            // The paper's eq. (14): 1.3e-3 on a response peaking at 0.157 (0.8 %).
            assert!(err > 1e-3 && err < 2e-3, "{err}");
        }
        last = err;
    }
    // In the time domain the Padé error of a delayed jump falls slowly (about 1/order^1.3
    // here), far slower than in frequency.
    assert!(last < 1.5e-4, "{last}");
}

#[test]
fn margins_of_quasi_rational_loops() {
    use canalid_design::margins::{margins, quasi_margins};
    // A Tf read as a quasi-rational loop: the same margins (the phase followed by
    // continuity instead of the delay added in closed form), to the bisection's 1e-9.
    for l in [
        "2.056/(1+4*s^0.91)*exp(-1.05*s)*(1.051*s+0.3175)/s",
        "0.8/((600*s+1)*(120*s+1))*exp(-300*s)*1.2*(1+1/(600*s))",
        "1/(s^3+2*s^2+3*s+4)",
    ] {
        let g = parse(l).unwrap();
        let (a, b) = (
            margins(&g).unwrap(),
            quasi_margins(&QuasiTf::from_tf(&g)).unwrap(),
        );
        let rel = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-8 * x.abs().max(1.0),
            (None, None) => true,
            _ => false,
        };
        assert!(rel(a.gain_margin, b.gain_margin), "{l}: {a:?} vs {b:?}");
        assert!(rel(a.phase_margin_deg, b.phase_margin_deg), "{l}");
        assert!(rel(a.w_gc, b.w_gc) && rel(a.w_pc, b.w_pc), "{l}");
        assert!(rel(a.delay_margin_s, b.delay_margin_s), "{l}");
        assert!((a.ms - b.ms).abs() < 1e-9 * a.ms, "{l}");
    }
    // A loop over two delayed paths: its delay margin is the stability boundary of the
    // closed loop (an extra common delay of 0.98 DM keeps it stable, 1.02 DM does not),
    // and its gain margin the boundary of a gain.
    let pi = parse("(0.4*s+0.1)/s").unwrap();
    let g = parse_quasi("2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)").unwrap();
    let l = QuasiTf::from_tf(&pi).mul(&g);
    let m = quasi_margins(&l).unwrap();
    let dm = m.delay_margin_s.unwrap();
    let poles = |extra: f64, k: f64| {
        let d = QuasiTf::from_tf(&parse(&format!("{k}*exp(-{extra}*s)")).unwrap());
        let t = l.mul(&d).feedback(&QuasiTf::gain(1.0), false).unwrap();
        quasi_rhp_zeros(&t.den).unwrap()
    };
    assert_eq!(poles(0.98 * dm, 1.0), 0);
    assert!(poles(1.02 * dm, 1.0) > 0);
    let gm = m.gain_margin.unwrap();
    assert_eq!(poles(0.0, 0.98 * gm), 0);
    assert!(poles(0.0, 1.02 * gm) > 0);
}

#[test]
fn a_model_whose_delay_free_part_is_unstable() {
    // feedback(2 e^{-0.1 s}/(s - 1), 1): the characteristic s - 1 + 2 e^{-0.1 s} is stable
    // (k = 2 > a = 1 and tau = 0.1 < arccos(1/2)/sqrt(3) = 0.6046 s), although its
    // delay-free part s - 1 is not. The model decides stability (not the diagram's
    // decomposition), the diagram uses P = s + 1 (the loop without its delay), and the step
    // agrees with the unity loop of closed_loop_step within the two estimates, over a
    // horizon where an unstable P would have lost every digit (e^40).
    let q = parse_quasi("feedback(2/(s-1)*exp(-0.1*s), 1)").unwrap();
    let s = System::from_quasi(&q).unwrap();
    assert_eq!(s.rhp_poles().unwrap(), 0);
    let r = s.step(40.0, 0.02).unwrap();
    let want = closed_loop_step(
        &parse("2/(s-1)*exp(-0.1*s)").unwrap(),
        &parse("1").unwrap(),
        40.0,
        0.02,
    )
    .unwrap();
    let d =
        r.y.iter()
            .zip(&want.y)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(d <= r.error_estimate + want.error_estimate + 1e-12, "{d}");
    assert!((r.final_value - 2.0).abs() < 1e-12);
    // Past the delay boundary (tau = 0.7 s > 0.6046 s) the model is unstable: 2 poles.
    let q = parse_quasi("feedback(2/(s-1)*exp(-0.7*s), 1)").unwrap();
    assert_eq!(System::from_quasi(&q).unwrap().rhp_poles().unwrap(), 2);
}

#[test]
fn pi_tuning_of_a_plant_with_two_delayed_paths() {
    use canalid_design::closed_loop::loop_metrics;
    use canalid_design::margins::quasi_margins;
    use canalid_design::tune::tune_pi;
    // A Tf read as a quasi-rational plant tunes exactly as the Tf (the same diagram: one
    // block, one held error), and a plant with two delayed paths gets a PI whose loop has
    // the asked phase margin at the chosen crossover (quasi margins, an independent search)
    // and whose settling time `loop_metrics` reproduces.
    let g = parse("2.056/(1+5.041*s)*exp(-1.05*s)").unwrap();
    let wcs: Vec<f64> = (1..=20).map(|k| k as f64 * 0.05).collect();
    let a = tune_pi(&g, 60.0, 0.05, &wcs).unwrap();
    let b = tune_pi(&QuasiTf::from_tf(&g), 60.0, 0.05, &wcs).unwrap();
    assert_eq!(a.best.wc, b.best.wc);
    let (sa, sb) = (
        a.metrics.settling_time_s.unwrap(),
        b.metrics.settling_time_s.unwrap(),
    );
    assert!((sa - sb).abs() < 1e-9, "{sa} vs {sb}");
    let q = parse_quasi("2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)").unwrap();
    let wcs: Vec<f64> = (1..=30).map(|k| k as f64 * 0.01).collect();
    let t = tune_pi(&q, 60.0, 0.05, &wcs).unwrap();
    let c = t.best.tf();
    let m = quasi_margins(&QuasiTf::from_tf(&c).mul(&q)).unwrap();
    let pm_at_wc = m
        .gain_crossovers
        .iter()
        .find(|x| (x.0 - t.best.wc).abs() < 1e-6 * t.best.wc)
        .map(|x| x.1);
    assert!(
        pm_at_wc.is_some_and(|pm| (pm - 60.0).abs() < 1e-6),
        "{:?} at {}",
        m.gain_crossovers,
        t.best.wc
    );
    let (_, mm) = loop_metrics(&q, &c, t.horizon_s, t.horizon_s / 2000.0, 0.05).unwrap();
    let ts = mm.settling_time_s.unwrap();
    assert!(
        (ts - t.metrics.settling_time_s.unwrap()).abs() < 1e-9,
        "{ts}"
    );
}
