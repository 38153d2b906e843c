//! Preprocessing before identification: estimation/validation split, mean
//! and trend removal, and a check that the input was excited at all.
//!
//! ```
//! use canalid_data::{split_index, remove_mean, detrend_linear, Split};
//! let split: Split = "0.7".parse()?;
//! assert_eq!(split_index(100, split)?, 70);
//! let mut level_m = vec![1.0, 2.0, 3.0];
//! assert_eq!(remove_mean(&mut level_m), 2.0);
//! assert_eq!(level_m, vec![-1.0, 0.0, 1.0]);
//! let mut drift = vec![5.0, 7.0, 9.0];
//! assert_eq!(detrend_linear(&mut drift), (5.0, 2.0));
//! # Ok::<(), canalid_data::DataError>(())
//! ```

use crate::error::DataError;

/// How many samples go to estimation; the rest is for validation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Split {
    /// This fraction of the samples, in (0, 1), rounded to the nearest sample (the default
    /// is 0.7, as the command line's).
    Fraction(f64),
    /// This many samples.
    Count(usize),
    /// Every sample estimates; there is no validation part (`"all"`).
    All,
}

impl Default for Split {
    fn default() -> Self {
        Split::Fraction(0.7)
    }
}

impl std::str::FromStr for Split {
    type Err = DataError;

    /// `"0.7"` gives `Fraction(0.7)`, `"70%"` gives `Fraction(0.7)`, `"300"`
    /// gives `Count(300)`: text with a decimal point or exponent is a
    /// fraction, a plain integer is a count; `"all"` gives `All`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let text = s.trim();
        if text.eq_ignore_ascii_case("all") {
            return Ok(Split::All);
        }
        let invalid = |reason: &str| DataError::InvalidSplit {
            text: s.to_string(),
            reason: reason.to_string(),
        };
        if let Some(pct) = text.strip_suffix('%') {
            let p: f64 = pct
                .trim()
                .parse()
                .map_err(|_| invalid("not a percentage"))?;
            check_fraction(s, p / 100.0)?;
            return Ok(Split::Fraction(p / 100.0));
        }
        if !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit()) {
            let count: usize = text
                .parse()
                .map_err(|_| invalid("the count is too large"))?;
            if count == 0 {
                return Err(invalid("the estimation count must be at least 1"));
            }
            return Ok(Split::Count(count));
        }
        let f: f64 = text.parse().map_err(|_| invalid("not a number"))?;
        check_fraction(s, f)?;
        Ok(Split::Fraction(f))
    }
}

impl std::fmt::Display for Split {
    /// The form [`Split::from_str`](std::str::FromStr) reads back.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Split::Fraction(x) if x.fract() == 0.0 => write!(f, "{x:.1}"),
            Split::Fraction(x) => write!(f, "{x}"),
            Split::Count(n) => write!(f, "{n}"),
            Split::All => f.write_str("all"),
        }
    }
}

fn check_fraction(text: &str, f: f64) -> Result<(), DataError> {
    if f.is_finite() && f > 0.0 && f < 1.0 {
        Ok(())
    } else {
        Err(DataError::InvalidSplit {
            text: text.to_string(),
            reason: format!("the fraction {f} is not strictly between 0 and 1"),
        })
    }
}

/// Number of estimation samples out of `n` for `split`.
///
/// [`Split::All`] gives `n`: every sample estimates and nothing validates.
///
/// Errors: [`DataError::InvalidSplit`] for a fraction outside (0, 1) or a
/// zero count; [`DataError::SplitOutOfRange`] when the split leaves no
/// estimation sample or no validation sample (or, for `All`, the record is
/// empty).
pub fn split_index(n: usize, split: Split) -> Result<usize, DataError> {
    let estimation = match split {
        Split::All if n > 0 => return Ok(n),
        Split::All => 0,
        Split::Fraction(f) => {
            check_fraction(&f.to_string(), f)?;
            (f * n as f64).round() as usize
        }
        Split::Count(0) => {
            return Err(DataError::InvalidSplit {
                text: "0".to_string(),
                reason: "the estimation count must be at least 1".to_string(),
            })
        }
        Split::Count(c) => c,
    };
    if estimation == 0 || estimation >= n {
        return Err(DataError::SplitOutOfRange {
            samples: n,
            estimation,
            validation: n.saturating_sub(estimation),
        });
    }
    Ok(estimation)
}

/// Subtracts the mean from `x` and returns it (0 for an empty slice).
pub fn remove_mean(x: &mut [f64]) -> f64 {
    if x.is_empty() {
        return 0.0;
    }
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    for v in x.iter_mut() {
        *v -= mean;
    }
    mean
}

/// Subtracts the least-squares line `a + b * k` (`k` the sample index) from
/// `x` and returns `(a, b)`. One sample gives `(x[0], 0)`, none `(0, 0)`.
pub fn detrend_linear(x: &mut [f64]) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    // Centred index: the normal equations decouple, and there is no
    // cancellation between large sums of k and k^2 for long records.
    let k_mean = (n - 1) as f64 / 2.0;
    let x_mean = x.iter().sum::<f64>() / n as f64;
    let mut sxy = 0.0;
    let mut sxx = 0.0;
    for (k, &v) in x.iter().enumerate() {
        let dk = k as f64 - k_mean;
        sxy += dk * (v - x_mean);
        sxx += dk * dk;
    }
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let a = x_mean - b * k_mean;
    for (k, v) in x.iter_mut().enumerate() {
        *v -= a + b * k as f64;
    }
    (a, b)
}

/// Checks that input `name` varies: its range must exceed
/// `1e-12 * max(1, |mean|)`.
///
/// Errors: [`DataError::EmptyChannel`], [`DataError::NonFiniteValue`],
/// [`DataError::NoExcitation`].
pub fn check_excitation(name: &str, x: &[f64]) -> Result<(), DataError> {
    if x.is_empty() {
        return Err(DataError::EmptyChannel {
            name: name.to_string(),
        });
    }
    if let Some(index) = x.iter().position(|v| !v.is_finite()) {
        return Err(DataError::NonFiniteValue {
            name: name.to_string(),
            index,
        });
    }
    let (min, max) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    // Halves and a mean of scaled samples, so that values near f64::MAX neither overflow
    // the range (1e308 - (-1e308) = inf would pass as "varies") nor the mean ("constant at
    // inf" for a constant 1e308).
    let n = x.len() as f64;
    let mean: f64 = x.iter().map(|v| v / n).sum();
    if max / 2.0 - min / 2.0 <= 0.5e-12 * mean.abs().max(1.0) {
        return Err(DataError::NoExcitation {
            name: name.to_string(),
            value: x[0],
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_split_forms() {
        assert_eq!("0.7".parse::<Split>().unwrap(), Split::Fraction(0.7));
        assert_eq!(" 0.25 ".parse::<Split>().unwrap(), Split::Fraction(0.25));
        assert_eq!("70%".parse::<Split>().unwrap(), Split::Fraction(0.7));
        assert_eq!("300".parse::<Split>().unwrap(), Split::Count(300));
        assert_eq!("1".parse::<Split>().unwrap(), Split::Count(1));
        assert_eq!("5e-1".parse::<Split>().unwrap(), Split::Fraction(0.5));
        assert_eq!(" all ".parse::<Split>().unwrap(), Split::All);
        assert_eq!(split_index(420, Split::All).unwrap(), 420);
        assert!(matches!(
            split_index(0, Split::All),
            Err(DataError::SplitOutOfRange { .. })
        ));
    }

    #[test]
    fn parse_split_rejects() {
        for bad in [
            "0", "1.0", "0.0", "-0.5", "1.5", "abc", "", "nan", "100%", "0%", "x%",
        ] {
            let e = bad.parse::<Split>().expect_err(bad);
            assert!(matches!(e, DataError::InvalidSplit { .. }), "{bad}: {e}");
            let msg = e.to_string();
            assert!(msg.contains("`0.7`") && msg.contains("`300`"), "{msg}");
        }
    }

    #[test]
    fn split_display_round_trips() {
        for s in [
            Split::Fraction(0.7),
            Split::Count(300),
            Split::Fraction(0.125),
            Split::All,
        ] {
            assert_eq!(s.to_string().parse::<Split>().unwrap(), s);
        }
    }

    #[test]
    fn split_index_values() {
        assert_eq!(split_index(100, Split::Fraction(0.7)).unwrap(), 70);
        assert_eq!(split_index(10, Split::Fraction(0.66)).unwrap(), 7); // 6.6 rounds to 7
        assert_eq!(split_index(100, Split::Count(99)).unwrap(), 99);
        assert_eq!(split_index(2, Split::Count(1)).unwrap(), 1);
    }

    #[test]
    fn split_index_errors() {
        let e = split_index(100, Split::Count(100)).unwrap_err();
        assert!(matches!(
            e,
            DataError::SplitOutOfRange {
                samples: 100,
                estimation: 100,
                validation: 0
            }
        ));
        assert!(e.to_string().contains("0 validation samples"), "{e}");
        assert!(matches!(
            split_index(100, Split::Count(150)),
            Err(DataError::SplitOutOfRange { validation: 0, .. })
        ));
        assert!(matches!(
            split_index(1, Split::Fraction(0.7)),
            Err(DataError::SplitOutOfRange { .. })
        ));
        // 0.01 of 10 rounds to no estimation sample at all.
        assert!(matches!(
            split_index(10, Split::Fraction(0.01)),
            Err(DataError::SplitOutOfRange { estimation: 0, .. })
        ));
        assert!(matches!(
            split_index(0, Split::Count(1)),
            Err(DataError::SplitOutOfRange { .. })
        ));
        assert!(matches!(
            split_index(10, Split::Count(0)),
            Err(DataError::InvalidSplit { .. })
        ));
        assert!(matches!(
            split_index(10, Split::Fraction(f64::NAN)),
            Err(DataError::InvalidSplit { .. })
        ));
    }

    #[test]
    fn remove_mean_values() {
        let mut x = vec![1.0, 2.0, 6.0];
        assert_eq!(remove_mean(&mut x), 3.0);
        assert_eq!(x, vec![-2.0, -1.0, 3.0]);
        let mut e: Vec<f64> = vec![];
        assert_eq!(remove_mean(&mut e), 0.0);
    }

    #[test]
    fn detrend_recovers_line_and_leaves_residual() {
        // x = 3 - 0.5 k + r, with r orthogonal to both 1 and k, so the
        // least-squares line is exactly (3, -0.5) and r is what remains.
        let r = [1.0, -1.0, -1.0, 1.0];
        let mut x: Vec<f64> = (0..4).map(|k| 3.0 - 0.5 * k as f64 + r[k]).collect();
        let (a, b) = detrend_linear(&mut x);
        assert!((a - 3.0).abs() < 1e-12, "{a}");
        assert!((b + 0.5).abs() < 1e-12, "{b}");
        for (got, want) in x.iter().zip(r) {
            assert!((got - want).abs() < 1e-12);
        }
    }

    #[test]
    fn detrend_small_inputs() {
        let mut one = vec![4.0];
        assert_eq!(detrend_linear(&mut one), (4.0, 0.0));
        assert_eq!(one, vec![0.0]);
        let mut none: Vec<f64> = vec![];
        assert_eq!(detrend_linear(&mut none), (0.0, 0.0));
    }

    #[test]
    fn excitation_checks() {
        assert!(check_excitation("gate_m", &[0.1, 0.2]).is_ok());
        let e = check_excitation("gate_m", &[0.3; 10]).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, DataError::NoExcitation { .. }));
        assert!(msg.contains("`gate_m` never changes"), "{msg}");
        // Near f64::MAX: the constant is named as it is, and a swing of the full range
        // is excitation.
        let e = check_excitation("u", &[1e308, 1e308, 1e308]).unwrap_err();
        assert!(e.to_string().contains("constant at 1e308"), "{e}");
        assert!(check_excitation("u", &[1e308, -1e308, 1e308]).is_ok());
        assert!(msg.contains("nothing can be identified"), "{msg}");
        // Rounding noise on a large constant is still a constant.
        let big = [1e6, 1e6 + 1e-7, 1e6];
        assert!(check_excitation("q", &big).is_err());
        // A tiny but real step on a small signal counts as excitation.
        assert!(check_excitation("q", &[0.0, 1e-9]).is_ok());
        assert!(matches!(
            check_excitation("q", &[]),
            Err(DataError::EmptyChannel { .. })
        ));
        assert!(matches!(
            check_excitation("q", &[1.0, f64::NAN]),
            Err(DataError::NonFiniteValue { index: 1, .. })
        ));
    }
}
