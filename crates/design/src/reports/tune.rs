//! The reports of controller tuning: the PI for the least settling time (and its refinement),
//! the PI for the least IAE of an input disturbance, the filtered PID, and the sampled PI of
//! a discrete plant with its limited step.

use super::{MarginsSummary, StepMetricsSummary, SCHEMA_VERSION};
use crate::digital::{
    digital_step, DigitalTuning, DiscretePlant, Discretization, Limits, ANTI_WINDUP,
};
use crate::margins::{margins, quasi_margins};
use crate::metrics::step_metrics;
use crate::pid::{PidShape, PidSweepPoint, PidTuning};
use crate::tune::{
    DisturbancePoint, DisturbanceTuning, Jump, Pi, RefinePoint, Refinement, SweepPoint, Tuning,
};
use crate::DesignError;
use canalid_lti::continuous::{QuasiTf, Tf};
use serde::Serialize;

/// A plant tuned for: one `N/D e^{-tau s}`, or an interconnection of delayed blocks.
#[derive(Clone, Copy, Debug)]
pub enum PlantRef<'a> {
    /// One transfer function with one delay.
    Tf(&'a Tf),
    /// A ratio of quasi-polynomials (several delayed paths).
    Quasi(&'a QuasiTf),
}

impl PlantRef<'_> {
    /// The margins of the loop of `pi` on this plant, when they exist.
    pub fn pi_margins(&self, pi: &Pi) -> Option<MarginsSummary> {
        let m = match self {
            PlantRef::Tf(g) => margins(&pi.tf().mul(g)).ok(),
            PlantRef::Quasi(q) => quasi_margins(&QuasiTf::from_tf(&pi.tf()).mul(q)).ok(),
        };
        m.as_ref().map(MarginsSummary::from)
    }
}

/// The grid optimum of a PI tuning, when the refined one is the answer.
#[derive(Clone, Debug, Serialize)]
pub struct PiGridOptimum {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// Its crossover (rad/s).
    pub wc: f64,
    /// Settling time (s).
    pub settling_time_s: Option<f64>,
    /// Peak.
    pub peak: f64,
    /// Overshoot (percent).
    pub overshoot_percent: f64,
    /// `max |u|`.
    pub control_peak: Option<f64>,
    /// The step-halving error estimate of `y`.
    pub error_estimate: f64,
    /// The controller as an expression.
    pub controller: String,
}

/// How a PI's grid optimum was refined.
#[derive(Clone, Debug, Serialize)]
pub struct PiRefinementReport {
    /// The method.
    pub method: &'static str,
    /// The `w_c` interval searched (rad/s).
    pub interval: [f64; 2],
    /// Points evaluated.
    pub evaluations: usize,
    /// The tolerance on `w_c` reached (rad/s).
    pub wc_tolerance: f64,
    /// The relative tolerance asked for.
    pub relative_tolerance: Option<f64>,
    /// Whether it beat the grid optimum.
    pub improved: bool,
    /// The horizon of the simulations (s).
    pub horizon_s: f64,
    /// Their finest step (s): the horizon's step `horizon/2000` halved.
    pub dt_s: f64,
    /// The jump of the settling time met, if any.
    pub jump: Option<Jump>,
    /// Every point evaluated.
    pub points: Vec<RefinePoint>,
}

/// A PI tuned for the least settling time of the set-point step (refined with a
/// refinement); the answer at the top.
#[derive(Clone, Debug, Serialize)]
pub struct TunePiReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// The crossover designed for (rad/s).
    pub wc: f64,
    /// Settling time (s).
    pub settling_time_s: Option<f64>,
    /// Peak.
    pub peak: f64,
    /// Overshoot (percent).
    pub overshoot_percent: f64,
    /// `max |u|`.
    pub control_peak: Option<f64>,
    /// The step-halving error estimate of `y`.
    pub error_estimate: f64,
    /// The phase margin designed for (degrees).
    pub phase_margin_deg: f64,
    /// The settling band.
    pub band: f64,
    /// The controller as an expression.
    pub controller: String,
    /// The margins of the loop.
    pub margins: Option<MarginsSummary>,
    /// The sweep of `w_c`.
    pub sweep: Vec<SweepPoint>,
    /// The grid optimum, with a refinement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid_optimum: Option<PiGridOptimum>,
    /// The refinement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refinement: Option<PiRefinementReport>,
}

/// The report of the tuning `t` on `plant` for `phase_margin_deg` in the `band`, refined to
/// `refined` at the relative tolerance given with it; the answer is the refined optimum
/// when there is one.
pub fn tune_pi_report(
    plant: PlantRef<'_>,
    phase_margin_deg: f64,
    band: f64,
    t: &Tuning,
    refined: Option<(&Refinement, f64)>,
) -> TunePiReport {
    let (best, metrics, error_estimate) = match refined {
        Some((r, _)) => (r.best, &r.metrics, r.error_estimate),
        None => (t.best, &t.metrics, t.error_estimate),
    };
    TunePiReport {
        schema_version: SCHEMA_VERSION,
        kp: best.kp,
        ki: best.ki,
        wc: best.wc,
        settling_time_s: metrics.settling_time_s,
        peak: metrics.peak,
        overshoot_percent: metrics.overshoot_percent,
        control_peak: metrics.control_peak,
        error_estimate,
        phase_margin_deg,
        band,
        controller: best.tf().to_expression(),
        margins: plant.pi_margins(&best),
        sweep: t.sweep.clone(),
        grid_optimum: refined.map(|_| PiGridOptimum {
            kp: t.best.kp,
            ki: t.best.ki,
            wc: t.best.wc,
            settling_time_s: t.metrics.settling_time_s,
            peak: t.metrics.peak,
            overshoot_percent: t.metrics.overshoot_percent,
            control_peak: t.metrics.control_peak,
            error_estimate: t.error_estimate,
            controller: t.best.tf().to_expression(),
        }),
        refinement: refined.map(|(r, tol)| PiRefinementReport {
            method: "between the grid points next to the grid optimum: a scan of 20 steps, bisection on the location of each jump of the settling time (a change of the number of band-edge crossings) next to the best scan point, golden section on the smooth piece; every point simulated with the step-halving check at the grid optimum's horizon and step",
            interval: r.interval,
            evaluations: r.evaluations,
            wc_tolerance: r.wc_tolerance,
            relative_tolerance: Some(tol),
            improved: r.improved,
            horizon_s: t.horizon_s,
            dt_s: t.horizon_s / 4000.0,
            jump: r.jump,
            points: r.points.clone(),
        }),
    }
}

/// A PI tuned for the least IAE of the response to a unit step at the plant input.
#[derive(Clone, Debug, Serialize)]
pub struct TuneDisturbanceReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// The crossover designed for (rad/s).
    pub wc: f64,
    /// `disturbance`.
    pub objective: &'static str,
    /// What is minimised, and what the other numbers mean.
    pub objective_definition: &'static str,
    /// The IAE of the disturbance response (s).
    pub iae: Option<f64>,
    /// The recovery time (s).
    pub settling_time_s: Option<f64>,
    /// The peak deviation.
    pub peak: Option<f64>,
    /// The step-halving error estimate of `y`.
    pub error_estimate: f64,
    /// The phase margin designed for (degrees).
    pub phase_margin_deg: f64,
    /// The recovery band (fraction of the peak deviation).
    pub band: f64,
    /// The controller as an expression.
    pub controller: String,
    /// The margins of the loop.
    pub margins: Option<MarginsSummary>,
    /// The sweep of `w_c`.
    pub sweep: Vec<DisturbancePoint>,
}

/// The report of the disturbance tuning `t` on `plant` for `phase_margin_deg` in `band`.
pub fn tune_disturbance_report(
    plant: &Tf,
    phase_margin_deg: f64,
    band: f64,
    t: &DisturbanceTuning,
) -> TuneDisturbanceReport {
    TuneDisturbanceReport {
        schema_version: SCHEMA_VERSION,
        kp: t.best.kp,
        ki: t.best.ki,
        wc: t.best.wc,
        objective: "disturbance",
        objective_definition: "least IAE int |y| of the response to a unit step at the plant input; settling_time_s is the time to recover within band x the peak deviation, peak the peak deviation",
        iae: t.point.iae,
        settling_time_s: t.point.recovery_time_s,
        peak: t.point.peak_deviation,
        error_estimate: t.error_estimate,
        phase_margin_deg,
        band,
        controller: t.best.tf().to_expression(),
        margins: PlantRef::Tf(plant).pi_margins(&t.best),
        sweep: t.sweep.clone(),
    }
}

/// A filtered PID tuned for the least settling time.
#[derive(Clone, Debug, Serialize)]
pub struct TunePidReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// Derivative gain (s).
    pub kd: f64,
    /// The derivative filter's time constant (s).
    pub tf_s: f64,
    /// Integral time `kp/ki` (s).
    pub ti_s: f64,
    /// Derivative time `kd/kp` (s).
    pub td_s: f64,
    /// The shape's `Ti/Td`.
    pub ti_over_td: f64,
    /// The shape's filter ratio `N`.
    pub filter_n: f64,
    /// The crossover designed for (rad/s).
    pub wc: f64,
    /// Settling time (s).
    pub settling_time_s: Option<f64>,
    /// Peak.
    pub peak: f64,
    /// Overshoot (percent).
    pub overshoot_percent: f64,
    /// `max |u|`.
    pub control_peak: Option<f64>,
    /// The step-halving error estimate of `y`.
    pub error_estimate: f64,
    /// The phase margin designed for (degrees).
    pub phase_margin_deg: f64,
    /// The settling band.
    pub band: f64,
    /// The controller as an expression.
    pub controller: String,
    /// The margins of the loop.
    pub margins: Option<MarginsSummary>,
    /// The sweep of `w_c`.
    pub sweep: Vec<PidSweepPoint>,
}

/// The report of the PID tuning `t` with `shape` on `plant` for `phase_margin_deg` in
/// `band`. Errors when the optimum is not a valid controller.
pub fn tune_pid_report(
    plant: &Tf,
    shape: &PidShape,
    phase_margin_deg: f64,
    band: f64,
    t: &PidTuning,
) -> Result<TunePidReport, DesignError> {
    let c = t.best.tf()?;
    let b = &t.best;
    Ok(TunePidReport {
        schema_version: SCHEMA_VERSION,
        kp: b.kp,
        ki: b.ki,
        kd: b.kd,
        tf_s: b.tf_s,
        ti_s: b.kp / b.ki,
        td_s: b.kd / b.kp,
        ti_over_td: shape.ti_over_td,
        filter_n: shape.filter_n,
        wc: b.wc,
        settling_time_s: t.metrics.settling_time_s,
        peak: t.metrics.peak,
        overshoot_percent: t.metrics.overshoot_percent,
        control_peak: t.metrics.control_peak,
        error_estimate: t.error_estimate,
        phase_margin_deg,
        band,
        controller: c.to_expression(),
        margins: margins(&c.mul(plant))
            .ok()
            .as_ref()
            .map(MarginsSummary::from),
        sweep: t.sweep.clone(),
    })
}

/// How the sampled PI runs.
#[derive(Clone, Debug, Serialize)]
pub struct DiscreteSummary {
    /// The sample time (s).
    pub ts_s: f64,
    /// The discretisation of the integrator.
    pub discretize: Discretization,
    /// The control law.
    pub form: &'static str,
    /// `c0` of the velocity form.
    pub c0: f64,
    /// `c1` of the velocity form.
    pub c1: f64,
    /// The sensitivity-peak bound of the tuning, if any.
    pub ms_max: Option<f64>,
    /// Where the metrics are taken.
    pub metrics_at: &'static str,
}

/// The sampled PI's step under gate and rate limits.
#[derive(Clone, Debug, Serialize)]
pub struct LimitedStepReport {
    /// Lowest control value.
    pub u_min: Option<f64>,
    /// Highest control value.
    pub u_max: Option<f64>,
    /// Largest rate (per s).
    pub rate_max_per_s: Option<f64>,
    /// The anti-windup scheme.
    pub anti_windup: &'static str,
    /// Samples where a limit was active.
    pub limited_samples: usize,
    /// The step metrics with the limits.
    pub metrics: StepMetricsSummary,
}

/// The step of the sampled PI `c` (velocity-form coefficients) of the tuning `t` on `g`
/// under `limits`, over three times the unlimited settling time (at least 1 s), with its
/// metrics in `band`.
pub fn limited_step(
    g: &DiscretePlant,
    c: [f64; 2],
    t: &DigitalTuning,
    limits: &Limits,
    band: f64,
) -> Result<LimitedStepReport, DesignError> {
    let horizon = 3.0 * t.metrics.settling_time_s.unwrap_or(0.0).max(1.0);
    let n = (horizon / g.ts_s).ceil() as usize;
    let r = digital_step(g, c, n, limits)?;
    let m = step_metrics(&r.t, &r.y, 0.0, 1.0, band, Some(&r.u))?;
    Ok(LimitedStepReport {
        u_min: limits.u_min,
        u_max: limits.u_max,
        rate_max_per_s: limits.rate_max_per_s,
        anti_windup: ANTI_WINDUP,
        limited_samples: r.limited_samples,
        metrics: (&m).into(),
    })
}

/// A sampled PI tuned on a discrete plant.
#[derive(Clone, Debug, Serialize)]
pub struct DigitalTuneReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// The crossover designed for (rad/s).
    pub wc: f64,
    /// Settling time at the samples (s).
    pub settling_time_s: Option<f64>,
    /// Peak.
    pub peak: f64,
    /// Overshoot (percent).
    pub overshoot_percent: f64,
    /// `max |u|`.
    pub control_peak: Option<f64>,
    /// The phase margin designed for (degrees).
    pub phase_margin_deg: f64,
    /// The settling band.
    pub band: f64,
    /// How it runs.
    pub discrete: DiscreteSummary,
    /// Its step under limits, when any were given (`null` otherwise).
    pub limited_step: Option<LimitedStepReport>,
    /// The margins of the sampled loop.
    pub margins: MarginsSummary,
    /// The sweep of `w_c`.
    pub sweep: Vec<SweepPoint>,
}

/// The report of the digital tuning `t` at the sample time `ts` (s) with `method`
/// (coefficients `c`) for `phase_margin_deg` in `band`, with its bound `ms_max` and the
/// `limited` step.
#[allow(clippy::too_many_arguments)]
pub fn digital_tune_report(
    t: &DigitalTuning,
    ts: f64,
    method: Discretization,
    c: [f64; 2],
    ms_max: Option<f64>,
    phase_margin_deg: f64,
    band: f64,
    limited: Option<LimitedStepReport>,
) -> DigitalTuneReport {
    DigitalTuneReport {
        schema_version: SCHEMA_VERSION,
        kp: t.best.kp,
        ki: t.best.ki,
        wc: t.best.wc,
        settling_time_s: t.metrics.settling_time_s,
        peak: t.metrics.peak,
        overshoot_percent: t.metrics.overshoot_percent,
        control_peak: t.metrics.control_peak,
        phase_margin_deg,
        band,
        discrete: DiscreteSummary {
            ts_s: ts,
            discretize: method,
            form: "velocity: u_k = u_{k-1} + c0 e_k + c1 e_{k-1}",
            c0: c[0],
            c1: c[1],
            ms_max,
            metrics_at: "the samples",
        },
        limited_step: limited,
        margins: (&t.margins).into(),
        sweep: t.sweep.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_lti::continuous::parse;

    #[test]
    fn pid_report_times_and_pi_margins() {
        // The PI 1 + 1/s on 1/(s + 1): L = 1/s, PM 90° at 1 rad/s.
        let g = parse("1/(s+1)").unwrap();
        let pi = Pi {
            kp: 1.0,
            ki: 1.0,
            wc: 1.0,
        };
        let m = PlantRef::Tf(&g).pi_margins(&pi).unwrap();
        assert!((m.phase_margin_deg.unwrap() - 90.0).abs() < 1e-6);
        assert!((m.w_gc.unwrap() - 1.0).abs() < 1e-9);
        let q = canalid_lti::continuous::parse_quasi("1/(s+1)").unwrap();
        let mq = PlantRef::Quasi(&q).pi_margins(&pi).unwrap();
        assert!((mq.phase_margin_deg.unwrap() - 90.0).abs() < 1e-6);
        // The PID tuning's Ti = kp/ki and Td = kd/kp.
        let shape = PidShape {
            ti_over_td: 4.0,
            filter_n: 10.0,
        };
        let g = parse("2.056/(1+5.041*s)*exp(-1.05*s)").unwrap();
        let wcs: Vec<f64> = (1..=20).map(|k| 0.05 * k as f64).collect();
        let t = crate::pid::tune_pid(&g, 60.0, 0.05, &wcs, &shape).unwrap();
        let r = tune_pid_report(&g, &shape, 60.0, 0.05, &t).unwrap();
        assert!(
            (r.ti_s / r.td_s - 4.0).abs() < 1e-6,
            "{} {}",
            r.ti_s,
            r.td_s
        );
        assert!((r.ti_s - t.best.kp / t.best.ki).abs() < 1e-12);
    }
}
