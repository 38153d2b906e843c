//! Data preparation before identification: the two channels of a record, its
//! estimation/validation split, the excitation check and the removal of the operating point
//! (detrending), in one call.
//!
//! The deviations `u - u_offset`, `y - y_offset` are what an identification works on
//! (Ljung, *System Identification*, 2nd ed., sec. 14.1: "Signal offsets and trends"). The
//! offset is estimated on the estimation part only, so the validation part is not used to
//! prepare the model that it validates:
//!
//! - [`Detrend::Offset`] (the default) removes the input's mean and a first estimate of the
//!   output's offset ([`joint_output_offset`]); the identification then estimates the
//!   offset jointly with the model (a constant in its predictor). For a record that starts
//!   at rest with slow dynamics the output's mean is *not* the gain times the input's mean:
//!   the mean leaves a constant in the data that a model can only represent by a spurious
//!   slow mode (a paper-000-like pool: 0.16 cm left, and an OE(3,3) with a 106 000 s pole
//!   ranked first);
//! - [`Detrend::Initial`] removes the means of the samples before the input first moves
//!   (or of the first [`PrepareOptions::initial_samples`]): the operating point as the
//!   record shows it at rest;
//! - [`Detrend::Mean`] removes the mean of the estimation part;
//! - [`Detrend::Linear`] removes a line `a + b k` from the *output*, extended over the
//!   record, and the *mean* of the input: a drifting level is a disturbance, while a line
//!   fitted to a gate's PRBS is an artefact of its switching that, extended over the
//!   validation part, adds a fake ramp (a PRBS gate's fitted slope gave an 11 cm ramp and a
//!   3.5 % validation FIT for the true model). The output's line is estimated *jointly*
//!   with the response to the input ([`joint_output_line`]): the level's own response to a
//!   PRBS has a slope over a finite part too, and a line fitted to the level alone takes it
//!   for drift (the true model then scored 70 %);
//! - with [`Detrend::None`] nothing is removed.
//!
//! A given operating point ([`PrepareOptions::u0`], [`PrepareOptions::y0`]) replaces the
//! detrending of its channel. [`prepare_with_validation`] prepares an estimation record and
//! a separate validation record, each with its own operating point; [`resample_warnings`]
//! says where resampling invented data.
//!
//! ```
//! use canalid_data::{prepare, Dataset, Detrend, PrepareOptions, Split};
//! let gate_m: Vec<f64> = (0..10).map(|k| if k % 3 == 0 { 1.2 } else { 1.0 }).collect();
//! let level_m: Vec<f64> = (0..10).map(|k| 2.0 + 0.01 * k as f64).collect();
//! let ds = Dataset::new(60.0, vec!["gate_m".into(), "level_m".into()], vec![gate_m, level_m])?;
//! let opts = PrepareOptions {
//!     input: "gate_m".into(),
//!     output: "level_m".into(),
//!     split: Split::Count(6),
//!     detrend: "linear".parse::<Detrend>()?,
//!     u0: Some(1.0),
//!     y0: None,
//!     initial_samples: None,
//! };
//! let p = prepare(&ds, &opts)?;
//! assert_eq!(p.n_estimation, 6);
//! assert_eq!(p.u_offset, vec![1.0; 10]);
//! // The output's line of the estimation part, extended: the drift is removed everywhere.
//! assert!(p.y.iter().all(|v| v.abs() < 1e-12));
//! // The input loses its mean only (here the given operating point).
//! # Ok::<(), canalid_data::DataError>(())
//! ```

use crate::dataset::Dataset;
use crate::error::DataError;
use crate::prep::{check_excitation, detrend_linear, split_index, Split};

/// How the operating point of a channel is removed before identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Detrend {
    /// The output's offset is estimated: here a first value jointly with a finite impulse
    /// response from the input ([`joint_output_offset`]), refined by the identification
    /// itself (a constant in the predictor, estimated with the model parameters); the
    /// input's mean. The right choice for a record that starts at rest or is slow against
    /// its length, where the output's mean is not the gain times the input's mean.
    #[default]
    Offset,
    /// The means of the samples before the input first moves (or of the first
    /// [`PrepareOptions::initial_samples`]): the operating point a record that starts at
    /// rest shows before the experiment begins.
    Initial,
    /// Nothing is removed (the data are already deviations).
    None,
    /// The mean of the estimation part.
    Mean,
    /// The least-squares line of the output's estimation part, extended over the record;
    /// the input's mean.
    Linear,
}

impl Detrend {
    /// Every mode, in the order of the documentation.
    pub const ALL: [Detrend; 5] = [
        Detrend::Offset,
        Detrend::Initial,
        Detrend::Mean,
        Detrend::Linear,
        Detrend::None,
    ];

    /// The name [`Detrend::from_str`](std::str::FromStr) reads: `offset`, `initial`,
    /// `none`, `mean` or `linear`.
    pub fn name(self) -> &'static str {
        match self {
            Detrend::Offset => "offset",
            Detrend::Initial => "initial",
            Detrend::None => "none",
            Detrend::Mean => "mean",
            Detrend::Linear => "linear",
        }
    }

    /// Whether the identification estimates the output's offset with the model
    /// ([`Detrend::Offset`]).
    pub fn estimates_offset(self) -> bool {
        self == Detrend::Offset
    }
}

impl std::fmt::Display for Detrend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Detrend {
    type Err = DataError;

    /// `"offset"`, `"initial"`, `"none"`, `"mean"` or `"linear"` (surrounding spaces
    /// ignored, case-sensitive).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Detrend::ALL
            .into_iter()
            .find(|d| d.name() == s.trim())
            .ok_or_else(|| DataError::InvalidDetrend {
                text: s.to_string(),
            })
    }
}

/// What [`prepare`] does to a record.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PrepareOptions {
    /// The input channel (e.g. the gate opening).
    pub input: String,
    /// The output channel (e.g. the downstream water level).
    pub output: String,
    /// The estimation part; the rest validates.
    pub split: Split,
    /// How the operating point is removed.
    pub detrend: Detrend,
    /// The input's operating point, in the units of its channel; replaces the detrending of
    /// the input.
    pub u0: Option<f64>,
    /// The output's operating point; replaces the detrending of the output.
    pub y0: Option<f64>,
    /// With [`Detrend::Initial`]: the number of samples at the start that are at rest
    /// (default: those before the input first moves).
    pub initial_samples: Option<usize>,
}

/// A prepared record: the deviations, the split, and what was removed.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepared {
    /// The output minus [`Prepared::y_offset`].
    pub y: Vec<f64>,
    /// The input minus [`Prepared::u_offset`].
    pub u: Vec<f64>,
    /// Time of each sample, s (from the record's start).
    pub time_s: Vec<f64>,
    /// Samples of the estimation part (the first ones); the rest validates.
    pub n_estimation: usize,
    /// Sample time, s.
    pub sample_time_s: f64,
    /// What was removed from the output (the operating point or trend), per sample.
    pub y_offset: Vec<f64>,
    /// What was removed from the input (the operating point or trend), per sample.
    pub u_offset: Vec<f64>,
}

/// Prepares the record `ds` for identification: takes the two channels of `opts`, splits
/// them, checks that the input varies on the estimation part and removes the operating
/// points.
///
/// Errors: [`DataError::MissingColumn`] for a channel `ds` does not hold;
/// [`DataError::InvalidSplit`] or [`DataError::SplitOutOfRange`] for a split that leaves a
/// part empty ([`split_index`]); [`DataError::EmptyChannel`], [`DataError::NonFiniteValue`]
/// or [`DataError::NoExcitation`] for an input that does not vary on the estimation part
/// ([`check_excitation`]); [`DataError::InvalidOperatingPoint`] for a non-finite `u0` or
/// `y0`.
pub fn prepare(ds: &Dataset, opts: &PrepareOptions) -> Result<Prepared, DataError> {
    let mut u = ds.channel(&opts.input)?.to_vec();
    let mut y = ds.channel(&opts.output)?.to_vec();
    for (channel, value) in [(&opts.input, opts.u0), (&opts.output, opts.y0)] {
        if let Some(v) = value.filter(|v| !v.is_finite()) {
            return Err(DataError::InvalidOperatingPoint {
                channel: channel.clone(),
                value: v,
            });
        }
    }
    let n = y.len();
    let ne = split_index(n, opts.split)?;
    check_excitation(&opts.input, &u[..ne])?;
    let rest = match opts.detrend {
        Detrend::Initial => Some(samples_at_rest(
            &opts.input,
            &u[..ne],
            opts.initial_samples,
        )?),
        _ => None,
    };
    let remove = |x: &mut Vec<f64>, given: Option<f64>, output: bool, u_dev: &[f64]| -> Vec<f64> {
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let offset: Vec<f64> = match (given, opts.detrend) {
            (Some(v), _) => vec![v; n],
            (None, Detrend::None) => vec![0.0; n],
            (None, Detrend::Linear) if output => {
                // Line estimated on the estimation part with the input's response, extended
                // over the record.
                let (c0, c1) = joint_output_line(&x[..ne], &u_dev[..ne]);
                (0..n).map(|k| c0 + c1 * k as f64).collect()
            }
            (None, Detrend::Offset) if output => {
                vec![joint_output_offset(&x[..ne], &u_dev[..ne]); n]
            }
            (None, Detrend::Initial) => vec![mean(&x[..rest.unwrap_or(1)]); n],
            (None, Detrend::Mean | Detrend::Linear | Detrend::Offset) => vec![mean(&x[..ne]); n],
        };
        for (xi, oi) in x.iter_mut().zip(&offset) {
            *xi -= oi;
        }
        offset
    };
    let u_mean_est = u[..ne].iter().sum::<f64>() / ne as f64;
    let u_dev: Vec<f64> = u
        .iter()
        .map(|v| v - opts.u0.unwrap_or(u_mean_est))
        .collect();
    let u_offset = remove(&mut u, opts.u0, false, &u_dev);
    let y_offset = remove(&mut y, opts.y0, true, &u_dev);
    Ok(Prepared {
        time_s: ds.time_s(),
        y,
        u,
        n_estimation: ne,
        sample_time_s: ds.sample_time_s,
        y_offset,
        u_offset,
    })
}

/// The samples at rest at the start of `u` (the estimation part): `given` when set (checked
/// against the part's length), else the samples before the input first moves, i.e. first
/// differs from its first value by more than `1e-9` of the input's range.
///
/// Errors: [`DataError::InvalidInitialSamples`] for a count of 0 or beyond the part;
/// [`DataError::NotAtRest`] when the input moves at the second sample already (nothing to
/// average but one sample, and no evidence that the output was at rest).
pub fn samples_at_rest(channel: &str, u: &[f64], given: Option<usize>) -> Result<usize, DataError> {
    if let Some(k) = given {
        if k == 0 || k > u.len() {
            return Err(DataError::InvalidInitialSamples {
                requested: k,
                available: u.len(),
            });
        }
        return Ok(k);
    }
    let (lo, hi) = u
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let tol = 1e-9 * (hi - lo).abs().max(f64::MIN_POSITIVE);
    let first = u.first().copied().unwrap_or(0.0);
    let moves_at = u
        .iter()
        .position(|v| (v - first).abs() > tol)
        .unwrap_or(u.len());
    if moves_at < 2 {
        return Err(DataError::NotAtRest {
            channel: channel.to_string(),
            moves_at,
        });
    }
    Ok(moves_at)
}

/// The constant `c` of the output `y` estimated jointly with a finite impulse response
/// from the input deviations `u` by least squares,
///
/// ```text
/// y(t) = sum_{j < L} h_j u(t - j) + c + v(t),   t = L-1 .. N-1,   L = min(N/4, 200),
/// ```
///
/// the first value of [`Detrend::Offset`], which the identification then refines with the
/// model. Unlike the output's mean, `c` is not moved by the slow response to an input
/// whose mean over the part differs from its value before the record (a record that starts
/// at rest): the FIR carries that response. Too short a record (`N < 40`) or a singular
/// system gives the output's mean.
pub fn joint_output_offset(y: &[f64], u: &[f64]) -> f64 {
    let n = y.len().min(u.len());
    let mean = y[..n].iter().sum::<f64>() / n.max(1) as f64;
    if n < 40 {
        return mean;
    }
    joint_fir_fit(&y[..n], &u[..n], false).map_or(mean, |(c0, _)| c0)
}

/// The line `(a, b)` (value `a + b k` at sample `k`) of the output `y`, estimated jointly
/// with a finite impulse response from the input deviations `u` by least squares:
///
/// ```text
/// y(t) = sum_{j < L} h_j u(t - j) + a + b t + v(t),   t = L-1 .. N-1,   L = min(N/4, 200),
/// ```
///
/// the regressors of the line centred and scaled. A FIR of a quarter of the record spans
/// the settling of any pool the record can identify, and needs no orders; least squares is
/// unbiased for `a, b` with coloured `v`. Too short a record (`N < 40`) or a singular
/// system gives the line of `y` alone ([`detrend_linear`]).
pub fn joint_output_line(y: &[f64], u: &[f64]) -> (f64, f64) {
    let n = y.len().min(u.len());
    let alone = || detrend_linear(&mut y[..n].to_vec());
    if n < 40 {
        return alone();
    }
    joint_fir_fit(&y[..n], &u[..n], true).unwrap_or_else(alone)
}

/// The least-squares fit of `y` by a FIR of `L = min(N/4, 200)` taps from `u`, a constant
/// and (with `slope`) a line, the line's regressors centred and scaled; returns the
/// constant and slope (`a + b k`), or `None` for a singular system. `N >= 40`.
fn joint_fir_fit(y: &[f64], u: &[f64], slope: bool) -> Option<(f64, f64)> {
    let n = y.len();
    let l = (n / 4).min(200);
    let p = l + 1 + usize::from(slope);
    let tc = (n - 1) as f64 / 2.0;
    let ts = tc.max(1.0);
    let mut g = vec![0.0; p * p];
    let mut r = vec![0.0; p];
    let mut row = vec![0.0; p];
    for t in l - 1..n {
        for j in 0..l {
            row[j] = u[t - j];
        }
        row[l] = 1.0;
        if slope {
            row[l + 1] = (t as f64 - tc) / ts;
        }
        for a in 0..p {
            r[a] += row[a] * y[t];
            for b in 0..=a {
                g[a * p + b] += row[a] * row[b];
            }
        }
    }
    cholesky_solve(&mut g, &mut r, p)?;
    if slope {
        let (c0, c1) = (r[l], r[l + 1]);
        Some((c0 - c1 * tc / ts, c1 / ts))
    } else {
        Some((r[l], 0.0))
    }
}

/// Solves `G x = r` in place (`G` symmetric positive definite, lower triangle filled, row
/// major `p x p`), with a ridge of 1e-12 of the trace against a singular PRBS lag matrix.
/// `None` when `G` is not positive definite.
fn cholesky_solve(g: &mut [f64], r: &mut [f64], p: usize) -> Option<()> {
    let trace: f64 = (0..p).map(|i| g[i * p + i]).sum();
    for i in 0..p {
        g[i * p + i] += 1e-12 * trace;
    }
    for j in 0..p {
        let mut d = g[j * p + j];
        for k in 0..j {
            d -= g[j * p + k] * g[j * p + k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        g[j * p + j] = d;
        for i in j + 1..p {
            let mut v = g[i * p + j];
            for k in 0..j {
                v -= g[i * p + k] * g[j * p + k];
            }
            g[i * p + j] = v / d;
        }
    }
    for i in 0..p {
        let mut v = r[i];
        for k in 0..i {
            v -= g[i * p + k] * r[k];
        }
        r[i] = v / g[i * p + i];
    }
    for i in (0..p).rev() {
        let mut v = r[i];
        for k in i + 1..p {
            v -= g[k * p + i] * r[k];
        }
        r[i] = v / g[i * p + i];
    }
    r.iter().all(|v| v.is_finite()).then_some(())
}

/// Prepares an estimation record `est` (all of it estimates; `opts.split` is not used) and a
/// separate validation record `val`, each detrended with its own operating point (its own
/// means, or the output's own line), and joins them: `n_estimation = est.len()`, the
/// validation part follows, with `val`'s own times. The validation part is another
/// experiment: nothing should be carried over from the estimation part into it.
///
/// Errors: those of [`prepare`] for either record, and [`DataError::SampleTimeMismatch`]
/// when the sample times differ by more than 1e-9 relative.
pub fn prepare_with_validation(
    est: &Dataset,
    val: &Dataset,
    opts: &PrepareOptions,
) -> Result<Prepared, DataError> {
    let (te, tv) = (est.sample_time_s, val.sample_time_s);
    if (te - tv).abs() > 1e-9 * te.abs().max(tv.abs()) {
        return Err(DataError::SampleTimeMismatch {
            estimation_s: te,
            validation_s: tv,
        });
    }
    let whole = PrepareOptions {
        split: Split::All,
        ..opts.clone()
    };
    let mut p = prepare(est, &whole)?;
    let v = prepare(val, &whole)?;
    p.y.extend(v.y);
    p.u.extend(v.u);
    p.time_s.extend(v.time_s);
    p.y_offset.extend(v.y_offset);
    p.u_offset.extend(v.u_offset);
    Ok(p)
}

/// A run of samples that resampling filled between two samples of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct FilledSpan {
    /// Index of the first filled sample.
    pub first: usize,
    /// Filled samples in a row.
    pub len: usize,
    /// File line of the sample before the gap.
    pub line_before: usize,
    /// File line of the sample after the gap (0 when the gap reaches the end).
    pub line_after: usize,
}

/// The samples of `ds` that no row of the file gave: after resampling onto a uniform grid
/// ([`crate::CsvOptions::resample`]) each sample keeps the file line of the row at or before
/// it, so a line repeated `r + 1` times is a gap of `r` samples filled by interpolation.
pub fn filled_spans(ds: &Dataset) -> Vec<FilledSpan> {
    let l = &ds.lines;
    let mut out = Vec::new();
    let mut k = 0;
    while k < l.len() {
        let mut e = k + 1;
        while e < l.len() && l[e] == l[k] {
            e += 1;
        }
        if e - k > 1 {
            out.push(FilledSpan {
                first: k + 1,
                len: e - k - 1,
                line_before: l[k],
                line_after: l.get(e).copied().unwrap_or(0),
            });
        }
        k = e;
    }
    out
}

/// Warnings about invented data: every run of more than one filled sample in a row, named
/// by its times and file lines, and the total when more than 2 % of the record was filled.
/// Empty for a file that needed no filling. (One filled sample in a row is a time stamp
/// that came late; longer runs are outages whose values are straight lines, not
/// measurements, and can change the sign of an identified gain.)
pub fn resample_warnings(ds: &Dataset) -> Vec<String> {
    let spans = filled_spans(ds);
    let total: usize = spans.iter().map(|s| s.len).sum();
    let n = ds.len().max(1);
    let t = |k: usize| ds.start_time_s + k as f64 * ds.sample_time_s;
    let mut out: Vec<String> = spans
        .iter()
        .filter(|s| s.len > 1)
        .map(|s| {
            format!(
                "{} samples in a row were interpolated at {} s to {} s (between file lines {} and {}): they are not measurements",
                s.len,
                t(s.first),
                t(s.first + s.len - 1),
                s.line_before,
                s.line_after
            )
        })
        .collect();
    if total as f64 > 0.02 * n as f64 {
        out.push(format!(
            "{total} of {n} samples ({:.1} %) were interpolated, more than 2 % of the record",
            100.0 * total as f64 / n as f64
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> Dataset {
        let u: Vec<f64> = (0..8).map(|k| [1.0, 3.0][k % 2]).collect();
        let y: Vec<f64> = (0..8).map(|k| 10.0 + 0.5 * k as f64).collect();
        Dataset::new(60.0, vec!["u".into(), "y".into()], vec![u, y]).unwrap()
    }

    fn opts(detrend: Detrend) -> PrepareOptions {
        PrepareOptions {
            input: "u".into(),
            output: "y".into(),
            split: Split::Count(4),
            detrend,
            u0: None,
            y0: None,
            initial_samples: None,
        }
    }

    #[test]
    fn detrend_reads_and_prints_its_names() {
        for d in Detrend::ALL {
            assert_eq!(d.to_string().parse::<Detrend>().unwrap(), d);
        }
        assert_eq!(" mean ".parse::<Detrend>().unwrap(), Detrend::Mean);
        let e = "quadratic".parse::<Detrend>().unwrap_err();
        assert!(
            matches!(&e, DataError::InvalidDetrend { text } if text == "quadratic"),
            "{e}"
        );
        let msg = e.to_string();
        assert!(
            msg.contains("`quadratic`") && msg.contains("`linear`"),
            "{msg}"
        );
        assert!(!msg.contains("--"), "{msg}");
    }

    /// A record that starts at rest (input 2.0, level 10.0) for 20 samples, then a
    /// switching input around 2.5 through a first-order lag `K = 0.8`, pole 0.95.
    fn record_from_rest() -> (Dataset, f64) {
        let n = 400;
        // Random holds of 5 samples (a periodic input would make the FIR's lags and the
        // constant collinear).
        let mut rng = crate::rng::Rng::new(7);
        let mut level = 3.0;
        let u: Vec<f64> = (0..n)
            .map(|k| {
                if k < 20 {
                    2.0
                } else {
                    if k % 5 == 0 {
                        level = if rng.normal() > -0.3 { 3.0 } else { 1.5 };
                    }
                    level
                }
            })
            .collect();
        let mut x = 0.0;
        let y: Vec<f64> = u
            .iter()
            .map(|&uk| {
                let yk = 10.0 + x;
                x = 0.95 * x + 0.05 * 0.8 * (uk - 2.0);
                yk
            })
            .collect();
        let ds = Dataset::new(60.0, vec!["u".into(), "y".into()], vec![u, y]).unwrap();
        (ds, 0.8)
    }

    #[test]
    fn offset_is_the_constant_beside_the_input_response_not_the_mean() {
        let (ds, gain) = record_from_rest();
        let mut o = opts(Detrend::Offset);
        o.split = Split::Count(300);
        let p = prepare(&ds, &o).unwrap();
        let u = ds.channel("u").unwrap();
        let u_mean = u[..300].iter().sum::<f64>() / 300.0;
        assert_eq!(p.u_offset[0], u_mean);
        // In deviations from the input's mean, the level's constant is 10 + K (mean - 2).
        let truth = 10.0 + gain * (u_mean - 2.0);
        // 7e-3: the FIR of 75 taps drops 0.95^75 = 2.1e-2 of the gain 0.8, which acts on
        // the input mean's distance from the rest, about 0.4: at most 6.8e-3.
        let err = (p.y_offset[0] - truth).abs();
        assert!(err < 7e-3, "{} vs {truth}", p.y_offset[0]);
        // The mean is off by the start-up transient (0.32 decaying over 20 of the 300
        // samples: about 0.02), several times more.
        let y = ds.channel("y").unwrap();
        let mean = y[..300].iter().sum::<f64>() / 300.0;
        assert!((mean - truth).abs() > 5.0 * err, "{mean} {truth} {err}");
        assert!(Detrend::Offset.estimates_offset() && !Detrend::Mean.estimates_offset());
        assert_eq!(Detrend::default(), Detrend::Offset);
    }

    #[test]
    fn initial_takes_the_samples_before_the_input_moves() {
        let (ds, _) = record_from_rest();
        let mut o = opts(Detrend::Initial);
        o.split = Split::Count(300);
        let p = prepare(&ds, &o).unwrap();
        assert_eq!(p.u_offset, vec![2.0; 400]);
        assert_eq!(p.y_offset, vec![10.0; 400]);
        assert_eq!(
            samples_at_rest("u", ds.channel("u").unwrap(), None).unwrap(),
            20
        );
        o.initial_samples = Some(5);
        assert_eq!(prepare(&ds, &o).unwrap().y_offset[0], 10.0);
        o.initial_samples = Some(301);
        assert!(matches!(
            prepare(&ds, &o),
            Err(DataError::InvalidInitialSamples {
                requested: 301,
                available: 300
            })
        ));
        // A record whose input moves at once is refused, naming the channel.
        let e = prepare(&record(), &opts(Detrend::Initial)).unwrap_err();
        assert!(
            matches!(&e, DataError::NotAtRest { channel, moves_at: 1 } if channel == "u"),
            "{e}"
        );
        assert!(e.to_string().contains("offset"), "{e}");
    }

    #[test]
    fn mean_is_taken_on_the_estimation_part() {
        let p = prepare(&record(), &opts(Detrend::Mean)).unwrap();
        assert_eq!(p.n_estimation, 4);
        assert_eq!(p.u_offset, vec![2.0; 8]);
        // Mean of 10, 10.5, 11, 11.5.
        assert_eq!(p.y_offset, vec![10.75; 8]);
        assert_eq!(p.y[7], 13.5 - 10.75);
        assert_eq!(p.time_s[1], 60.0);
        assert_eq!(p.sample_time_s, 60.0);
    }

    #[test]
    fn linear_and_none_and_given_points() {
        let p = prepare(&record(), &opts(Detrend::Linear)).unwrap();
        assert!(p.y.iter().all(|v| v.abs() < 1e-12), "{:?}", p.y);
        let p = prepare(&record(), &opts(Detrend::None)).unwrap();
        assert_eq!(p.u_offset, vec![0.0; 8]);
        assert_eq!(p.y[0], 10.0);
        let mut o = opts(Detrend::Mean);
        o.u0 = Some(1.0);
        o.y0 = Some(10.0);
        let p = prepare(&record(), &o).unwrap();
        assert_eq!(p.u[0], 0.0);
        assert_eq!(p.y[2], 1.0);
    }

    #[test]
    fn linear_detrends_the_output_only_and_the_input_keeps_a_mean() {
        // A PRBS-like input whose estimation part happens to have a slope: its line would be
        // extended as a ramp over the validation part; only its mean goes.
        let u: Vec<f64> = (0..12)
            .map(|k| if k < 3 || k == 5 { -1.0 } else { 1.0 })
            .collect();
        let y: Vec<f64> = (0..12).map(|k| 4.0 + 0.25 * k as f64).collect();
        let ds = Dataset::new(60.0, vec!["u".into(), "y".into()], vec![u.clone(), y]).unwrap();
        let mut o = opts(Detrend::Linear);
        o.split = Split::Count(8);
        let p = prepare(&ds, &o).unwrap();
        let mean8 = u[..8].iter().sum::<f64>() / 8.0;
        assert_eq!(p.u_offset, vec![mean8; 12]);
        assert!(p.y.iter().all(|v| v.abs() < 1e-12), "{:?}", p.y);
    }

    #[test]
    fn the_joint_line_is_exact_under_a_response_that_a_line_alone_takes_for_drift() {
        // y = a first-order response to a switching input + the line 3 - 0.02 k, noise-free.
        // The FIR of N/4 = 50 taps holds the response to 0.8^50 = 1.4e-5 relative.
        let n = 200;
        let u: Vec<f64> = (0..n)
            .map(|k| if (k / 23) % 3 == 0 { 1.0 } else { -0.5 })
            .collect();
        let mut resp = vec![0.0; n];
        for k in 1..n {
            resp[k] = 0.8 * resp[k - 1] + 0.2 * u[k - 1];
        }
        let y: Vec<f64> = (0..n).map(|k| resp[k] + 3.0 - 0.02 * k as f64).collect();
        let (a, b) = joint_output_line(&y, &u);
        // 1e-4: the truncated FIR tail (1.4e-5 of a response of order 1) and the ridge.
        assert!((a - 3.0).abs() < 1e-4 && (b + 0.02).abs() < 1e-6, "{a} {b}");
        // The line of y alone is off: the response has a slope of its own over the record.
        let (a0, b0) = detrend_linear(&mut y.clone());
        assert!((b0 + 0.02).abs() > 10.0 * (b + 0.02).abs(), "{a0} {b0}");
    }

    #[test]
    fn a_separate_validation_record_has_its_own_operating_point() {
        let est = record();
        let u: Vec<f64> = (0..5).map(|k| [5.0, 7.0][k % 2]).collect();
        let y: Vec<f64> = vec![20.0; 5];
        let val = Dataset::new(60.0, vec!["u".into(), "y".into()], vec![u, y]).unwrap();
        let p = prepare_with_validation(&est, &val, &opts(Detrend::Mean)).unwrap();
        assert_eq!(p.n_estimation, 8);
        assert_eq!(p.y.len(), 13);
        // Estimation: mean of the whole first record (10 + 0.5 k, k < 8: 11.75).
        assert_eq!(p.y_offset[0], 11.75);
        assert_eq!(p.y_offset[8], 20.0);
        assert_eq!(p.u_offset[8], 5.8);
        assert_eq!(p.time_s[8], 0.0);
        let other =
            Dataset::new(30.0, vec!["u".into(), "y".into()], vec![vec![1.0, 2.0]; 2]).unwrap();
        assert!(matches!(
            prepare_with_validation(&est, &other, &opts(Detrend::Mean)),
            Err(DataError::SampleTimeMismatch { .. })
        ));
    }

    #[test]
    fn resampling_over_an_outage_is_named() {
        // 100 rows at 60 s with an outage of 5 missing rows after t = 1200 s, and one late
        // time stamp (a single filled sample: no warning by itself).
        let mut text = String::from("t,u,y\n");
        for k in 0..100 {
            if (21..26).contains(&k) {
                continue;
            }
            let t = if k == 60 {
                60.0 * k as f64 + 40.0
            } else {
                60.0 * k as f64
            };
            text.push_str(&format!("{t},{},{}\n", k % 3, k));
        }
        let opts = crate::CsvOptions::with_time_column("t").with_resample(true);
        let ds = crate::parse_csv(text.as_bytes(), "outage.csv", &opts).unwrap();
        assert_eq!(ds.len(), 100);
        let spans = filled_spans(&ds);
        assert_eq!(spans[0].first, 21);
        assert_eq!(spans[0].len, 5);
        assert_eq!((spans[0].line_before, spans[0].line_after), (22, 23));
        let w = resample_warnings(&ds);
        assert!(
            w[0].starts_with("5 samples in a row were interpolated at 1260 s to 1500 s"),
            "{w:?}"
        );
        // 6 of 100 filled: more than 2 %.
        assert!(
            w.iter().any(|m| m.starts_with("6 of 100 samples (6.0 %)")),
            "{w:?}"
        );
        // A uniform file: nothing.
        let ds = Dataset::new(60.0, vec!["u".into()], vec![vec![1.0, 2.0, 3.0]]).unwrap();
        assert!(resample_warnings(&ds).is_empty());
    }

    #[test]
    fn errors_are_typed() {
        let mut o = opts(Detrend::Mean);
        o.split = Split::Count(8);
        assert!(matches!(
            prepare(&record(), &o),
            Err(DataError::SplitOutOfRange { samples: 8, .. })
        ));
        let mut o = opts(Detrend::Mean);
        o.input = "q".into();
        assert!(matches!(
            prepare(&record(), &o),
            Err(DataError::MissingColumn { .. })
        ));
        let mut o = opts(Detrend::Mean);
        o.input = "y".into();
        o.output = "u".into();
        o.split = Split::Count(1);
        assert!(matches!(
            prepare(&record(), &o),
            Err(DataError::NoExcitation { .. })
        ));
        let mut o = opts(Detrend::Mean);
        o.y0 = Some(f64::NAN);
        let e = prepare(&record(), &o).unwrap_err();
        assert!(
            matches!(&e, DataError::InvalidOperatingPoint { channel, .. } if channel == "y"),
            "{e}"
        );
    }
}
