//! Data taken under control: a test for feedback, and the two-stage method.
//!
//! **Feedback test** (a Granger-type test of whether past residuals predict the input;
//! Granger 1969, Ljung 1999 sec. 13.4 and 16.6), in the univariate-residual form of Haugh
//! (1976, *J. Am. Stat. Assoc.* 71:378, eq. 2.5). Under open loop the input is independent
//! of the noise, so the input at `t` is independent of the residuals `eps(t - k)`, `k >= 1`,
//! of a model that explains the input's effect; under feedback `u(t)` reacts to past
//! outputs and so to past noise, and the correlation appears at positive lags. The test:
//!
//! 1. whiten the input and the residuals, each by its own least-squares AR model of order
//!    `p = min(20, N/10)`: `w(t) = u(t) + a_1 u(t-1) + .. + a_p u(t-p)`, `v(t)` likewise;
//! 2. `rho(k) = sum_t w(t) v(t-k) / sqrt(sum w^2 sum v^2)`, `k = k0..M`, with `k0 = 0`
//!    when the model has no direct term (`nk >= 1`, [`feedback_test_from`]: a controller
//!    that acts within the sample leaves its strongest trace at lag 0), otherwise `k0 = 1`;
//! 3. `S = N_w sum_{k=k0}^M rho(k)^2`, which is asymptotically chi-square with
//!    `M - k0 + 1` degrees of freedom when the two series are independent (Haugh 1976, Theorem 1: the sample
//!    cross-correlations of two independent white series are independent with variance
//!    `1/N`). Whitening both matters: one coloured series left (the residuals of OE carry
//!    the noise colour; a PRBS with long holds is not an AR process) inflates the variance
//!    of `rho` by Bartlett's factor `sum_j rho_w(j) rho_v(j)`;
//! 4. feedback is flagged when `S` exceeds the chi-square quantile at the confidence level
//!    (99 % by default: about one false alarm in 100 open-loop records).
//!
//! Under feedback the direct prediction-error method with a correct noise model (ARMAX,
//! BJ) stays consistent; OE and instrumental variables with inputs as instruments do not
//! (Ljung 1999 sec. 13.4, Forssell & Ljung 1999, Automatica 35:1215).
//!
//! **Two-stage method** (Van den Hof & Schrama 1993, Automatica 29:1523): when the
//! reference `r` of the loop is recorded, it is independent of the noise. Stage 1 projects
//! the input on the reference, `u_r(t) = sum_{k=0}^{L} s_k r(t-k)` (a causal FIR estimate of
//! the sensitivity `S_ur`, least squares); stage 2 identifies the plant from `u_r` to `y`,
//! where `u - u_r` (the part of the input the noise caused) has been removed, so that OE
//! and the other structures are consistent again. At a finite record the FIR, fitted on the
//! same samples, keeps about `L / N` of that noise-driven part: the estimate carries a bias
//! that grows with `L` and that its reported sd does not include (measured on a PI loop
//! with 1500 samples: 0.38 of one estimate's sd at `L = 60`, 0.79 at 150, 1.5 at 300;
//! `crates/ident/tests/feedback.rs`). `L` should cover the loop's settling and no more.

use crate::error::IdentError;
use crate::lsq::QrLsq;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

/// Confidence level of the feedback test.
pub const FEEDBACK_CONFIDENCE: f64 = 0.99;

/// Lags tested.
pub const FEEDBACK_LAGS: usize = 25;

/// The outcome of the feedback test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeedbackTest {
    /// `S = N_w sum rho(k)^2` over lags `1..=lags`.
    pub statistic: f64,
    /// The first lag tested: 0 when the model has no direct term (lag 0 is then part of
    /// the test, [`feedback_test_from`]), otherwise 1.
    #[serde(default = "one")]
    pub first_lag: usize,
    /// The last lag `M`; the degrees of freedom are `M - first_lag + 1`.
    pub lags: usize,
    /// Confidence level.
    pub confidence: f64,
    /// The chi-square quantile `S` is compared with.
    pub threshold: f64,
    /// `P(chi2_M > S)`.
    pub p_value: f64,
    /// Order of the AR models that whitened the input and the residuals.
    pub ar_order: usize,
    /// Samples of the whitened input.
    pub n: usize,
    /// The largest `|rho(k)|` and its lag.
    pub max_abs_correlation: f64,
    /// Lag of the largest `|rho(k)|`, samples.
    pub max_lag: usize,
    /// `S > threshold`, and the residuals carry no input effect inside the model's delay
    /// ([`FeedbackTest::delay_overestimated`]).
    pub feedback_detected: bool,
    /// The other side, residuals that *follow* the input inside the model's delay:
    /// `S_u = N_w sum_{k=1}^{nk-1} rho_u(k)^2`, `rho_u(k)` the correlation of `w(t)` with
    /// `v(t + k)`. `null` when the model's delay is below 2 samples.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub input_effect: Option<InputEffect>,
    /// `S_u` exceeds its quantile: the residuals follow the input at lags where the model
    /// says the input has no effect yet. The input acts sooner than the model's delay; such a
    /// residual, whitened imperfectly (a PRBS with holds is not an AR process), also makes
    /// `S` large without any feedback, so feedback is then not concluded.
    #[serde(default)]
    pub delay_overestimated: bool,
}

/// The residual-follows-input side of [`FeedbackTest`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputEffect {
    /// `S_u` over lags `1..=last_lag`.
    pub statistic: f64,
    /// The last lag tested, `nk - 1`.
    pub last_lag: usize,
    /// The chi-square quantile (`last_lag` degrees of freedom, same confidence).
    pub threshold: f64,
    /// The largest `|rho_u(k)|`.
    pub max_abs_correlation: f64,
    /// Its lag.
    pub max_lag: usize,
}

impl FeedbackTest {
    /// The warning a report carries when feedback is detected.
    pub fn warning(&self) -> Option<String> {
        if self.delay_overestimated {
            let ie = self.input_effect.as_ref()?;
            return Some(format!(
                "the delay is overestimated: the residuals follow the input at lag {} (|rho| = \
                 {:.3}; chi-square S = {:.1} over lags 1..{} > {:.1}, the {} % quantile), inside \
                 the model's delay of {} samples, where the model gives the input no effect. A \
                 smaller nk explains it; feedback is not concluded from these residuals",
                ie.max_lag,
                ie.max_abs_correlation,
                ie.statistic,
                ie.last_lag,
                ie.threshold,
                100.0 * self.confidence,
                ie.last_lag + 1
            ));
        }
        self.feedback_detected.then(|| {
            format!(
                "feedback in the data: the input is correlated with past residuals (chi-square \
                 S = {:.1} over lags {}..{} > {:.1}, the {} % quantile; p = {:.1e}; largest \
                 |rho| = {:.3} at lag {}). The data look recorded under control: OE and IV \
                 estimates may be biased, ARMAX and BJ (direct prediction error with a noise \
                 model) stay consistent; with the loop's reference recorded, the two-stage \
                 method removes the bias",
                self.statistic,
                self.first_lag,
                self.lags,
                self.threshold,
                100.0 * self.confidence,
                self.p_value,
                self.max_abs_correlation,
                self.max_lag
            )
        })
    }
}

fn one() -> usize {
    1
}

/// Innovations of `x` by a least-squares AR model of order `p`: `w(t)`, `t = p..N`.
fn whiten(x: &[f64], p: usize) -> Option<Vec<f64>> {
    if p == 0 {
        return Some(x.to_vec());
    }
    let mut lsq = QrLsq::new(p);
    let mut phi = vec![0.0; p];
    for t in p..x.len() {
        for k in 0..p {
            phi[k] = x[t - 1 - k];
        }
        lsq.push(&phi, x[t]);
    }
    let sol = lsq.solve().ok()?;
    Some(
        (p..x.len())
            .map(|t| x[t] - (0..p).map(|k| sol.theta[k] * x[t - 1 - k]).sum::<f64>())
            .collect(),
    )
}

/// Tests whether the residuals `eps` of a model predict the input `u` (see the module docs).
///
/// Errors: [`IdentError::LengthMismatch`] for signals of different lengths,
/// [`IdentError::InvalidConfidence`] for a level outside (0, 1),
/// [`IdentError::TooFewSamples`] when fewer than `4 (p + lags)` samples remain.
pub fn feedback_test(
    u: &[f64],
    eps: &[f64],
    lags: usize,
    confidence: f64,
) -> Result<FeedbackTest, IdentError> {
    feedback_test_from(u, eps, 1, lags, confidence)
}

/// [`feedback_test`] over the lags `first_lag..=lags` (`first_lag` 0 or 1; `lags >=
/// first_lag`): `S` then has `lags - first_lag + 1` degrees of freedom.
///
/// Lag 0 belongs in the test when the model has no direct term (`nk >= 1`) and neither
/// has the plant: in open loop the input's innovation `w(t)` is then independent of the
/// whitened residual `v(t)` too, whatever the model's error (the error reaches `v(t)`
/// through `u(t-1), u(t-2), ...` only). A controller that reads the level at `t` and sets
/// the gate at `t` (a PLC's usual cycle) puts its strongest trace there: `u(t)` reacts to
/// the noise in `y(t)` within the sample, which lags `>= 1` do not see.
///
/// Errors: as [`feedback_test`].
///
/// # Panics
///
/// When `first_lag > 1` (a programming error: the test starts at lag 0 or 1).
pub fn feedback_test_from(
    u: &[f64],
    eps: &[f64],
    first_lag: usize,
    lags: usize,
    confidence: f64,
) -> Result<FeedbackTest, IdentError> {
    feedback_test_with_delay(u, eps, first_lag, lags, confidence, 0)
}

/// [`feedback_test_from`] with the other side for a model of delay `model_nk`: whether the
/// residuals follow the input at lags `1..model_nk` ([`FeedbackTest::input_effect`]). Under
/// open loop with the right delay, `w(t)` is independent of `v(t + k)` for `k < nk` (the
/// residual's input content comes from `u(t + k - nk)` and earlier, before `t`), so `S_u` is
/// chi-square with `nk - 1` degrees of freedom, with or without feedback (the noise is white
/// and the input at `t` does not depend on later noise). A large `S_u` means that the input
/// acts sooner than `nk` says: the delay is overestimated ([`FeedbackTest::delay_overestimated`]).
///
/// Errors: as [`feedback_test`].
///
/// # Panics
///
/// When `first_lag > 1`.
pub fn feedback_test_with_delay(
    u: &[f64],
    eps: &[f64],
    first_lag: usize,
    lags: usize,
    confidence: f64,
    model_nk: usize,
) -> Result<FeedbackTest, IdentError> {
    assert!(first_lag <= 1, "the feedback test starts at lag 0 or 1");
    if u.len() != eps.len() {
        return Err(IdentError::LengthMismatch {
            input: u.len(),
            output: eps.len(),
        });
    }
    if !(confidence > 0.0 && confidence < 1.0) {
        return Err(IdentError::InvalidConfidence { value: confidence });
    }
    let n = u.len();
    let p = 20.min(n / 10);
    let lags = lags.max(1);
    if n < 4 * (p + lags) || lags == 0 {
        return Err(IdentError::TooFewSamples {
            structure: "feedback test".into(),
            orders: format!("{lags} lags"),
            parameters: p + lags,
            needed: 4 * (p + lags),
            available: n,
        });
    }
    let w = whiten(u, p).ok_or_else(|| IdentError::RankDeficient {
        structure: "feedback test".into(),
        orders: format!("AR({p}) of the input"),
        condition: f64::INFINITY,
    })?;
    let v = whiten(eps, p).ok_or_else(|| IdentError::RankDeficient {
        structure: "feedback test".into(),
        orders: format!("AR({p}) of the residuals"),
        condition: f64::INFINITY,
    })?;
    // w[s] and v[s] are the innovations at t = s + p.
    let e = &v[..];
    let nw = w.len();
    let sw: f64 = w.iter().map(|v| v * v).sum();
    let se: f64 = e.iter().map(|v| v * v).sum();
    let den = (sw * se).sqrt();
    let corr = |sum: f64| if den > 0.0 { sum / den } else { 0.0 };
    // Residuals leading the input (feedback): w(t) against v(t - k).
    let (stat, max_abs, max_lag) = correlations(first_lag..=lags, |k| {
        corr((k..nw).map(|s| w[s] * e[s - k]).sum())
    });
    let stat = stat * nw as f64;
    let dof = lags + 1 - first_lag;
    let chi = ChiSquared::new(dof as f64).expect("at least one lag");
    let threshold = chi.inverse_cdf(confidence);
    let last = model_nk.saturating_sub(1).min(nw / 4);
    let input_effect = (last >= 1).then(|| {
        // Residuals following the input inside the delay: w(t) against v(t + k).
        let (st, max_abs, max_lag) = correlations(1..=last, |k| {
            corr((0..nw - k).map(|s| w[s] * e[s + k]).sum())
        });
        let chi = ChiSquared::new(last as f64).expect("at least one lag");
        InputEffect {
            statistic: st * nw as f64,
            last_lag: last,
            threshold: chi.inverse_cdf(confidence),
            max_abs_correlation: max_abs,
            max_lag,
        }
    });
    let delay_overestimated = input_effect
        .as_ref()
        .is_some_and(|ie| ie.statistic > ie.threshold);
    Ok(FeedbackTest {
        statistic: stat,
        first_lag,
        lags,
        confidence,
        threshold,
        p_value: 1.0 - chi.cdf(stat),
        ar_order: p,
        n: nw,
        max_abs_correlation: max_abs,
        max_lag,
        feedback_detected: stat > threshold && !delay_overestimated,
        input_effect,
        delay_overestimated,
    })
}

/// `(sum rho(k)^2, max |rho(k)|, its lag)` over `lags` (the first lag when all are 0).
fn correlations(
    lags: std::ops::RangeInclusive<usize>,
    rho: impl Fn(usize) -> f64,
) -> (f64, f64, usize) {
    let mut out = (0.0, 0.0f64, *lags.start());
    for k in lags {
        let r = rho(k);
        out.0 += r * r;
        if r.abs() > out.1 {
            out.1 = r.abs();
            out.2 = k;
        }
    }
    out
}

/// Stage 1 of the two-stage method: the input projected on the reference by a causal FIR
/// of `taps` coefficients (lags 0..taps-1), fitted on samples `[0, n_fit)` by least
/// squares and applied to the whole record; with the FIT % of the projection on `[0, n_fit)`.
///
/// Errors: [`IdentError::LengthMismatch`], [`IdentError::ConstantReference`] for a constant
/// reference, [`IdentError::TooFewSamples`] when `n_fit < 4 taps`,
/// [`IdentError::RankDeficient`] when the reference does not excite `taps` lags.
pub fn project_on_reference(
    u: &[f64],
    r: &[f64],
    n_fit: usize,
    taps: usize,
) -> Result<(Vec<f64>, f64), IdentError> {
    project_on_signals(u, &[r], n_fit, taps)
}

/// The inputs of a record with several inputs after stage 1 of the two-stage method
/// ([`two_stage_inputs`]).
#[derive(Clone, Debug, PartialEq)]
pub struct TwoStageInputs {
    /// The inputs, those under control replaced by their projections.
    pub columns: Vec<Vec<f64>>,
    /// FIT % of each projection on the fitting part, `(input index, FIT)`.
    pub projection_fit_percent: Vec<(usize, f64)>,
    /// What was done, in words (for a report's warnings).
    pub note: String,
}

/// Stage 1 of the two-stage method on a record with several inputs: each input of
/// `under_control` (indices into `columns`) is replaced by its projection on the reference
/// and on the inputs that no controller moves ([`project_on_signals`], FIRs of `taps`
/// coefficients fitted on `[0, n_fit)`); the other inputs are kept as they are. `names`
/// and `reference_name` label the note.
///
/// Errors: those of [`project_on_signals`].
///
/// # Panics
///
/// When `under_control` is empty or holds an index outside `columns`, or `names` is not one
/// name per column (programming errors: callers resolve the names first).
pub fn two_stage_inputs(
    columns: &[Vec<f64>],
    names: &[String],
    reference: &[f64],
    reference_name: &str,
    under_control: &[usize],
    n_fit: usize,
    taps: usize,
) -> Result<TwoStageInputs, IdentError> {
    assert!(!under_control.is_empty(), "no input under control");
    assert!(under_control.iter().all(|&i| i < columns.len()));
    assert_eq!(names.len(), columns.len());
    let exogenous: Vec<usize> = (0..columns.len())
        .filter(|i| !under_control.contains(i))
        .collect();
    let mut external: Vec<&[f64]> = vec![reference];
    external.extend(exogenous.iter().map(|&i| columns[i].as_slice()));
    let mut out = columns.to_vec();
    let mut fits = Vec::new();
    for &i in under_control {
        let (ur, fit) = project_on_signals(&columns[i], &external, n_fit, taps)?;
        out[i] = ur;
        fits.push((i, fit));
    }
    let others = if exogenous.is_empty() {
        String::new()
    } else {
        format!(
            " and the inputs no controller moves ({})",
            exogenous
                .iter()
                .map(|&i| format!("`{}`", names[i]))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let fit_text = fits
        .iter()
        .map(|&(i, f)| format!("`{}` {f:.1} %", names[i]))
        .collect::<Vec<_>>()
        .join(", ");
    Ok(TwoStageInputs {
        columns: out,
        projection_fit_percent: fits,
        note: format!(
            "two-stage method (Van den Hof & Schrama 1993): the input(s) under control are projected on the reference `{reference_name}`{others} (causal FIRs of {taps} taps fitted on the estimation part; FIT of the projection: {fit_text}); the model is estimated from the projected input(s), and FIT and residual tests are on them"
        ),
    })
}

/// Stage 1 of the two-stage method with several external signals: `u` projected on causal
/// FIRs of `taps` coefficients of every signal in `external` (the reference first, then
/// the measured inputs that no controller moves, e.g. an offtake flow),
/// `u_r(t) = sum_s sum_{k=0}^{taps-1} c_{s,k} x_s(t-k)`, fitted on `[0, n_fit)` by least
/// squares. With a pool's gate under control and its offtake measured, the gate's
/// projection keeps what the reference and the offtake explain and drops what the noise
/// caused through the loop; the offtake itself, independent of the noise, needs no
/// projection (Van den Hof & Schrama 1993 with several external signals, Forssell & Ljung
/// 1999, sec. 4).
///
/// Errors: as [`project_on_reference`] (the constancy check is on the reference,
/// `external[0]`); [`IdentError::LengthMismatch`] for an external signal of another length.
///
/// # Panics
///
/// When `external` is empty (a programming error).
pub fn project_on_signals(
    u: &[f64],
    external: &[&[f64]],
    n_fit: usize,
    taps: usize,
) -> Result<(Vec<f64>, f64), IdentError> {
    assert!(!external.is_empty(), "the projection needs a reference");
    if let Some(x) = external.iter().find(|x| x.len() != u.len()) {
        return Err(IdentError::LengthMismatch {
            input: u.len(),
            output: x.len(),
        });
    }
    let n_fit = n_fit.min(u.len());
    let taps = taps.max(1);
    let np = taps * external.len();
    let what = if external.len() == 1 {
        format!("FIR of {taps} taps")
    } else {
        format!("FIR of {taps} taps on each of {} signals", external.len())
    };
    if n_fit < 4 * np {
        return Err(IdentError::TooFewSamples {
            structure: "two-stage projection".into(),
            orders: what.clone(),
            parameters: np,
            needed: 4 * np,
            available: n_fit,
        });
    }
    let r = external[0];
    let r0 = r[..n_fit].iter().sum::<f64>() / n_fit as f64;
    if r[..n_fit]
        .iter()
        .all(|v| (v - r0).abs() <= 1e-12 * r0.abs().max(1e-300))
    {
        return Err(IdentError::ConstantReference);
    }
    let mut lsq = QrLsq::new(np);
    let mut phi = vec![0.0; np];
    let reg = |t: usize, phi: &mut [f64]| {
        for (s, x) in external.iter().enumerate() {
            for k in 0..taps {
                phi[s * taps + k] = if t >= k { x[t - k] } else { 0.0 };
            }
        }
    };
    for t in 0..n_fit {
        reg(t, &mut phi);
        lsq.push(&phi, u[t]);
    }
    let sol = lsq.solve().map_err(|cond| IdentError::RankDeficient {
        structure: "two-stage projection".into(),
        orders: what.clone(),
        condition: cond,
    })?;
    let ur: Vec<f64> = (0..u.len())
        .map(|t| {
            reg(t, &mut phi);
            phi.iter().zip(&sol.theta).map(|(a, b)| a * b).sum()
        })
        .collect();
    let fit = crate::validate::fit_percent(&u[..n_fit], &ur[..n_fit]);
    Ok((ur, fit))
}
