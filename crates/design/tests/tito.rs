//! The TITO model with the pump loop closed, against an exact oracle and the paper's models.

use canalid_design::tito::{paper_pid, pump_loop_step};
use canalid_lti::continuous::{builtin, parse, Tf, Tito};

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

/// Exact y1 when G11 = G12 = k e^{-tau s}/(1 + T s), R = 1: the unity-feedback step.
fn y1_exact(k: f64, tc: f64, tau: f64, t: f64) -> f64 {
    let mut y = 0.0;
    let mut n = 1u32;
    while (n as f64) * tau < t {
        let sign = if n % 2 == 1 { 1.0 } else { -1.0 };
        y += sign * k.powi(n as i32) * gamma_p(n, (t - n as f64 * tau) / tc);
        n += 1;
    }
    y
}

#[test]
fn pump_loop_against_the_method_of_steps() {
    // G11 = G12 = G21 = 0.8 e^{-1.3 s}/(1 + 2 s), G22 = 0, R = 1:
    // y1 = L/(1+L) step, y2 = -G21 R y1 = -(S_L - y1) with S_L the step of L.
    let g = parse("0.8/(1+2*s)*exp(-1.3*s)").unwrap();
    let zero = Tf::from_pairs(&[], &[(1.0, 0.0)], 0.0).unwrap();
    let m = Tito {
        name: "test".into(),
        g: [[g.clone(), g.clone()], [g.clone(), zero]],
        inputs: ["u1".into(), "u2".into()],
        outputs: ["y1".into(), "y2".into()],
        params: [[None, None], [None, None]],
    };
    let r = pump_loop_step(&m, &parse("1").unwrap(), 20.0, 0.01).unwrap();
    let mut e1: f64 = 0.0;
    let mut e2: f64 = 0.0;
    for (k, &t) in r.t.iter().enumerate() {
        let y1 = y1_exact(0.8, 2.0, 1.3, t);
        let sl = if t > 1.3 {
            0.8 * (1.0 - (-(t - 1.3) / 2.0).exp())
        } else {
            0.0
        };
        e1 = e1.max((r.y1[k] - y1).abs());
        e2 = e2.max((r.y2[k] + (sl - y1)).abs());
        assert!((r.u1[k] + r.y1[k]).abs() < 1e-12);
    }
    println!(
        "pump loop oracle: y1 error {e1:.2e}, y2 error {e2:.2e}, estimate {:.2e}",
        r.error_estimate
    );
    assert!(e1 < 1e-6 && e2 < 1e-6, "{e1} {e2}");
    assert!(e1.max(e2) <= r.error_estimate);
}

#[test]
fn paper_models_converge_to_their_final_values() {
    for name in ["paper001-table1", "paper001-table2"] {
        let m = builtin(name).unwrap();
        let r = pump_loop_step(&m, &paper_pid(), 200.0, 0.05).unwrap();
        let n = r.t.len() - 1;
        println!(
            "{name}: y2(200) = {:.6} (final {:.6}), y1 peak {:.5}, estimate {:.1e}",
            r.y2[n],
            r.final_y2,
            r.y1.iter().fold(0.0f64, |a, b| a.max(b.abs())),
            r.error_estimate
        );
        assert!(r.error_estimate < 1e-4, "{}", r.error_estimate);
        // The fractional tails are slow: within 1 % of the analytic final value at 200 s.
        assert!(
            (r.y2[n] - r.final_y2).abs() < 0.01 * r.final_y2.abs(),
            "{name}"
        );
        assert!(r.y1[n].abs() < 0.01);
        if name == "paper001-table1" {
            // Eq. (10) as printed, (G22 + (G11 G22 - G21 G22) R)/(1 + G11 R), would end at
            // G22(0) - G21(0) G22(0)/G11(0) = 0.2896; the simulation of the loop itself (no
            // formula) ends at the corrected form's 0.64995.
            let printed = 0.5 - 0.8653 * 0.5 / 2.056;
            assert!((r.y2[n] - printed).abs() > 0.3);
            assert!((r.y2[n] - (0.5 + 0.3563 * 0.8653 / 2.056)).abs() < 1e-4);
        }
    }
}

/// The frequency formula (eq. 12 corrected) against the Fourier transform of the simulated
/// step: `H(jw) = y_f + j w int (y - y_f) e^{-j w t} dt` (two code paths sharing only the
/// model).
#[test]
fn pump_loop_freq_matches_the_simulated_step() {
    use canalid_design::tito::pump_loop_freq;
    use num_complex::Complex64;
    let m = builtin("paper001-table1").unwrap();
    let r = pump_loop_step(&m, &paper_pid(), 300.0, 0.02).unwrap();
    let ws = [0.05, 0.2, 0.5, 1.0];
    let (mag, ph) = pump_loop_freq(&m, &paper_pid(), &ws).unwrap();
    for (i, &w) in ws.iter().enumerate() {
        let mut acc = Complex64::new(0.0, 0.0);
        for k in 1..r.t.len() {
            let f = |j: usize| (r.y2[j] - r.final_y2) * Complex64::from_polar(1.0, -w * r.t[j]);
            acc += 0.5 * r.dt * (f(k - 1) + f(k));
        }
        let h = Complex64::new(r.final_y2, 0.0) + Complex64::new(0.0, w) * acc;
        let want = Complex64::from_polar(mag[i], ph[i].to_radians());
        println!("w = {w}: from the step {h:.5}, formula {want:.5}");
        assert!((h - want).norm() < 1e-4, "w = {w}: {h} vs {want}");
    }
}
