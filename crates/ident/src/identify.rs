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
    /// Initial-condition policy of the simulation FIT.
    pub initial_condition: InitialCondition,
    /// Horizon of the k-step prediction FIT.
    pub prediction_horizon: usize,
    /// Maximum lag of the residual tests.
    pub max_lag: usize,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        IdentifyOptions {
            pem: PemOptions::default(),
            initial_condition: InitialCondition::Estimate,
            prediction_horizon: 1,
            max_lag: 25,
        }
    }
}

/// The start of the warning of [`ModelReport::with_continuous_or_warning`].
pub const NO_CONTINUOUS_WARNING: &str = "no continuous reading: ";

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
    /// Initial-condition policy at the start of each part.
    pub initial_condition: InitialCondition,
    /// FIT of the k-step predictor (zero initial conditions at the record start).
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
    Ok(report(rec, est, opts))
}

/// Validates an estimate on a record and builds its report.
pub fn report(rec: &Record<'_>, est: Estimate, opts: &IdentifyOptions) -> ModelReport {
    let n = rec.y.len();
    let ne = rec.n_estimation.min(n);
    let m = &est.model;
    let o = m.orders;
    let ic = opts.initial_condition;
    let fit_est = fit_percent(&rec.y[..ne], &simulate_segment(m, rec.y, rec.u, 0..ne, ic));
    let has_val = ne < n;
    let fit_val =
        has_val.then(|| fit_percent(&rec.y[ne..], &simulate_segment(m, rec.y, rec.u, ne..n, ic)));
    let pred = m.predict(rec.y, rec.u, opts.prediction_horizon);
    let prediction = PredictionFit {
        horizon: opts.prediction_horizon.max(1),
        estimation: fit_percent(&rec.y[..ne], &pred[..ne]),
        validation: has_val.then(|| fit_percent(&rec.y[ne..], &pred[ne..])),
    };
    let eps = m.residuals(rec.y, rec.u);
    let residual_tests = if has_val {
        residual_tests(
            &eps[ne..],
            &rec.u[ne..],
            opts.max_lag,
            o.nc + o.nd,
            "validation",
        )
    } else {
        // Skip the start-up transient of the zero-initial-condition filters.
        let skip = o.na.max(o.nk + o.nb).max(o.nf).min(ne / 4);
        residual_tests(
            &eps[skip..ne],
            &rec.u[skip..ne],
            opts.max_lag,
            o.nc + o.nd,
            "estimation",
        )
    };
    let d = o.n_params();
    let information_criteria = InformationCriteria::new(est.loss, d, est.n_samples);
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
    let conv = &est.convergence;
    if !conv.stop_reason.converged() {
        warnings.push(format!(
            "the prediction-error search did not converge ({} after {} iterations); the estimate may not be a minimum",
            conv.stop_reason.describe(),
            conv.iterations
        ));
    }
    let stable = m.is_stable();
    if !stable {
        warnings.push("the input-output model is unstable (a root of A F on or outside the unit circle); its simulation diverges".into());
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
        fit_percent: FitPercent {
            estimation: fit_est,
            validation: fit_val,
            horizon: "inf".into(),
            initial_condition: ic,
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
        },
        n_estimation: ne,
        n_validation: n - ne,
        effective_nk,
        warnings,
        continuous: None,
    }
}
