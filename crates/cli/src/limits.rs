//! The work and memory budget of one command: the counts, sizes and durations a user gives
//! are checked against it before anything is allocated or looped over, so that a typing
//! error (`--samples 1000000000`, `--duration 1e9`) gets a message instead of a panic, an
//! abort on a failed allocation or a run without end.
//!
//! The budget is counted in values of the largest array a command holds at once:
//! [`MAX_VALUES`] = 2^27 floats (1 GiB), about a tenth of a laptop's memory; a written
//! signal is limited to [`MAX_SAMPLES`] rows (a CSV of about 250 MB). Each check states the
//! estimate it made (for example samples times horizon steps for the step bands).
//!
//! A machine with more memory, or a user who means it, raises every limit by a factor with
//! the global flag `--budget FACTOR` (1 to 1024; 1 by default).

use crate::bad_input;
use anyhow::Result;
use std::sync::OnceLock;

/// The factor of `--budget`, set once by `main`.
static FACTOR: OnceLock<f64> = OnceLock::new();

/// The largest factor `--budget` takes.
pub const MAX_FACTOR: f64 = 1024.0;

/// Sets the budget factor of this run (`--budget`); an error for a factor outside
/// `[1, MAX_FACTOR]`.
pub fn set_factor(factor: f64) -> Result<()> {
    if !(factor.is_finite() && (1.0..=MAX_FACTOR).contains(&factor)) {
        return Err(bad_input(format!(
            "--budget {factor}: a factor from 1 (the default limits) to {MAX_FACTOR} that multiplies every limit"
        )));
    }
    let _ = FACTOR.set(factor);
    Ok(())
}

fn factor() -> f64 {
    FACTOR.get().copied().unwrap_or(1.0)
}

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
    within(flags, what, estimate, limit, factor(), unit, fix)
}

/// The check at the budget factor `k`: `estimate <= limit k`; over it, the message offers
/// the factor that would admit the estimate when there is one.
fn within(
    flags: &str,
    what: &str,
    estimate: f64,
    limit: f64,
    k: f64,
    unit: &str,
    fix: &str,
) -> Result<()> {
    let limit = limit * k;
    if estimate.is_finite() && estimate <= limit {
        return Ok(());
    }
    let needed = (k * estimate / limit).ceil().max(2.0);
    let raise = if needed <= MAX_FACTOR {
        format!(" (or raise the limits with --budget {needed})")
    } else {
        String::new()
    };
    Err(bad_input(format!(
        "{flags}: {what} is {} {unit}, over the limit of {} {unit} of one command; {fix}{raise}",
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
    fn the_budget_factor_scales_the_limit_and_is_offered() {
        // Within twice the limit: refused at factor 1 with the factor that would do...
        let e = within(
            "--samples",
            "the band",
            150.0,
            100.0,
            1.0,
            "values",
            "lower it",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--budget 2"), "{e}");
        // ...and accepted at factor 2 (the limit times the factor).
        assert!(within(
            "--samples",
            "the band",
            150.0,
            100.0,
            2.0,
            "values",
            "lower it"
        )
        .is_ok());
        // At factor 2, 350 needs 4 (rounded up).
        let e = within(
            "--samples",
            "the band",
            350.0,
            100.0,
            2.0,
            "values",
            "lower it",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("--budget 4"), "{e}");
        // Far beyond any budget: no factor is offered.
        let e = within(
            "--samples",
            "the band",
            1e300,
            100.0,
            1.0,
            "values",
            "lower it",
        )
        .unwrap_err()
        .to_string();
        assert!(!e.contains("--budget"), "{e}");
        assert!(set_factor(0.5).is_err() && set_factor(f64::NAN).is_err());
        assert!(set_factor(2000.0).is_err());
    }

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
            e.contains("1.342e8")
                && e.ends_with("lower --samples, --horizon (or raise the limits with --budget 15)"),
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
