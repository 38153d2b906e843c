//! Reading and writing experiment CSV files, with validation.
//!
//! # File format
//!
//! - The first line that is not a comment is a header of channel names
//!   (unique, non-empty; unquoted names are trimmed). Lines whose first
//!   character is `#` are comments; blank lines are ignored anywhere.
//! - Fields are separated by commas. When the header has no comma but a `;`
//!   (or else a tab), that character is the delimiter; with a `;` or tab
//!   delimiter a decimal comma (`1,5`) is accepted too, as spreadsheets in
//!   many locales write it. Fields may be quoted with `"`.
//! - Every row has one field per header column.
//! - The time column ([`TimeSpec::Column`]) holds seconds (`12.5`) or ISO
//!   8601 timestamps (see [`crate::timefmt`]); times must strictly increase.
//!   Without a time column ([`TimeSpec::SampleTime`]) rows are taken as
//!   uniformly spaced at the given sample time, starting at 0 s.
//! - Every loaded cell must be a finite number: NaN and infinities are
//!   refused, since an identification cannot use them and silently dropping
//!   rows would break the uniform sampling.
//!
//! # Uniform sampling
//!
//! The expected step is the median of the time differences. Each difference
//! must match it within
//! `rel_tolerance * step + min(ulp, step / 4) + 8 * eps * |t|`, where `ulp` is
//! one unit in the last printed digit of the time column (the finest one
//! found, e.g. 0.1 s for `12.3`): times rounded when printed differ from the
//! true ones by up to half a unit each, so their differences by up to one
//! unit. Capping that at a quarter step keeps a missing sample (an error of a
//! whole step) detectable however coarsely the times were printed. The
//! `8 * eps * |t|` term absorbs the rounding of large times such as Unix
//! seconds.
//!
//! When the file is uniform the sample time is `(t_last - t_first) / (n - 1)`,
//! which averages out the print rounding (the median step of `0.333, 0.667,
//! 1.000` would be `0.333`, this gives `1/3`). When it is not, the read fails
//! with [`DataError::NonUniform`] unless [`CsvOptions::resample`] is set: the
//! channels are then linearly interpolated onto the grid `t_first + k * step`
//! (step = the median difference) for every `k` with grid time `<= t_last`,
//! gaps included. Interpolation across a long gap invents data; the caller
//! should warn about it.
//!
//! ```
//! use canalid_data::{read_csv, CsvOptions};
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("pool1.csv");
//! std::fs::write(&path, "# pool 1, 2021\ntime_s,gate_m,level_m\n0,0.10,1.50\n60,0.12,1.49\n120,0.12,1.47\n")?;
//! let data = read_csv(&path, &CsvOptions::with_time_column("time_s"))?;
//! assert_eq!(data.sample_time_s, 60.0);
//! assert_eq!(data.names, vec!["gate_m", "level_m"]);
//! assert_eq!(data.channel("level_m")?, &[1.50, 1.49, 1.47]);
//! assert_eq!(data.lines, vec![3, 4, 5]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::dataset::Dataset;
use crate::error::DataError;
use crate::timefmt::{parse_iso8601, Timestamp};
use records::{quote, Records};

mod records;

/// Name of the time column that [`write_csv`] writes by default and that
/// [`CsvOptions::default`] reads.
pub const DEFAULT_TIME_COLUMN: &str = "time_s";

/// Default relative tolerance of the sampling-uniformity check.
pub const DEFAULT_REL_TOLERANCE: f64 = 1e-6;

/// Most samples that resampling may create (guards memory against a file
/// whose median step is tiny compared to its span).
pub const MAX_RESAMPLED_SAMPLES: usize = 100_000_000;

/// Where the sample times come from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum TimeSpec {
    /// A column of the file holds the time of each row (seconds or ISO 8601).
    Column(String),
    /// Rows are uniformly spaced by this many seconds, starting at 0.
    SampleTime(f64),
}

/// How to read an experiment CSV.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CsvOptions {
    /// Where the times come from.
    pub time: TimeSpec,
    /// Channels to load (in this order); empty loads every column except the
    /// time column, in file order. Columns not loaded are not parsed, so
    /// text in a notes column does no harm.
    pub required: Vec<String>,
    /// Interpolate non-uniform data onto a uniform grid instead of failing.
    pub resample: bool,
    /// Relative part of the uniformity tolerance (see the module docs).
    pub rel_tolerance: f64,
    /// The format of the time column's date-times, in `strftime` notation (`%d/%m/%Y
    /// %H:%M:%S` for a SCADA export); `None` reads seconds or ISO 8601. With `%z` in it the
    /// zone of each row is applied, without it the times are taken as UTC (only differences
    /// matter).
    #[serde(default)]
    pub time_format: Option<String>,
}

impl Default for CsvOptions {
    /// Time column [`DEFAULT_TIME_COLUMN`], all channels, no resampling,
    /// [`DEFAULT_REL_TOLERANCE`].
    fn default() -> Self {
        CsvOptions {
            time: TimeSpec::Column(DEFAULT_TIME_COLUMN.to_string()),
            required: Vec::new(),
            resample: false,
            rel_tolerance: DEFAULT_REL_TOLERANCE,
            time_format: None,
        }
    }
}

impl CsvOptions {
    /// Defaults with the times in column `name`.
    pub fn with_time_column(name: impl Into<String>) -> Self {
        CsvOptions {
            time: TimeSpec::Column(name.into()),
            ..CsvOptions::default()
        }
    }

    /// Defaults with a fixed sample time and no time column.
    pub fn with_sample_time(sample_time_s: f64) -> Self {
        CsvOptions {
            time: TimeSpec::SampleTime(sample_time_s),
            ..CsvOptions::default()
        }
    }

    /// The same options loading only `names`.
    pub fn require<I, S>(mut self, names: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.required = names.into_iter().map(Into::into).collect();
        self
    }

    /// The same options with the time column read with the `strftime` format `format`
    /// (see [`CsvOptions::time_format`]).
    pub fn with_time_format(mut self, format: Option<String>) -> Self {
        self.time_format = format;
        self
    }

    /// The same options with resampling switched on or off.
    pub fn with_resample(mut self, resample: bool) -> Self {
        self.resample = resample;
        self
    }
}

/// The largest magnitude of a data cell: squares of 1e100 (1e200), summed over 10^7 samples,
/// stay far below the overflow of double precision (1.8e308); a cell beyond it is a unit error
/// ([`DataError::OutOfScale`]), not data.
pub const MAX_DATA_MAGNITUDE: f64 = 1e100;

/// Reads and validates an experiment CSV file (format in the module docs).
///
/// Errors: [`DataError::Read`] when the file cannot be read, and every
/// validation error of [`parse_csv`].
pub fn read_csv(path: &Path, opts: &CsvOptions) -> Result<Dataset, DataError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| DataError::Read {
        file: file.clone(),
        source,
    })?;
    parse_csv(&bytes, &file, opts)
}

/// Parses CSV text already in memory; `source` names it in error messages
/// and in [`Dataset::source`].
///
/// Errors: [`DataError::EmptyFile`], [`DataError::NoHeader`],
/// [`DataError::EmptyColumnName`], [`DataError::DuplicateColumn`],
/// [`DataError::MissingColumn`], [`DataError::NoChannels`],
/// [`DataError::NoDataRows`], [`DataError::RaggedRow`],
/// [`DataError::NonNumeric`], [`DataError::NonFinite`],
/// [`DataError::InvalidTime`], [`DataError::TimeNotIncreasing`],
/// [`DataError::TooFewRows`], [`DataError::NonUniform`],
/// [`DataError::InvalidSampleTime`], [`DataError::InvalidTolerance`],
/// [`DataError::TooManySamples`], [`DataError::NotUtf8`],
/// [`DataError::UnclosedQuote`].
pub fn parse_csv(bytes: &[u8], source: &str, opts: &CsvOptions) -> Result<Dataset, DataError> {
    let file = source.to_string();
    if !(opts.rel_tolerance.is_finite() && opts.rel_tolerance >= 0.0) {
        return Err(DataError::InvalidTolerance {
            value: opts.rel_tolerance,
        });
    }
    if let Some(f) = &opts.time_format {
        check_time_format(f)?;
    }
    if let TimeSpec::SampleTime(ts) = opts.time {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(DataError::InvalidSampleTime { value: ts });
        }
    }
    // Spreadsheet programs on Windows like to start UTF-8 files with a BOM,
    // which would otherwise become part of the first column name.
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let text = std::str::from_utf8(bytes).map_err(|e| DataError::NotUtf8 {
        file: file.clone(),
        line: 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count(),
    })?;
    let delimiter = detect_delimiter(bytes);
    let decimal_comma = delimiter != b',';
    let mut records = Records::new(text, char::from(delimiter));
    let unclosed = |line: usize| DataError::UnclosedQuote {
        file: file.clone(),
        line,
    };

    let header = match records.next() {
        None => return Err(DataError::EmptyFile { file }),
        Some(r) => r.map_err(unclosed)?,
    };
    let header_line = header.line;
    let names: Vec<String> = header.fields;
    check_header(&file, header_line, &names, delimiter, decimal_comma)?;

    let find = |name: &str| {
        let name = name.trim();
        names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| DataError::MissingColumn {
                file: file.clone(),
                name: name.to_string(),
                available: names.clone(),
            })
    };
    let (time_idx, fixed_ts) = match &opts.time {
        TimeSpec::Column(name) => (Some(find(name)?), f64::NAN),
        TimeSpec::SampleTime(ts) => (None, *ts),
    };
    let mut selected: Vec<usize> = Vec::new();
    if opts.required.is_empty() {
        selected.extend((0..names.len()).filter(|&i| Some(i) != time_idx));
    } else {
        for name in &opts.required {
            let i = find(name)?;
            if !selected.contains(&i) {
                selected.push(i);
            }
        }
    }
    if selected.is_empty() {
        return Err(DataError::NoChannels {
            file,
            time_column: time_idx.map(|i| names[i].clone()).unwrap_or_default(),
        });
    }

    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); selected.len()];
    let mut lines: Vec<usize> = Vec::new();
    let mut clock = time_idx
        .map(|i| TimeReader::new(i, names[i].clone(), decimal_comma, opts.time_format.clone()));
    for record in records {
        let record = record.map_err(unclosed)?;
        let line = record.line;
        let record = record.fields;
        if record.len() != names.len() {
            return Err(DataError::RaggedRow {
                file,
                line,
                expected: names.len(),
                found: record.len(),
            });
        }
        if let Some(clock) = clock.as_mut() {
            clock.push(&file, line, &record[clock.index])?;
        }
        for (col, &idx) in columns.iter_mut().zip(&selected) {
            let text = &record[idx];
            let value = parse_number(text, decimal_comma).ok_or_else(|| DataError::NonNumeric {
                file: file.clone(),
                line,
                column: names[idx].clone(),
                text: text.to_string(),
            })?;
            if !value.is_finite() {
                return Err(DataError::NonFinite {
                    file,
                    line,
                    column: names[idx].clone(),
                    text: text.to_string(),
                });
            }
            if value.abs() > MAX_DATA_MAGNITUDE {
                return Err(DataError::OutOfScale {
                    file,
                    line,
                    column: names[idx].clone(),
                    value,
                });
            }
            col.push(value);
        }
        lines.push(line);
    }
    if lines.is_empty() {
        return Err(DataError::NoDataRows { file, header_line });
    }

    let out_names: Vec<String> = selected.iter().map(|&i| names[i].clone()).collect();
    let (sample_time_s, start_time_s) = match clock {
        None => (fixed_ts, 0.0),
        Some(clock) => {
            let n = clock.rel_s.len();
            if n < 2 {
                return Err(DataError::TooFewRows { file, rows: n });
            }
            let uniformity = clock.check_uniform(opts.rel_tolerance);
            match uniformity {
                Ok(()) => (clock.rel_s[n - 1] / (n - 1) as f64, clock.start_s),
                Err((i, median_s)) if !opts.resample => {
                    return Err(DataError::NonUniform {
                        file,
                        line: lines[i],
                        expected_step_s: median_s,
                        found_step_s: clock.rel_s[i] - clock.rel_s[i - 1],
                    });
                }
                Err((_, median_s)) => {
                    let (new_cols, new_lines) =
                        resample_linear(&clock.rel_s, &columns, &lines, median_s)?;
                    columns = new_cols;
                    lines = new_lines;
                    (median_s, clock.start_s)
                }
            }
        }
    };
    // Times close to the f64 limits can overflow when subtracted.
    if !(sample_time_s.is_finite() && sample_time_s > 0.0 && start_time_s.is_finite()) {
        return Err(DataError::InvalidSampleTime {
            value: sample_time_s,
        });
    }
    Ok(Dataset {
        sample_time_s,
        start_time_s,
        names: out_names,
        columns,
        source: file,
        lines,
    })
}

/// The header (the first line that is neither blank nor a comment, as the
/// record reader sees it) decides the delimiter: a comma anywhere in it wins,
/// then `;`, then tab.
fn detect_delimiter(bytes: &[u8]) -> u8 {
    let header = bytes
        .split(|&b| b == b'\n')
        .find(|l| l.first() != Some(&b'#') && !l.trim_ascii().is_empty())
        .unwrap_or(&[]);
    if header.contains(&b',') {
        b','
    } else if header.contains(&b';') {
        b';'
    } else if header.contains(&b'\t') {
        b'\t'
    } else {
        b','
    }
}

fn check_header(
    file: &str,
    line: usize,
    names: &[String],
    delimiter: u8,
    decimal_comma: bool,
) -> Result<(), DataError> {
    let looks_like_data = names.iter().all(|n| {
        parse_number(n, decimal_comma).is_some_and(f64::is_finite) || parse_iso8601(n).is_ok()
    });
    if looks_like_data {
        return Err(DataError::NoHeader {
            file: file.to_string(),
            line,
            text: names.join(&(delimiter as char).to_string()),
        });
    }
    for (i, name) in names.iter().enumerate() {
        if name.is_empty() {
            return Err(DataError::EmptyColumnName {
                file: file.to_string(),
                line,
                column: i + 1,
            });
        }
        if let Some(j) = names[..i].iter().position(|m| m == name) {
            return Err(DataError::DuplicateColumn {
                file: file.to_string(),
                line,
                name: name.clone(),
                first: j + 1,
                second: i + 1,
            });
        }
    }
    Ok(())
}

/// A number as Rust reads it (which includes `NaN` and `inf`, so that they
/// can be reported as such); with `decimal_comma`, `1,5` reads as 1.5.
fn parse_number(text: &str, decimal_comma: bool) -> Option<f64> {
    if let Ok(v) = text.parse::<f64>() {
        return Some(v);
    }
    if decimal_comma && text.contains(',') && !text.contains('.') {
        return text.replacen(',', ".", 1).parse::<f64>().ok();
    }
    None
}

/// One unit in the last printed digit of a number: `12.30` gives 0.01,
/// `1.5e-3` gives 1e-4, `7` gives 1.
fn printed_ulp(text: &str) -> f64 {
    let (mantissa, exponent) = match text.find(['e', 'E']) {
        Some(p) => (&text[..p], text[p + 1..].parse::<i32>().unwrap_or(0)),
        None => (text, 0),
    };
    let decimals = match mantissa.find(['.', ',']) {
        Some(p) => mantissa.len() - p - 1,
        None => 0,
    };
    let decimals = i32::try_from(decimals).unwrap_or(i32::MAX / 2);
    10f64.powi(exponent.saturating_sub(decimals))
}

#[derive(Debug, Clone, Copy)]
enum TimeKind {
    Seconds { first_s: f64 },
    Iso { first: Timestamp },
}

/// Refuses a format that chrono cannot read, or one without any date or time field.
fn check_time_format(format: &str) -> Result<(), DataError> {
    use chrono::format::{Item, StrftimeItems};
    let bad = |reason: &str| DataError::InvalidTimeFormat {
        format: format.to_string(),
        reason: reason.to_string(),
    };
    let items: Vec<Item<'_>> = StrftimeItems::new(format).collect();
    if items.iter().any(|i| matches!(i, Item::Error)) {
        return Err(bad("an unknown % specifier"));
    }
    if !items
        .iter()
        .any(|i| matches!(i, Item::Numeric(..) | Item::Fixed(..)))
    {
        return Err(bad("it has no date or time field such as %Y or %H"));
    }
    Ok(())
}

/// A date-time in the `strftime` format `format` (chrono's notation), as a [`Timestamp`]: with
/// a zone (`%z`) it is applied, without one the time is taken as UTC.
fn parse_with_format(text: &str, format: &str) -> Result<Timestamp, String> {
    let text = text.trim();
    let dt = match chrono::DateTime::parse_from_str(text, format) {
        Ok(d) => d.naive_utc(),
        Err(_) => chrono::NaiveDateTime::parse_from_str(text, format)
            .or_else(|e| {
                // A date alone (`%d/%m/%Y`) is midnight.
                chrono::NaiveDate::parse_from_str(text, format)
                    .map(|d| d.and_time(chrono::NaiveTime::MIN))
                    .map_err(|_| e)
            })
            .map_err(|e| format!("does not match the time format `{format}` ({e})"))?,
    };
    let utc = dt.and_utc();
    let nanos = utc.timestamp_subsec_nanos();
    // Digits after the seconds' decimal point as printed: they bound the rounding.
    let fraction_digits = text
        .rsplit_once(['.', ','])
        .map(|(_, f)| f.chars().take_while(char::is_ascii_digit).count() as u32)
        .filter(|_| nanos > 0)
        .unwrap_or(0);
    Ok(Timestamp {
        unix_s: utc.timestamp(),
        frac_s: f64::from(nanos) * 1e-9,
        fraction_digits,
    })
}

/// Reads the time column row by row, keeping times relative to the first
/// row so that epoch-sized ISO times keep their sub-second detail.
struct TimeReader {
    index: usize,
    column: String,
    decimal_comma: bool,
    format: Option<String>,
    kind: Option<TimeKind>,
    rel_s: Vec<f64>,
    start_s: f64,
    finest_ulp_s: f64,
    previous: Option<(usize, f64, String)>,
}

impl TimeReader {
    fn new(index: usize, column: String, decimal_comma: bool, format: Option<String>) -> Self {
        TimeReader {
            index,
            column,
            decimal_comma,
            format,
            kind: None,
            rel_s: Vec::new(),
            start_s: 0.0,
            finest_ulp_s: f64::INFINITY,
            previous: None,
        }
    }

    fn invalid(&self, file: &str, line: usize, text: &str, reason: String) -> DataError {
        DataError::InvalidTime {
            file: file.to_string(),
            line,
            column: self.column.clone(),
            text: text.to_string(),
            reason,
        }
    }

    fn push(&mut self, file: &str, line: usize, text: &str) -> Result<(), DataError> {
        let formatted = match &self.format {
            Some(f) => Some(
                parse_with_format(text, f)
                    .map_err(|reason| self.invalid(file, line, text, reason))?,
            ),
            None => None,
        };
        let (rel_s, abs_s, ulp_s) = if let Some(ts) = formatted {
            let ulp_s = 10f64.powi(-i32::try_from(ts.fraction_digits).unwrap_or(300));
            match self.kind {
                Some(TimeKind::Iso { first }) => (ts.seconds_since(&first), ts.as_f64_s(), ulp_s),
                _ => {
                    self.kind = Some(TimeKind::Iso { first: ts });
                    self.start_s = ts.as_f64_s();
                    (0.0, ts.as_f64_s(), ulp_s)
                }
            }
        } else if let Some(v) = parse_number(text, self.decimal_comma) {
            if !v.is_finite() {
                return Err(DataError::NonFinite {
                    file: file.to_string(),
                    line,
                    column: self.column.clone(),
                    text: text.to_string(),
                });
            }
            match self.kind {
                None => {
                    self.kind = Some(TimeKind::Seconds { first_s: v });
                    self.start_s = v;
                    (0.0, v, printed_ulp(text))
                }
                Some(TimeKind::Seconds { first_s }) => (v - first_s, v, printed_ulp(text)),
                Some(TimeKind::Iso { .. }) => {
                    return Err(self.invalid(
                        file,
                        line,
                        text,
                        "a number, but the rows above hold ISO timestamps".to_string(),
                    ))
                }
            }
        } else {
            let ts = match parse_iso8601(text) {
                Ok(ts) => ts,
                Err(reason) => {
                    let reason = match self.kind {
                        Some(TimeKind::Seconds { .. }) => {
                            "not a number of seconds like the rows above".to_string()
                        }
                        Some(TimeKind::Iso { .. }) => reason,
                        None if looks_like_date(text) => reason,
                        None => "neither a number of seconds nor an ISO 8601 timestamp".to_string(),
                    };
                    return Err(self.invalid(file, line, text, reason));
                }
            };
            let ulp_s = 10f64.powi(-i32::try_from(ts.fraction_digits).unwrap_or(300));
            match self.kind {
                None => {
                    self.kind = Some(TimeKind::Iso { first: ts });
                    self.start_s = ts.as_f64_s();
                    (0.0, ts.as_f64_s(), ulp_s)
                }
                Some(TimeKind::Iso { first }) => (ts.seconds_since(&first), ts.as_f64_s(), ulp_s),
                Some(TimeKind::Seconds { .. }) => {
                    return Err(self.invalid(
                        file,
                        line,
                        text,
                        "an ISO timestamp, but the rows above hold seconds".to_string(),
                    ))
                }
            }
        };
        if let Some((previous_line, previous_s, previous_text)) = &self.previous {
            let previous_rel = self.rel_s.last().copied().unwrap_or(f64::NEG_INFINITY);
            // Seconds compare exactly as printed (their differences to the
            // first time may round or overflow); ISO times only relatively.
            let not_after = match self.kind {
                Some(TimeKind::Seconds { .. }) => abs_s <= *previous_s,
                _ => rel_s <= previous_rel,
            };
            if not_after {
                return Err(DataError::TimeNotIncreasing {
                    file: file.to_string(),
                    line,
                    previous_line: *previous_line,
                    previous_s: *previous_s,
                    time_s: abs_s,
                    previous_text: previous_text.clone(),
                    text: text.to_string(),
                });
            }
        }
        self.rel_s.push(rel_s);
        self.finest_ulp_s = self.finest_ulp_s.min(ulp_s);
        match &mut self.previous {
            Some((l, s, t)) => {
                *l = line;
                *s = abs_s;
                t.clear();
                t.push_str(text);
            }
            None => self.previous = Some((line, abs_s, text.to_string())),
        }
        Ok(())
    }

    /// `Err((i, median))` names the first row `i` whose step from row `i-1`
    /// is off the median step by more than the tolerance (module docs).
    fn check_uniform(&self, rel_tolerance: f64) -> Result<(), (usize, f64)> {
        let diffs: Vec<f64> = self.rel_s.windows(2).map(|w| w[1] - w[0]).collect();
        let median_s = median(&diffs);
        let last_rel = self.rel_s.last().copied().unwrap_or(0.0);
        let magnitude = match self.kind {
            Some(TimeKind::Seconds { first_s }) => first_s.abs() + last_rel.abs(),
            _ => last_rel.abs(),
        };
        let tol_s = rel_tolerance * median_s
            + self.finest_ulp_s.min(0.25 * median_s)
            + 8.0 * f64::EPSILON * magnitude;
        // A NaN deviation (times near the f64 limits) must count as off.
        let off = |d: &f64| {
            let dev = (d - median_s).abs();
            dev.is_nan() || dev > tol_s
        };
        match diffs.iter().position(off) {
            Some(k) => Err((k + 1, median_s)),
            None => Ok(()),
        }
    }
}

fn looks_like_date(text: &str) -> bool {
    let b = text.as_bytes();
    b.len() >= 5 && b[..4].iter().all(u8::is_ascii_digit) && b[4] == b'-'
}

/// Median of a non-empty slice (mean of the two middle values for even length).
fn median(x: &[f64]) -> f64 {
    let mut v = x.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

type Resampled = (Vec<Vec<f64>>, Vec<usize>);

/// Linear interpolation of `columns` (sampled at strictly increasing
/// `rel_s`, `rel_s[0] == 0`) onto `k * step_s`, `k = 0..=floor(span/step)`.
/// Each new sample keeps the file line of the original sample at or before it.
fn resample_linear(
    rel_s: &[f64],
    columns: &[Vec<f64>],
    lines: &[usize],
    step_s: f64,
) -> Result<Resampled, DataError> {
    let n = rel_s.len();
    let span_s = rel_s[n - 1];
    // The small allowance keeps the last grid point when span/step is a whole
    // number that rounding pushed just below it.
    let steps = (span_s / step_s + 1e-9).floor();
    let requested = steps + 1.0;
    if requested.is_nan() || requested > MAX_RESAMPLED_SAMPLES as f64 {
        return Err(DataError::TooManySamples {
            what: "resampling onto a uniform grid",
            requested,
            limit: MAX_RESAMPLED_SAMPLES,
        });
    }
    let count = requested as usize;
    let mut out: Vec<Vec<f64>> = vec![Vec::with_capacity(count); columns.len()];
    let mut out_lines = Vec::with_capacity(count);
    let mut j = 0;
    for k in 0..count {
        let t = k as f64 * step_s;
        while j + 2 < n && rel_s[j + 1] <= t {
            j += 1;
        }
        let (t0, t1) = (rel_s[j], rel_s[j + 1]);
        let w = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        for (o, c) in out.iter_mut().zip(columns) {
            o.push(c[j] + w * (c[j + 1] - c[j]));
        }
        out_lines.push(if t >= t1 { lines[j + 1] } else { lines[j] });
    }
    Ok((out, out_lines))
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `data` as CSV: a time column (`time_column`, default
/// [`DEFAULT_TIME_COLUMN`]) holding `start + k * ts`, then every channel, all
/// with shortest round-trip formatting, so that [`read_csv`] gives back the
/// same values.
///
/// The file is written to a temporary file in the same folder and renamed
/// over `path`, so that a reader never sees half a file and a failed write
/// leaves an existing file untouched.
///
/// Errors: [`DataError::Write`], [`DataError::TimeColumnClash`],
/// [`DataError::EmptyColumnName`] for an empty time column name, and the invariant
/// errors of [`Dataset::validate`].
pub fn write_csv(path: &Path, data: &Dataset, time_column: Option<&str>) -> Result<(), DataError> {
    let file = path.display().to_string();
    data.validate()?;
    let time_name = time_column.unwrap_or(DEFAULT_TIME_COLUMN);
    if time_name.trim().is_empty() {
        return Err(DataError::EmptyColumnName {
            file,
            line: 1,
            column: 1,
        });
    }
    if data.names.iter().any(|n| n == time_name) {
        return Err(DataError::TimeColumnClash {
            file,
            name: time_name.to_string(),
        });
    }
    let write_error = |source| DataError::Write {
        file: file.clone(),
        source,
    };
    let file_name = path.file_name().ok_or_else(|| {
        write_error(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "the path does not name a file",
        ))
    })?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = dir.join(format!(
        ".{}.{}-{}.tmp",
        file_name.to_string_lossy(),
        std::process::id(),
        TEMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = write_rows(&tmp, data, time_name).and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(write_error(e));
    }
    Ok(())
}

fn write_rows(tmp: &Path, data: &Dataset, time_name: &str) -> std::io::Result<()> {
    let f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(tmp)?;
    let mut w = std::io::BufWriter::new(f);
    let mut line = String::new();
    line.push_str(&quote(time_name, ',', true));
    for name in &data.names {
        line.push(',');
        line.push_str(&quote(name, ',', false));
    }
    line.push('\n');
    w.write_all(line.as_bytes())?;
    for k in 0..data.len() {
        line.clear();
        // `{}` prints the shortest text that parses back to the same f64.
        let _ = write!(
            line,
            "{}",
            data.start_time_s + k as f64 * data.sample_time_s
        );
        for col in &data.columns {
            let _ = write!(line, ",{}", col[k]);
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    let f = w.into_inner().map_err(|e| e.into_error())?;
    f.sync_all()
}

#[cfg(test)]
mod tests;
