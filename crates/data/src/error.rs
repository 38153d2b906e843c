//! The error type of this crate.
//!
//! Every variant carries the facts as structured fields (file, 1-based line,
//! column, offending text, numbers) so that callers can react to them, and a
//! `Display` message that names where the problem is and what to do about it,
//! so that the command line can print it unchanged.

use std::fmt::Write as _;

/// Everything that can go wrong while reading, writing, preparing or
/// generating experiment data.
///
/// `file` fields hold the path as given by the caller (or `<memory>` for
/// data built in memory); `line` fields are 1-based line numbers in that file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// The file could not be opened or read.
    #[error(
        "cannot read `{file}`: {source}; check that the path is right and the file is readable"
    )]
    Read {
        /// The path that was asked for.
        file: String,
        /// The operating-system error.
        source: std::io::Error,
    },

    /// The file (or its temporary sibling) could not be written or renamed.
    #[error("cannot write `{file}`: {source}; check that the folder exists and is writable")]
    Write {
        /// The path that was asked for.
        file: String,
        /// The operating-system error.
        source: std::io::Error,
    },

    /// The file has no header row: it is empty, blank or holds only comments.
    #[error(
        "`{file}` is empty: no header row found; the first line that is not a `#` comment must \
         name the columns, e.g. `time_s,u,y`, followed by one row per sample"
    )]
    EmptyFile {
        /// The file.
        file: String,
    },

    /// The first row looks like numbers rather than column names.
    #[error(
        "`{file}` line {line}: the first row `{text}` looks like data, not column names; add a \
         header row naming the columns, e.g. `time_s,u,y`"
    )]
    NoHeader {
        /// The file.
        file: String,
        /// Line of the row taken as header.
        line: usize,
        /// The row as found.
        text: String,
    },

    /// There is a header but no data row after it.
    #[error(
        "`{file}` has a header (line {header_line}) but no data rows; add at least one row of \
         samples below the header"
    )]
    NoDataRows {
        /// The file.
        file: String,
        /// Line of the header.
        header_line: usize,
    },

    /// The file has a time column but no other column to identify from.
    #[error(
        "`{file}` has no data column besides the time column `{time_column}`; add the measured \
         channels (e.g. gate opening and water level) as further columns"
    )]
    NoChannels {
        /// The file.
        file: String,
        /// The time column.
        time_column: String,
    },

    /// A header field is empty.
    #[error(
        "`{file}` line {line}: column {column} of the header has no name; name every column, or \
         remove the trailing delimiter"
    )]
    EmptyColumnName {
        /// The file.
        file: String,
        /// Line of the header.
        line: usize,
        /// 1-based position of the column.
        column: usize,
    },

    /// Two header fields carry the same name.
    #[error(
        "`{file}` line {line}: column name `{name}` appears twice (columns {first} and {second}); \
         rename one of them so every column name is unique"
    )]
    DuplicateColumn {
        /// The file.
        file: String,
        /// Line of the header.
        line: usize,
        /// The repeated name.
        name: String,
        /// 1-based position of the first occurrence.
        first: usize,
        /// 1-based position of the second occurrence.
        second: usize,
    },

    /// A channel name given in memory appears twice.
    #[error("channel name `{name}` appears twice; channel names must be unique")]
    DuplicateName {
        /// The repeated name.
        name: String,
    },

    /// A column that was asked for does not exist.
    #[error(
        "column `{name}` not found in `{file}`; available columns: {list}{hint}",
        list = list_names(.available),
        hint = suggestion(.name, .available)
    )]
    MissingColumn {
        /// The file (or `<memory>`).
        file: String,
        /// The name asked for.
        name: String,
        /// The names that exist.
        available: Vec<String>,
    },

    /// A row has a different number of fields than the header.
    #[error(
        "`{file}` line {line}: expected {expected} fields (one per header column), found {found}; \
         fix the row so that it has one value per column"
    )]
    RaggedRow {
        /// The file.
        file: String,
        /// Line of the row.
        line: usize,
        /// Number of header columns.
        expected: usize,
        /// Number of fields in the row.
        found: usize,
    },

    /// A cell is not a number.
    #[error(
        "`{file}` line {line}, column `{column}`: {found} is not a number; fix the value or remove \
         the row (write numbers like `0.25` or `-1.5e-3`)",
        found = describe_text(.text)
    )]
    NonNumeric {
        /// The file.
        file: String,
        /// Line of the row.
        line: usize,
        /// Name of the column.
        column: String,
        /// The cell as found (trimmed).
        text: String,
    },

    /// A cell is NaN or infinite.
    #[error(
        "`{file}` line {line}, column `{column}`: `{text}` is not a finite number; NaN/inf are not \
         allowed: remove or interpolate the row"
    )]
    NonFinite {
        /// The file.
        file: String,
        /// Line of the row.
        line: usize,
        /// Name of the column.
        column: String,
        /// The cell as found (trimmed).
        text: String,
    },

    /// A data cell so large that the estimators' sums of squares would overflow.
    #[error(
        "`{file}` line {line}, column `{column}`: {value:e} is beyond +-1e100, where the \
         estimators' sums of squares overflow; give the column in units where its values are \
         ordinary numbers (m, cm, m3/s)"
    )]
    OutOfScale {
        /// The file.
        file: String,
        /// Line of the row.
        line: usize,
        /// Name of the column.
        column: String,
        /// The value.
        value: f64,
    },

    /// A time cell is neither seconds nor an ISO 8601 timestamp.
    #[error(
        "`{file}` line {line}, time column `{column}`: cannot read {found} as a time ({reason}); \
         write seconds (e.g. `12.5`) or ISO 8601 timestamps (e.g. `2021-03-04T10:15:00Z`), the \
         same kind in every row",
        found = describe_text(.text)
    )]
    InvalidTime {
        /// The file.
        file: String,
        /// Line of the row.
        line: usize,
        /// Name of the time column.
        column: String,
        /// The cell as found (trimmed).
        text: String,
        /// Why it could not be read.
        reason: String,
    },

    /// A time is not after the time of the row before it.
    #[error(
        "`{file}` line {line}: time `{text}` is not after `{previous_text}` on line \
         {previous_line}; times must strictly increase: sort the rows by time and remove \
         duplicated samples"
    )]
    TimeNotIncreasing {
        /// The file.
        file: String,
        /// Line of the offending row.
        line: usize,
        /// Line of the row before it.
        previous_line: usize,
        /// Time of the row before, seconds (numeric value, or since the Unix epoch for ISO).
        previous_s: f64,
        /// Time of the offending row, seconds.
        time_s: f64,
        /// Time cell of the row before, as found.
        previous_text: String,
        /// Time cell of the offending row, as found.
        text: String,
    },

    /// The time steps are not uniform (jitter or a gap).
    #[error(
        "`{file}` line {line}: sampling is not uniform: this sample comes {found} s after \
         the previous one, expected {expected} s (the median step){gap}; fix the time \
         column, or resample the record (interpolate it onto a uniform grid)",
        found = short(*.found_step_s),
        expected = short(*.expected_step_s),
        gap = gap_note(*.expected_step_s, *.found_step_s)
    )]
    NonUniform {
        /// The file.
        file: String,
        /// Line of the first sample whose step is off.
        line: usize,
        /// The median step, seconds.
        expected_step_s: f64,
        /// The step found before this sample, seconds.
        found_step_s: f64,
    },

    /// Too few rows to infer the sample time from the time column.
    #[error(
        "`{file}` has only {rows} data row(s); at least 2 are needed to infer the sample time \
         from the time column: add rows, or give the sample time instead of a time column"
    )]
    TooFewRows {
        /// The file.
        file: String,
        /// Number of data rows found.
        rows: usize,
    },

    /// A sample time is zero, negative or not finite.
    #[error("sample time must be a finite number of seconds > 0, got {value}; give a positive sample time (e.g. 60 s)")]
    InvalidSampleTime {
        /// The value given.
        value: f64,
    },

    /// The uniformity tolerance is negative or not finite.
    #[error("relative tolerance must be a finite number >= 0, got {value}")]
    InvalidTolerance {
        /// The value given.
        value: f64,
    },

    /// A time format that is not a `strftime` format.
    #[error("the time format `{format}` is not a valid strftime format ({reason}); write it like %d/%m/%Y %H:%M:%S")]
    InvalidTimeFormat {
        /// The format given.
        format: String,
        /// What is wrong.
        reason: String,
    },

    /// Channel names and columns do not pair up.
    #[error("{names} channel names but {columns} columns; give exactly one name per column")]
    CountMismatch {
        /// Number of names.
        names: usize,
        /// Number of columns.
        columns: usize,
    },

    /// Channels of different lengths.
    #[error(
        "channel `{name}` has {found} samples but `{first_name}` has {expected}; all channels \
         must have the same length"
    )]
    LengthMismatch {
        /// The channel whose length differs.
        name: String,
        /// The first channel, whose length sets the expectation.
        first_name: String,
        /// Length of the first channel.
        expected: usize,
        /// Length of this channel.
        found: usize,
    },

    /// A channel has the same name as the time column that is to be written.
    #[error(
        "cannot write `{file}`: a channel is already named `{name}`, the name asked for the time \
         column; choose another time column name"
    )]
    TimeColumnClash {
        /// The file.
        file: String,
        /// The clashing name.
        name: String,
    },

    /// The file is not UTF-8 text.
    #[error(
        "`{file}` line {line}: the text is not valid UTF-8; save the file as UTF-8 text (in a \
         spreadsheet: CSV UTF-8)"
    )]
    NotUtf8 {
        /// The file.
        file: String,
        /// Line of the first invalid byte.
        line: usize,
    },

    /// A quoted field is never closed.
    #[error(
        "`{file}` line {line}: a quoted field (starting with `\"`) is never closed; add the \
         closing `\"` or remove the stray quote"
    )]
    UnclosedQuote {
        /// The file.
        file: String,
        /// Line where the record with the open quote starts.
        line: usize,
    },

    /// An estimation/validation split could not be read.
    #[error(
        "invalid split `{text}`: {reason}; give a fraction in (0, 1) such as `0.7`, a percentage \
         such as `70%`, a number of estimation samples such as `300`, or `all`"
    )]
    InvalidSplit {
        /// The text or value given.
        text: String,
        /// What is wrong with it.
        reason: String,
    },

    /// The estimation and validation records are sampled differently.
    #[error(
        "the validation record is sampled every {validation_s} s but the estimation record \
         every {estimation_s} s; give records with the same sample time"
    )]
    SampleTimeMismatch {
        /// Sample time of the estimation record, s.
        estimation_s: f64,
        /// Sample time of the validation record, s.
        validation_s: f64,
    },

    /// A detrending mode could not be read.
    #[error("invalid detrending `{text}`: give `offset`, `initial`, `mean`, `linear` or `none`")]
    InvalidDetrend {
        /// The text given.
        text: String,
    },

    /// `initial` detrending on a record whose input does not rest at its start: there are
    /// no samples before the first move to take the operating point from.
    #[error(
        "the input `{channel}` moves from the first sample (it changes at sample {moves_at}): \
         the record does not start at rest, so there is no operating point before the first \
         move; detrend by `offset` (estimated with the model) or `mean`, or give the number \
         of samples at rest explicitly"
    )]
    NotAtRest {
        /// The input channel.
        channel: String,
        /// Index of the first sample that differs from the first one.
        moves_at: usize,
    },

    /// An explicit count of initial samples that the record cannot give.
    #[error(
        "{requested} initial samples were asked for the operating point, but the estimation \
         part has {available}; give between 1 and {available}"
    )]
    InvalidInitialSamples {
        /// The count asked for.
        requested: usize,
        /// Samples of the estimation part.
        available: usize,
    },

    /// An operating point to subtract is NaN or infinite.
    #[error(
        "the operating point {value} of `{channel}` is not a finite number; give it in the \
         units of the channel"
    )]
    InvalidOperatingPoint {
        /// The channel it belongs to.
        channel: String,
        /// The value given.
        value: f64,
    },

    /// A split leaves one of the two parts empty.
    #[error(
        "the split gives {estimation} estimation and {validation} validation samples out of \
         {samples}; both parts need at least 1 sample: {advice}",
        advice = split_advice(*.estimation, *.validation)
    )]
    SplitOutOfRange {
        /// Total number of samples.
        samples: usize,
        /// Samples the split would give to estimation.
        estimation: usize,
        /// Samples left for validation.
        validation: usize,
    },

    /// A channel has no samples.
    #[error("channel `{name}` has no samples; nothing can be identified from it")]
    EmptyChannel {
        /// The channel.
        name: String,
    },

    /// A channel value is NaN or infinite.
    #[error("channel `{name}` sample {index} is NaN or infinite; remove or interpolate it")]
    NonFiniteValue {
        /// The channel.
        name: String,
        /// 0-based sample index.
        index: usize,
    },

    /// An input never changes.
    #[error(
        "input `{name}` never changes (constant at {shown}), so nothing can be identified from \
         it; use an experiment in which this input varies, e.g. a PRBS on the gate",
        shown = short(*.value)
    )]
    NoExcitation {
        /// The channel.
        name: String,
        /// Its (constant) mean value.
        value: f64,
    },

    /// An experiment-signal parameter is invalid.
    #[error("invalid PRBS {parameter} = {value}: {reason}")]
    InvalidPrbs {
        /// Name of the parameter, as in the spec struct.
        parameter: &'static str,
        /// The value given.
        value: f64,
        /// What is wrong and what to give instead.
        reason: String,
    },

    /// A step-signal parameter is invalid.
    #[error("invalid step {parameter} = {value}: {reason}")]
    InvalidStep {
        /// Name of the parameter, as in the spec struct.
        parameter: &'static str,
        /// The value given.
        value: f64,
        /// What is wrong and what to give instead.
        reason: String,
    },

    /// The step does not fall inside the experiment.
    #[error(
        "the step at {step_time_s} s does not fall inside the experiment of {duration_s} s; \
         give finite times with 0 <= step time < duration"
    )]
    InvalidStepTiming {
        /// Time of the step, s.
        step_time_s: f64,
        /// Length of the experiment, s.
        duration_s: f64,
    },

    /// A request would need an unreasonable number of samples.
    #[error(
        "{what} would need {requested} samples, more than the limit of {limit}; use a longer \
         sample time or a shorter duration"
    )]
    TooManySamples {
        /// What was asked for.
        what: &'static str,
        /// Samples the request would need.
        requested: f64,
        /// The limit.
        limit: usize,
    },
}

/// A number rounded to 10 significant digits: float noise such as
/// `1.2000000000000002` would only distract in a message.
fn short(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-6..1e15).contains(&x.abs()) {
        // Scientific: `1e308`, not 309 digits.
        return crate::fmt::short(x);
    }
    let rounded = format!("{x:.9e}").parse::<f64>().unwrap_or(x);
    format!("{rounded}")
}

fn split_advice(estimation: usize, validation: usize) -> &'static str {
    if validation == 0 {
        "choose a smaller split"
    } else if estimation == 0 {
        "choose a larger split"
    } else {
        "choose another split"
    }
}

fn list_names(names: &[String]) -> String {
    if names.is_empty() {
        return "(none)".to_string();
    }
    let mut out = String::new();
    for (i, n) in names.iter().enumerate() {
        if i > 0 {
            out.push_str(", ");
        }
        let _ = write!(out, "`{n}`");
    }
    out
}

/// Names are case-sensitive; a user who typed `Level` for `level` deserves
/// to be told which one exists.
fn suggestion(name: &str, available: &[String]) -> String {
    let wanted = name.trim().to_lowercase();
    match available.iter().find(|a| a.to_lowercase() == wanted) {
        Some(a) => format!(" (did you mean `{a}`? names are case-sensitive)"),
        None => String::new(),
    }
}

fn describe_text(text: &str) -> String {
    if text.is_empty() {
        "an empty cell".to_string()
    } else {
        format!("`{text}`")
    }
}

/// A step close to a whole multiple of the expected one is almost always a
/// logger outage; saying so points the user to the real cause.
fn gap_note(expected_step_s: f64, found_step_s: f64) -> String {
    if expected_step_s.is_nan() || expected_step_s <= 0.0 || !found_step_s.is_finite() {
        return String::new();
    }
    let ratio = found_step_s / expected_step_s;
    if ratio >= 1.5 {
        let missing = ratio.round() - 1.0;
        format!(", a gap of about {missing} missing sample(s)")
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_column_lists_names_and_suggests_case() {
        let e = DataError::MissingColumn {
            file: "a.csv".into(),
            name: "Level".into(),
            available: vec!["time_s".into(), "level".into()],
        };
        let msg = e.to_string();
        assert!(msg.contains("`Level`"), "{msg}");
        assert!(msg.contains("`time_s`, `level`"), "{msg}");
        assert!(msg.contains("did you mean `level`"), "{msg}");
    }

    #[test]
    fn missing_column_without_candidates() {
        let e = DataError::MissingColumn {
            file: "<memory>".into(),
            name: "q".into(),
            available: vec![],
        };
        let msg = e.to_string();
        assert!(msg.contains("(none)"), "{msg}");
        assert!(!msg.contains("did you mean"), "{msg}");
    }

    #[test]
    fn gap_note_counts_missing_samples() {
        assert_eq!(
            gap_note(60.0, 180.0),
            ", a gap of about 2 missing sample(s)"
        );
        assert_eq!(gap_note(60.0, 61.0), "");
        assert_eq!(gap_note(0.0, 61.0), "");
    }

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(short(1.2000000000000002), "1.2");
        assert_eq!(short(60.0), "60");
        assert_eq!(short(1.0 / 3.0), "0.3333333333");
        assert_eq!(short(f64::NAN), "NaN");
        let e = DataError::NonUniform {
            file: "f.csv".into(),
            line: 4,
            expected_step_s: 1.0,
            found_step_s: 1.2000000000000002,
        };
        assert!(e.to_string().contains("comes 1.2 s after"), "{e}");
    }

    #[test]
    fn split_advice_depends_on_side() {
        assert_eq!(split_advice(10, 0), "choose a smaller split");
        assert_eq!(split_advice(0, 10), "choose a larger split");
    }

    #[test]
    fn empty_cell_is_described() {
        assert_eq!(describe_text(""), "an empty cell");
        assert_eq!(describe_text("abc"), "`abc`");
    }

    #[test]
    fn error_is_send_sync() {
        fn check<T: Send + Sync + 'static>() {}
        check::<DataError>();
    }
}
