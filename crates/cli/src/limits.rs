//! The work and memory budget of one command: the counts, sizes and durations a user gives
//! are checked against it before anything is allocated or looped over, so that a typing
//! error (`--samples 1000000000`, `--duration 1e9`) gets a message instead of a panic, an
//! abort on a failed allocation or a run without end.
//!
//! The budget is counted in values of the largest array a command holds at once:
//! [`MAX_VALUES`] = 2^27 floats (1 GiB), about a tenth of a laptop's memory; a written
//! signal is limited to [`MAX_SAMPLES`] rows (a CSV of about 250 MB). Each check states the
//! estimate it made (for example samples times horizon steps for the step bands).

use crate::bad_input;
use anyhow::Result;

/// Largest number of values (f64) one command holds at once: 2^27, 1 GiB.
pub const MAX_VALUES: f64 = 134_217_728.0;

/// Largest number of samples of a signal written to a file.
pub const MAX_SAMPLES: f64 = 1e7;

/// Largest number of members of a model set evaluated one after the other.
pub const MAX_MEMBERS: f64 = 1e5;

/// An error naming `flags` when `estimate` (what the command would hold, described by
/// `what`) exceeds `limit`, the fix "lower `flags`".
pub fn check(flags: &str, what: &str, estimate: f64, limit: f64, unit: &str) -> Result<()> {
    check_with_fix(
        flags,
        what,
        estimate,
        limit,
        unit,
        &format!("lower {flags}"),
    )
}

/// [`check`] with the fix written out (`"lower --duration or raise --ts"`).
pub fn check_with_fix(
    flags: &str,
    what: &str,
    estimate: f64,
    limit: f64,
    unit: &str,
    fix: &str,
) -> Result<()> {
    if estimate.is_finite() && estimate <= limit {
        return Ok(());
    }
    Err(bad_input(format!(
        "{flags}: {what} is {} {unit}, over the limit of {} {unit} of one command; {fix}",
        short(estimate),
        short(limit)
    )))
}

fn short(x: f64) -> String {
    if !x.is_finite() {
        "unbounded".into()
    } else if x < 1e6 {
        format!("{x:.0}")
    } else {
        format!("{x:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn over_the_limit_names_the_flags_and_both_numbers() {
        assert!(check("--samples", "the band", 10.0, 100.0, "values").is_ok());
        let e = check(
            "--samples, --horizon",
            "the band",
            2e9,
            MAX_VALUES,
            "values",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("--samples, --horizon: the band is 2.000e9 values"),
            "{e}"
        );
        assert!(
            e.contains("1.342e8") && e.ends_with("lower --samples, --horizon"),
            "{e}"
        );
        let e = check(
            "--duration",
            "the signal",
            f64::INFINITY,
            MAX_SAMPLES,
            "samples",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unbounded"), "{e}");
        // NaN is over any limit, never let through.
        assert!(check("--x", "y", f64::NAN, 1.0, "values").is_err());
    }
}
