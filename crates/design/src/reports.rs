//! Reports: the results of the loop tools as serialisable types (issue 13, "one output
//! layer"). A front end computes nothing itself: it calls a builder here, serialises the
//! report (`serde`, field names as the JSON keys) and prints it.
//!
//! Units are in the field names (`_s`, `_rad_s`, `_deg`) or stated in the docs; ratios
//! (gain margin, `M_s`, `M_t`) carry none. Every top-level report has a `schema_version`
//! ([`SCHEMA_VERSION`]), incremented when a key is renamed or removed (added keys keep it).

use crate::closed_loop::{closed_loop_metrics, ClosedLoopStep};
use crate::frequency::{
    loop_frequency, nyquist_encirclements, open_loop_response, pole_order_at_origin, Channel,
    LoopFrequency, OpenLoop,
};
use crate::interconnect::System;
use crate::margins::{margins, Margins};
use crate::metrics::StepMetrics;
use crate::robust::{
    Candidate, Member, RefinedCandidate, RobustBoundary, RobustRefinement, RobustReport,
    RobustTuneOptions, RobustTuning, Worst,
};
use crate::stability::{closed_loop_rhp_poles, rhp_zeros};
use crate::DesignError;
use canalid_lti::continuous::{simulate, Excitation, FreqResponse, SimOptions, Tf, Tito};
use serde::Serialize;
use std::collections::BTreeMap;

pub mod step;
pub mod tune;

/// The `schema_version` of the loop tools' reports.
pub const SCHEMA_VERSION: u32 = 1;

/// A report `R` with the identified model `M` it was computed on (a `"model"` key next to
/// the report's own, absent without a model).
#[derive(Clone, Debug, Serialize)]
pub struct WithModel<R, M> {
    /// The report.
    #[serde(flatten)]
    pub report: R,
    /// The identified model, when the plant came from one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<M>,
}

/// The margins of a loop as reported: [`Margins`] without the crossover lists.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MarginsSummary {
    /// Gain margin (ratio); `None` (infinite) without a phase crossover.
    pub gain_margin: Option<f64>,
    /// Phase crossover of the gain margin (rad/s).
    pub w_pc: Option<f64>,
    /// Phase margin (degrees); `None` (infinite) without a gain crossover.
    pub phase_margin_deg: Option<f64>,
    /// Gain crossover of the phase margin (rad/s).
    pub w_gc: Option<f64>,
    /// Delay margin (s).
    pub delay_margin_s: Option<f64>,
    /// Sensitivity peak `M_s` (ratio).
    pub ms: f64,
    /// Frequency of `M_s` (rad/s).
    pub w_ms: f64,
}

impl From<&Margins> for MarginsSummary {
    fn from(m: &Margins) -> Self {
        MarginsSummary {
            gain_margin: m.gain_margin,
            w_pc: m.w_pc,
            phase_margin_deg: m.phase_margin_deg,
            w_gc: m.w_gc,
            delay_margin_s: m.delay_margin_s,
            ms: m.ms,
            w_ms: m.w_ms,
        }
    }
}

/// One gain crossover `|L(j w)| = 1`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GainCrossover {
    /// Its frequency (rad/s).
    pub w_rad_s: f64,
    /// The phase margin there (degrees).
    pub phase_margin_deg: f64,
}

/// One phase crossover `arg L(j w) = -180° + 360° k`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseCrossover {
    /// Its frequency (rad/s).
    pub w_rad_s: f64,
    /// The gain margin there (ratio).
    pub gain_margin: f64,
}

/// Every crossover of a loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Crossovers {
    /// The gain crossovers.
    pub gain: Vec<GainCrossover>,
    /// The phase crossovers searched.
    pub phase: Vec<PhaseCrossover>,
}

impl From<&Margins> for Crossovers {
    fn from(m: &Margins) -> Self {
        Crossovers {
            gain: m
                .gain_crossovers
                .iter()
                .map(|&(w_rad_s, phase_margin_deg)| GainCrossover {
                    w_rad_s,
                    phase_margin_deg,
                })
                .collect(),
            phase: m
                .phase_crossovers
                .iter()
                .map(|&(w_rad_s, gain_margin)| PhaseCrossover {
                    w_rad_s,
                    gain_margin,
                })
                .collect(),
        }
    }
}

/// The step metrics as reported: [`StepMetrics`] without the initial value (0 for a step
/// from rest).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepMetricsSummary {
    /// The analytic final value.
    pub final_value: f64,
    /// The peak value.
    pub peak: f64,
    /// Time of the peak (s).
    pub peak_time_s: f64,
    /// Overshoot (percent of the step).
    pub overshoot_percent: f64,
    /// Undershoot (percent of the step).
    pub undershoot_percent: f64,
    /// 10–90 % rise time (s).
    pub rise_time_s: Option<f64>,
    /// Settling time in the band (s).
    pub settling_time_s: Option<f64>,
    /// The settling band (fraction of the step).
    pub band: f64,
    /// Integral of the absolute error (s).
    pub iae: f64,
    /// Integral of the squared error (s).
    pub ise: f64,
    /// `max |u|` of the control signal.
    pub control_peak: Option<f64>,
}

impl From<&StepMetrics> for StepMetricsSummary {
    fn from(m: &StepMetrics) -> Self {
        StepMetricsSummary {
            final_value: m.final_value,
            peak: m.peak,
            peak_time_s: m.peak_time_s,
            overshoot_percent: m.overshoot_percent,
            undershoot_percent: m.undershoot_percent,
            rise_time_s: m.rise_time_s,
            settling_time_s: m.settling_time_s,
            band: m.band,
            iae: m.iae,
            ise: m.ise,
            control_peak: m.control_peak,
        }
    }
}

/// The frequency-domain analysis of a unity-feedback loop `L = C G` on a grid.
#[derive(Clone, Debug)]
pub struct LoopAnalysis {
    /// The plant `G`.
    pub plant: Tf,
    /// The controller `C`.
    pub controller: Tf,
    /// `L = C G`.
    pub loop_tf: Tf,
    /// The grid (rad/s), increasing.
    pub w: Vec<f64>,
    /// Whether the grid's range is the default one of the loop
    /// ([`crate::frequency::default_range`]), at either end.
    pub default_range: bool,
    /// Closed-loop poles in the right half-plane (exact count).
    pub closed_loop_rhp_poles: i64,
    /// Open-loop poles in the right half-plane.
    pub open_loop_rhp_poles: i64,
    /// The Nyquist count from the sampled curve, or why there is none.
    pub nyquist_encirclements: Result<i64, DesignError>,
    /// The margins of `L` (stable or not), when they exist.
    pub margins: Option<Margins>,
    /// `L(j w)` on the grid.
    pub open_loop: OpenLoop,
    /// `S`, `T`, `CS`, bandwidth and `M_t`, for a stable closed loop only.
    pub frequency: Option<LoopFrequency>,
}

/// A caveat of a [`LoopAnalysis`] (the front end words it for its own options).
#[derive(Clone, Debug, PartialEq)]
pub enum LoopNote {
    /// The sampled Nyquist curve gives another closed-loop pole count than the exact one:
    /// the grid does not resolve the curve.
    NyquistMismatch {
        /// `P + N` from the samples.
        sampled: i64,
        /// Open-loop right-half-plane poles `P`.
        open_loop_rhp_poles: i64,
        /// Encirclements `N` from the samples.
        encirclements: i64,
        /// The exact closed-loop count.
        exact: i64,
    },
    /// The sampled curve gives no count (the library's reason).
    NyquistUncounted(String),
    /// Where `|L| >= 0.5` the grid steps by more than 0.5 rad of delay phase: the sampled
    /// Nyquist curve cuts corners (the phases are exact).
    CoarseDelayGrid {
        /// The largest step (rad).
        max_delay_step_rad: f64,
    },
}

/// Analyses the loop of `controller` on `plant` on the grid `w` (positive, increasing):
/// stability by the exact count, the margins of `L` whatever the stability (as
/// python-control's `stability_margins` and MATLAB's `margin`), `L(j w)`, and for a stable
/// loop `S`, `T`, `CS`, the bandwidth and `M_t`.
pub fn analyse_loop(
    plant: &Tf,
    controller: &Tf,
    w: Vec<f64>,
    default_range: bool,
) -> Result<LoopAnalysis, DesignError> {
    let l = controller.mul(plant);
    let z = closed_loop_rhp_poles(&l)?;
    let p = rhp_zeros(&l.den)?;
    let ol = open_loop_response(&l, &w)?;
    let n = nyquist_encirclements(&ol.re, &ol.im, pole_order_at_origin(&l));
    let frequency = if z == 0 {
        Some(loop_frequency(plant, controller, &w)?)
    } else {
        None
    };
    Ok(LoopAnalysis {
        plant: plant.clone(),
        controller: controller.clone(),
        margins: margins(&l).ok(),
        loop_tf: l,
        w,
        default_range,
        closed_loop_rhp_poles: z,
        open_loop_rhp_poles: p,
        nyquist_encirclements: n,
        open_loop: ol,
        frequency,
    })
}

impl LoopAnalysis {
    /// Whether the closed loop is stable.
    pub fn stable(&self) -> bool {
        self.closed_loop_rhp_poles == 0
    }

    /// The caveats of the analysis, in the order they are reported.
    pub fn notes(&self) -> Vec<LoopNote> {
        let (z, p) = (self.closed_loop_rhp_poles, self.open_loop_rhp_poles);
        let mut notes = Vec::new();
        match &self.nyquist_encirclements {
            Ok(n) if p + n != z => notes.push(LoopNote::NyquistMismatch {
                sampled: p + n,
                open_loop_rhp_poles: p,
                encirclements: *n,
                exact: z,
            }),
            Ok(_) => {}
            Err(e) => notes.push(LoopNote::NyquistUncounted(format!("{e}"))),
        }
        if let Some(f) = &self.frequency {
            if f.max_delay_step_rad > 0.5 {
                notes.push(LoopNote::CoarseDelayGrid {
                    max_delay_step_rad: f.max_delay_step_rad,
                });
            }
        }
        notes
    }

    /// The report, with the caller's wording of [`Self::notes`] and of the definitions.
    pub fn report(&self, notes: Vec<String>, definitions: &str) -> LoopReport {
        let f = self.frequency.as_ref();
        let w = &self.w;
        LoopReport {
            schema_version: SCHEMA_VERSION,
            plant: self.plant.to_expression(),
            controller: self.controller.to_expression(),
            loop_tf: self.loop_tf.to_expression(),
            stable: self.stable(),
            closed_loop_rhp_poles: self.closed_loop_rhp_poles,
            open_loop_rhp_poles: self.open_loop_rhp_poles,
            nyquist_encirclements: self.nyquist_encirclements.as_ref().ok().copied(),
            margins: self.margins.as_ref().map(MarginsSummary::from),
            crossovers: self.margins.as_ref().map(Crossovers::from),
            bandwidth_rad_s: f.and_then(|f| f.bandwidth_rad_s),
            mt: f.map(|f| f.mt),
            w_mt: f.map(|f| f.w_mt),
            range: FrequencyRange {
                w_min: w[0],
                w_max: w[w.len() - 1],
                points: w.len(),
                default: self.default_range,
                max_delay_step_rad: f.map(|f| f.max_delay_step_rad),
            },
            w: w.clone(),
            open_loop: self.open_loop.clone(),
            sensitivity: f.map(|f| f.sensitivity.clone()),
            complementary_sensitivity: f.map(|f| f.complementary_sensitivity.clone()),
            control_sensitivity: f.map(|f| f.control_sensitivity.clone()),
            notes,
            definitions: definitions.to_string(),
        }
    }
}

/// The frequency grid of a [`LoopReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrequencyRange {
    /// Lowest frequency (rad/s).
    pub w_min: f64,
    /// Highest frequency (rad/s).
    pub w_max: f64,
    /// Number of frequencies.
    pub points: usize,
    /// Whether an end is the loop's default.
    pub default: bool,
    /// The largest delay phase step where `|L| >= 0.5` (rad); stable loops only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_delay_step_rad: Option<f64>,
}

/// The report of a loop analysis ([`LoopAnalysis::report`]); `None` is `null`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// `G` as an expression.
    pub plant: String,
    /// `C` as an expression.
    pub controller: String,
    /// `L = C G` as an expression.
    #[serde(rename = "loop")]
    pub loop_tf: String,
    /// Whether the closed loop is stable.
    pub stable: bool,
    /// Closed-loop right-half-plane poles (exact count).
    pub closed_loop_rhp_poles: i64,
    /// Open-loop right-half-plane poles.
    pub open_loop_rhp_poles: i64,
    /// The Nyquist count of the sampled curve.
    pub nyquist_encirclements: Option<i64>,
    /// The margins of `L`.
    pub margins: Option<MarginsSummary>,
    /// Every crossover of `L`.
    pub crossovers: Option<Crossovers>,
    /// The closed-loop bandwidth (rad/s).
    pub bandwidth_rad_s: Option<f64>,
    /// `M_t = max |T|` (ratio).
    pub mt: Option<f64>,
    /// Frequency of `M_t` (rad/s).
    pub w_mt: Option<f64>,
    /// The grid.
    pub range: FrequencyRange,
    /// The frequencies (rad/s).
    pub w: Vec<f64>,
    /// `L(j w)`.
    pub open_loop: OpenLoop,
    /// `S(j w)`, stable loops only.
    pub sensitivity: Option<Channel>,
    /// `T(j w)`, stable loops only.
    pub complementary_sensitivity: Option<Channel>,
    /// `C S (j w)`, stable loops only.
    pub control_sensitivity: Option<Channel>,
    /// Caveats, worded by the front end.
    pub notes: Vec<String>,
    /// The definitions of the quantities.
    pub definitions: String,
}

/// One compared controller's closed-loop unit step on a plant.
#[derive(Clone, Debug)]
pub struct ComparedStep {
    /// The step and its metrics, for a stable loop.
    pub step: Option<(ClosedLoopStep, StepMetrics)>,
    /// Closed-loop poles in the right half-plane (0 for a stable loop).
    pub rhp_poles: i64,
    /// The margins of the loop (stable loops only).
    pub margins: Option<Margins>,
}

/// The closed-loop unit step of `controller` on `plant` to `t_end` (s) with the step `dt`
/// (s) and the settling `band`: an unstable loop is a result without numbers, other errors
/// are errors.
pub fn compare_step(
    plant: &Tf,
    controller: &Tf,
    t_end: f64,
    dt: f64,
    band: f64,
) -> Result<ComparedStep, DesignError> {
    match closed_loop_metrics(plant, controller, t_end, dt, band) {
        Ok((r, m)) => Ok(ComparedStep {
            margins: margins(&controller.mul(plant)).ok(),
            step: Some((r, m)),
            rhp_poles: 0,
        }),
        Err(DesignError::Unstable { rhp_poles }) => Ok(ComparedStep {
            step: None,
            rhp_poles,
            margins: None,
        }),
        Err(e) => Err(e),
    }
}

/// A compared controller as reported: the step metrics, the time step and error estimate
/// and the margins for a stable loop; the pole count only for an unstable one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComparedStepReport {
    /// The controller as given.
    pub controller: String,
    /// Whether the closed loop is stable.
    pub stable: bool,
    /// Closed-loop right-half-plane poles.
    pub closed_loop_rhp_poles: i64,
    /// The step metrics (stable loops).
    #[serde(flatten)]
    pub metrics: Option<StepMetricsSummary>,
    /// The simulation step (s; stable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// The step-halving error estimate of `y` (stable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_estimate: Option<f64>,
    /// The margins (stable loops: present, `null` when there are none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margins: Option<Option<MarginsSummary>>,
}

impl ComparedStepReport {
    /// The report of `c`, the controller given as `text`.
    pub fn new(text: &str, c: &ComparedStep) -> Self {
        match &c.step {
            Some((r, m)) => ComparedStepReport {
                controller: text.to_string(),
                stable: true,
                closed_loop_rhp_poles: 0,
                metrics: Some(m.into()),
                dt: Some(r.dt),
                error_estimate: Some(r.error_estimate),
                margins: Some(c.margins.as_ref().map(MarginsSummary::from)),
            },
            None => ComparedStepReport {
                controller: text.to_string(),
                stable: false,
                closed_loop_rhp_poles: c.rhp_poles,
                metrics: None,
                dt: None,
                error_estimate: None,
                margins: None,
            },
        }
    }
}

/// A member of a [`RobustEvaluationReport`]: its [`Member`] numbers and whether its closed
/// loop is stable.
#[derive(Clone, Debug, Serialize)]
pub struct MemberReport {
    /// The member's numbers.
    #[serde(flatten)]
    pub member: Member,
    /// Whether its closed loop is stable (no right-half-plane pole).
    pub stable: bool,
}

fn member_reports(r: &RobustReport) -> Vec<MemberReport> {
    r.members
        .iter()
        .map(|m| MemberReport {
            member: m.clone(),
            stable: m.rhp_poles == 0,
        })
        .collect()
}

/// A controller evaluated over a model set ([`crate::robust::evaluate`]); `S` describes
/// where the set came from (flattened: its keys sit next to these).
#[derive(Clone, Debug, Serialize)]
pub struct RobustEvaluationReport<S> {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The controller as an expression.
    pub controller: String,
    /// The horizon of the steps (s).
    pub t_end_s: f64,
    /// The finest simulation step (s): `t_end/2000` halved for the error check.
    pub dt_s: f64,
    /// The settling band (fraction of the step).
    pub band: f64,
    /// Every member's plant as an expression, in order.
    pub plants: Vec<String>,
    /// Every member.
    pub members: Vec<MemberReport>,
    /// The worst case.
    pub worst: Worst,
    /// The origin of the set.
    #[serde(flatten)]
    pub set: S,
}

/// The report of `r`, the evaluation of `controller` over `plants` to `t_end` (s) with the
/// settling `band`, from the set described by `set`.
pub fn robust_evaluation_report<S>(
    controller: &Tf,
    plants: &[(String, Tf)],
    t_end: f64,
    band: f64,
    r: &RobustReport,
    set: S,
) -> RobustEvaluationReport<S> {
    RobustEvaluationReport {
        schema_version: SCHEMA_VERSION,
        controller: controller.to_expression(),
        t_end_s: t_end,
        dt_s: t_end / 4000.0,
        band,
        plants: plants.iter().map(|(_, g)| g.to_expression()).collect(),
        members: member_reports(r),
        worst: r.worst.clone(),
        set,
    }
}

/// The robust PI's grid optimum, when the refined one is the answer.
#[derive(Clone, Debug, Serialize)]
pub struct RobustGridOptimum {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain (1/s).
    pub ki: f64,
    /// The crossover designed for on the nominal (rad/s).
    pub wc: f64,
    /// The nominal phase margin designed for (degrees).
    pub design_pm_deg: f64,
    /// Worst-case settling time (s).
    pub settling_time_s: f64,
    /// The same, by its full name (s).
    pub worst_settling_time_s: f64,
    /// Worst-case peak.
    pub peak: Option<f64>,
    /// The controller as an expression.
    pub controller: String,
}

/// How the robust PI's grid optimum was refined.
#[derive(Clone, Debug, Serialize)]
pub struct RobustRefinementReport {
    /// The method.
    pub method: &'static str,
    /// The `w_c` interval searched (rad/s; `wc_interval` under its older name).
    pub interval: [f64; 2],
    /// The `w_c` interval searched (rad/s).
    pub wc_interval: [f64; 2],
    /// The design phase-margin interval searched (degrees).
    pub design_pm_interval: [f64; 2],
    /// Points evaluated.
    pub evaluations: usize,
    /// The tolerance on `w_c` reached (rad/s).
    pub wc_tolerance: f64,
    /// The tolerance on the design phase margin reached (degrees).
    pub design_pm_tolerance: f64,
    /// The relative tolerance asked for.
    pub relative_tolerance: Option<f64>,
    /// Coordinate-search passes.
    pub passes: usize,
    /// Steps along an oblique boundary.
    pub ridge_steps: usize,
    /// Whether the refinement beat the grid optimum.
    pub improved: bool,
    /// The horizons of the members (s).
    pub horizons_s: Vec<f64>,
    /// The feasibility boundary met, if any.
    pub boundary: Option<RobustBoundary>,
    /// Every point evaluated.
    pub points: Vec<RefinedCandidate>,
}

/// A robust PI tuning ([`crate::robust::robust_tune_pi`], refined with
/// [`crate::robust::refine_robust_pi`]): the answer at the top, the set's members and worst
/// case with it; `S` describes where the set came from (flattened).
#[derive(Clone, Debug, Serialize)]
pub struct RobustTuneReport<S> {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The method.
    pub method: &'static str,
    /// Proportional gain of the answer.
    pub kp: f64,
    /// Integral gain of the answer (1/s).
    pub ki: f64,
    /// Its design crossover on the nominal (rad/s).
    pub wc: f64,
    /// Its design phase margin on the nominal (degrees).
    pub design_pm_deg: f64,
    /// Its worst-case settling time (s).
    pub settling_time_s: f64,
    /// The same, by its full name (s).
    pub worst_settling_time_s: f64,
    /// Its worst-case peak.
    pub peak: Option<f64>,
    /// The phase margin required on every member (degrees).
    pub phase_margin_deg: f64,
    /// The gain margin required on every member (ratio), if any.
    pub gain_margin: Option<f64>,
    /// The settling band.
    pub band: f64,
    /// The answer as an expression.
    pub controller: String,
    /// The nominal plant as an expression.
    pub nominal: String,
    /// Every grid candidate.
    pub candidates: Vec<Candidate>,
    /// Every member under the answer.
    pub members: Vec<MemberReport>,
    /// The worst case under the answer.
    pub worst: Worst,
    /// The origin of the set.
    #[serde(flatten)]
    pub set: S,
    /// The grid optimum, with a refinement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grid_optimum: Option<RobustGridOptimum>,
    /// The refinement.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refinement: Option<RobustRefinementReport>,
}

/// The report of the robust tuning `t` (with its refinement `refined` at the relative
/// tolerance `relative_tolerance`) of a PI on `nominal` under `opts`, over the set described
/// by `set`. The answer is the refined optimum when there is one.
pub fn robust_tune_report<S>(
    nominal: &Tf,
    opts: &RobustTuneOptions,
    t: &RobustTuning,
    refined: Option<(&RobustRefinement, f64)>,
    set: S,
) -> RobustTuneReport<S> {
    let (best, design_pm_deg, worst_ts, report) = match refined {
        Some((r, _)) => (r.best, r.design_pm_deg, r.worst_settling_time_s, &r.report),
        None => (t.best, t.design_pm_deg, t.worst_settling_time_s, &t.report),
    };
    RobustTuneReport {
        schema_version: SCHEMA_VERSION,
        method: "PI of the phase-margin condition on the nominal plant at each (w_c, design PM) of the grid; feasible if every member is stable with PM >= phase_margin_deg (and GM >= gain_margin); least worst-case settling time, the 8 best re-simulated accurately",
        kp: best.kp,
        ki: best.ki,
        wc: best.wc,
        design_pm_deg,
        settling_time_s: worst_ts,
        worst_settling_time_s: worst_ts,
        peak: report.worst.peak,
        phase_margin_deg: opts.phase_margin_deg,
        gain_margin: opts.gain_margin,
        band: opts.band,
        controller: best.tf().to_expression(),
        nominal: nominal.to_expression(),
        candidates: t.candidates.clone(),
        members: member_reports(report),
        worst: report.worst.clone(),
        set,
        grid_optimum: refined.map(|_| RobustGridOptimum {
            kp: t.best.kp,
            ki: t.best.ki,
            wc: t.best.wc,
            design_pm_deg: t.design_pm_deg,
            settling_time_s: t.worst_settling_time_s,
            worst_settling_time_s: t.worst_settling_time_s,
            peak: t.report.worst.peak,
            controller: t.best.tf().to_expression(),
        }),
        refinement: refined.map(|(r, tol)| RobustRefinementReport {
            method: "coordinate search in (w_c, design PM) between the grid points next to the grid optimum: line searches along w_c then the design PM (a scan of 10 steps, bisection on the location of each change of piece - worst member, its band-edge crossings, feasibility - next to the best scan point, golden section on the smooth piece), repeated until no move; ridge steps along a boundary that runs obliquely; margins checked on every member at every point, each member simulated with the step-halving check at its horizon and step of the grid optimum",
            interval: r.wc_interval,
            wc_interval: r.wc_interval,
            design_pm_interval: r.design_pm_interval,
            evaluations: r.evaluations,
            wc_tolerance: r.wc_tolerance,
            design_pm_tolerance: r.design_pm_tolerance,
            relative_tolerance: Some(tol),
            passes: r.passes,
            ridge_steps: r.ridge_steps,
            improved: r.improved,
            horizons_s: t.horizons_s.clone(),
            boundary: r.boundary.clone(),
            points: r.points.clone(),
        }),
    }
}

/// The simulated response of one model (`canalid simulate` of a block or an
/// interconnection).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResponseReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Times (s).
    pub t: Vec<f64>,
    /// The output.
    pub y: Vec<f64>,
    /// The model as an expression.
    pub model: String,
    /// `step`, `impulse` or `input`.
    pub excitation: String,
    /// The time step (s).
    pub dt: f64,
    /// How it was simulated.
    pub method: String,
    /// The step-halving error estimate of an interconnection's step (`null` for its input
    /// response; absent for a block).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_estimate: Option<Option<f64>>,
    /// The simulator's notes.
    pub notes: Vec<String>,
}

/// How an interconnection is simulated.
pub const INTERCONNECTION_METHOD: &str =
    "interconnection (blocks exact, loop signals held linearly)";

/// The unit step of the interconnection `sys` to `t_end` (s) at the step `dt` (s): simulated
/// at `dt/2` with its error estimate, returned at `dt` like a block, as `(t, y, error)`.
pub fn interconnection_step(
    sys: &System,
    t_end: f64,
    dt: f64,
) -> Result<(Vec<f64>, Vec<f64>, f64), DesignError> {
    let r = sys.step(t_end, dt)?;
    let t: Vec<f64> = r.t.iter().step_by(2).copied().collect();
    let y: Vec<f64> = r.y.iter().step_by(2).copied().collect();
    Ok((t, y, r.error_estimate))
}

/// The response of a two-input, two-output model to its two inputs together.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TitoResponseReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Times (s).
    pub t: Vec<f64>,
    /// Output 1.
    pub y1: Vec<f64>,
    /// Output 2.
    pub y2: Vec<f64>,
    /// The model's name.
    pub model: String,
    /// `input`.
    pub excitation: String,
    /// The time step (s).
    pub dt: f64,
    /// The inputs' names.
    pub inputs: [String; 2],
    /// The outputs' names.
    pub outputs: [String; 2],
    /// The simulator's notes.
    pub notes: Vec<String>,
}

/// The response of each output of a two-input, two-output model to each input alone: the
/// key `<excitation>_u<j>` holds `y1`, `y2` for input `j`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TitoChannelsReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Times (s).
    pub t: Vec<f64>,
    /// The model's name.
    pub model: String,
    /// The time step (s).
    pub dt: f64,
    /// The inputs' names.
    pub inputs: [String; 2],
    /// The outputs' names.
    pub outputs: [String; 2],
    /// `<excitation>_u<j>` -> `y<i>` -> the response of output `i` to input `j`.
    #[serde(flatten)]
    pub responses: BTreeMap<String, BTreeMap<String, Vec<f64>>>,
}

impl TitoChannelsReport {
    /// The response of output `i` (1 or 2) to input `j` (1 or 2) under `excitation`.
    pub fn response(&self, excitation: &str, i: usize, j: usize) -> &[f64] {
        &self.responses[&format!("{excitation}_u{j}")][&format!("y{i}")]
    }
}

/// Each element of `m` simulated alone under `excitation` (named `what`) to `t_end` (s).
pub fn tito_channels(
    m: &Tito,
    what: &str,
    excitation: Excitation<'_>,
    t_end: f64,
    opts: &SimOptions,
) -> Result<TitoChannelsReport, canalid_lti::continuous::ModelError> {
    let mut responses = BTreeMap::new();
    let mut t = Vec::new();
    for j in 0..2 {
        let mut per = BTreeMap::new();
        for i in 0..2 {
            let r = simulate(&m.g[i][j], excitation, t_end, opts)?;
            per.insert(format!("y{}", i + 1), r.y);
            t = r.t;
        }
        responses.insert(format!("{what}_u{}", j + 1), per);
    }
    Ok(TitoChannelsReport {
        schema_version: SCHEMA_VERSION,
        t,
        model: m.name.clone(),
        dt: opts.dt,
        inputs: m.inputs.clone(),
        outputs: m.outputs.clone(),
        responses,
    })
}

/// The frequency response of one model.
#[derive(Clone, Debug, Serialize)]
pub struct FrequencyResponseReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The response (`w` in rad/s, magnitude, dB, unwrapped phase in degrees).
    #[serde(flatten)]
    pub response: FreqResponse,
    /// The model as an expression.
    pub model: String,
}

/// One element's frequency response in a [`FrequencyResponsesReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ElementResponse {
    /// `|G(j w)|`.
    pub magnitude: Vec<f64>,
    /// `20 log10 |G(j w)|`.
    pub magnitude_db: Vec<f64>,
    /// `arg G(j w)` (degrees, unwrapped, delay included).
    pub phase_deg: Vec<f64>,
    /// The element as an expression.
    pub model: String,
}

/// The frequency responses of several elements on one grid, keyed by the element's name.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FrequencyResponsesReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The grid (rad/s).
    pub w: Vec<f64>,
    /// Name -> response.
    #[serde(flatten)]
    pub elements: BTreeMap<String, ElementResponse>,
}

/// The metrics of one response of a two-input, two-output model: step metrics, or
/// disturbance metrics when the analytic final value is 0 (a disturbance that is rejected).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ResponseMetricsReport {
    /// `step` or `disturbance`.
    pub metric_kind: &'static str,
    /// The analytic final value.
    pub final_value: f64,
    /// The peak (step) or the largest deviation (disturbance).
    pub peak: f64,
    /// Its time (s).
    pub peak_time_s: f64,
    /// Overshoot (percent of the step; `null` for a disturbance).
    pub overshoot_percent: Option<f64>,
    /// Undershoot (percent of the step; step metrics only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub undershoot_percent: Option<f64>,
    /// 10–90 % rise time (s; step metrics only, `null` when not reached).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rise_time_s: Option<Option<f64>>,
    /// Settling time in the band (s).
    pub settling_time_s: Option<f64>,
    /// The band (fraction of the step, or of the peak deviation for a disturbance).
    pub band: f64,
    /// Integral of the absolute error (s).
    pub iae: f64,
    /// Integral of the squared error (s).
    pub ise: f64,
    /// `max |u1|` (step metrics always, `null` without `u1`; disturbance metrics with `u1`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control_peak: Option<Option<f64>>,
}

/// The metrics of `y` sampled at `t` towards the analytic `final_value` (finite) in the
/// settling `band`, with the control signal `u1` when there is one: disturbance metrics
/// when the final value is 0, step metrics from 0 otherwise.
pub fn response_metrics(
    t: &[f64],
    y: &[f64],
    u1: Option<&[f64]>,
    final_value: f64,
    band: f64,
) -> Result<ResponseMetricsReport, DesignError> {
    use crate::metrics::{disturbance_metrics, step_metrics};
    let peak_u = u1.map(|u| u.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    Ok(if final_value == 0.0 {
        let d = disturbance_metrics(t, y, 0.0, band)?;
        ResponseMetricsReport {
            metric_kind: "disturbance",
            final_value: d.final_value,
            peak: d.peak,
            peak_time_s: d.peak_time_s,
            overshoot_percent: None,
            undershoot_percent: None,
            rise_time_s: None,
            settling_time_s: d.settling_time_s,
            band,
            iae: d.iae,
            ise: d.ise,
            control_peak: peak_u.map(Some),
        }
    } else {
        let s = step_metrics(t, y, 0.0, final_value, band, u1)?;
        ResponseMetricsReport {
            metric_kind: "step",
            final_value: s.final_value,
            peak: s.peak,
            peak_time_s: s.peak_time_s,
            overshoot_percent: Some(s.overshoot_percent),
            undershoot_percent: Some(s.undershoot_percent),
            rise_time_s: Some(s.rise_time_s),
            settling_time_s: s.settling_time_s,
            band: s.band,
            iae: s.iae,
            ise: s.ise,
            control_peak: Some(peak_u.or(s.control_peak)),
        }
    })
}

/// Padé minus exact for each metric (`null` where either has none).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MetricDifferences {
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
}

/// `a - b` when both are finite numbers (a metric difference; `None` otherwise).
pub(crate) fn difference(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(x), Some(e)) if x.is_finite() && e.is_finite() => Some(x - e),
        _ => None,
    }
}

impl MetricDifferences {
    /// `approx - exact`, metric by metric.
    pub fn between(approx: &ResponseMetricsReport, exact: &ResponseMetricsReport) -> Self {
        let (a, e) = (approx, exact);
        MetricDifferences {
            final_value: difference(Some(a.final_value), Some(e.final_value)),
            peak: difference(Some(a.peak), Some(e.peak)),
            peak_time_s: difference(Some(a.peak_time_s), Some(e.peak_time_s)),
            overshoot_percent: difference(a.overshoot_percent, e.overshoot_percent),
            rise_time_s: difference(a.rise_time_s.flatten(), e.rise_time_s.flatten()),
            settling_time_s: difference(a.settling_time_s, e.settling_time_s),
            iae: difference(Some(a.iae), Some(e.iae)),
            ise: difference(Some(a.ise), Some(e.ise)),
        }
    }
}

/// A response with every delay replaced by its Padé approximation, against the exact one.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PadeComparison {
    /// The Padé response's metrics.
    #[serde(flatten)]
    pub metrics: ResponseMetricsReport,
    /// The Padé order.
    pub order: usize,
    /// Padé minus exact, metric by metric.
    pub error: MetricDifferences,
    /// `max_k |y_pade(t_k) - y(t_k)|`.
    pub max_abs_difference: f64,
    /// The step-halving error estimate of the Padé response.
    pub error_estimate: f64,
}

impl PadeComparison {
    /// The comparison of the Padé (order `order`) response `y_pade` with its `metrics` and
    /// `error_estimate`, against the exact response `y` with `exact` metrics.
    pub fn new(
        order: usize,
        metrics: ResponseMetricsReport,
        exact: &ResponseMetricsReport,
        y_pade: &[f64],
        y: &[f64],
        error_estimate: f64,
    ) -> Self {
        PadeComparison {
            error: MetricDifferences::between(&metrics, exact),
            metrics,
            order,
            max_abs_difference: y_pade
                .iter()
                .zip(y)
                .fold(0.0f64, |acc, (x, e)| acc.max((x - e).abs())),
            error_estimate,
        }
    }
}

/// A compared pump controller's gate step in a [`TitoStepReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComparedTitoReport {
    /// The controller as given.
    pub controller: String,
    /// Whether the pump loop is stable.
    pub stable: bool,
    /// The metrics (stable loops).
    #[serde(flatten)]
    pub metrics: Option<ResponseMetricsReport>,
    /// The simulation step (s; stable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// The step-halving error estimate (stable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_estimate: Option<f64>,
    /// Closed-loop right-half-plane poles (unstable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub closed_loop_rhp_poles: Option<i64>,
}

/// A step of one input of a two-input, two-output model, open or with the pump loop closed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TitoStepReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The metrics of the chosen output.
    #[serde(flatten)]
    pub metrics: ResponseMetricsReport,
    /// The Padé comparison, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pade: Option<PadeComparison>,
    /// The model's name.
    pub model: String,
    /// The input stepped (`u1` or `u2`).
    pub input: String,
    /// The output reported (`y1` or `y2`).
    pub output: String,
    /// Whether the pump loop is closed.
    pub close_pump_loop: bool,
    /// The pump controller, with the pump loop closed.
    pub controller: Option<String>,
    /// The simulation step (s).
    pub dt: f64,
    /// The step-halving error estimate (0 for the exact open-loop step).
    pub error_estimate: f64,
    /// Times (s), when the response is asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<Vec<f64>>,
    /// The output, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<Vec<f64>>,
    /// The pump command (`null` with the pump loop open), when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u1: Option<Option<Vec<f64>>>,
    /// The compared pump controllers, when any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compare: Option<Vec<ComparedTitoReport>>,
}

/// `20 log10` of each magnitude.
pub fn magnitude_db(m: &[f64]) -> Vec<f64> {
    m.iter().map(|v| 20.0 * v.log10()).collect()
}

/// A compared pump controller in a [`TitoFreqReport`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComparedPumpFreq {
    /// The controller as given.
    pub controller: String,
    /// Whether the pump loop is stable.
    pub stable: bool,
    /// `|H(j w)|` (stable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnitude: Option<Vec<f64>>,
    /// `20 log10 |H(j w)|` (stable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub magnitude_db: Option<Vec<f64>>,
    /// `arg H(j w)` in degrees (stable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phase_deg: Option<Vec<f64>>,
    /// The bandwidth (rad/s; stable loops, `null` when `|H|` stays above).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bandwidth_rad_s: Option<Option<f64>>,
    /// Closed-loop right-half-plane poles (unstable loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub closed_loop_rhp_poles: Option<i64>,
}

impl ComparedPumpFreq {
    /// A stable pump loop's `|H|`, phase (degrees) and bandwidth (rad/s).
    pub fn stable(controller: &str, magnitude: &[f64], phase_deg: &[f64], bw: Option<f64>) -> Self {
        ComparedPumpFreq {
            controller: controller.to_string(),
            stable: true,
            magnitude: Some(magnitude.to_vec()),
            magnitude_db: Some(magnitude_db(magnitude)),
            phase_deg: Some(phase_deg.to_vec()),
            bandwidth_rad_s: Some(bw),
            closed_loop_rhp_poles: None,
        }
    }

    /// An unstable pump loop with `rhp_poles` closed-loop poles in the right half-plane.
    pub fn unstable(controller: &str, rhp_poles: i64) -> Self {
        ComparedPumpFreq {
            controller: controller.to_string(),
            stable: false,
            magnitude: None,
            magnitude_db: None,
            phase_deg: None,
            bandwidth_rad_s: None,
            closed_loop_rhp_poles: Some(rhp_poles),
        }
    }
}

/// The gate-to-`y_dwe` frequency response of a two-input, two-output model with its pump
/// loop closed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TitoFreqReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The grid (rad/s).
    pub w: Vec<f64>,
    /// `|H(j w)|`.
    pub magnitude: Vec<f64>,
    /// `20 log10 |H(j w)|`.
    pub magnitude_db: Vec<f64>,
    /// `arg H(j w)` (degrees, delays included).
    pub phase_deg: Vec<f64>,
    /// The bandwidth (rad/s).
    pub bandwidth_rad_s: Option<f64>,
    /// The model's name.
    pub model: String,
    /// The pump controller as an expression.
    pub controller: String,
    /// The compared pump controllers, when any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compare: Option<Vec<ComparedPumpFreq>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use canalid_lti::continuous::parse;
    use num_complex::Complex64;

    fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| lo * (hi / lo).powf(k as f64 / (n - 1) as f64))
            .collect()
    }

    #[test]
    fn loop_report_first_order_with_integrator() {
        // L = 1/s: |T| = 1/|1 + j w|, bandwidth 1 rad/s, one gain crossover at 1 rad/s with
        // PM = 90°, no phase crossover, M_s = 1 (|1 + L| >= 1).
        let g = parse("1/s").unwrap();
        let c = parse("1").unwrap();
        let a = analyse_loop(&g, &c, grid(1e-3, 1e3, 601), false).unwrap();
        assert!(a.stable() && a.notes().is_empty());
        let r = a.report(vec![], "defs");
        assert!((r.bandwidth_rad_s.unwrap() - 1.0).abs() < 1e-6, "{r:?}");
        let m = r.margins.as_ref().unwrap();
        assert!((m.phase_margin_deg.unwrap() - 90.0).abs() < 1e-6);
        assert!(m.gain_margin.is_none());
        let x = r.crossovers.as_ref().unwrap();
        assert_eq!(x.gain.len(), 1);
        assert!((x.gain[0].w_rad_s - 1.0).abs() < 1e-9);
        // S(j w) = j w/(1 + j w) at the grid's 300th point, against the closed form.
        let k = 300;
        let w = r.w[k];
        let s = Complex64::new(0.0, w) / Complex64::new(1.0, w);
        let got = r.sensitivity.as_ref().unwrap().magnitude[k];
        assert!((got - s.norm()).abs() < 1e-12, "{got} vs {}", s.norm());
        assert_eq!(r.range.points, 601);
        assert_eq!(r.range.w_min, 1e-3);
        assert_eq!(r.schema_version, SCHEMA_VERSION);
    }

    #[test]
    fn loop_report_unstable_has_no_closed_loop_channels() {
        // L = 2/(s - 1) e^{-s}... keep it rational: L = 0.5/(s - 1) has a closed-loop pole at
        // s = 0.5 (1 + L = 0 at s = 1 - 0.5).
        let g = parse("0.5/(s-1)").unwrap();
        let c = parse("1").unwrap();
        let a = analyse_loop(&g, &c, grid(1e-2, 1e2, 200), false).unwrap();
        assert_eq!(a.closed_loop_rhp_poles, 1);
        assert_eq!(a.open_loop_rhp_poles, 1);
        let r = a.report(vec![], "");
        assert!(!r.stable && r.sensitivity.is_none() && r.mt.is_none());
        assert!(r.range.max_delay_step_rad.is_none());
    }

    #[test]
    fn robust_evaluation_report_of_two_integrators() {
        // C = 1 on 1/s and 2/s: PMs 90°, steps 1 - e^{-t} and 1 - e^{-2t}; the worst settling
        // time is the slower member's ln(1/band) s.
        let c = parse("1").unwrap();
        let set = vec![
            ("a".to_string(), parse("1/s").unwrap()),
            ("b".to_string(), parse("2/s").unwrap()),
        ];
        let r = crate::robust::evaluate(&c, &set, 20.0, 0.02).unwrap();
        let rep = robust_evaluation_report(&c, &set, 20.0, 0.02, &r, ());
        assert_eq!(rep.plants.len(), 2);
        assert!(rep.members.iter().all(|m| m.stable));
        assert_eq!(rep.dt_s, 20.0 / 4000.0);
        let ts = rep.worst.settling_time_s.unwrap();
        assert!((ts - 50f64.ln()).abs() < 1e-2, "{ts}");
    }

    #[test]
    fn interconnection_step_is_returned_at_dt() {
        // 1/(s + 1) as an interconnection: y = 1 - e^{-t} at the requested step.
        let q = canalid_lti::continuous::parse_quasi("1/(s+1)").unwrap();
        let sys = System::from_quasi(&q).unwrap();
        let (t, y, err) = interconnection_step(&sys, 5.0, 0.01).unwrap();
        assert!((t[1] - 0.01).abs() < 1e-12, "{}", t[1]);
        let k = 100;
        assert!((t[k] - 1.0).abs() < 1e-9);
        assert!((y[k] - (1.0 - (-1f64).exp())).abs() < 1e-4, "{}", y[k]);
        assert!(err < 1e-3);
    }

    #[test]
    fn tito_channels_settle_at_the_elements_gains() {
        let m = canalid_lti::continuous::builtin("paper001-table1").unwrap();
        let opts = SimOptions {
            dt: 0.05,
            method: canalid_lti::continuous::Method::Exact,
        };
        let r = tito_channels(&m, "step", Excitation::Step, 200.0, &opts).unwrap();
        assert_eq!(r.responses.len(), 2);
        // G11 = 2.056 e^{-1.05 s}/(5.041 s + 1): its step ends at 2.056.
        let y11 = r.response("step", 1, 1);
        assert!(
            (y11[y11.len() - 1] - 2.056).abs() < 1e-6,
            "{}",
            y11[y11.len() - 1]
        );
        let y12 = r.response("step", 1, 2);
        assert!((y12[y12.len() - 1] + 0.3563).abs() < 1e-6);
        assert_eq!(r.t.len(), y11.len());
    }

    #[test]
    fn response_metrics_step_and_disturbance() {
        let t: Vec<f64> = (0..=20000).map(|k| k as f64 * 1e-3).collect();
        // A step y = 1 - e^{-t}: IAE = 1 s, settling in the 2 % band at ln 50 s.
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t).exp()).collect();
        let u: Vec<f64> = t.iter().map(|t| (-t).exp() * 3.0).collect();
        let s = response_metrics(&t, &y, Some(&u), 1.0, 0.02).unwrap();
        assert_eq!(s.metric_kind, "step");
        assert!((s.iae - 1.0).abs() < 1e-4, "{}", s.iae);
        assert!((s.settling_time_s.unwrap() - 50f64.ln()).abs() < 2e-3);
        assert_eq!(s.control_peak, Some(Some(3.0)));
        // A rejected disturbance y = t e^{-t}: its peak e^{-1} at t = 1 s, IAE = 1 s.
        let d: Vec<f64> = t.iter().map(|t| t * (-t).exp()).collect();
        let r = response_metrics(&t, &d, None, 0.0, 0.05).unwrap();
        assert_eq!(r.metric_kind, "disturbance");
        assert!((r.peak - (-1f64).exp()).abs() < 1e-6);
        assert!((r.peak_time_s - 1.0).abs() < 2e-3);
        assert!((r.iae - 1.0).abs() < 1e-3, "{}", r.iae);
        assert!(r.overshoot_percent.is_none() && r.control_peak.is_none());
        // Padé against exact: the differences and the largest gap.
        let y2: Vec<f64> = y.iter().map(|v| v * 1.01).collect();
        let s2 = response_metrics(&t, &y2, None, 1.01, 0.02).unwrap();
        let p = PadeComparison::new(2, s2, &s, &y2, &y, 0.0);
        assert!((p.error.final_value.unwrap() - 0.01).abs() < 1e-12);
        assert!((p.max_abs_difference - 0.01 * y[20000]).abs() < 1e-12);
        assert!(p.error.overshoot_percent.is_some());
        assert_eq!(magnitude_db(&[10.0, 0.1]), vec![20.0, -20.0]);
    }

    #[test]
    fn compared_step_reports_the_metrics_of_the_step() {
        // y = 1 - e^{-t} for L = 1/s: the final value 1, IAE = 1 s (the integral of e^{-t}).
        let g = parse("1/s").unwrap();
        let c = parse("1").unwrap();
        let s = compare_step(&g, &c, 20.0, 0.005, 0.02).unwrap();
        let r = ComparedStepReport::new("1", &s);
        let m = r.metrics.as_ref().unwrap();
        assert!((m.iae - 1.0).abs() < 1e-3, "{}", m.iae);
        assert!((m.settling_time_s.unwrap() - 50f64.ln()).abs() < 1e-2);
        assert!(r.stable && r.margins.is_some());
        let u = compare_step(&parse("0.5/(s-1)").unwrap(), &c, 20.0, 0.01, 0.02).unwrap();
        let r = ComparedStepReport::new("1", &u);
        assert!(!r.stable && r.closed_loop_rhp_poles == 1 && r.metrics.is_none());
    }
}
