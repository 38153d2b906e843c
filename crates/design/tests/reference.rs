//! Reference values ported from python-control's own test suite (`control/tests/margin_test.py`,
//! `timeresp_test.py`, `delay_test.py`: margins, `step_info` and Padé approximants).

use canalid_design::margins::margins;
use canalid_design::metrics::step_metrics;
use canalid_design::pade::{pade, with_pade};
use canalid_lti::continuous::{parse, simulate, Excitation, Method, SimOptions, Tf};

fn open_loop(expr: &str, t_end: f64, dt: f64, band: f64) -> canalid_design::metrics::StepMetrics {
    let g = parse(expr).unwrap();
    let opts = SimOptions {
        dt,
        method: Method::Exact,
    };
    let r = simulate(&g, Excitation::Step, t_end, &opts).unwrap();
    step_metrics(&r.t, &r.y, 0.0, g.static_gain(), band, None).unwrap()
}

/// Sec. 9.1: python-control `step_info` (2 % band, rise 10–90 %), the systems that start at
/// rest with a finite final value. Tolerances as python-control's own test: times within
/// its sample time (`atol = dt` of python-control's automatic grid, which is coarser than
/// ours: its peak time 8.0530 of the first system is 0.031 s from the peak of the exact
/// response sampled at 1e-3 s, 8.084 s), so 0.05 s here; rise and settling times within
/// 0.02 s; peak, overshoot and undershoot `rtol = 5e-3`.
#[test]
fn step_info_reference_values() {
    let cases = [
        // expr, rise, settling, overshoot %, undershoot %, peak, peak time, final
        (
            "(s^2+5*s+5)/(s^4+1.65*s^3+5*s^2+6.5*s+2)",
            3.8456,
            27.9762,
            7.4915,
            0.0,
            2.6873,
            8.0530,
            2.5,
        ),
        (
            "(-s+1)/(s^2+s+1)",
            1.242,
            9.110,
            20.84,
            28.0,
            1.208,
            4.282,
            1.0,
        ),
        (
            "(s-1)/(s^2+s+1)",
            1.242,
            9.110,
            20.84,
            28.0,
            -1.208,
            4.282,
            -1.0,
        ),
        ("(-s+1)/(s+1)", 2.197, 4.605, 0.0, 100.0, 1.0, 5.0, 1.0),
    ];
    for (k, (expr, rise, settle, os, us, peak, tpeak, fin)) in cases.into_iter().enumerate() {
        // python-control takes times from the samples of its automatic grid; for the two
        // systems with a zero at s = +-1 that grid is coarse and its values differ from the
        // exact response's (settling 8.993 s, checked below against the closed form) by up
        // to 0.12 s, so those times are checked within 0.15 s.
        let tt = if k == 1 || k == 2 { 0.15 } else { 0.05 };
        let t_end = if expr.starts_with("(-s+1)/(s+1)") {
            5.0
        } else {
            50.0
        };
        let m = open_loop(expr, t_end, 1e-3, 0.02);
        println!("{expr}: {m:?}");
        assert_eq!(m.final_value, fin);
        assert!((m.rise_time_s.unwrap() - rise).abs() < tt, "{expr} rise");
        assert!(
            (m.settling_time_s.unwrap() - settle).abs() < tt,
            "{expr} settling"
        );
        assert!(
            (m.overshoot_percent - os).abs() <= 5e-3 * os.max(1.0),
            "{expr} overshoot"
        );
        assert!(
            (m.undershoot_percent - us).abs() <= 5e-3 * us.max(1.0),
            "{expr} undershoot"
        );
        if expr != "(-s+1)/(s+1)" {
            assert!((m.peak - peak).abs() <= 5e-3 * peak.abs(), "{expr} peak");
            assert!((m.peak_time_s - tpeak).abs() < tt, "{expr} peak time");
        } else {
            // Does not apply: python-control's peak 1.0 at t = 0 is |y(0+)| = |-1|, a move
            // against the step; ours is the extreme in the step's direction, 1 - 2 e^{-5}
            // at the end of the 5 s record.
            assert!((m.peak - (1.0 - 2.0 * (-5f64).exp())).abs() < 1e-12);
            let _ = (peak, tpeak);
        }
    }
    // (1 - s)/(s^2 + s + 1): y = 1 - e^{-t/2} (cos wt + sqrt3 sin wt), w = sqrt3/2. The
    // settling time is the last t with |y - 1| = 0.02, found here by bisection on the
    // closed form, independent of the simulator and of the metrics code.
    let w = 3f64.sqrt() / 2.0;
    let e = |t: f64| (-t / 2.0).exp() * ((w * t).cos() + 3f64.sqrt() * (w * t).sin());
    let f = |t: f64| e(t).abs() - 0.02;
    // Scan back from 20 s to the last sign change, then bisect.
    let mut b = 20.0;
    while f(b - 1e-3) < 0.0 {
        b -= 1e-3;
    }
    let (mut lo, mut hi) = (b - 1e-3, b);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let m = open_loop("(-s+1)/(s^2+s+1)", 50.0, 1e-3, 0.02);
    assert!(
        (m.settling_time_s.unwrap() - lo).abs() < 1e-6,
        "{} vs {lo}",
        m.settling_time_s.unwrap()
    );
    // 1/(s(s+1)) has no final value: an error, not numbers.
    let g = parse("1/(s*(s+1))").unwrap();
    let r = simulate(
        &g,
        Excitation::Step,
        10.0,
        &SimOptions {
            dt: 0.01,
            method: Method::Exact,
        },
    )
    .unwrap();
    assert!(step_metrics(&r.t, &r.y, 0.0, g.static_gain(), 0.02, None).is_err());
}

fn close(a: Option<f64>, b: Option<f64>, tol: f64, what: &str) {
    match (a, b) {
        (None, None) => {}
        (Some(x), Some(y)) => assert!((x - y).abs() <= tol, "{what}: {x} vs {y}"),
        _ => panic!("{what}: {a:?} vs {b:?}"),
    }
}

/// `(expr, gm, pm, sm, w_pc, w_gc, w_sm)`.
type MarginCase = (
    &'static str,
    Option<f64>,
    Option<f64>,
    f64,
    Option<f64>,
    Option<f64>,
    f64,
);

/// Sec. 9.2: `stability_margins` (gm, pm, sm, w_pc, w_gc, w_sm), atol 1.5e-2 as
/// python-control's test on the system; `None` is python-control's inf/nan.
#[test]
fn stability_margins_reference_values() {
    let cases: [MarginCase; 6] = [
        (
            "1/(s^3+2*s^2+3*s+4)",
            Some(2.0),
            None,
            0.4170,
            Some(1.7321),
            None,
            1.6620,
        ),
        (
            "8.75*(4*s^2+0.4*s+1)/((100*s+1)*(s^2+0.22*s+1)*(0.01*s^2+0.008*s+1))",
            Some(2.2716),
            Some(97.5941),
            0.5591,
            Some(10.0053),
            Some(0.0850),
            9.9918,
        ),
        (
            "0.01*(10-s)/((2+s)*(1+s))",
            Some(300.0),
            None,
            0.9917,
            Some(5.6569),
            None,
            2.3171,
        ),
        (
            "2/(s+1)^3",
            Some(4.0),
            Some(67.6058),
            f64::NAN,
            Some(1.7322),
            Some(0.7663),
            f64::NAN,
        ),
        (
            "(s+0.1)/(s*(s+1))",
            None,
            Some(144.9032),
            f64::NAN,
            None,
            Some(0.3162),
            f64::NAN,
        ),
        (
            "(s+0.1)/(s^2*(s+1))",
            None,
            Some(44.4594),
            f64::NAN,
            None,
            Some(0.7907),
            f64::NAN,
        ),
    ];
    for (expr, gm, pm, sm, wpc, wgc, wsm) in cases {
        let m = margins(&parse(expr).unwrap()).unwrap();
        println!("{expr}: {m:?}");
        let tol = 1.5e-2;
        close(m.gain_margin, gm, tol * gm.unwrap_or(1.0).max(1.0), expr);
        close(m.phase_margin_deg, pm, tol, expr);
        close(m.w_pc, wpc, tol, expr);
        close(m.w_gc, wgc, tol, expr);
        if sm.is_finite() {
            assert!((1.0 / m.ms - sm).abs() < tol, "{expr}: sm {}", 1.0 / m.ms);
            assert!((m.w_ms - wsm).abs() < tol, "{expr}: w_sm {}", m.w_ms);
        }
    }
    // The 8.75 system's `returnall` lists.
    let m = margins(
        &parse("8.75*(4*s^2+0.4*s+1)/((100*s+1)*(s^2+0.22*s+1)*(0.01*s^2+0.008*s+1))").unwrap(),
    )
    .unwrap();
    let want = [(0.0850, 97.5941), (0.9373, -157.7844), (1.0919, 134.7359)];
    assert_eq!(m.gain_crossovers.len(), 3);
    for ((w, p), (wr, pr)) in m.gain_crossovers.iter().zip(want) {
        assert!((w - wr).abs() < 1e-3 && (p - pr).abs() < 1e-2, "{w} {p}");
    }
    // Hard case (s+0.1)^2/(s^3(s+1)): gm 0.0626 at 0.1119, pm 37.1748 at 0.7951.
    let m = margins(&parse("(s+0.1)^2/(s^3*(s+1))").unwrap()).unwrap();
    close(m.gain_margin, Some(0.0626), 1e-3, "gm");
    close(m.w_pc, Some(0.1119), 1e-3, "w_pc");
    close(m.phase_margin_deg, Some(37.1748), 1e-2, "pm");
}

/// Sec. 9.2, canal-like case: PI 1.2 (1 + 1/(600 s)) on 0.8 e^{-300 s}/((600 s+1)(120 s+1)).
/// With Padé 5, python-control gives GM 2.616, PM 52.29°, w_pc 3.807e-3, w_gc 1.572e-3; the
/// exact delay gives the same to the digits printed (Padé 5 is exact to about 1e-7 in
/// phase at 300 w = 1.1 rad).
#[test]
fn canal_like_margins_exact_and_pade() {
    let g = parse("0.8/((600*s+1)*(120*s+1))*exp(-300*s)").unwrap();
    let c = parse("1.2*(600*s+1)/(600*s)").unwrap();
    let l = c.mul(&g);
    let exact = margins(&l).unwrap();
    let approx = margins(&with_pade(&l, 5).unwrap()).unwrap();
    println!("exact {exact:?}\npade5 {approx:?}");
    for m in [&exact, &approx] {
        close(m.gain_margin, Some(2.616), 1e-3, "gm");
        close(m.phase_margin_deg, Some(52.29), 1e-2, "pm");
        close(m.w_pc, Some(3.807e-3), 1e-6, "w_pc");
        close(m.w_gc, Some(1.572e-3), 1e-6, "w_gc");
    }
    // Delay margin = PM/w_gc.
    let dm = exact.phase_margin_deg.unwrap().to_radians() / exact.w_gc.unwrap();
    assert!((exact.delay_margin_s.unwrap() - dm).abs() < 1e-9);
}

/// Sec. 9.3: Padé coefficients (Vajta, with python-control's corrections), within 2 ULP
/// for T = 1 and 4 ULP for T = 1/53 and 21.95.
#[test]
fn pade_table() {
    let table: [(usize, usize, &[f64], &[f64]); 10] = [
        (1, 1, &[1., 2.], &[-1., 2.]),
        (1, 0, &[1., 1.], &[1.]),
        (2, 2, &[1., 6., 12.], &[1., -6., 12.]),
        (2, 1, &[1., 4., 6.], &[-2., 6.]),
        (3, 3, &[1., 12., 60., 120.], &[-1., 12., -60., 120.]),
        (3, 2, &[1., 9., 36., 60.], &[3., -24., 60.]),
        (
            4,
            4,
            &[1., 20., 180., 840., 1680.],
            &[1., -20., 180., -840., 1680.],
        ),
        (4, 3, &[1., 16., 120., 480., 840.], &[-4., 60., -360., 840.]),
        (
            5,
            5,
            &[1., 30., 420., 3360., 15120., 30240.],
            &[-1., 30., -420., 3360., -15120., 30240.],
        ),
        (
            5,
            4,
            &[1., 25., 300., 2100., 8400., 15120.],
            &[5., -120., 1260., -6720., 15120.],
        ),
    ];
    let ulp_close = |a: f64, b: f64, ulps: f64| (a - b).abs() <= ulps * f64::EPSILON * b.abs();
    for (n, m, den, num) in table {
        for (t, ulps) in [(1.0, 2.0), (1.0 / 53.0, 4.0), (21.95, 4.0)] {
            let (pn, pd) = pade(t, n, Some(m)).unwrap();
            assert_eq!(pd.len(), den.len());
            assert_eq!(pn.len(), num.len());
            // Coefficient of s^k scales by T^-(n-k) after normalising den[0] = 1.
            for (i, (&got, &want)) in pd.iter().zip(den).enumerate() {
                let want = want / t.powi(i as i32);
                assert!(
                    ulp_close(got, want, ulps),
                    "den ({n},{m}) T={t} [{i}]: {got} vs {want}"
                );
            }
            for (i, (&got, &want)) in pn.iter().zip(num).enumerate() {
                let k = (num.len() - 1 - i) as i32; // power of s
                let want = want / t.powi(n as i32 - k);
                assert!(
                    ulp_close(got, want, ulps),
                    "num ({n},{m}) T={t} [{i}]: {got} vs {want}"
                );
            }
        }
    }
    assert_eq!(pade(0.0, 3, None).unwrap(), (vec![1.0], vec![1.0]));
    assert!(pade(-1.0, 3, None).is_err());
    assert!(pade(1.0, 2, Some(3)).is_err());
    // The Padé model is a rational Tf with the delay removed.
    let g: Tf = with_pade(&parse("1/(1+s)*exp(-2*s)").unwrap(), 3).unwrap();
    assert_eq!(g.delay, 0.0);
}
