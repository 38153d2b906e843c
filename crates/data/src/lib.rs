//! Experiment data for canalid.
//!
//! An identification of a canal pool starts from an experiment record: gate
//! openings, flows and water levels sampled at a fixed rate. This crate
//! reads such records from CSV files and validates them thoroughly (every
//! problem is reported with the file, line and column, and what to do about
//! it), prepares them (split, mean and trend removal, excitation check) and
//! generates the binary experiment signals used to excite a pool.
//!
//! - [`Dataset`]: uniformly sampled named channels.
//! - [`csvio`]: [`read_csv`] / [`write_csv`], options in [`CsvOptions`].
//! - [`prep`]: [`Split`], [`split_index`], [`remove_mean`],
//!   [`detrend_linear`], [`check_excitation`].
//! - [`prepare`](mod@prepare): [`prepare()`] a record for identification (channels, split,
//!   excitation, [`Detrend`] or a given operating point) into [`Prepared`] deviations.
//! - [`signal`]: random-hold PRBS ([`PrbsSpec`]), maximum-length
//!   shift-register PRBS ([`Prbs`]) and steps ([`StepSpec`]), and what an
//!   experiment excites: [`excitation_spectrum`], [`power_fraction_below`],
//!   [`mls_band_3db_rad_s`].
//! - [`rng`]: the deterministic random number generator behind them.
//! - [`timefmt`]: the ISO 8601 reader for time columns.
//!
//! All times are in seconds and names carry their unit (`sample_time_s`).
//!
//! ```
//! use canalid_data::{check_excitation, read_csv, write_csv, CsvOptions, Dataset, PrbsSpec};
//!
//! // Design a gate experiment: +-5 cm, switching on a 2-minute grid.
//! let spec = PrbsSpec {
//!     amplitude: 0.05,
//!     base_interval_s: 120.0,
//!     max_hold_s: 600.0,
//!     duration_s: 3600.0,
//!     sample_time_s: 60.0,
//!     seed: 7,
//! };
//! let gate_m = spec.generate()?;
//! let level_m: Vec<f64> = gate_m.iter().map(|g| 1.5 + 0.3 * g).collect();
//! let data = Dataset::new(60.0, vec!["gate_m".into(), "level_m".into()], vec![gate_m, level_m])?;
//!
//! // Round trip through a CSV file.
//! let dir = tempfile::tempdir()?;
//! let path = dir.path().join("experiment.csv");
//! write_csv(&path, &data, None)?;
//! let back = read_csv(&path, &CsvOptions::default())?;
//! assert_eq!(back.columns, data.columns);
//! assert_eq!(back.sample_time_s, 60.0);
//! check_excitation("gate_m", back.channel("gate_m")?)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod csvio;
mod dataset;
pub mod error;
pub mod fmt;
pub mod prep;
pub mod prepare;
pub mod rng;
pub mod signal;
pub mod timefmt;

pub use csvio::{parse_csv, read_csv, write_csv, CsvOptions, TimeSpec};
pub use dataset::{Dataset, MEMORY_SOURCE};
pub use error::DataError;
pub use prep::{check_excitation, detrend_linear, remove_mean, split_index, Split};
pub use prepare::{
    filled_spans, joint_output_line, joint_output_offset, prepare, prepare_with_validation,
    resample_warnings, samples_at_rest, Detrend, FilledSpan, PrepareOptions, Prepared,
};
pub use signal::{
    excitation_spectrum, mls_band_3db_rad_s, power_fraction_below, power_spectrum, prbs_holds,
    step_signal, switch_count, ExcitationSpectrum, Prbs, PrbsSpec, StepSpec,
};
