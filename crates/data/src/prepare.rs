//! Data preparation before identification: the two channels of a record, its
//! estimation/validation split, the excitation check and the removal of the operating point
//! (detrending), in one call.
//!
//! The deviations `u - u_offset`, `y - y_offset` are what an identification works on
//! (Ljung, *System Identification*, 2nd ed., sec. 14.1: "Signal offsets and trends"). The
//! offset is estimated on the estimation part only, so the validation part is not used to
//! prepare the model that it validates:
//!
//! - [`Detrend::Mean`] removes the mean of the estimation part;
//! - [`Detrend::Linear`] removes the least-squares line `a + b k` of the estimation part
//!   ([`detrend_linear`]), extended over the record;
//! - with [`Detrend::None`] nothing is removed.
//!
//! A given operating point ([`PrepareOptions::u0`], [`PrepareOptions::y0`]) replaces the
//! detrending of its channel.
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
//! };
//! let p = prepare(&ds, &opts)?;
//! assert_eq!(p.n_estimation, 6);
//! assert_eq!(p.u_offset, vec![1.0; 10]);
//! // The line of the estimation part, extended: the drift is removed everywhere.
//! assert!(p.y.iter().all(|v| v.abs() < 1e-12));
//! # Ok::<(), canalid_data::DataError>(())
//! ```

use crate::dataset::Dataset;
use crate::error::DataError;
use crate::prep::{check_excitation, detrend_linear, split_index, Split};

/// How the operating point of a channel is removed before identification.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Detrend {
    /// Nothing is removed (the data are already deviations).
    None,
    /// The mean of the estimation part.
    #[default]
    Mean,
    /// The least-squares line of the estimation part, extended over the record.
    Linear,
}

impl Detrend {
    /// Every mode, in the order of the documentation.
    pub const ALL: [Detrend; 3] = [Detrend::Mean, Detrend::Linear, Detrend::None];

    /// The name [`Detrend::from_str`](std::str::FromStr) reads: `none`, `mean` or `linear`.
    pub fn name(self) -> &'static str {
        match self {
            Detrend::None => "none",
            Detrend::Mean => "mean",
            Detrend::Linear => "linear",
        }
    }
}

impl std::fmt::Display for Detrend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Detrend {
    type Err = DataError;

    /// `"none"`, `"mean"` or `"linear"` (surrounding spaces ignored, case-sensitive).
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
#[derive(Debug, Clone, PartialEq)]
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
    let remove = |x: &mut Vec<f64>, given: Option<f64>| -> Vec<f64> {
        let offset: Vec<f64> = match (given, opts.detrend) {
            (Some(v), _) => vec![v; n],
            (None, Detrend::None) => vec![0.0; n],
            (None, Detrend::Linear) => {
                // Line fitted on the estimation part, extended over the record.
                let mut est = x[..ne].to_vec();
                let (c0, c1) = detrend_linear(&mut est);
                (0..n).map(|k| c0 + c1 * k as f64).collect()
            }
            (None, Detrend::Mean) => {
                let m = x[..ne].iter().sum::<f64>() / ne as f64;
                vec![m; n]
            }
        };
        for (xi, oi) in x.iter_mut().zip(&offset) {
            *xi -= oi;
        }
        offset
    };
    let u_offset = remove(&mut u, opts.u0);
    let y_offset = remove(&mut y, opts.y0);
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
