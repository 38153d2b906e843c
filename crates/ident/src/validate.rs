//! Validation: FIT %, k-step prediction, residual tests and information criteria.
//!
//! ## FIT
//!
//! `FIT = 100 (1 - |y - yhat| / |y - mean(y)|)` (the NRMSE of MATLAB's `compare`), on a
//! segment of the record.
//!
//! * **Simulation** (infinite horizon): `yhat = B/(A F) u(t-nk)`. The input term is filtered
//!   over the whole record (the input before the record's first sample is taken as zero), and
//!   the initial state of `1/(A F)` follows the [`InitialCondition`] policy:
//!   - `Carry` (the default of [`crate::IdentifyOptions`]): one simulation from the start of
//!     the record, its initial state fitted (as below) on the samples *before* the segment
//!     (the estimation part) and carried on through the segment. No state is fitted on the
//!     segment itself, so a model whose state would have to be re-fitted to hide a
//!     divergent mode scores what it is. On a segment that starts the record, it is
//!     `Estimate`.
//!   - `Estimate` (MATLAB `compare`'s default) fits the `deg(A F)` free-response
//!     coefficients to the segment itself by least squares, so a segment that starts away
//!     from equilibrium is not penalised for a transient that no model could know. It is
//!     the right policy for a separate validation record, and the one used there.
//!   - `Zero` starts `1/(A F)` at rest at the segment start.
//! * **k-step prediction**: `yhat(t | t-k)` from [`PolyModel::predict`] (Ljung 1999,
//!   eq. 3.31, in the form that is right for an unstable `G`), run over the record from zero
//!   initial conditions and scored on the segment.
//!
//! ## Residual tests
//!
//! On the one-step prediction errors `eps` of the segment (filters run from the record
//! start), with `M = 25` lags and 99 % bounds (MATLAB `resid` defaults):
//!
//! * whiteness: `r_ee(k) = R_e(k)/R_e(0)`, `k = 1..M`, bound `z/sqrt(N)` with
//!   `z = 2.5758`; Ljung–Box `Q = N (N+2) sum r_ee(k)^2/(N-k)` against `chi2(M - nc - nd)`.
//!   Verdict: pass when `p(Q) >= 0.01` and no lag exceeds the Bonferroni bound (below).
//! * independence: `r_eu(k) = R_eu(k)/sqrt(R_e(0) R_u(0))`, `k = -M..M`, with the bound for
//!   coloured signals `z sqrt(P / (N R_e(0) R_u(0)))`, `P = sum_k R_e(k) R_u(k)` over
//!   `|k| <= M` (Ljung 1999, ch. 16). A PRBS with long holds is strongly coloured and the
//!   naive `z/sqrt(N)` would fail good models. Verdict: pass when the number of lags outside
//!   the bound is at most the 99 % quantile of Binomial(2M+1, 0.01), and no lag exceeds the
//!   Bonferroni-corrected bound (`z` at `1 - 0.01/(2 L)` for `L` lags, family-wise 1 %).
//!   Both are joint tests: one lag in 51 just over a 99 % line happens by chance 40 % of the
//!   time and does not fail a model, while one lag far outside does.
//!
//! ## Information criteria
//!
//! With `V` the loss that the estimate minimised (for ARX over its regression rows, for the
//! prediction-error method with the initial state profiled out when it is estimated), `N`
//! the samples of that loss and `d` *every* estimated coefficient (the model's parameters
//! plus the initial-state coefficients estimated with them):
//! `AIC = ln V + 2d/N` (MATLAB's normalised AIC; Akaike 1974),
//! `AICc = AIC + 2d(d+1)/(N(N-d-1))` (Hurvich and Tsai 1989, normalised the same way; for
//! the records of a few hundred samples that canal experiments give, AIC alone favours
//! spare parameters), `MDL = V (1 + d ln N / N)` (Rissanen 1978, as in `selstruc`),
//! `FPE = V (1 + d/N)/(1 - d/N)` (Ljung 1999, eq. 16.32).

use crate::lsq::QrLsq;
use crate::model::PolyModel;
use serde::{Deserialize, Serialize};
use statrs::distribution::{Binomial, ChiSquared, ContinuousCDF, DiscreteCDF, Normal};

/// How the simulation's initial state at the start of a segment is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum InitialCondition {
    /// Start at rest (all deviations zero).
    Zero,
    /// Fit the free response to the segment by least squares (MATLAB `compare` default).
    #[default]
    Estimate,
    /// Simulate from the record start, the initial state fitted on the samples before the
    /// segment, and carry it on through the segment (no state fitted on the segment). For
    /// the prediction-error estimate it means the same as `Estimate`.
    Carry,
}

impl InitialCondition {
    /// The name used in JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            InitialCondition::Zero => "zero",
            InitialCondition::Estimate => "estimate",
            InitialCondition::Carry => "carry",
        }
    }
}

/// FIT % of `yhat` against `y`. `-inf` when `y` is constant and not matched.
pub fn fit_percent(y: &[f64], yhat: &[f64]) -> f64 {
    let n = y.len().min(yhat.len());
    if n == 0 {
        return f64::NAN;
    }
    let mean = y[..n].iter().sum::<f64>() / n as f64;
    let num: f64 = y[..n]
        .iter()
        .zip(&yhat[..n])
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    let den: f64 = y[..n].iter().map(|a| (a - mean) * (a - mean)).sum();
    if den == 0.0 {
        return if num == 0.0 { 100.0 } else { f64::NEG_INFINITY };
    }
    100.0 * (1.0 - (num / den).sqrt())
}

/// The simulated output on `range` of the record (see the module docs for the policy).
///
/// # Panics
/// If `range` is outside the record or `y` and `u` differ in length.
pub fn simulate_segment(
    model: &PolyModel,
    y: &[f64],
    u: &[f64],
    range: std::ops::Range<usize>,
    ic: InitialCondition,
) -> Vec<f64> {
    assert_eq!(y.len(), u.len());
    assert!(range.end <= y.len() && range.start <= range.end);
    if ic == InitialCondition::Carry {
        // One simulation over [0, end), its free response fitted on [0, start) (the whole
        // range when the segment starts the record).
        let fit_end = if range.start == 0 {
            range.end
        } else {
            range.start
        };
        let full = simulate_fitted(model, y, u, range.end, fit_end);
        return full[range].to_vec();
    }
    let den = model.g_denominator();
    // Input term over the record up to the segment end, then the recursion on the segment.
    let w = canalid_lti::filtered(&model.b_delayed(), &[1.0], &u[..range.end]);
    let w = &w[range.clone()];
    let forced = canalid_lti::filtered(&[1.0], &den, w);
    if ic == InitialCondition::Zero {
        return forced;
    }
    // A segment that starts the record has no known input history: the inputs still in
    // the delay line of `B q^-nk` are part of its unknown state, as in the state-space
    // realisation of the model (MATLAB's `compare` with 'InitialCondition' 'estimate').
    let n_state = if range.start == 0 {
        state_dimension(model)
    } else {
        den.len() - 1
    };
    add_free_response(&den, &y[range], forced, usize::MAX, n_state)
}

/// The dimension of the state of `B q^-nk / (A F)` with its delay line:
/// `max(deg(A F), nk + nb - 1)`.
fn state_dimension(model: &PolyModel) -> usize {
    let den = model.g_denominator().len() - 1;
    den.max((model.orders.nk + model.b.len()).saturating_sub(1))
}

/// The simulation over `[0, end)` with the free response of `1/(A F)` fitted on
/// `[0, fit_end)`.
fn simulate_fitted(
    model: &PolyModel,
    y: &[f64],
    u: &[f64],
    end: usize,
    fit_end: usize,
) -> Vec<f64> {
    let den = model.g_denominator();
    let forced = canalid_lti::filtered(&model.b_delayed(), &den, &u[..end]);
    add_free_response(&den, &y[..fit_end], forced, fit_end, den.len() - 1)
}

/// The free responses of `1/den` over `len` samples: the responses to impulses at
/// `t = 0..n_free`, which span every initial state when `n_free >= deg(den)` (beyond it,
/// the inputs still pending in a delay line).
fn free_response_basis(den: &[f64], n_free: usize, len: usize) -> Vec<Vec<f64>> {
    (0..n_free)
        .map(|i| {
            let mut x = vec![0.0; len];
            x[i] = 1.0;
            canalid_lti::filtered(&[1.0], den, &x)
        })
        .collect()
}

/// `forced` plus the free response of `1/den` that fits `y` (the first `fit_len` samples
/// of `forced`, at most `y.len()`) by least squares, spanned by [`free_response_basis`]
/// with `n_free` impulses. Too short a fit window (at most twice the state dimension) or
/// a singular fit leaves `forced` as it is; a fit that overflows (a strongly unstable
/// model) gives non-finite values, which score as the worst FIT.
fn add_free_response(
    den: &[f64],
    y: &[f64],
    forced: Vec<f64>,
    fit_len: usize,
    n_free: usize,
) -> Vec<f64> {
    let fit_len = fit_len.min(y.len()).min(forced.len());
    if n_free == 0 || fit_len <= 2 * n_free {
        return forced;
    }
    let basis = free_response_basis(den, n_free, forced.len());
    let mut q = QrLsq::new(n_free);
    let mut row = vec![0.0; n_free];
    for (t, (yt, ft)) in y[..fit_len].iter().zip(&forced).enumerate() {
        for (r, b) in row.iter_mut().zip(&basis) {
            *r = b[t];
        }
        q.push(&row, yt - ft);
    }
    match q.solve() {
        Ok(s) => forced
            .iter()
            .enumerate()
            .map(|(t, f)| {
                f + s
                    .theta
                    .iter()
                    .zip(&basis)
                    .map(|(c, b)| c * b[t])
                    .sum::<f64>()
            })
            .collect(),
        Err(_) => forced,
    }
}

/// The output offset of a record that a model did not see (a separate validation record):
/// the constant `c` of the least-squares fit
///
/// ```text
/// y(t) = G(q) u(t) + sum_i s_i f_i(t) + c,   f_i the free responses of 1/(A F),
/// ```
///
/// `i < max(deg(A F), nk + nb - 1)` (the state with the inputs still in the delay line),
/// the initial state and the offset estimated together, as the state alone is by
/// [`InitialCondition::Estimate`]. A record too short for the fit (at most twice the
/// unknowns) or a singular fit gives the mean of `y - G u`.
pub fn segment_output_offset(model: &PolyModel, y: &[f64], u: &[f64]) -> f64 {
    let n = y.len().min(u.len());
    let den = model.g_denominator();
    let forced = canalid_lti::filtered(&model.b_delayed(), &den, &u[..n]);
    let resid: Vec<f64> = y[..n].iter().zip(&forced).map(|(a, b)| a - b).collect();
    let mean = resid.iter().sum::<f64>() / n.max(1) as f64;
    let n_free = state_dimension(model);
    let p = n_free + 1;
    if n <= 2 * p {
        return mean;
    }
    let basis = free_response_basis(&den, n_free, n);
    let mut q = QrLsq::new(p);
    let mut row = vec![0.0; p];
    for (t, r) in resid.iter().enumerate() {
        for (x, b) in row.iter_mut().zip(&basis) {
            *x = b[t];
        }
        row[n_free] = 1.0;
        q.push(&row, *r);
    }
    match q.solve() {
        Ok(s) if s.theta[n_free].is_finite() => s.theta[n_free],
        _ => mean,
    }
}

/// Correlation test results over lags.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CorrelationTest {
    /// Lags of `values`.
    pub lags: Vec<i64>,
    /// Normalised correlation at each lag.
    pub values: Vec<f64>,
    /// The 99 % bound on |value| (per lag).
    pub bound: f64,
    /// Lags whose value is outside the bound.
    pub lags_outside: Vec<i64>,
    /// Largest |value|.
    pub max_abs: f64,
    /// The family-wise (Bonferroni) 99 % bound on max |value|.
    pub family_bound: f64,
    /// Pass/fail verdict of the joint test (see the module docs).
    pub pass: bool,
}

/// Ljung–Box portmanteau statistic.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LjungBox {
    /// Q statistic.
    pub q: f64,
    /// Degrees of freedom `M - nc - nd`.
    pub dof: usize,
    /// p-value.
    pub p_value: f64,
}

/// Residual whiteness and residual–input independence.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResidualTests {
    /// Data the residuals were computed on ("validation" or "estimation").
    pub data: String,
    /// Number of residuals.
    pub n: usize,
    /// Maximum lag.
    pub max_lag: usize,
    /// Confidence level of the bounds.
    pub confidence: f64,
    /// Autocorrelation of the residuals, lags 1..M.
    pub whiteness: CorrelationTest,
    /// Ljung–Box test of whiteness.
    pub ljung_box: LjungBox,
    /// Cross-correlation residual–input, lags -M..M (positive: input leads).
    pub independence: CorrelationTest,
    /// Overall verdict: whiteness and independence both pass.
    pub pass: bool,
}

fn xcov(a: &[f64], b: &[f64], k: i64) -> f64 {
    // R_ab(k) = 1/N sum_t a(t+k) b(t)
    let n = a.len();
    let mut s = 0.0;
    if k >= 0 {
        let k = k as usize;
        for t in 0..n.saturating_sub(k) {
            s += a[t + k] * b[t];
        }
    } else {
        let k = (-k) as usize;
        for t in k..n {
            s += a[t - k] * b[t];
        }
    }
    s / n as f64
}

/// z for a two-sided 99 % bound.
pub const Z99: f64 = 2.575_829_303_548_901;

/// Residual tests on `eps` and `u` (same length; means removed inside).
pub fn residual_tests(
    eps: &[f64],
    u: &[f64],
    max_lag: usize,
    noise_params: usize,
    data: &str,
) -> ResidualTests {
    let n = eps.len();
    let center = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len().max(1) as f64;
        x.iter().map(|v| v - m).collect::<Vec<f64>>()
    };
    let e = center(eps);
    let uc = center(u);
    let m = max_lag.min(n.saturating_sub(2)).max(1);
    let re0 = xcov(&e, &e, 0);
    let ru0 = xcov(&uc, &uc, 0);
    let sqrt_n = (n as f64).sqrt();
    // Whiteness.
    let lags_w: Vec<i64> = (1..=m as i64).collect();
    let vals_w: Vec<f64> = lags_w.iter().map(|&k| xcov(&e, &e, k) / re0).collect();
    let bound_w = Z99 / sqrt_n;
    let q: f64 = vals_w
        .iter()
        .enumerate()
        .map(|(i, r)| r * r / (n as f64 - (i + 1) as f64))
        .sum::<f64>()
        * n as f64
        * (n as f64 + 2.0);
    let dof = m.saturating_sub(noise_params).max(1);
    let p_value = ChiSquared::new(dof as f64)
        .map(|c| 1.0 - c.cdf(q))
        .unwrap_or(f64::NAN);
    let outside = |lags: &[i64], vals: &[f64], b: f64| -> Vec<i64> {
        lags.iter()
            .zip(vals)
            .filter(|(_, v)| v.abs() > b)
            .map(|(k, _)| *k)
            .collect()
    };
    let lo_w = outside(&lags_w, &vals_w, bound_w);
    let family_z = |lags: usize| Normal::standard().inverse_cdf(1.0 - 0.01 / (2.0 * lags as f64));
    let max_w = vals_w.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
    let family_w = bound_w / Z99 * family_z(vals_w.len());
    let whiteness = CorrelationTest {
        max_abs: max_w,
        family_bound: family_w,
        pass: p_value >= 0.01 && max_w <= family_w,
        lags: lags_w,
        values: vals_w,
        bound: bound_w,
        lags_outside: lo_w,
    };
    // Independence, with the bound for coloured signals.
    let lags_x: Vec<i64> = (-(m as i64)..=m as i64).collect();
    let denom = (re0 * ru0).sqrt();
    let vals_x: Vec<f64> = lags_x.iter().map(|&k| xcov(&e, &uc, k) / denom).collect();
    let p: f64 = lags_x
        .iter()
        .map(|&k| xcov(&e, &e, k) * xcov(&uc, &uc, k))
        .sum();
    let bound_x = Z99 * (p.max(0.0) / (n as f64 * re0 * ru0)).sqrt();
    let lo_x = outside(&lags_x, &vals_x, bound_x);
    let allowed = Binomial::new(0.01, lags_x.len() as u64)
        .map(|b| b.inverse_cdf(0.99))
        .unwrap_or(0);
    let max_x = vals_x.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
    let family_x = bound_x / Z99 * family_z(vals_x.len());
    let independence = CorrelationTest {
        max_abs: max_x,
        family_bound: family_x,
        pass: (lo_x.len() as u64) <= allowed && max_x <= family_x,
        lags: lags_x,
        values: vals_x,
        bound: bound_x,
        lags_outside: lo_x,
    };
    ResidualTests {
        data: data.into(),
        n,
        max_lag: m,
        confidence: 0.99,
        pass: whiteness.pass && independence.pass,
        whiteness,
        ljung_box: LjungBox { q, dof, p_value },
        independence,
    }
}

/// Information criteria of a fit (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InformationCriteria {
    /// `ln V + 2d/N`.
    pub aic: f64,
    /// `AIC + 2d(d+1)/(N(N-d-1))` (infinite when `N <= d + 1`).
    pub aicc: f64,
    /// `V (1 + d ln N / N)`.
    pub mdl: f64,
    /// `V (1 + d/N)/(1 - d/N)`.
    pub fpe: f64,
    /// `d`: every estimated coefficient, the initial-state coefficients included.
    pub n_coefficients: usize,
    /// `N`: samples of the loss.
    pub n_samples: usize,
}

impl InformationCriteria {
    /// From the loss `v`, `d` estimated coefficients and `n` samples.
    pub fn new(v: f64, d: usize, n: usize) -> Self {
        let (df, nf) = (d as f64, n as f64);
        let aic = v.ln() + 2.0 * df / nf;
        let aicc = if n > d + 1 {
            aic + 2.0 * df * (df + 1.0) / (nf * (nf - df - 1.0))
        } else {
            f64::INFINITY
        };
        InformationCriteria {
            aic,
            aicc,
            mdl: v * (1.0 + df * nf.ln() / nf),
            fpe: v * (1.0 + df / nf) / (1.0 - df / nf),
            n_coefficients: d,
            n_samples: n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Orders, Structure};

    #[test]
    fn fit_definition() {
        let y = [1.0, 2.0, 3.0];
        assert_eq!(fit_percent(&y, &y), 100.0);
        assert_eq!(fit_percent(&y, &[2.0, 2.0, 2.0]), 0.0);
        // |e| = 1, |y - mean| = sqrt(2): FIT = 100 (1 - 1/sqrt 2).
        let f = fit_percent(&y, &[1.0, 2.0, 4.0]);
        assert!((f - 100.0 * (1.0 - 0.5f64.sqrt())).abs() < 1e-12);
    }

    #[test]
    fn estimated_initial_state_removes_the_transient() {
        // A noise-free record: a segment started mid-record is reproduced exactly with the
        // estimated initial state, not with a zero one.
        let m = PolyModel::from_theta(
            Structure::Oe,
            Orders {
                nb: 2,
                nf: 2,
                nk: 6,
                ..Default::default()
            },
            60.0,
            &[0.01232, -0.01094, -1.412, 0.4464],
        );
        let u: Vec<f64> = (0..400)
            .map(|t| if (t / 17) % 2 == 0 { 100.0 } else { -100.0 })
            .collect();
        let y = m.simulate(&u);
        let seg = 250..400;
        let est = simulate_segment(&m, &y, &u, seg.clone(), InitialCondition::Estimate);
        assert!(fit_percent(&y[seg.clone()], &est) > 99.999_999);
        let zero = simulate_segment(&m, &y, &u, seg.clone(), InitialCondition::Zero);
        assert!(fit_percent(&y[seg], &zero) < 99.0);
    }

    #[test]
    fn white_noise_passes_and_coloured_fails() {
        let mut s: u64 = 12345;
        let mut next = || {
            let mut acc = 0.0;
            for _ in 0..12 {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                acc += (s >> 11) as f64 / (1u64 << 53) as f64;
            }
            acc - 6.0
        };
        let e: Vec<f64> = (0..1000).map(|_| next()).collect();
        let u: Vec<f64> = (0..1000).map(|_| next()).collect();
        let r = residual_tests(&e, &u, 25, 0, "validation");
        assert!(r.whiteness.pass && r.independence.pass, "{:?}", r.ljung_box);
        // White bound for white input: P = R_e(0) R_u(0) + small terms, so about z/sqrt(N).
        assert!((r.independence.bound - Z99 / 1000f64.sqrt()).abs() < 0.2 * Z99 / 1000f64.sqrt());
        let coloured = canalid_lti::filtered(&[1.0], &[1.0, -0.7], &e);
        let r = residual_tests(&coloured, &u, 25, 0, "validation");
        assert!(!r.whiteness.pass);
        assert!((r.whiteness.values[0] - 0.7).abs() < 0.08);
        // Residual that contains the input: independence fails.
        let leak: Vec<f64> = e.iter().zip(&u).map(|(a, b)| a + 0.5 * b).collect();
        let r = residual_tests(&leak, &u, 25, 0, "validation");
        assert!(!r.independence.pass);
        assert_eq!(r.independence.lags_outside, vec![0]);
    }

    #[test]
    fn information_criteria_values() {
        let ic = InformationCriteria::new(2.0, 4, 100);
        assert!((ic.aic - (2f64.ln() + 0.08)).abs() < 1e-15);
        assert!((ic.mdl - 2.0 * (1.0 + 4.0 * 100f64.ln() / 100.0)).abs() < 1e-15);
        assert!((ic.fpe - 2.0 * 1.04 / 0.96).abs() < 1e-15);
        // AICc of Hurvich and Tsai: AIC + 2 d (d+1) / (N (N - d - 1)) = AIC + 40/9500.
        assert!((ic.aicc - (ic.aic + 40.0 / 9500.0)).abs() < 1e-15);
        assert_eq!((ic.n_coefficients, ic.n_samples), (4, 100));
        assert_eq!(InformationCriteria::new(2.0, 9, 10).aicc, f64::INFINITY);
    }

    #[test]
    fn carried_simulation_keeps_the_estimation_state_and_exposes_a_divergent_mode() {
        // Noise-free data of a stable OE started away from rest (a nonzero initial state):
        // the state fitted on the estimation part, carried on, reproduces the validation part
        // exactly, as an independent simulation from that initial state does.
        let m = PolyModel::from_theta(
            Structure::Oe,
            Orders {
                nb: 2,
                nf: 2,
                nk: 3,
                ..Default::default()
            },
            60.0,
            &[0.2, -0.1, -1.5, 0.7],
        );
        let n = 300;
        let u: Vec<f64> = (0..n)
            .map(|t| if (t / 13) % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        // y(t) = 1.5 y(t-1) - 0.7 y(t-2) + 0.2 u(t-3) - 0.1 u(t-4), y(-1) = 2, y(-2) = 1.
        let mut y = vec![0.0; n];
        for t in 0..n {
            let yp = |k: usize| {
                if t >= k {
                    y[t - k]
                } else {
                    [2.0, 1.0][k - t - 1]
                }
            };
            let up = |k: usize| if t >= k { u[t - k] } else { 0.0 };
            y[t] = 1.5 * yp(1) - 0.7 * yp(2) + 0.2 * up(3) - 0.1 * up(4);
        }
        let carried = simulate_segment(&m, &y, &u, 200..n, InitialCondition::Carry);
        for (a, b) in carried.iter().zip(&y[200..]) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        // An unstable model whose state is re-fitted on the validation part looks fine; the
        // carried simulation shows the divergence. The data: the stable model plus noise.
        let bad = PolyModel::from_theta(
            Structure::Oe,
            Orders {
                nb: 1,
                nf: 1,
                nk: 3,
                ..Default::default()
            },
            60.0,
            &[0.05, -1.05],
        );
        let noisy: Vec<f64> = y
            .iter()
            .enumerate()
            .map(|(t, v)| v + 0.01 * (((t * 7919) % 101) as f64 / 101.0 - 0.5))
            .collect();
        let seg = 200..n;
        let re_fitted = simulate_segment(&bad, &noisy, &u, seg.clone(), InitialCondition::Estimate);
        let carried = simulate_segment(&bad, &noisy, &u, seg.clone(), InitialCondition::Carry);
        let (fe, fc) = (
            fit_percent(&noisy[seg.clone()], &re_fitted),
            fit_percent(&noisy[seg], &carried),
        );
        assert!(fc < fe - 50.0, "carried {fc} vs re-fitted {fe}");
    }
}
