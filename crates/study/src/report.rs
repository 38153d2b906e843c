//! The study report: every number of `report.json`, the figures and model files in
//! memory, and [`StudyReport::write`] that puts them into a folder.
//!
//! The keys of `report.json` (schema version [`SCHEMA_VERSION`]) are listed in
//! `crates/cli/STUDY.md` of the canalid sources. Each step is an [`Outcome`]: its numbers,
//! or why there are none.

use crate::spec::{ControllerSpec, IdentifySpec, UncertaintySpec};
use crate::StudyError;
use canalid_design::reports::MarginsSummary;
use canalid_design::robust::{Member, Worst};
use canalid_design::tune::SweepPoint;
use canalid_ident::modelset::Ranges;
use canalid_ident::search::Candidate;
use canalid_ident::uncertainty::UncertaintyReport;
use canalid_ident::ModelReport;
use serde::Serialize;
use std::path::Path;

/// Version of the `report.json` schema.
pub const SCHEMA_VERSION: u32 = 1;

/// The outcome of a step: `{"status": "ok", ...}`, `{"status": "failed", "reason"}` or
/// `{"status": "skipped", "reason"}`.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "status", rename_all = "lowercase")]
pub enum Outcome<T> {
    /// The step gave its result.
    Ok(T),
    /// The step ran and gave no result.
    Failed {
        /// Why.
        reason: String,
    },
    /// The step did not run (not asked for, or a step it needs failed).
    Skipped {
        /// Why.
        reason: String,
    },
}

impl<T> Outcome<T> {
    /// The result, if the step gave one.
    pub fn ok(&self) -> Option<&T> {
        match self {
            Outcome::Ok(v) => Some(v),
            _ => None,
        }
    }

    /// Why there is no result.
    pub fn reason(&self) -> Option<&str> {
        match self {
            Outcome::Ok(_) => None,
            Outcome::Failed { reason } | Outcome::Skipped { reason } => Some(reason),
        }
    }
}

/// A result without numbers of its own (`{"status": "ok"}`).
#[derive(Clone, Debug, Serialize)]
pub struct Done {}

/// The whole report: what `report.json` holds, and the figures and model files kept in
/// memory until [`StudyReport::write`].
#[derive(Debug, Serialize)]
pub struct StudyReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The version of canalid that wrote it.
    pub canalid_version: &'static str,
    /// The study.
    pub study: StudyInfo,
    /// One per `[[experiment]]`, in the study's order.
    pub experiments: Vec<ExperimentResult>,
    /// The unit steps of every experiment's model overlaid, when at least one has a model.
    pub steps_figure: Option<String>,
    /// The model set over the experiments (eq. 20).
    pub model_set: Outcome<ModelSetResult>,
    /// The controller (`skipped` without `[controller]`).
    pub controller: Outcome<ControllerResult>,
    /// The closed-loop step on a virtual canal (`[closed_loop]`).
    pub closed_loop: Outcome<crate::closed_loop_step::ClosedLoopResult>,
    /// The steps that failed, in words.
    pub failures: Vec<String>,
    /// What to know before trusting a number (non-converged estimates, failed residual
    /// tests, unstable members, ...).
    pub warnings: Vec<String>,
    /// The files written, relative to the report folder.
    pub files: Files,
    /// The subcommands that redo each step.
    pub commands: Vec<CommandLine>,
    /// The figures and model files of [`StudyReport::files`], in memory.
    #[serde(skip)]
    pub artifacts: Vec<Artifact>,
}

/// The study as read.
#[derive(Debug, Serialize)]
pub struct StudyInfo {
    /// `name`.
    pub name: String,
    /// `description`.
    pub description: Option<String>,
    /// The study file.
    pub file: String,
    /// The report folder.
    pub out_dir: String,
    /// `[identify]` with its defaults.
    pub identify: IdentifySpec,
    /// `[uncertainty]` with its defaults.
    pub uncertainty: UncertaintySpec,
    /// `[controller]` with its defaults, when given.
    pub controller: Option<ControllerSpec>,
}

/// Min, max and mean of a channel.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Stats {
    /// Least value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Stats {
    /// Of the samples `x`.
    pub fn of(x: &[f64]) -> Stats {
        let (mut min, mut max, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for v in x {
            min = min.min(*v);
            max = max.max(*v);
            sum += v;
        }
        Stats {
            min,
            max,
            mean: sum / x.len().max(1) as f64,
        }
    }
}

/// What the data file of an experiment holds and how it was prepared.
#[derive(Debug, Serialize)]
pub struct DataSummary {
    /// Samples.
    pub samples: usize,
    /// Sample time, s.
    pub sample_time_s: f64,
    /// `(samples - 1) Ts`, s.
    pub duration_s: f64,
    /// Samples of the estimation part.
    pub n_estimation: usize,
    /// Samples of the validation part.
    pub n_validation: usize,
    /// `mean`, `linear` or `none`.
    pub detrend: String,
    /// The input as measured.
    pub input: Stats,
    /// The output as measured.
    pub output: Stats,
    /// Mean of what the detrending removed from the input.
    pub input_offset: f64,
    /// Mean of what the detrending removed from the output.
    pub output_offset: f64,
}

/// The search of one experiment.
#[derive(Debug, Serialize)]
pub struct SearchResult {
    /// The ranking criterion, as `identify --search` names it.
    pub ranked_by: String,
    /// Candidates in the grid.
    pub n_candidates: usize,
    /// Of which could not be estimated (each with its `error`).
    pub n_failed: usize,
    /// The ranked table of `identify --search --json` (`candidates`).
    pub candidates: Vec<Candidate>,
}

/// Figures of one experiment, relative to the report folder.
#[derive(Debug, Default, Serialize)]
pub struct ExperimentFigures {
    /// Measured and simulated output on the validation data.
    pub compare: Option<String>,
    /// Residual correlations of the chosen model.
    pub residuals: Option<String>,
    /// Unit step with its confidence band.
    pub step_band: Option<String>,
    /// The raw data: input and output as read, with the split.
    pub data: Option<String>,
    /// Bode diagram with the band of the parameter ellipsoid.
    pub bode_band: Option<String>,
}

/// One experiment, from its data to its model set `U_p`.
#[derive(Debug, Serialize)]
pub struct ExperimentResult {
    /// `name`.
    pub name: String,
    /// `operating_point`.
    pub operating_point: Option<String>,
    /// `flow_m3s`.
    pub flow_m3s: Option<f64>,
    /// `data` as written in the study.
    pub data: String,
    /// The data file as read (resolved against the study's folder).
    pub data_path: String,
    /// Input column.
    pub input: String,
    /// Output column.
    pub output: String,
    /// The data.
    pub summary: DataSummary,
    /// The search.
    pub search: Outcome<SearchResult>,
    /// The chosen model in the `identify --search --continuous --json` schema (its `best`),
    /// `null` when the search failed.
    pub model: Option<ModelReport>,
    /// Its continuous reading (the numbers are `model.continuous`).
    pub continuous: Outcome<Done>,
    /// Its model set `U_p` (eq. 2), as `canalid uncertainty --json` writes it.
    pub uncertainty: Outcome<UncertaintyReport>,
    /// Its figures.
    pub figures: ExperimentFigures,
    /// The model file, relative to the report folder.
    pub model_file: Option<String>,
    /// With measured disturbances (`inputs` of more than one column): the joint model that
    /// removed their effect from the output before `model` was identified.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbances: Option<DisturbanceModel>,
}

/// The joint model of an experiment with measured disturbances: every input of `inputs`
/// (the manipulated one first) by the MISO search of `canalid identify --input a,b
/// --search` over the study's structures and orders (the delays of the disturbances from 0
/// to the largest `nk`). The simulated responses of the disturbances are subtracted from
/// the output; the study's search, model set and controller then work on the manipulated
/// input's channel.
#[derive(Debug, Serialize)]
pub struct DisturbanceModel {
    /// The inputs of the joint model, the manipulated one first.
    pub inputs: Vec<String>,
    /// Structure and orders of the joint model, e.g. `ARMAX na=2 nb=[2, 1] nc=1 nk=[6, 1]`.
    pub label: String,
    /// Delay of each input, samples.
    pub nk: Vec<usize>,
    /// Static gain of each input's channel, output units per input unit.
    pub static_gains: Vec<f64>,
    /// Validation FIT % of the joint model (`null` without a validation part).
    pub fit_validation: Option<f64>,
    /// Candidates of the MISO search.
    pub n_candidates: usize,
    /// The joint model (the `identify --input a,b --json` schema), relative to the report
    /// folder.
    pub model_file: Option<String>,
}

/// One operating point of the model set.
#[derive(Debug, Serialize)]
pub struct SetMember {
    /// The experiment.
    pub experiment: String,
    /// Its `operating_point`.
    pub operating_point: Option<String>,
    /// Its `flow_m3s`.
    pub flow_m3s: Option<f64>,
    /// Static gain.
    pub gain: f64,
    /// Its standard deviation.
    pub gain_std: Option<f64>,
    /// Slowest pole time constant, s.
    pub t1_s: f64,
    /// Its standard deviation.
    pub t1_std_s: Option<f64>,
    /// Second pole time constant, s.
    pub t2_s: Option<f64>,
    /// Its standard deviation.
    pub t2_std_s: Option<f64>,
    /// Continuous delay `(nk - 1) Ts`, s.
    pub delay_s: f64,
}

/// The model set of eq. (20): ranges of K, T1, T2 and the delay over the experiments.
#[derive(Debug, Serialize)]
pub struct ModelSetResult {
    /// Confidence of the intervals that widen the ranges.
    pub confidence: f64,
    /// How the ranges are built.
    pub definition: String,
    /// The operating points.
    pub members: Vec<SetMember>,
    /// `[low, high]` of `gain`, `t1_s`, `t2_s` (null for first-order models), `delay_s`,
    /// as `canalid modelset --json` writes them.
    pub ranges: Ranges,
    /// The set in the `canalid modelset --json` schema, relative to the report folder.
    pub file: String,
}

/// The nominal plant of the tuning: the first experiment's identified model itself.
#[derive(Debug, Serialize)]
pub struct NominalPlant {
    /// The experiment it comes from (the first).
    pub experiment: String,
    /// The identified model, e.g. `ARMAX na=2 nb=2 nc=2 nk=6`.
    pub model: String,
    /// What the plant is: the exact zero-order-hold continuous equivalent of the identified
    /// model, zeros and delay kept (as `tune pi --model`).
    pub kind: String,
    /// Its static gain.
    pub gain: f64,
    /// Its delay, s.
    pub delay_s: f64,
    /// The plant as `tune pi --plant` takes it.
    pub expression: String,
    /// The closest SOPDT of the model, a reading only (never the design plant).
    pub closest_sopdt: Option<SopdtReading>,
    /// `[T1, T2]` of the closest SOPDT, s (`closest_sopdt.time_constants_s`; the key of
    /// reports written when the SOPDT was the design plant, kept for their readers).
    pub time_constants_s: Option<[f64; 2]>,
    /// RMS step error of the closest SOPDT against the model, fraction of the gain
    /// (`closest_sopdt.fit_error`, kept as `time_constants_s`).
    pub fit_error: Option<f64>,
}

/// The closest SOPDT `K e^(-tau s)/((T1 s + 1)(T2 s + 1))` of a model, as a reading.
#[derive(Debug, Serialize)]
pub struct SopdtReading {
    /// K.
    pub gain: f64,
    /// `[T1, T2]`, s.
    pub time_constants_s: [f64; 2],
    /// tau, s.
    pub delay_s: f64,
    /// RMS step error against the exact continuous model, fraction of the gain.
    pub fit_error: f64,
    /// A time constant at the fit's bound or below Ts/10.
    pub degenerate: bool,
    /// Why, when degenerate.
    pub why_degenerate: Option<String>,
}

/// The set on which the controllers are checked and the robust PI tuned.
#[derive(Debug, Serialize)]
pub struct CheckSet {
    /// `identified` (the identified models and samples of their ellipsoids) or `box` (the
    /// centre and corners of eq. (20)'s ranges, `modelset_box = true`).
    pub kind: String,
    /// How its members are made.
    pub definition: String,
    /// Models in the set, evaluated or not.
    pub n_models: usize,
    /// Members evaluated.
    pub n_evaluated: usize,
    /// The models left out (no continuous equivalent, or unstable), `NAME (status): reason`.
    pub excluded: Vec<String>,
    /// Points without ellipsoid samples, and why.
    pub warnings: Vec<String>,
}

/// The PI tuned on the nominal plant (`canalid tune pi`).
#[derive(Debug, Serialize)]
pub struct PiResult {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, 1/s.
    pub ki: f64,
    /// Crossover of the design, rad/s.
    pub wc: f64,
    /// `(kp s + ki)/s` as the subcommands take it.
    pub controller: String,
    /// Settling time on the nominal plant, s.
    pub settling_time_s: Option<f64>,
    /// Peak of the unit step.
    pub peak: f64,
    /// Overshoot, %.
    pub overshoot_percent: f64,
    /// Peak of the control signal.
    pub control_peak: Option<f64>,
    /// Step-halving error estimate of the response.
    pub error_estimate: f64,
    /// The margins of the loop on the nominal plant (the same object as `tune pi --json`'s
    /// `margins`; `None` when they cannot be computed).
    pub margins: Option<MarginsSummary>,
    /// Every crossover of the grid.
    pub sweep: Vec<SweepPoint>,
}

/// The robust PI over the model set (`canalid tune pi --robust --modelset`).
#[derive(Debug, Serialize)]
pub struct RobustPiResult {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, 1/s.
    pub ki: f64,
    /// Crossover of the condition on the nominal plant, rad/s.
    pub wc: f64,
    /// The phase margin it was designed for on the nominal plant, degrees.
    pub design_pm_deg: f64,
    /// Worst settling time over the members, s.
    pub worst_settling_time_s: f64,
    /// Worst peak over the members.
    pub peak: Option<f64>,
    /// `(kp s + ki)/s`.
    pub controller: String,
    /// The gain margin required of every member.
    pub gain_margin: Option<f64>,
    /// Candidates tried.
    pub n_candidates: usize,
    /// Of which feasible.
    pub n_feasible: usize,
    /// Every candidate, as `tune pi --robust --json` lists them.
    pub candidates: Vec<canalid_design::robust::Candidate>,
}

/// One member in an evaluation, as `canalid robust --json` writes it.
#[derive(Clone, Debug, Serialize)]
pub struct EvaluatedMember {
    /// The member's numbers.
    #[serde(flatten)]
    pub member: Member,
    /// `rhp_poles == 0`.
    pub stable: bool,
}

/// A controller evaluated over a set.
#[derive(Debug, Serialize)]
pub struct EvalResult {
    /// Every member.
    pub members: Vec<EvaluatedMember>,
    /// The worst case.
    pub worst: Worst,
    /// Members whose loop is unstable.
    pub n_unstable: usize,
}

/// One controller on one set (`canalid robust`).
#[derive(Debug, Serialize)]
pub struct Evaluation {
    /// `nominal PI` or `robust PI`.
    pub controller_name: String,
    /// The controller.
    pub controller: String,
    /// Its proportional gain.
    pub kp: f64,
    /// Its integral gain, 1/s.
    pub ki: f64,
    /// `model set` (the identified models and their ellipsoid samples, or with
    /// `modelset_box` the box of the ranges) or `operating points` (the exact continuous
    /// model of each experiment).
    pub set: String,
    /// Horizon of each simulation, s (step `t_end_s/2000` and its half).
    pub t_end_s: f64,
    /// Settling band.
    pub band: f64,
    /// The member names.
    pub names: Vec<String>,
    /// The member plants.
    pub plants: Vec<String>,
    /// The evaluation.
    pub result: Outcome<EvalResult>,
}

/// The controller step.
#[derive(Debug, Serialize)]
pub struct ControllerResult {
    /// Phase margin asked for, degrees.
    pub phase_margin_deg: f64,
    /// Settling band.
    pub band: f64,
    /// Crossover range, rad/s.
    pub wc: [f64; 2],
    /// Its step.
    pub wc_step: f64,
    /// The plant of the tuning.
    pub nominal_plant: NominalPlant,
    /// The PI on the nominal plant.
    pub nominal_pi: Outcome<PiResult>,
    /// The robust PI (`skipped` unless `robust = true`).
    pub robust_pi: Outcome<RobustPiResult>,
    /// The key in this object of the recommended PI (`nominal_pi` or `robust_pi`), `null`
    /// when none meets the specification on every identified model and set member.
    pub recommended: Option<String>,
    /// Why: each PI judged against the specification ([`crate::verdict`]).
    pub verdict: crate::verdict::Verdict,
    /// The set on which the PIs are checked (and the robust PI tuned).
    pub check_set: CheckSet,
    /// Each controller on the model set and on the operating points.
    pub evaluations: Vec<Evaluation>,
    /// Figures, relative to the report folder.
    pub figures: Vec<String>,
}

/// The files of the report, relative to its folder.
#[derive(Debug, Default, Serialize)]
pub struct Files {
    /// `report.html`.
    pub report_html: String,
    /// `report.json`.
    pub report_json: String,
    /// The figures (SVG).
    pub figures: Vec<String>,
    /// The chosen models (`identify --json` schema) and the model set.
    pub models: Vec<String>,
}

/// A command line that redoes one step.
#[derive(Debug, Serialize)]
pub struct CommandLine {
    /// The step.
    pub step: String,
    /// The command.
    pub command: String,
}

/// A file of the report other than `report.json` and `report.html`, kept in memory.
#[derive(Clone, Debug)]
pub struct Artifact {
    /// Its path relative to the report folder, `/`-separated (`figures/compare-a.svg`).
    pub path: String,
    /// Its content.
    pub content: ArtifactContent,
}

/// What an [`Artifact`] holds.
#[derive(Clone, Debug)]
pub enum ArtifactContent {
    /// An SVG figure.
    Svg(String),
    /// A JSON document (a model in the `identify --json` schema, the model set).
    Json(String),
}

impl ArtifactContent {
    /// The text of the file.
    pub fn text(&self) -> &str {
        match self {
            ArtifactContent::Svg(s) | ArtifactContent::Json(s) => s,
        }
    }
}

impl StudyReport {
    /// The SVG text of the figure at `path` (relative to the report folder), if the run
    /// drew it.
    pub fn figure_svg(&self, path: &str) -> Option<&str> {
        self.artifacts.iter().find_map(|a| match &a.content {
            ArtifactContent::Svg(s) if a.path == path => Some(s.as_str()),
            _ => None,
        })
    }

    /// `report.json`: every number of the report, pretty-printed, with a final newline.
    ///
    /// Errors: [`StudyError::Serialize`] (not expected: the report holds plain data).
    pub fn to_json(&self) -> Result<String, StudyError> {
        serde_json::to_string_pretty(self)
            .map(|t| format!("{t}\n"))
            .map_err(|e| StudyError::Serialize {
                what: "the report".into(),
                message: e.to_string(),
            })
    }

    /// The HTML page of the report ([`crate::html::render`]).
    pub fn to_html(&self) -> String {
        crate::html::render(self)
    }

    /// Writes the report into the folder `dir` (created if missing): `report.json`,
    /// `report.html`, `figures/*.svg` and `models/*.json`, through
    /// [`canalid_report::folder::write_folder`]: every file atomically (a temporary file in
    /// the same folder, then a rename), the old `report.json` and `report.html` removed first
    /// and the new ones written last (a killed run leaves no old report beside new models),
    /// the figures and models of a previous run that this one does not write (an experiment
    /// no longer in the study) removed, and a manifest of what was written, so that the next
    /// run into `dir` can tell its own files from a user's
    /// ([`canalid_report::folder::check_folder`], which the caller runs first).
    ///
    /// Errors: [`StudyError::Write`] for a folder or a file that cannot be created;
    /// [`StudyError::Serialize`].
    pub fn write(&self, dir: impl AsRef<Path>) -> Result<(), StudyError> {
        self.write_owning(dir, &[])
    }

    /// [`StudyReport::write`], with `also_own`: files the caller wrote into `dir` itself
    /// (the demo's data and `study.toml`), recorded in the manifest with the report's.
    ///
    /// Errors: as [`StudyReport::write`].
    pub fn write_owning(&self, dir: impl AsRef<Path>, also_own: &[&str]) -> Result<(), StudyError> {
        let dir = dir.as_ref();
        let mut files: Vec<(String, Vec<u8>)> = self
            .artifacts
            .iter()
            .map(|a| (a.path.clone(), a.content.text().as_bytes().to_vec()))
            .collect();
        files.push((self.files.report_json.clone(), self.to_json()?.into_bytes()));
        files.push((self.files.report_html.clone(), self.to_html().into_bytes()));
        canalid_report::folder::write_folder(dir, &files, also_own, 2).map_err(|e| match e {
            canalid_report::folder::FolderError::Io { path, source } => StudyError::Write {
                path: path.display().to_string(),
                source,
            },
            other => StudyError::Write {
                path: dir.display().to_string(),
                source: std::io::Error::other(other.to_string()),
            },
        })
    }
}

/// The names a study report holds in its folder, for
/// [`canalid_report::folder::check_folder`] on an output written before manifests existed.
pub const REPORT_NAMES: [&str; 4] = ["report.json", "report.html", "figures", "models"];

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename
/// ([`canalid_report::folder::write_atomic`]; no temporary file is left on a failure).
///
/// Errors: [`StudyError::Write`].
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), StudyError> {
    canalid_report::folder::write_atomic(path, bytes, 0).map_err(|e| StudyError::Write {
        path: path.display().to_string(),
        source: match e {
            canalid_report::folder::FolderError::Io { source, .. } => source,
            other => std::io::Error::other(other.to_string()),
        },
    })
}
