//! The identification pipeline of one model: estimate on the estimation part, validate on
//! the validation part, and collect everything in a serialisable [`ModelReport`].

use crate::error::IdentError;
use crate::estimate::{estimate, Estimate, PemOptions};
use crate::model::{parameter_names, Orders, PolyModel, Structure};
use crate::validate::{
    fit_percent, residual_tests, simulate_segment, InformationCriteria, InitialCondition,
    ResidualTests,
};
use serde::{Deserialize, Serialize};

/// Version of the JSON schema of [`ModelReport`] and [`crate::search::SearchReport`].
pub const SCHEMA_VERSION: u32 = 1;

/// An experiment record split into an estimation part `[0, n_estimation)` and a validation
/// part `[n_estimation, len)`.
#[derive(Clone, Copy, Debug)]
pub struct Record<'a> {
    /// Output samples (deviations from the operating point).
    pub y: &'a [f64],
    /// Input samples (deviations from the operating point).
    pub u: &'a [f64],
    /// Samples used for estimation; the rest validates.
    pub n_estimation: usize,
    /// Sample time in seconds.
    pub sample_time_s: f64,
}

/// Options of [`identify`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdentifyOptions {
    /// Prediction-error search settings.
    pub pem: PemOptions,
    /// Initial-condition policy of the simulation FIT (default [`InitialCondition::Carry`];
    /// on a separate validation record `Carry` estimates the state there, as `compare`).
    pub initial_condition: InitialCondition,
    /// Horizon of the k-step prediction FIT.
    pub prediction_horizon: usize,
    /// Maximum lag of the residual tests.
    pub max_lag: usize,
    /// Let a search rank and choose models that are not admissible (unstable or integrating
    /// `A F`, noise model with a unit-circle root; see [`PolyModel::inadmissible_reason`]).
    /// Default false.
    pub allow_unstable: bool,
    /// The validation part `[n_estimation, len)` of the record is a separate experiment
    /// (its own initial state, no continuation of the estimation part). Default false.
    pub separate_validation: bool,
    /// Let a search choose a model whose free response dominates its validation FIT
    /// ([`ModelReport::free_response_dominates`]). Default false.
    #[serde(default)]
    pub allow_free_response: bool,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            pem: PemOptions::default(),
            initial_condition: InitialCondition::Carry,
            prediction_horizon: 1,
            max_lag: 25,
            allow_unstable: false,
            separate_validation: false,
            allow_free_response: false,
        }
    }
}

/// The start of the warning of [`ModelReport::with_continuous_or_warning`].
pub const NO_CONTINUOUS_WARNING: &str = "no continuous reading: ";

/// Fewest validation samples for models with `n_params` parameters: `max(20, 4 n_params)`.
/// Below that the FIT of a short part separates nothing and the residual tests have no lags
/// to test (a 1-sample part gave FIT `-inf` and a NaN Ljung–Box p).
pub fn min_validation_samples(n_params: usize) -> usize {
    (4 * n_params).max(20)
}

/// One named parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// `a1`, `b2`, ...
    pub name: String,
    /// Estimate.
    pub value: f64,
    /// Standard deviation (`null` in JSON when not identifiable).
    pub std: f64,
}

/// FIT of the k-step predictor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PredictionFit {
    /// k.
    pub horizon: usize,
    /// FIT % on the estimation part.
    pub estimation: f64,
    /// FIT % on the validation part (`null` without validation data).
    pub validation: Option<f64>,
}

/// FIT % figures with the conventions that produced them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitPercent {
    /// Simulation FIT on the estimation part.
    pub estimation: f64,
    /// Simulation FIT on the validation part (`null` without validation data).
    pub validation: Option<f64>,
    /// Always `"inf"`: these two are pure simulation.
    pub horizon: String,
    /// Initial-condition policy of the validation FIT as used: `carry` on the continuation
    /// of the estimation record, `estimate` on a separate validation record (asked for
    /// `carry`), or the policy asked for. On the estimation part `carry` is `estimate`.
    pub initial_condition: InitialCondition,
    /// Whether the validation part is a separate record (`false`: it continues the
    /// estimation part).
    #[serde(default)]
    pub separate_validation: bool,
    /// FIT of the k-step predictor (zero initial conditions at the record start, and at the
    /// start of a separate validation record).
    pub prediction: PredictionFit,
    /// Simulation FIT on the validation part from the input alone: one simulation from rest
    /// at the record's start (zero state, after the estimated offset), so no fitted initial
    /// state reaches the validation part; the estimation part is the transient it is given.
    /// On a separate validation record: from rest at its start, scored after its first
    /// quarter (the transient), with the carried FIT recomputed on the same samples for
    /// [`ModelReport::free_response_dominates`]. `null` without validation data.
    #[serde(default)]
    pub validation_from_rest: Option<f64>,
    /// On a separate validation record, when the fit estimated the output offset: that
    /// record's own output offset (its operating point less the first estimate removed
    /// with the data), estimated there together with its initial state
    /// ([`crate::validate::segment_output_offset`]) and removed before it is scored.
    /// `null` otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation_output_offset: Option<f64>,
}

/// The largest relative sd of a static gain that a model for control may have.
pub const GAIN_RELATIVE_SD_LIMIT: f64 = 0.5;

/// Points by which the carried validation FIT may exceed
/// [`FitPercent::validation_from_rest`] before the free response is said to dominate.
pub const FREE_RESPONSE_MARGIN: f64 = 5.0;

/// What was removed from the record before the model was fitted, and what the fit itself
/// estimated (the output offset of [`canalid_data::Detrend::Offset`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Preprocessing {
    /// The detrending mode (`offset`, `initial`, `mean`, `linear`, `none`; `given` when
    /// both operating points were given).
    pub detrend: String,
    /// The input's operating point, in its units (the mean of what was removed).
    pub input_offset: f64,
    /// The output's operating point, in its units: with `offset`, the first estimate
    /// removed before the fit plus the fit's own constant; for `linear`, the mean of the
    /// removed line.
    pub output_offset: f64,
    /// Standard deviation of [`Preprocessing::output_offset`] from the fit's covariance
    /// (`null` unless it was estimated with the model).
    pub output_offset_std: Option<f64>,
    /// The part of the output offset that the fit estimated (`null` when none).
    #[serde(default)]
    pub output_offset_fitted: Option<f64>,
}

/// The search record, as reported.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EstimationInfo {
    /// "least squares (QR)" or "prediction error (Gauss-Newton / Levenberg-Marquardt)".
    pub method: String,
    /// Samples in the loss.
    pub n_samples: usize,
    /// Accepted iterations.
    pub iterations: usize,
    /// Cost evaluations.
    pub cost_evaluations: usize,
    /// Machine-readable stop reason.
    pub stop_reason: crate::estimate::StopReason,
    /// The stop reason in words.
    pub stop_description: String,
    /// Whether a minimum was found.
    pub converged: bool,
    /// Loss at the initial estimate.
    pub initial_loss: f64,
    /// Initial conditions of the prediction-error filters.
    pub initial_condition: String,
    /// The covariance formula used ([`crate::coloured::describe`]).
    #[serde(default)]
    pub covariance: String,
    /// AR order of the residual model in the covariance; 0 for the white-noise formula.
    #[serde(default)]
    pub covariance_ar_order: usize,
}

/// Everything known about one identified model; its JSON form is the `identify` schema.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// Structure.
    pub structure: Structure,
    /// Sample time (s).
    pub sample_time_s: f64,
    /// Orders and delay.
    pub orders: Orders,
    /// `[1, a1, ..]`.
    #[serde(rename = "A")]
    pub a: Vec<f64>,
    /// `[b1, ..]` without the nk leading zeros.
    #[serde(rename = "B")]
    pub b: Vec<f64>,
    /// `[1, c1, ..]`.
    #[serde(rename = "C")]
    pub c: Vec<f64>,
    /// `[1, d1, ..]`.
    #[serde(rename = "D")]
    pub d: Vec<f64>,
    /// `[1, f1, ..]`.
    #[serde(rename = "F")]
    pub f: Vec<f64>,
    /// Parameters with standard deviations.
    pub parameters: Vec<Parameter>,
    /// Covariance of the parameters, rows in `parameters` order.
    pub covariance: Vec<Vec<f64>>,
    /// Innovation variance `N V/(N - d)`.
    pub noise_variance: f64,
    /// Loss `V` on the estimation data.
    pub loss: f64,
    /// Static gain `B(1)/(A(1) F(1))` (output units per input unit).
    pub static_gain: f64,
    /// Whether `A F` has every root inside the unit circle.
    pub stable: bool,
    /// Whether a search may hand this model to a user: `A F` stable and no root of `C` or
    /// `D` at the unit circle ([`PolyModel::inadmissible_reason`]).
    pub admissible: bool,
    /// Why the model is not admissible (`null` when it is).
    pub inadmissible_reason: Option<String>,
    /// FIT % figures.
    pub fit_percent: FitPercent,
    /// Residual tests.
    pub residual_tests: ResidualTests,
    /// AIC, MDL, FPE.
    pub information_criteria: InformationCriteria,
    /// How the estimate was found.
    pub estimation: EstimationInfo,
    /// Samples of the estimation and validation parts.
    pub n_estimation: usize,
    /// Samples of the validation part.
    pub n_validation: usize,
    /// The delay the estimate shows: `nk` plus the leading B coefficients that are not
    /// significant (`|b| < 2 sd`). A model with a spare leading tap (nk = 5, b1 ~ 0) reads as
    /// the same 6-sample delay.
    pub effective_nk: usize,
    /// Things a user should know before trusting the model.
    pub warnings: Vec<String>,
    /// The continuous-time reading (`identify --continuous`), see
    /// [`crate::continuous::ContinuousReport`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continuous: Option<crate::continuous::ContinuousReport>,
    /// The feedback test on the estimation part ([`crate::feedback`]): whether past
    /// residuals predict the input (data recorded under control); `null` when the part is
    /// too short to test.
    #[serde(default)]
    pub feedback: Option<crate::feedback::FeedbackTest>,
    /// The operating point removed and the offset estimated with the model (`null` when the
    /// caller did not say how the record was prepared and no offset was fitted).
    #[serde(default)]
    pub preprocessing: Option<Preprocessing>,
    /// The carried validation FIT exceeds the FIT from rest
    /// ([`FitPercent::validation_from_rest`]) by more than [`FREE_RESPONSE_MARGIN`] points:
    /// the fitted initial state, not the input, explains the validation part. A search does
    /// not choose such a model unless allowed.
    #[serde(default)]
    pub free_response_dominates: bool,
    /// A pole and a zero coincide within 2 sd ([`crate::parsimony::cancellation`]): a search
    /// ranks such a model below the candidate with fewer parameters whose FIT is within one
    /// point.
    #[serde(default)]
    pub overparameterised: bool,
}

impl ModelReport {
    /// The parameter covariance as a matrix.
    pub fn covariance_matrix(&self) -> nalgebra::DMatrix<f64> {
        let d = self.covariance.len();
        nalgebra::DMatrix::from_fn(d, d, |i, j| {
            self.covariance[i].get(j).copied().unwrap_or(f64::NAN)
        })
    }

    /// Adds the continuous reading with standard deviations from the covariance.
    pub fn with_continuous(mut self) -> Result<Self, IdentError> {
        self.continuous = Some(self.continuous_reading()?);
        Ok(self)
    }

    /// As [`ModelReport::with_continuous`], but a model without a continuous equivalent is
    /// kept as it is, without `continuous` and with a warning that starts with
    /// [`NO_CONTINUOUS_WARNING`] and says why.
    pub fn with_continuous_or_warning(mut self) -> Self {
        match self.continuous_reading() {
            Ok(c) => self.continuous = Some(c),
            Err(e) => self.warnings.push(format!("{NO_CONTINUOUS_WARNING}{e}")),
        }
        self
    }

    fn continuous_reading(&self) -> Result<crate::continuous::ContinuousReport, IdentError> {
        let cov = self.covariance_matrix();
        let has_cov = cov.iter().all(|v| v.is_finite()) && cov.nrows() == self.parameters.len();
        crate::continuous::continuous_report(&self.model(), has_cov.then_some(&cov))
    }

    /// Completes [`ModelReport::preprocessing`] with what was removed before the fit:
    /// `detrend` by name, and the input's and output's operating points removed (the means
    /// of what was subtracted). The offset the fit estimated, if any, is added to the
    /// output's.
    pub fn with_preparation(
        mut self,
        detrend: &str,
        input_offset: f64,
        output_offset_removed: f64,
    ) -> Self {
        let fitted = self
            .preprocessing
            .as_ref()
            .and_then(|p| p.output_offset_fitted);
        let std = self
            .preprocessing
            .as_ref()
            .and_then(|p| p.output_offset_std);
        self.preprocessing = Some(Preprocessing {
            detrend: detrend.to_string(),
            input_offset,
            output_offset: output_offset_removed + fitted.unwrap_or(0.0),
            output_offset_std: std,
            output_offset_fitted: fitted,
        });
        self
    }

    /// `p` with the output offsets this report removed ([`output_offset_at`]) moved from
    /// the data into the removed operating point, so a figure drawn from it shows what the
    /// report scores. `separate`: the validation part is a separate record.
    pub fn shifted(&self, p: &canalid_data::Prepared, separate: bool) -> canalid_data::Prepared {
        let (c, c_val) = (
            self.fitted_output_offset(),
            self.fit_percent.validation_output_offset,
        );
        let mut q = p.clone();
        let ne = p.n_estimation.min(q.y.len());
        for k in 0..q.y.len() {
            let d = output_offset_at(k, ne, separate, c, c_val);
            q.y[k] -= d;
            q.y_offset[k] += d;
        }
        q
    }

    /// The constant the fit estimated in the output (0 when none): the data the report's
    /// simulations and residuals compare with are the prepared output less this.
    pub fn fitted_output_offset(&self) -> f64 {
        self.preprocessing
            .as_ref()
            .and_then(|p| p.output_offset_fitted)
            .unwrap_or(0.0)
    }

    /// Standard deviation of [`ModelReport::static_gain`] by first-order propagation of
    /// the covariance through `K = B(1) / (A(1) F(1))`: `dK/db_j = 1/(A(1) F(1))`,
    /// `dK/da_i = -K/A(1)`, `dK/df_i = -K/F(1)`. Infinite when the covariance is not
    /// finite (parameters not identifiable).
    pub fn static_gain_std(&self) -> f64 {
        let o = self.orders;
        let d = self.parameters.len();
        let cov = self.covariance_matrix();
        if cov.nrows() != d || cov.iter().any(|v| !v.is_finite()) {
            return f64::INFINITY;
        }
        let (a1, f1) = (self.a.iter().sum::<f64>(), self.f.iter().sum::<f64>());
        let k = self.static_gain;
        let mut g = vec![0.0; d];
        for gi in g.iter_mut().take(o.na) {
            *gi = -k / a1;
        }
        for gi in g.iter_mut().skip(o.na).take(o.nb) {
            *gi = 1.0 / (a1 * f1);
        }
        let i_f = o.na + o.nb + o.nc + o.nd;
        for gi in g.iter_mut().skip(i_f).take(o.nf) {
            *gi = -k / f1;
        }
        let var: f64 = (0..d)
            .map(|i| (0..d).map(|j| g[i] * cov[(i, j)] * g[j]).sum::<f64>())
            .sum();
        if var.is_finite() && var >= 0.0 {
            var.sqrt()
        } else {
            f64::INFINITY
        }
    }

    /// Why the static gain is not determined by the data: its 95 % interval
    /// `K +/- 1.96 sd` includes zero, or its relative sd exceeds
    /// [`GAIN_RELATIVE_SD_LIMIT`]. `None` when it is determined. A model for control needs a
    /// gain of known sign and size.
    pub fn undetermined_gain_reason(&self) -> Option<String> {
        let k = self.static_gain;
        let sd = self.static_gain_std();
        if !sd.is_finite() || !k.is_finite() {
            return Some(format!(
                "the static gain {k:.4e} is not identifiable (its sd is not finite)"
            ));
        }
        if k.abs() <= 1.96 * sd {
            return Some(format!(
                "the static gain's 95 % interval {k:.4e} +/- {:.3e} includes zero",
                1.96 * sd
            ));
        }
        let rel = sd / k.abs();
        (rel > GAIN_RELATIVE_SD_LIMIT).then(|| {
            format!(
                "the static gain {k:.4e} has a relative sd of {:.0} % (more than {:.0} %)",
                100.0 * rel,
                100.0 * GAIN_RELATIVE_SD_LIMIT
            )
        })
    }

    /// The model itself.
    pub fn model(&self) -> PolyModel {
        PolyModel {
            structure: self.structure,
            orders: self.orders,
            sample_time_s: self.sample_time_s,
            a: self.a.clone(),
            b: self.b.clone(),
            c: self.c.clone(),
            d: self.d.clone(),
            f: self.f.clone(),
        }
    }
}

/// Estimates and validates one model.
///
/// Errors: those of [`estimate`], and [`IdentError::ValidationTooShort`] when the validation
/// part is shorter than [`min_validation_samples`].
pub fn identify(
    rec: &Record<'_>,
    structure: Structure,
    orders: Orders,
    opts: &IdentifyOptions,
) -> Result<ModelReport, IdentError> {
    let ne = rec.n_estimation.min(rec.y.len());
    let est = estimate(
        structure,
        orders,
        rec.sample_time_s,
        &rec.y[..ne],
        &rec.u[..ne],
        &opts.pem,
    )?;
    check_validation_length(rec, est.model.orders.n_params())?;
    Ok(report_with_offset(rec, est, opts))
}

/// [`report`] on the record less the output offset the fit estimated (if any): on the
/// estimation part, and on a validation part that continues it (a separate validation
/// record has its own operating point).
///
/// A separate validation record's own offset is estimated there, with its initial state
/// ([`FitPercent::validation_output_offset`]): the estimation record's offset says nothing
/// of another experiment's operating point, and the first (FIR) estimate removed with the
/// data is poor on a short record.
pub fn report_with_offset(rec: &Record<'_>, est: Estimate, opts: &IdentifyOptions) -> ModelReport {
    let Some(off) = est.output_offset else {
        return report(rec, est, opts);
    };
    let n = rec.y.len();
    let ne = rec.n_estimation.min(n);
    let separate = opts.separate_validation && ne < n;
    let c_val = separate
        .then(|| crate::validate::segment_output_offset(&est.model, &rec.y[ne..], &rec.u[ne..]));
    if off.value == 0.0 && c_val.is_none() {
        return report(rec, est, opts);
    }
    let y: Vec<f64> = rec
        .y
        .iter()
        .enumerate()
        .map(|(k, v)| v - output_offset_at(k, ne, separate, off.value, c_val))
        .collect();
    let mut r = report(&Record { y: &y, ..*rec }, est, opts);
    r.fit_percent.validation_output_offset = c_val;
    r
}

/// The output offset removed at sample `k` of a record whose first `n_estimation` samples
/// estimated the model: the fitted offset on the estimation part and on a validation part
/// that continues it; on a `separate` validation record its own offset (`validation`,
/// [`FitPercent::validation_output_offset`]), or none when it was not estimated.
pub fn output_offset_at(
    k: usize,
    n_estimation: usize,
    separate: bool,
    fitted: f64,
    validation: Option<f64>,
) -> f64 {
    if separate && k >= n_estimation {
        validation.unwrap_or(0.0)
    } else {
        fitted
    }
}

/// [`IdentError::ValidationTooShort`] when `rec` has a validation part shorter than
/// [`min_validation_samples`]`(n_params)`.
pub fn check_validation_length(rec: &Record<'_>, n_params: usize) -> Result<(), IdentError> {
    let n = rec.y.len();
    let nv = n - rec.n_estimation.min(n);
    let needed = min_validation_samples(n_params);
    if nv > 0 && nv < needed {
        return Err(IdentError::ValidationTooShort {
            available: nv,
            parameters: n_params,
            needed,
        });
    }
    Ok(())
}

/// The simulation that the reported FIT scores, and the samples it covers: the validation
/// part when there is one (carried on, or on its own for a separate record), else the
/// estimation part. A figure drawn from it shows exactly the reported FIT.
pub fn scored_simulation(
    m: &PolyModel,
    rec: &Record<'_>,
    opts: &IdentifyOptions,
) -> (std::ops::Range<usize>, Vec<f64>) {
    let n = rec.y.len();
    let ne = rec.n_estimation.min(n);
    let ic = opts.initial_condition;
    if ne == n {
        return (0..n, simulate_segment(m, rec.y, rec.u, 0..n, ic));
    }
    if opts.separate_validation {
        let ic = if ic == InitialCondition::Carry {
            InitialCondition::Estimate
        } else {
            ic
        };
        let sim = simulate_segment(m, &rec.y[ne..], &rec.u[ne..], 0..n - ne, ic);
        (ne..n, sim)
    } else {
        (ne..n, simulate_segment(m, rec.y, rec.u, ne..n, ic))
    }
}

/// Validates an estimate on a record and builds its report.
pub fn report(rec: &Record<'_>, est: Estimate, opts: &IdentifyOptions) -> ModelReport {
    let n = rec.y.len();
    let ne = rec.n_estimation.min(n);
    let m = &est.model;
    let o = m.orders;
    let ic = opts.initial_condition;
    let separate = opts.separate_validation && ne < n;
    let fit_est = fit_percent(&rec.y[..ne], &simulate_segment(m, rec.y, rec.u, 0..ne, ic));
    let has_val = ne < n;
    // On a separate record nothing carries over: its state is estimated (as `compare`).
    let ic_val = if separate && ic == InitialCondition::Carry {
        InitialCondition::Estimate
    } else {
        ic
    };
    let (yv, uv) = (&rec.y[ne..], &rec.u[ne..]);
    let scored = has_val.then(|| scored_simulation(m, rec, opts));
    let fit_val = scored
        .as_ref()
        .map(|(seg, sim)| fit_percent(&rec.y[seg.clone()], sim));
    // The validation part from the input alone, and the carried FIT on the same samples.
    let from_rest = scored.as_ref().map(|(_, sim)| {
        if separate {
            let nv = n - ne;
            let s0 = nv / 4;
            let rest = simulate_segment(m, yv, uv, 0..nv, InitialCondition::Zero);
            (
                fit_percent(&yv[s0..], &rest[s0..]),
                fit_percent(&yv[s0..], &sim[s0..]),
            )
        } else {
            let rest = simulate_segment(m, rec.y, rec.u, 0..n, InitialCondition::Zero);
            (
                fit_percent(&rec.y[ne..], &rest[ne..]),
                fit_percent(&rec.y[ne..], sim),
            )
        }
    });
    let free_response_dominates = from_rest.is_some_and(|(rest, carried)| {
        carried - rest > FREE_RESPONSE_MARGIN || (carried.is_finite() && !rest.is_finite())
    });
    let k = opts.prediction_horizon.max(1);
    let pred = if separate {
        let mut p = m.predict(&rec.y[..ne], &rec.u[..ne], k);
        p.extend(m.predict(yv, uv, k));
        p
    } else {
        m.predict(rec.y, rec.u, k)
    };
    let prediction = PredictionFit {
        horizon: k,
        estimation: fit_percent(&rec.y[..ne], &pred[..ne]),
        validation: has_val.then(|| fit_percent(&rec.y[ne..], &pred[ne..])),
    };
    // Skip the start-up transient of the zero-initial-condition filters.
    let skip = |len: usize| o.na.max(o.nk + o.nb).max(o.nf).min(len / 4);
    let residual_tests = if separate {
        let eps = m.residuals(yv, uv);
        let s0 = skip(n - ne);
        residual_tests(
            &eps[s0..],
            &uv[s0..],
            opts.max_lag,
            o.nc + o.nd,
            "validation",
        )
    } else if has_val {
        let eps = m.residuals(rec.y, rec.u);
        residual_tests(
            &eps[ne..],
            &rec.u[ne..],
            opts.max_lag,
            o.nc + o.nd,
            "validation",
        )
    } else {
        let eps = m.residuals(rec.y, rec.u);
        let skip = skip(ne);
        residual_tests(
            &eps[skip..ne],
            &rec.u[skip..ne],
            opts.max_lag,
            o.nc + o.nd,
            "estimation",
        )
    };
    let d = o.n_params();
    // Every estimated coefficient counts, the initial state's too, on the loss minimised.
    let information_criteria = InformationCriteria::new(
        est.loss,
        d + est.n_initial_state + usize::from(est.output_offset.is_some()),
        est.n_samples,
    );
    let std = est.std();
    let names = parameter_names(&o);
    let theta = m.theta();
    let parameters: Vec<Parameter> = names
        .into_iter()
        .zip(theta.iter().zip(&std))
        .map(|(name, (value, std))| Parameter {
            name,
            value: *value,
            std: *std,
        })
        .collect();
    let covariance: Vec<Vec<f64>> = (0..d)
        .map(|i| (0..d).map(|j| est.covariance[(i, j)]).collect())
        .collect();
    let mut warnings = Vec::new();
    let feedback = {
        let eps = m.residuals(&rec.y[..ne], &rec.u[..ne]);
        let s0 = skip(ne);
        // Lag 0 is tested when the model has no direct term (`feedback_test_from`).
        let first_lag = usize::from(o.nk == 0);
        crate::feedback::feedback_test_with_delay(
            &rec.u[s0..ne],
            &eps[s0..],
            first_lag,
            crate::feedback::FEEDBACK_LAGS,
            crate::feedback::FEEDBACK_CONFIDENCE,
            o.nk,
        )
        .ok()
    };
    if let Some(w) = feedback.as_ref().and_then(|f| f.warning()) {
        warnings.push(w);
    }
    let conv = &est.convergence;
    if !conv.stop_reason.converged() {
        warnings.push(format!(
            "the prediction-error search did not converge ({} after {} iterations); the estimate may not be a minimum",
            conv.stop_reason.describe(),
            conv.iterations
        ));
    }
    let stable = m.is_stable();
    let inadmissible_reason = m
        .inadmissible_reason()
        .or_else(|| crate::parsimony::slow_mode_reason(m, ne));
    if !stable {
        warnings.push("the input-output model is unstable (a root of A F on or outside the unit circle); its simulation diverges".into());
    } else if let Some(r) = &inadmissible_reason {
        warnings.push(format!(
            "not admissible: {r}; a search does not choose such a model unless unstable models are allowed"
        ));
    }
    if let (Some(b1), Some(&s1)) = (m.b.first(), std.get(o.na)) {
        if b1.abs() < s1 {
            warnings.push(format!(
                "b1 = {b1:.4e} is smaller than its standard deviation {s1:.2e}: nk = {} may be too small",
                o.nk
            ));
        }
    }
    if std.iter().any(|s| !s.is_finite()) {
        warnings.push("some parameters are not identifiable from these data (singular information matrix); their std is null".into());
    }
    let cancellation = crate::parsimony::cancellation(m, &est.covariance);
    if let Some(c) = &cancellation {
        warnings.push(format!("over-parameterised: {}", c.describe()));
    }
    if let Some((rest, carried)) = from_rest.filter(|_| free_response_dominates) {
        warnings.push(format!(
            "the free response dominates: the validation FIT is {carried:.1} % with the fitted initial state carried on and {rest:.1} % from rest; the input explains less than the FIT says (a slow mode playing an offset or a trend?)"
        ));
    }
    let preprocessing = est.output_offset.map(|off| Preprocessing {
        detrend: "offset".into(),
        input_offset: 0.0,
        output_offset: off.value,
        output_offset_std: Some(off.std),
        output_offset_fitted: Some(off.value),
    });
    let mut effective_nk = o.nk;
    for i in 0..o.nb.saturating_sub(1) {
        let (b, sd) = (m.b[i], std[o.na + i]);
        if b.abs() < 2.0 * sd {
            effective_nk += 1;
        } else {
            break;
        }
    }
    let method = if conv.stop_reason == crate::estimate::StopReason::LeastSquares {
        "least squares (QR)"
    } else {
        "prediction error (Gauss-Newton / Levenberg-Marquardt)"
    };
    let initial_condition = if conv.stop_reason == crate::estimate::StopReason::LeastSquares {
        "rows t >= max(na, nk+nb-1): no value before the first sample is used".to_string()
    } else if opts.pem.initial_condition == InitialCondition::Zero {
        // (`Carry` is `Estimate` for the estimate.)
        "zero: filters start at rest at the first estimation sample".to_string()
    } else {
        "estimate: the predictor's free response is estimated jointly (variable projection)"
            .to_string()
    };
    ModelReport {
        schema_version: SCHEMA_VERSION,
        structure: m.structure,
        sample_time_s: rec.sample_time_s,
        orders: o,
        a: m.a.clone(),
        b: m.b.clone(),
        c: m.c.clone(),
        d: m.d.clone(),
        f: m.f.clone(),
        parameters,
        covariance,
        noise_variance: est.noise_variance,
        loss: est.loss,
        static_gain: m.static_gain(),
        stable,
        admissible: inadmissible_reason.is_none(),
        inadmissible_reason,
        fit_percent: FitPercent {
            estimation: fit_est,
            validation: fit_val,
            horizon: "inf".into(),
            initial_condition: ic_val,
            separate_validation: separate,
            prediction,
            validation_from_rest: from_rest.map(|r| r.0),
            validation_output_offset: None,
        },
        residual_tests,
        information_criteria,
        estimation: EstimationInfo {
            method: method.into(),
            n_samples: est.n_samples,
            iterations: conv.iterations,
            cost_evaluations: conv.cost_evaluations,
            stop_reason: conv.stop_reason,
            stop_description: conv.stop_reason.describe().into(),
            converged: conv.stop_reason.converged(),
            initial_loss: conv.initial_loss,
            initial_condition,
            covariance: crate::coloured::describe(
                est.covariance_ar_order,
                m.structure == Structure::Oe,
            ),
            covariance_ar_order: est.covariance_ar_order,
        },
        n_estimation: ne,
        n_validation: n - ne,
        effective_nk,
        warnings,
        continuous: None,
        feedback,
        preprocessing,
        free_response_dominates,
        overparameterised: cancellation.is_some(),
    }
}
