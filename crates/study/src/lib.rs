//! # canalid-study — the whole canalid job as an API
//!
//! A *study* describes the path of identification for control for one canal pool in a TOML
//! file: its experiments and their data files, the operating points, the model structures to
//! try and the controller specification. This crate reads it, runs it and renders its report:
//!
//! 1. [`Study::from_toml`] reads and checks the study file ([`spec`]): every key and type,
//!    with errors that name the file, the line and the key ([`StudyError`]).
//! 2. [`Study::run`] reads and checks every data file (columns, split, excitation), then, in
//!    memory and without writing anything ([`run`](mod@run)):
//!    - per experiment: the data are prepared ([`canalid_data::prepare()`]), structures,
//!      orders and delays are searched ([`canalid_ident::search_ranked`]), the chosen model
//!      is read in continuous time (gain, time constants, delay, closest SOPDT) and its model
//!      set `U_p` is computed (paper 000, eq. 2: [`canalid_ident::uncertainty`]);
//!    - across the experiments: the model set of paper 000's eq. (20), the ranges of K, T1,
//!      T2 and the delay ([`canalid_ident::modelset::build`]);
//!    - a PI tuned on the first experiment's closest SOPDT by the phase-margin condition
//!      swept over the crossover (paper 001, sec. 5: [`canalid_design::tune::tune_pi`]),
//!      optionally a robust PI over the model set, and each PI evaluated on every member of
//!      the set and on every operating point ([`canalid_design::robust`]).
//!
//!    An [`Observe`]r hears of each step ([`Event`]). A step that fails is recorded in the
//!    report with its reason, never as numbers ([`Outcome`], [`StudyReport::failures`]).
//! 3. [`StudyReport`] holds every number (its JSON is `report.json`), the figures as SVG and
//!    the model files in memory; [`html::render`] renders the page, and
//!    [`StudyReport::write`] writes `report.json`, `report.html`, `figures/` and `models/`
//!    into a folder, each file atomically.
//!
//! The format of the study file and the keys of `report.json` are documented in
//! `crates/cli/STUDY.md` of the canalid sources; the `canalid run STUDY.toml` command is this
//! crate behind a command line.
//!
//! ## Example
//!
//! The 7-hour PRBS experiment of paper 000 on its eq. (17) (ARMAX(2,2,2,6) at 60 s),
//! identified with a small search, and the report written:
//!
//! ```
//! use canalid_study::{Event, RunOptions, Study};
//!
//! let dir = tempfile::tempdir()?;
//! // The experiment: gate opening (cm) and level, in deviation variables.
//! let exp = canalid_ident::synthetic::bocal_experiment(1)?;
//! let data = canalid_data::Dataset::new(
//!     60.0,
//!     vec!["gate_cm".into(), "level".into()],
//!     vec![exp.u, exp.y],
//! )?;
//! canalid_data::write_csv(&dir.path().join("bocal.csv"), &data, Some("time_s"))?;
//! std::fs::write(
//!     dir.path().join("study.toml"),
//!     r#"
//! name = "Bocal pool"
//! [[experiment]]
//! name = "nominal"
//! data = "bocal.csv"
//! input = "gate_cm"
//! output = "level"
//! time = "time_s"
//! [identify]
//! structures = ["armax"]
//! na = 2
//! nb = 2
//! nc = 2
//! nk = "5..7"
//! split = 300
//! detrend = "none"
//! "#,
//! )?;
//!
//! let study = Study::from_toml(dir.path().join("study.toml"))?;
//! let out = dir.path().join("report");
//! let mut steps = Vec::new();
//! let report = study.run(
//!     &RunOptions { out_dir: out.clone() },
//!     &mut |e: &Event| steps.push(e.to_string()),
//! )?;
//! assert!(steps[0].ends_with("1 experiment(s) read and checked"));
//! // Only the identification was asked for: no controller, and no failure.
//! assert!(report.controller.reason().is_some());
//! assert!(report.failures.is_empty(), "{:?}", report.failures);
//! let model = report.experiments[0].model.as_ref().unwrap();
//! assert_eq!(model.orders.nk, 6);
//! let k = model.continuous.as_ref().unwrap().gain;
//! assert!((k - 0.0401).abs() < 0.005, "{k}");
//!
//! report.write(&out)?;
//! assert!(out.join("report.html").is_file());
//! assert!(out.join("figures/compare-nominal.svg").is_file());
//! assert!(out.join("models/nominal.json").is_file());
//! let json: serde_json::Value =
//!     serde_json::from_str(&std::fs::read_to_string(out.join("report.json"))?)?;
//! assert_eq!(json["schema_version"], 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod canal_loop;
pub mod closed_loop_step;
pub mod controller_file;
pub mod demo;
pub mod error;
pub mod figures;
pub mod html;
pub mod observe;
pub mod plant;
pub mod report;
pub mod run;
pub mod spec;
pub mod verdict;

pub use error::StudyError;
pub use observe::{Event, Observe, Quiet};
pub use report::{Outcome, StudyReport, SCHEMA_VERSION};
pub use run::RunOptions;
pub use spec::{ControllerSpec, ExperimentSpec, IdentifySpec, Study, UncertaintySpec};
