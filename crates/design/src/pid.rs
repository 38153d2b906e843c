//! PID with a first-order derivative filter by the phase-margin condition at the crossover,
//! swept over the crossover for the least settling time (as [`crate::tune::tune_pi`]).
//!
//! The controller is the parallel form with a filtered derivative,
//!
//! ```text
//! C(s) = Kp + Ki/s + Kd s/(Tf s + 1),   Ti = Kp/Ki,  Td = Kd/Kp,  Tf = Td/N,
//! ```
//!
//! with the ratio `Ti = r Td` fixed (`r = 4`, the ratio of the Ziegler-Nichols rules,
//! Åström and Hägglund, *PID Controllers: Theory, Design, and Tuning*, 2nd ed., ISA 1995,
//! sec. 4.3; `N = 10` the usual filter, sec. 3.3). With `x = w_c Td`, the controller at the
//! crossover is `Kp S(x)`, `S(x) = 1 - j/(r x) + j x/(1 + j x/N)`: the phase-margin
//! condition `C(j w_c) G(j w_c) = e^{j(-pi + PM)}` asks `arg S(x) = arg(e^{j(-pi + PM)} /
//! G(j w_c))`, solved for the least `x > 0` (the least derivative action; `arg S` rises from
//! `-90°` at `x = 0` to its largest lead, then falls to 0), then `Kp = 1/|G(j w_c) S(x)|`.
//! A crossover whose required phase is outside `(-90°, max arg S]` has no such PID
//! (infeasible). Each feasible PID's loop is checked by the Nyquist count and its unit step
//! simulated with the exact delay; the best points are simulated again accurately.

use crate::closed_loop::{loop_metrics, LoopPlant};
use crate::metrics::StepMetrics;
use crate::tune::{horizon, PointStatus, REFINED};
use crate::DesignError;
use canalid_lti::continuous::Tf;
use num_complex::Complex64;
use serde::Serialize;

/// The shape of the PID: `Ti = ti_over_td Td`, `Tf = Td/filter_n`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PidShape {
    /// `Ti/Td` (> 0; 4 by default).
    pub ti_over_td: f64,
    /// `N = Td/Tf` (> 0; 10 by default).
    pub filter_n: f64,
}

impl Default for PidShape {
    /// `Ti = 4 Td`, `N = 10`.
    fn default() -> Self {
        PidShape {
            ti_over_td: 4.0,
            filter_n: 10.0,
        }
    }
}

/// A PID with a filtered derivative, `Kp + Ki/s + Kd s/(Tf s + 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Pid {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, 1/s.
    pub ki: f64,
    /// Derivative gain, s.
    pub kd: f64,
    /// Time constant of the derivative filter, s.
    pub tf_s: f64,
    /// The crossover it was designed for, rad/s.
    pub wc: f64,
}

impl Pid {
    /// `[(Kp Tf + Kd) s^2 + (Kp + Ki Tf) s + Ki] / [Tf s^2 + s]`.
    ///
    /// Errors: [`DesignError::InvalidArgument`] when a gain is not finite or `Tf <= 0`.
    pub fn tf(&self) -> Result<Tf, DesignError> {
        for (name, value) in [("kp", self.kp), ("ki", self.ki), ("kd", self.kd)] {
            if !value.is_finite() {
                return Err(DesignError::InvalidArgument {
                    name,
                    value,
                    reason: "a PID gain must be a finite number".into(),
                });
            }
        }
        if !(self.tf_s.is_finite() && self.tf_s > 0.0) {
            return Err(DesignError::InvalidArgument {
                name: "filter time constant",
                value: self.tf_s,
                reason: "a positive number of seconds".into(),
            });
        }
        let (kp, ki, kd, tf) = (self.kp, self.ki, self.kd, self.tf_s);
        Ok(Tf::from_pairs(
            &[(ki, 0.0), (kp + ki * tf, 1.0), (kp * tf + kd, 2.0)],
            &[(1.0, 1.0), (tf, 2.0)],
            0.0,
        )?)
    }
}

/// `S(x) = 1 - j/(r x) + j x/(1 + j x/N)` (module docs).
fn shape_at(x: f64, s: &PidShape) -> Complex64 {
    let j = Complex64::new(0.0, 1.0);
    Complex64::new(1.0, -1.0 / (s.ti_over_td * x)) + j * x / (Complex64::new(1.0, x / s.filter_n))
}

/// The PID of shape `shape` that gives the phase margin `phase_margin_deg` at the gain
/// crossover `wc` (module docs).
///
/// Errors: [`DesignError::InvalidArgument`] for a bad `wc`, margin or shape, or a plant
/// response of zero or not finite at `wc`; [`DesignError::InfeasiblePi`] (Kp, Ki NaN) when
/// no PID of the shape gives the margin there.
pub fn pid_at_crossover<P: LoopPlant + ?Sized>(
    g: &P,
    wc: f64,
    phase_margin_deg: f64,
    shape: &PidShape,
) -> Result<Pid, DesignError> {
    if !(wc.is_finite() && wc > 0.0) {
        return Err(DesignError::InvalidArgument {
            name: "wc",
            value: wc,
            reason: "the crossover frequency must be a positive number of rad/s".into(),
        });
    }
    if !(phase_margin_deg.is_finite() && phase_margin_deg > 0.0 && phase_margin_deg < 180.0) {
        return Err(DesignError::InvalidArgument {
            name: "phase margin",
            value: phase_margin_deg,
            reason: "between 0 and 180 degrees".into(),
        });
    }
    for (name, value) in [("Ti/Td", shape.ti_over_td), ("N", shape.filter_n)] {
        if !(value.is_finite() && value > 0.0 && value <= 1e6) {
            return Err(DesignError::InvalidArgument {
                name,
                value,
                reason: "a positive ratio of at most 1e6".into(),
            });
        }
    }
    let gj = g.eval_jw(wc);
    if gj.norm() == 0.0 || !gj.norm().is_finite() {
        return Err(DesignError::InvalidArgument {
            name: "wc",
            value: wc,
            reason: format!("the plant's response there is {gj}"),
        });
    }
    let target = Complex64::from_polar(1.0, -std::f64::consts::PI + phase_margin_deg.to_radians());
    let need = (target / gj).arg();
    let infeasible = DesignError::InfeasiblePi {
        wc,
        phase_margin_deg,
        kp: f64::NAN,
        ki: f64::NAN,
    };
    // arg S rises from -90° (x -> 0) to its largest lead: the first grid point where it
    // passes `need` brackets the least root (400 points per decade from 1e-8 to 1e8, the
    // bracket then bisected to the last bit).
    let h = |x: f64| shape_at(x, shape).arg() - need;
    let ratio = 10f64.powf(1.0 / 400.0);
    let mut lo = 1e-8;
    if h(lo) >= 0.0 {
        return Err(infeasible);
    }
    let mut hi = lo * ratio;
    while h(hi) < 0.0 {
        lo = hi;
        hi *= ratio;
        if hi > 1e8 {
            return Err(infeasible);
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if h(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let x = hi;
    let kp = 1.0 / (gj.norm() * shape_at(x, shape).norm());
    let td = x / wc;
    let ti = shape.ti_over_td * td;
    let pid = Pid {
        kp,
        ki: kp / ti,
        kd: kp * td,
        tf_s: td / shape.filter_n,
        wc,
    };
    if !(pid.kp.is_finite() && pid.ki.is_finite() && pid.kd.is_finite() && pid.kp > 0.0) {
        return Err(DesignError::InvalidArgument {
            name: "wc",
            value: wc,
            reason: format!(
                "the plant's gain there, {:.3e}, needs a PID gain beyond the largest number; rescale the plant's units",
                gj.norm()
            ),
        });
    }
    Ok(pid)
}

/// One point of the PID sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PidSweepPoint {
    /// Crossover, rad/s.
    pub wc: f64,
    /// The PID (`None` when infeasible).
    pub pid: Option<Pid>,
    /// Outcome.
    pub status: PointStatus,
    /// Settling time for the band, s, when settled.
    pub settling_time_s: Option<f64>,
    /// Peak of the unit step, when simulated and stable.
    pub peak: Option<f64>,
    /// True when the values come from the accurate re-simulation (the best points).
    pub refined: bool,
}

/// The result of [`tune_pid`].
#[derive(Clone, Debug, Serialize)]
pub struct PidTuning {
    /// The optimum on the grid.
    pub best: Pid,
    /// The shape of every PID of the sweep.
    pub shape: PidShape,
    /// Its metrics, re-simulated with the step-halving check.
    pub metrics: StepMetrics,
    /// The step-halving error estimate of the optimum's response.
    pub error_estimate: f64,
    /// Every grid point.
    pub sweep: Vec<PidSweepPoint>,
    /// Horizon of the optimum's accurate simulation, s (step `horizon_s/2000`).
    pub horizon_s: f64,
}

/// The stability and settling of one PID's loop, the horizon doubled up to 3 times.
fn evaluate<P: LoopPlant + ?Sized>(
    g: &P,
    c: &Tf,
    wc: f64,
    band: f64,
) -> (PointStatus, Option<StepMetrics>) {
    if g.loop_stable(c).is_err() {
        return (PointStatus::Unstable, None);
    }
    crate::tune::settle_checked(g, c, wc, band)
}

/// The sweep of `wcs` (rad/s) with the phase margin `phase_margin_deg`, the PID shape and
/// the settling `band`, and its optimum (least settling time).
///
/// Errors: as [`crate::tune::tune_pi`] (no crossover, a bad band, no point that settles).
pub fn tune_pid<P: LoopPlant + ?Sized>(
    g: &P,
    phase_margin_deg: f64,
    band: f64,
    wcs: &[f64],
    shape: &PidShape,
) -> Result<PidTuning, DesignError> {
    crate::tune::check_sweep(wcs, band)?;
    let mut sweep = Vec::with_capacity(wcs.len());
    for &wc in wcs {
        let pid = match pid_at_crossover(g, wc, phase_margin_deg, shape) {
            Ok(p) => p,
            Err(DesignError::InfeasiblePi { .. }) => {
                sweep.push(PidSweepPoint {
                    wc,
                    pid: None,
                    status: PointStatus::Infeasible,
                    settling_time_s: None,
                    peak: None,
                    refined: false,
                });
                continue;
            }
            Err(e) => return Err(e),
        };
        let (status, m) = evaluate(g, &pid.tf()?, wc, band);
        sweep.push(PidSweepPoint {
            wc,
            pid: Some(pid),
            status,
            settling_time_s: m.as_ref().and_then(|m| m.settling_time_s),
            peak: m.map(|m| m.peak),
            refined: false,
        });
    }
    let mut order: Vec<usize> = (0..sweep.len())
        .filter(|&i| sweep[i].settling_time_s.is_some())
        .collect();
    if order.is_empty() {
        return Err(DesignError::InvalidArgument {
            name: "wc grid",
            value: wcs.len() as f64,
            reason: "no crossover of the grid gives a stable loop that settles".into(),
        });
    }
    order.sort_by(|&a, &b| {
        sweep[a]
            .settling_time_s
            .partial_cmp(&sweep[b].settling_time_s)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut chosen: Option<(f64, usize, StepMetrics, f64, f64)> = None;
    for &i in order.iter().take(REFINED) {
        let Some(pid) = sweep[i].pid else { continue };
        let t_end = horizon(g, pid.wc).max(3.0 * sweep[i].settling_time_s.unwrap_or(0.0));
        let (r, m) = loop_metrics(g, &pid.tf()?, t_end, t_end / 2000.0, band)?;
        let Some(ts) = m.settling_time_s else {
            continue;
        };
        sweep[i].settling_time_s = Some(ts);
        sweep[i].peak = Some(m.peak);
        sweep[i].refined = true;
        if chosen.as_ref().is_none_or(|c| ts < c.0) {
            chosen = Some((ts, i, m, r.error_estimate, t_end));
        }
    }
    let (_, i, metrics, error_estimate, horizon_s) =
        chosen.ok_or(DesignError::InvalidArgument {
            name: "wc grid",
            value: wcs.len() as f64,
            reason: "no crossover of the grid settles when simulated accurately".into(),
        })?;
    Ok(PidTuning {
        best: sweep[i].pid.expect("a settled point has a PID"),
        shape: *shape,
        metrics,
        error_estimate,
        sweep,
        horizon_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Paper 001's eq. (17) plant, `2.056 e^(-1.05 s)/(1 + 5.041 s)`.
    fn plant() -> Tf {
        Tf::from_pairs(&[(2.056, 0.0)], &[(1.0, 0.0), (5.041, 1.0)], 1.05).unwrap()
    }

    /// `G(jw)` and `C(jw)` written out in complex arithmetic, independently of `Tf`.
    fn loop_at(p: &Pid, w: f64) -> Complex64 {
        let s = Complex64::new(0.0, w);
        let g = 2.056 * (-1.05 * s).exp() / (1.0 + 5.041 * s);
        let c = p.kp + p.ki / s + p.kd * s / (p.tf_s * s + 1.0);
        c * g
    }

    #[test]
    fn the_pid_meets_the_condition_at_the_crossover() {
        let shape = PidShape::default();
        for (wc, pm) in [(0.3, 60.0), (0.8, 45.0), (1.2, 30.0)] {
            let p = pid_at_crossover(&plant(), wc, pm, &shape).unwrap();
            let l = loop_at(&p, wc);
            // The bisection ends at the last bit of x: |L| = 1 and the phase to 1e-9.
            assert!((l.norm() - 1.0).abs() < 1e-9, "wc {wc}: |L| = {}", l.norm());
            let phase = l.arg().to_degrees();
            assert!((phase - (-180.0 + pm)).abs() < 1e-7, "wc {wc}: {phase}");
            // The shape: Ti = 4 Td, Tf = Td/10.
            let (ti, td) = (p.kp / p.ki, p.kd / p.kp);
            assert!((ti / td - 4.0).abs() < 1e-12 && (td / p.tf_s - 10.0).abs() < 1e-9);
            // The transfer function is the same controller.
            let c = p.tf().unwrap();
            let s = Complex64::new(0.0, wc);
            let direct = p.kp + p.ki / s + p.kd * s / (p.tf_s * s + 1.0);
            assert!((c.eval_jw(wc) - direct).norm() < 1e-12 * direct.norm());
        }
        // A lead beyond what the filtered derivative gives: PM 170° at a crossover where
        // the plant lags by more than 90°.
        assert!(matches!(
            pid_at_crossover(&plant(), 2.0, 170.0, &shape),
            Err(DesignError::InfeasiblePi { .. })
        ));
    }

    #[test]
    fn the_tuned_pid_has_the_margin_at_a_higher_crossover_than_the_pi() {
        let g = plant();
        let wcs: Vec<f64> = (1..=60).map(|k| 0.02 * k as f64).collect();
        let t = tune_pid(&g, 60.0, 0.05, &wcs, &PidShape::default()).unwrap();
        // The margins routine (a frequency scan of the loop, not the closed form) finds the
        // phase margin asked for at the optimum: 0.05° covers its grid interpolation.
        let l = t.best.tf().unwrap().mul(&g);
        let m = crate::margins::margins(&l).unwrap();
        let pm = m.phase_margin_deg.unwrap();
        assert!((pm - 60.0).abs() < 0.05, "PM {pm}");
        assert!((m.w_gc.unwrap() - t.best.wc).abs() < 1e-3 * t.best.wc);
        assert!(t.metrics.settling_time_s.is_some());
        // The derivative's lead allows a higher crossover at the same margin than paper
        // 001's PI on the same grid (the settling times are not compared: the least one of
        // each sits at a jump of the band crossing and does not order the two).
        let pi = crate::tune::tune_pi(&g, 60.0, 0.05, &wcs).unwrap();
        assert!(t.best.wc > pi.best.wc, "{} vs {}", t.best.wc, pi.best.wc);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let g = plant();
        let bad = PidShape {
            ti_over_td: 0.0,
            filter_n: 10.0,
        };
        assert!(matches!(
            pid_at_crossover(&g, 0.5, 60.0, &bad),
            Err(DesignError::InvalidArgument { name: "Ti/Td", .. })
        ));
        assert!(pid_at_crossover(&g, -1.0, 60.0, &PidShape::default()).is_err());
        assert!(tune_pid(&g, 60.0, 0.05, &[], &PidShape::default()).is_err());
    }
}
