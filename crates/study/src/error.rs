//! The error type of this crate.

use canalid_data::DataError;

/// Everything that stops a study: a study file that cannot be read or is wrong, a data file
/// that does not fit it, or a report that cannot be written.
///
/// Messages name the study file, its line and the key at fault (never a command-line flag),
/// and say what to change. A step that fails during the run is not an error: it is written
/// into the report ([`crate::StudyReport::failures`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// The study file could not be read.
    #[error("cannot read the study `{file}`: {source}; check the path (see crates/cli/STUDY.md for the format)")]
    Read {
        /// The study file.
        file: String,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The study file is not TOML.
    #[error("{file}{}: not valid TOML: {message}", line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Toml {
        /// The study file.
        file: String,
        /// Line of the syntax error, when known.
        line: Option<usize>,
        /// What the TOML reader says.
        message: String,
    },
    /// A key of the study is unknown, missing, of the wrong type or out of range.
    #[error("{file} line {line}: {at}: {message}")]
    Invalid {
        /// The study file.
        file: String,
        /// Line of the key (or of its table).
        line: usize,
        /// The table and key, e.g. ``[identify] key `split` ``.
        at: String,
        /// What is wrong and what to give instead.
        message: String,
    },
    /// The data file of an experiment does not exist.
    #[error(
        "{file} line {line}: [[experiment]] `{experiment}`, key `data`: the data file `{path}` \
         does not exist (paths are relative to the study file's folder)"
    )]
    MissingDataFile {
        /// The study file.
        file: String,
        /// Line of the key `data`.
        line: usize,
        /// The experiment.
        experiment: String,
        /// The data file, resolved against the study's folder.
        path: String,
    },
    /// The two-stage projection on an experiment's `reference` failed (a constant
    /// reference, too short a record).
    #[error("{file} line {line}: [[experiment]] `{experiment}`, key `reference`: {source}")]
    Reference {
        /// The study file.
        file: String,
        /// Line of the key `reference`.
        line: usize,
        /// The experiment.
        experiment: String,
        /// Why.
        source: Box<canalid_ident::IdentError>,
    },
    /// The data file of an experiment does not fit the study (a column that is not there,
    /// a bad time stamp, a constant input, ...).
    #[error(
        "{file} line {line}: [[experiment]] `{experiment}`, key `{key}`: {source}{}",
        estimation.as_ref().map(|(data, n)| format!(" (file {data}, estimation part: samples 1..{n})")).unwrap_or_default()
    )]
    Data {
        /// The study file.
        file: String,
        /// Line of the key.
        line: usize,
        /// The experiment.
        experiment: String,
        /// The key that names what is wrong (`data`, `input`, `output`, `time`).
        key: &'static str,
        /// For a check on the estimation part: the data file and the part's length.
        estimation: Option<(String, usize)>,
        /// What the data reader found.
        source: Box<DataError>,
    },
    /// The split of `[identify]` does not fit the record of an experiment.
    #[error(
        "{file}: [identify] key `split` = {split}: on {data} ({samples} samples, experiment \
         `{experiment}`): {source}"
    )]
    Split {
        /// The study file.
        file: String,
        /// The split, as `[identify]` gives it.
        split: String,
        /// The data file.
        data: String,
        /// Samples of its record.
        samples: usize,
        /// The experiment.
        experiment: String,
        /// Why the split does not fit.
        source: Box<DataError>,
    },
    /// A file of the report could not be written.
    #[error("cannot write `{path}`: {source}; check that the folder is writable")]
    Write {
        /// The file.
        path: String,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A result could not be serialised to JSON.
    #[error("cannot serialise {what} to JSON: {message}")]
    Serialize {
        /// Which result.
        what: String,
        /// Why.
        message: String,
    },
}

impl StudyError {
    /// Whether the error is the user's input (the study file or its data files), as opposed
    /// to the report that could not be written.
    pub fn is_input_error(&self) -> bool {
        !matches!(
            self,
            StudyError::Write { .. } | StudyError::Serialize { .. }
        )
    }
}
