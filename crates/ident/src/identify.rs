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
    Ok(report(rec, est, opts))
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
    let fit_val = has_val.then(|| {
        let (seg, sim) = scored_simulation(m, rec, opts);
        fit_percent(&rec.y[seg], &sim)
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
    let information_criteria =
        InformationCriteria::new(est.loss, d + est.n_initial_state, est.n_samples);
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
        crate::feedback::feedback_test_from(
            &rec.u[s0..ne],
            &eps[s0..],
            first_lag,
            crate::feedback::FEEDBACK_LAGS,
            crate::feedback::FEEDBACK_CONFIDENCE,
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
    let inadmissible_reason = m.inadmissible_reason();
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
    }
}
