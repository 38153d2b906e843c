//! The error type of this crate.
//!
//! Every variant carries the facts as structured fields, and a `Display` message that says
//! what is wrong and what to do, so that the command line can print it unchanged. Physically
//! impossible states (a dry section, flow that is not subcritical, a Newton iteration that
//! does not converge) are errors, never numbers.

/// Everything that can go wrong in the virtual canal.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CanalError {
    /// A parameter is out of its physical range (negative length, zero width, NaN, ...).
    #[error("{name} = {}: {reason}", canalid_data::fmt::short(*.value))]
    InvalidParameter {
        /// Name of the parameter, with its unit (`bottom_width_m`).
        name: String,
        /// The value given.
        value: f64,
        /// What is required.
        reason: String,
    },

    /// Uniform flow needs a falling bed.
    #[error(
        "no normal depth: the bed slope is {bed_slope} (uniform flow needs a bed slope > 0); \
         give a downstream depth, the pool is then entirely under backwater"
    )]
    NoNormalDepth {
        /// The bed slope given.
        bed_slope: f64,
    },

    /// The flow is critical or supercritical where the method needs subcritical flow.
    #[error(
        "the flow is not subcritical at {location} (depth {depth_m:.4} m, flow {flow_m3s} m3/s, \
         Froude number {froude:.3}); the Saint-Venant solver and the ID/IDZ formulas hold only \
         for subcritical pools: raise the downstream level, lower the flow or flatten the bed"
    )]
    NotSubcritical {
        /// Where (pool, distance).
        location: String,
        /// The depth there, metres.
        depth_m: f64,
        /// The flow there, m3/s.
        flow_m3s: f64,
        /// Its Froude number.
        froude: f64,
    },

    /// A section ran dry (depth <= 0) or nearly so.
    #[error(
        "the canal runs dry at {location} at t = {time_s} s (depth {depth_m:.4} m); the pool \
         empties faster than it is fed: reduce the offtakes or the gate steps, or open the \
         upstream structure"
    )]
    Dry {
        /// Where (pool, distance).
        location: String,
        /// Simulated time, seconds.
        time_s: f64,
        /// The depth found, metres.
        depth_m: f64,
    },

    /// Newton's method did not converge within its iteration limit.
    #[error(
        "the Preissmann step from t = {time_s} s did not converge in {iterations} Newton \
         iterations (last update {last_update:.3e}), even split into 64 sub-steps; \
         {detail}; the state there is probably physically impossible for the model \
         (a pool emptying, a structure running dry): check the inputs at that time"
    )]
    NewtonNotConverged {
        /// Where the largest update was, the state there and the structure next to it.
        detail: String,
        /// Start of the step, seconds.
        time_s: f64,
        /// Iterations made.
        iterations: usize,
        /// Largest scaled update of the last iteration.
        last_update: f64,
    },

    /// The linear system of a step is singular (a structure closed on both sides, ...).
    #[error("the linear system of the step from t = {time_s} s is singular (row {row}); check that every pool has a boundary that fixes its level or flow")]
    Singular {
        /// Start of the step, seconds.
        time_s: f64,
        /// Row where the pivot vanished.
        row: usize,
    },

    /// A gate opening above the gate's height: the leaf cannot rise further.
    #[error(
        "{structure}: an opening of {opening_m:.4} m is above the gate height of {height_m} m \
         ({context}); {fix}"
    )]
    OpeningAboveGateHeight {
        /// Which structure.
        structure: String,
        /// The opening asked for, metres.
        opening_m: f64,
        /// The gate height (largest opening), metres.
        height_m: f64,
        /// Where the opening came from (the steady set-up, the controls of a step).
        context: String,
        /// What to do.
        fix: String,
    },

    /// A structure cannot pass the flow asked of it (steady state set-up).
    #[error("{structure}: {reason}")]
    Structure {
        /// Which structure.
        structure: String,
        /// What went wrong and what to do.
        reason: String,
    },

    /// A scenario is inconsistent or incomplete.
    #[error("scenario `{scenario}`: {reason}")]
    Scenario {
        /// Scenario name or file.
        scenario: String,
        /// What is wrong and what to do.
        reason: String,
    },

    /// A scenario file holds a key this program does not know.
    #[error(
        "`{file}`: unknown key `{key}` in [{table}]; the known keys are: {known}; check the \
         spelling"
    )]
    UnknownKey {
        /// The file.
        file: String,
        /// The table (`pool`, `gate`, ...).
        table: String,
        /// The key as written.
        key: String,
        /// The keys that are allowed there.
        known: String,
    },

    /// A scenario file is not valid TOML, or a value has the wrong type.
    #[error("`{file}`: {message}")]
    ScenarioFile {
        /// The file.
        file: String,
        /// The parser's message (with line and column).
        message: String,
    },

    /// An experiment input is inconsistent (lengths, channels, ...).
    #[error("experiment: {0}")]
    Experiment(String),

    /// An error from the data crate (CSV, PRBS).
    #[error(transparent)]
    Data(#[from] canalid_data::DataError),
}

/// Checks that `value` is finite and > 0.
pub(crate) fn positive(name: &str, value: f64) -> Result<f64, CanalError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CanalError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be a finite number > 0".into(),
        })
    }
}

/// Checks that `value` is finite and within `[lo, hi]`: the representable, physical range of
/// a quantity (`what` says why, e.g. "a pool is at most 1000 km long"). Values outside it make
/// the root finders and the grids meaningless (5e-324 m3/s, a 1e308 m pool), so they are
/// refused up front rather than computed on.
pub(crate) fn in_range(
    name: &str,
    value: f64,
    lo: f64,
    hi: f64,
    what: &str,
) -> Result<f64, CanalError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(value)
    } else {
        Err(CanalError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: format!("must be between {lo:e} and {hi:e} ({what})"),
        })
    }
}

/// The range of flows the hydraulics accept, m3/s: from a millilitre per second (a
/// laboratory flume runs at litres per second) to 10^5 m3/s (above the Amazon's mean flow).
pub(crate) const FLOW_RANGE_M3S: (f64, f64) = (1e-6, 1e5);

/// Checks a flow's magnitude against [`FLOW_RANGE_M3S`].
pub(crate) fn flow_in_range(name: &str, flow_m3s: f64) -> Result<f64, CanalError> {
    in_range(
        name,
        flow_m3s.abs(),
        FLOW_RANGE_M3S.0,
        FLOW_RANGE_M3S.1,
        "m3/s: from a laboratory flume to the largest rivers",
    )?;
    Ok(flow_m3s)
}

/// Checks that `value` is finite and >= 0.
pub(crate) fn non_negative(name: &str, value: f64) -> Result<f64, CanalError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CanalError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be a finite number >= 0".into(),
        })
    }
}

/// Checks that `value` is finite.
pub(crate) fn finite(name: &str, value: f64) -> Result<f64, CanalError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(CanalError::InvalidParameter {
            name: name.to_string(),
            value,
            reason: "must be a finite number".into(),
        })
    }
}
