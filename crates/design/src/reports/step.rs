//! The reports of a closed-loop step: the set-point step with its metrics (and the Padé and
//! compared controllers next to it), and the input-disturbance step.

use super::{difference, ComparedStepReport, MarginsSummary, StepMetricsSummary, SCHEMA_VERSION};
use crate::closed_loop::{ClosedLoopStep, DisturbanceStep};
use crate::margins::{margins, Margins};
use crate::metrics::{DisturbanceMetrics, StepMetrics};
use canalid_lti::continuous::Tf;
use serde::Serialize;

/// The unit set-point step of a unity-feedback loop.
#[derive(Clone, Debug, Serialize)]
pub struct StepReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The step metrics.
    #[serde(flatten)]
    pub metrics: StepMetricsSummary,
    /// The loop with every delay replaced by a Padé approximant, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pade: Option<PadeStepReport>,
    /// Compared controllers, when any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compare: Option<Vec<ComparedStepReport>>,
    /// Always true (an unstable loop has no report).
    pub stable: bool,
    /// The simulation step (s).
    pub dt: f64,
    /// The step-halving error estimate of `y`.
    pub error_estimate: f64,
    /// `L = C G` as an expression.
    #[serde(rename = "loop")]
    pub loop_tf: String,
    /// `interconnection` for a plant with several delayed paths; absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plant_kind: Option<&'static str>,
    /// The margins of `L` (`null` when there are none).
    pub margins: Option<MarginsSummary>,
    /// The definitions of the metrics.
    pub definitions: String,
    /// Times (s), when the response is asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<Vec<f64>>,
    /// The output, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<Vec<f64>>,
    /// The control signal, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<Vec<f64>>,
}

impl StepReport {
    /// The report of the step `r` with metrics `m` of the loop `loop_expr` with `margins`
    /// (the response kept with `with_response`), defined by `definitions`.
    pub fn new(
        r: &ClosedLoopStep,
        m: &StepMetrics,
        loop_expr: String,
        margins: Option<&Margins>,
        definitions: &str,
        with_response: bool,
    ) -> Self {
        StepReport {
            schema_version: SCHEMA_VERSION,
            metrics: m.into(),
            pade: None,
            compare: None,
            stable: true,
            dt: r.dt,
            error_estimate: r.error_estimate,
            loop_tf: loop_expr,
            plant_kind: None,
            margins: margins.map(MarginsSummary::from),
            definitions: definitions.to_string(),
            t: with_response.then(|| r.t.clone()),
            y: with_response.then(|| r.y.clone()),
            u: with_response.then(|| r.u.clone()),
        }
    }
}

/// Padé minus exact, metric by metric (`null` where either has none).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepMetricErrors {
    /// Final value.
    pub final_value: Option<f64>,
    /// Peak.
    pub peak: Option<f64>,
    /// Peak time (s).
    pub peak_time_s: Option<f64>,
    /// Overshoot (percentage points).
    pub overshoot_percent: Option<f64>,
    /// Rise time (s).
    pub rise_time_s: Option<f64>,
    /// Settling time (s).
    pub settling_time_s: Option<f64>,
    /// IAE (s).
    pub iae: Option<f64>,
    /// ISE (s).
    pub ise: Option<f64>,
    /// Control peak.
    pub control_peak: Option<f64>,
}

impl StepMetricErrors {
    /// `approx - exact`.
    pub fn between(a: &StepMetrics, e: &StepMetrics) -> Self {
        StepMetricErrors {
            final_value: difference(Some(a.final_value), Some(e.final_value)),
            peak: difference(Some(a.peak), Some(e.peak)),
            peak_time_s: difference(Some(a.peak_time_s), Some(e.peak_time_s)),
            overshoot_percent: difference(Some(a.overshoot_percent), Some(e.overshoot_percent)),
            rise_time_s: difference(a.rise_time_s, e.rise_time_s),
            settling_time_s: difference(a.settling_time_s, e.settling_time_s),
            iae: difference(Some(a.iae), Some(e.iae)),
            ise: difference(Some(a.ise), Some(e.ise)),
            control_peak: difference(a.control_peak, e.control_peak),
        }
    }
}

/// The loop with every delay replaced by its `(n, n)` Padé approximant, against the exact.
#[derive(Clone, Debug, Serialize)]
pub struct PadeStepReport {
    /// Its step metrics.
    #[serde(flatten)]
    pub metrics: StepMetricsSummary,
    /// The Padé order `n`.
    pub order: usize,
    /// The plant with Padé delays, as an expression.
    pub plant: String,
    /// The controller with Padé delays, as an expression.
    pub controller: String,
    /// The step-halving error estimate of its `y`.
    pub error_estimate: f64,
    /// The margins of its loop.
    pub margins: Option<MarginsSummary>,
    /// Padé minus exact.
    pub error: StepMetricErrors,
}

impl PadeStepReport {
    /// The report of the Padé loop `cp gp` (order `n`) with its step `rp` and metrics `mp`,
    /// against the `exact` metrics.
    pub fn new(
        n: usize,
        gp: &Tf,
        cp: &Tf,
        rp: &ClosedLoopStep,
        mp: &StepMetrics,
        exact: &StepMetrics,
    ) -> Self {
        PadeStepReport {
            metrics: mp.into(),
            order: n,
            plant: gp.to_expression(),
            controller: cp.to_expression(),
            error_estimate: rp.error_estimate,
            margins: margins(&cp.mul(gp)).ok().as_ref().map(MarginsSummary::from),
            error: StepMetricErrors::between(mp, exact),
        }
    }
}

/// The response to a unit step added to the plant input.
#[derive(Clone, Debug, Serialize)]
pub struct DisturbanceStepReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Where the disturbance enters: `input`.
    pub disturbance: &'static str,
    /// The analytic final value.
    pub final_value: f64,
    /// The peak deviation from the final value.
    pub peak_deviation: f64,
    /// Its time (s).
    pub peak_time_s: f64,
    /// The time to recover within `band` times the peak deviation (s).
    pub recovery_time_s: Option<f64>,
    /// The band (fraction of the peak deviation).
    pub band: f64,
    /// What the band means.
    pub band_definition: &'static str,
    /// Integral of `|y - y_final|` (s).
    pub iae: f64,
    /// Integral of `(y - y_final)^2` (s).
    pub ise: f64,
    /// `max |u|`.
    pub control_peak: f64,
    /// The last control value.
    pub final_control: Option<f64>,
    /// The simulation step (s).
    pub dt: f64,
    /// The step-halving error estimate of `y`.
    pub error_estimate: f64,
    /// `L = C G` as an expression.
    #[serde(rename = "loop")]
    pub loop_tf: String,
    /// The margins of `L`.
    pub margins: Option<MarginsSummary>,
    /// Times (s), when the response is asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<Vec<f64>>,
    /// The output, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<Vec<f64>>,
    /// The control signal, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<Vec<f64>>,
}

impl DisturbanceStepReport {
    /// The report of the input-disturbance step `r` of `controller` on `plant` with metrics
    /// `m` in the `band` (the response kept with `with_response`).
    pub fn new(
        plant: &Tf,
        controller: &Tf,
        r: &DisturbanceStep,
        m: &DisturbanceMetrics,
        band: f64,
        with_response: bool,
    ) -> Self {
        let l = controller.mul(plant);
        DisturbanceStepReport {
            schema_version: SCHEMA_VERSION,
            disturbance: "input",
            final_value: m.final_value,
            peak_deviation: m.peak - m.final_value,
            peak_time_s: m.peak_time_s,
            recovery_time_s: m.settling_time_s,
            band,
            band_definition: "|y - y_final| <= band * |peak deviation|",
            iae: m.iae,
            ise: m.ise,
            control_peak: r.u.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            final_control: r.u.last().copied(),
            dt: r.dt,
            error_estimate: r.error_estimate,
            margins: margins(&l).ok().as_ref().map(MarginsSummary::from),
            loop_tf: l.to_expression(),
            t: with_response.then(|| r.t.clone()),
            y: with_response.then(|| r.y.clone()),
            u: with_response.then(|| r.u.clone()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::{closed_loop_metrics, input_disturbance_step};
    use crate::metrics::disturbance_metrics;
    use canalid_lti::continuous::parse;

    #[test]
    fn step_and_disturbance_reports_of_an_integrator_loop() {
        // C = 1 on G = 1/s: y = 1 - e^{-t}, IAE = 1 s. A unit step at the plant input gives
        // Y = D/(s + 1), y = 1 - e^{-t} again (no integral action in C: y settles at 1) and
        // u = -y settles at -1, cancelling the disturbance.
        let (g, c) = (parse("1/s").unwrap(), parse("1").unwrap());
        let (r, m) = closed_loop_metrics(&g, &c, 20.0, 0.005, 0.02).unwrap();
        let s = StepReport::new(&r, &m, "1/s".into(), None, "defs", false);
        assert!((s.metrics.iae - 1.0).abs() < 1e-3);
        assert!(s.t.is_none() && s.stable);
        let d = input_disturbance_step(&g, &c, 20.0, 0.005).unwrap();
        let dm = disturbance_metrics(&d.t, &d.y, d.final_value, 0.05).unwrap();
        let rep = DisturbanceStepReport::new(&g, &c, &d, &dm, 0.05, true);
        assert!((rep.final_value - 1.0).abs() < 1e-9, "{}", rep.final_value);
        assert!((rep.final_control.unwrap() + 1.0).abs() < 1e-6);
        // The IAE of |y - 1| = e^{-t} is 1 s.
        assert!((rep.iae - 1.0).abs() < 1e-3, "{}", rep.iae);
        assert_eq!(rep.t.as_ref().unwrap().len(), d.t.len());
    }
}
