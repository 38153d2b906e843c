//! `canalid run STUDY.toml`: the whole path of one canal, from its experiments to a
//! controller checked on the model set, and the report (DESIGN.md, "The user's path").
//!
//! Each step calls the code of its subcommand, so that its numbers are those the subcommand
//! prints on the same files: `identify --search --continuous` per experiment (search, best
//! model, its continuous reading), `uncertainty` (eq. 2 of paper 000), `modelset` (the
//! ranges of eq. 20 over the experiments), `tune pi` on the nominal (first) experiment's
//! closest SOPDT, `tune pi --robust --modelset` when asked, and `robust` for the evaluation
//! of each controller over the set. The study format and the keys of `report.json` are in
//! `crates/cli/STUDY.md`.
//!
//! Everything the user gave is checked before the long work: the output folder, the study
//! file (keys, types, values) and every data file (columns, split, excitation). A step that
//! fails later (a search without any model, a model without a continuous equivalent, a
//! tuning without a feasible PI) is written into the report as failed, with its reason,
//! the steps that need it are marked as such, and the command exits with code 1 after
//! writing the report.

use crate::bad_input;
use crate::design_loop_cmd::margins_json;
use crate::identify_cmd::{
    attach_continuous, best_per_structure, csv_options, figures, grid, options, prepare_from,
    rank_by, IdentifyArgs,
};
use crate::output::{check_writable, emit_json, write_atomic};
use crate::study::{self, ControllerSpec, ExperimentSpec, Study};
use anyhow::{Context, Result};
use canalid_data::{read_csv, split_index, DataError, Dataset, Prepared, Split};
use canalid_design::closed_loop::closed_loop_step;
use canalid_design::margins::margins;
use canalid_design::robust::{
    box_members, evaluate, robust_tune_pi, sopdt, CandidateStatus, Member, RobustTuneOptions,
    SopdtBox, Worst,
};
use canalid_design::tune::{tune_pi, SweepPoint};
use canalid_ident::modelset::{self, OperatingPoint};
use canalid_ident::search::Candidate;
use canalid_ident::uncertainty::{uncertainty, UncertaintyReport};
use canalid_ident::{search_ranked, ModelReport, Record};
use canalid_lti::continuous::Tf;
use canalid_report::{line_plot, stacked_line_plots, LinePlot, Series};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Version of the `report.json` schema.
pub const SCHEMA_VERSION: u32 = 1;

/// Arguments of `canalid run`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "The study file (TOML) names the experiments and their data files, \
the search of `identify --search`, the confidence of the uncertainty and the model set, and the \
PI specification (phase margin, settling band, crossover range; robust over the model set with a \
gain margin). Its format, with a complete example, and the keys of report.json are in \
crates/cli/STUDY.md.\n\nWrites DIR/report.html (self-contained: figures inline), DIR/report.json \
(every number), DIR/figures/*.svg and DIR/models/*.json (each chosen model in the `identify \
--json` schema, and modelset.json as `canalid modelset --json` writes it), so that each step can \
be redone with its subcommand; the report lists those command lines.\n\nExample:\n  canalid run \
study.toml --out bocal-report"
)]
pub struct RunArgs {
    /// The study file (TOML; format in crates/cli/STUDY.md).
    #[arg(value_name = "STUDY.toml")]
    pub study: PathBuf,
    /// Folder of the report (created if missing); default `<STUDY>-report` in the current
    /// folder.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Also write report.json to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
}

// ---------------------------------------------------------------------------------------
// The report: report.json and the HTML are rendered from these structs.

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

/// The whole `report.json`.
#[derive(Debug, Serialize)]
pub struct RunReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The version of canalid that wrote it.
    pub canalid_version: &'static str,
    /// The study.
    pub study: StudyInfo,
    /// One per `[[experiment]]`, in the study's order.
    pub experiments: Vec<ExperimentResult>,
    /// The model set over the experiments (eq. 20).
    pub model_set: Outcome<ModelSetResult>,
    /// The controller (`skipped` without `[controller]`).
    pub controller: Outcome<ControllerResult>,
    /// The steps that failed, in words.
    pub failures: Vec<String>,
    /// What to know before trusting a number (non-converged estimates, failed residual
    /// tests, unstable members, ...).
    pub warnings: Vec<String>,
    /// The files written, relative to the report folder.
    pub files: Files,
    /// The subcommands that redo each step.
    pub commands: Vec<CommandLine>,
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
    pub identify: study::IdentifySpec,
    /// `[uncertainty]` with its defaults.
    pub uncertainty: study::UncertaintySpec,
    /// `[controller]` with its defaults, when given.
    pub controller: Option<study::ControllerSpec>,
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
    fn of(x: &[f64]) -> Stats {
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
    pub ranges: canalid_ident::modelset::Ranges,
    /// The set in the `canalid modelset --json` schema, relative to the report folder.
    pub file: String,
}

/// The nominal plant of the tuning.
#[derive(Debug, Serialize)]
pub struct NominalPlant {
    /// The experiment it comes from (the first).
    pub experiment: String,
    /// SOPDT gain.
    pub gain: f64,
    /// `[T1, T2]`, s.
    pub time_constants_s: [f64; 2],
    /// Delay, s.
    pub delay_s: f64,
    /// RMS step error of the SOPDT against the exact continuous model, fraction of the gain.
    pub fit_error: f64,
    /// The plant as `tune pi --plant` takes it.
    pub expression: String,
}

/// The margins of a loop, as `tune pi --json` writes them (`margins`).
#[derive(Clone, Debug, Serialize)]
pub struct LoopMargins {
    /// Gain margin (null: infinite).
    pub gain_margin: Option<f64>,
    /// Its phase crossover, rad/s.
    pub w_pc: Option<f64>,
    /// Phase margin, degrees.
    pub phase_margin_deg: Option<f64>,
    /// Its gain crossover, rad/s.
    pub w_gc: Option<f64>,
    /// Delay margin, s.
    pub delay_margin_s: Option<f64>,
    /// Sensitivity peak.
    pub ms: Option<f64>,
    /// Its frequency, rad/s.
    pub w_ms: Option<f64>,
}

impl LoopMargins {
    fn of(l: &Tf) -> Option<LoopMargins> {
        let m = margins(l).ok()?;
        let v = margins_json(&m);
        let f = |k: &str| v[k].as_f64();
        Some(LoopMargins {
            gain_margin: f("gain_margin"),
            w_pc: f("w_pc"),
            phase_margin_deg: f("phase_margin_deg"),
            w_gc: f("w_gc"),
            delay_margin_s: f("delay_margin_s"),
            ms: f("ms"),
            w_ms: f("w_ms"),
        })
    }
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
    /// Margins of the nominal loop.
    pub margins: Option<LoopMargins>,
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
    /// `model set` (the box of the ranges: centre and corners) or `operating points` (the
    /// exact continuous model of each experiment).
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

// ---------------------------------------------------------------------------------------
// Checks before the work.

/// One experiment read and prepared.
struct Loaded {
    spec: ExperimentSpec,
    args: IdentifyArgs,
    ds: Dataset,
    prepared: Prepared,
}

/// Checks that `dir` is, or can become, a writable folder, without creating anything.
fn check_out_dir(dir: &Path) -> Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(bad_input(format!(
                "--out {}: is a file, not a folder; give a folder for the report",
                dir.display()
            )));
        }
        return check_writable(&dir.join("report.json"), "--out");
    }
    // The folder will be created: its nearest existing ancestor must accept it.
    for anc in dir.ancestors().skip(1) {
        let anc = if anc.as_os_str().is_empty() {
            Path::new(".")
        } else {
            anc
        };
        if anc.exists() {
            if !anc.is_dir() {
                return Err(bad_input(format!(
                    "--out {}: {} is a file, so the folder cannot be created there",
                    dir.display(),
                    anc.display()
                )));
            }
            return check_writable(&anc.join(".canalid-run"), "--out").map_err(|_| {
                bad_input(format!(
                    "--out {}: cannot create a folder in {}; choose a writable place",
                    dir.display(),
                    anc.display()
                ))
            });
        }
    }
    Ok(())
}

/// Reads every data file of the study, with errors naming the study file and key.
fn load_experiments(study: &Study) -> Result<Vec<Loaded>> {
    let mut out = Vec::new();
    for e in &study.experiments {
        let args = study.identify_args(e);
        grid(&args)
            .map_err(|err| bad_input(format!("{}: [identify]: {err}", study.file.display())))?;
        if !e.data.is_file() {
            return Err(bad_input(format!(
                "{}: the data file `{}` does not exist (paths are relative to the study file's folder)",
                study.at(e, "data"),
                e.data.display()
            )));
        }
        let opts = csv_options(&args)
            .map_err(|err| bad_input(format!("{}: {err}", study.at(e, "input"))))?;
        let ds = read_csv(&e.data, &opts).map_err(|err| {
            let key = match &err {
                DataError::MissingColumn { name, .. } if *name == e.input => "input",
                DataError::MissingColumn { name, .. } if *name == e.output => "output",
                DataError::MissingColumn { name, .. } if Some(name) == e.time.as_ref() => "time",
                DataError::InvalidTime { .. } => "time",
                _ => "data",
            };
            bad_input(format!("{}: {err}", study.at(e, key)))
        })?;
        let split: Split = study.identify.split.parse().map_err(|err: DataError| {
            bad_input(format!(
                "{}: [identify] key `split`: {err}",
                study.file.display()
            ))
        })?;
        split_index(ds.len(), split).map_err(|err| {
            bad_input(format!(
                "{}: [identify] key `split` = {}: on {} ({} samples, experiment `{}`): {err}",
                study.file.display(),
                study.identify.split,
                e.data.display(),
                ds.len(),
                e.name
            ))
        })?;
        let prepared = prepare_from(&args, &ds)
            .map_err(|err| bad_input(format!("{}: {err}", study.at(e, "input"))))?;
        out.push(Loaded {
            spec: e.clone(),
            args,
            ds,
            prepared,
        });
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------
// The run.

/// `canalid run`.
pub fn run(a: RunArgs) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| default_out(&a.study));
    let quiet = a.json.as_deref() == Some("-");
    let report = run_study(&a.study, &out, a.json.as_deref(), quiet)?;
    finish(&report, &out)
}

/// `<stem>-report` in the current folder.
fn default_out(study: &Path) -> PathBuf {
    let stem = study
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "study".into());
    PathBuf::from(format!("{stem}-report"))
}

/// Exit code 1 when a step failed (the report is written first).
pub(crate) fn finish(report: &RunReport, out: &Path) -> Result<()> {
    if report.failures.is_empty() {
        Ok(())
    } else {
        Err(anyhow::anyhow!(
            "{} step(s) failed ({}); the report {} says why",
            report.failures.len(),
            report.failures.join("; "),
            out.join("report.html").display()
        ))
    }
}

/// Checks everything, runs the study, writes the report into `out` (and `json`), prints a
/// summary unless `quiet`, and returns the report.
pub(crate) fn run_study(
    study_file: &Path,
    out: &Path,
    json: Option<&str>,
    quiet: bool,
) -> Result<RunReport> {
    check_out_dir(out)?;
    if let Some(j) = json.filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    let study = study::load(study_file)?;
    let loaded = load_experiments(&study)?;
    let fig_dir = out.join("figures");
    let model_dir = out.join("models");
    for d in [out, &fig_dir, &model_dir] {
        std::fs::create_dir_all(d).map_err(|e| {
            bad_input(format!(
                "--out {}: cannot create {} ({e})",
                out.display(),
                d.display()
            ))
        })?;
    }
    let t0 = std::time::Instant::now();
    progress(&format!(
        "study {}: {} experiment(s) read and checked",
        study_file.display(),
        loaded.len()
    ));
    let report = execute(&study, &loaded, out)?;
    progress("writing the report");
    let text = serde_json::to_string_pretty(&report).context("cannot serialise the report")?;
    write_atomic(&out.join("report.json"), format!("{text}\n").as_bytes())?;
    let html = crate::run_report::render(&report, out);
    write_atomic(&out.join("report.html"), html.as_bytes())?;
    if let Some(j) = json {
        emit_json(j, &report)?;
    }
    if !quiet {
        crate::output::stdout(&crate::run_report::summary(&report));
        say!(
            "Report: {} (every number in {}; {:.1} s)",
            out.join("report.html").display(),
            out.join("report.json").display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(report)
}

/// A progress line on stderr, with the time since the process started.
fn progress(msg: &str) {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    let t0 = START.get_or_init(std::time::Instant::now);
    eprintln!("[{:6.1} s] {msg}", t0.elapsed().as_secs_f64());
}

/// A file name from an experiment name.
fn slug(name: &str, taken: &mut Vec<String>) -> String {
    let base: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect();
    let mut s = base.clone();
    let mut k = 2;
    while taken.contains(&s) {
        s = format!("{base}-{k}");
        k += 1;
    }
    taken.push(s.clone());
    s
}

fn rel(out: &Path, p: &Path) -> String {
    p.strip_prefix(out)
        .unwrap_or(p)
        .to_string_lossy()
        .replace('\\', "/")
}

fn execute(study: &Study, loaded: &[Loaded], out: &Path) -> Result<RunReport> {
    let mut failures = Vec::new();
    let mut warnings = Vec::new();
    let mut files = Files {
        report_html: "report.html".into(),
        report_json: "report.json".into(),
        ..Default::default()
    };
    let mut taken = Vec::new();
    let mut experiments = Vec::new();
    let n = loaded.len();
    for (i, l) in loaded.iter().enumerate() {
        let s = slug(&l.spec.name, &mut taken);
        progress(&format!(
            "[{}/{n}] {}: identification search on {}",
            i + 1,
            l.spec.name,
            l.spec.data.display()
        ));
        let r = experiment(study, l, &s, out, &mut files, &mut failures, &mut warnings)?;
        experiments.push(r);
    }
    progress(&format!("model set over {n} experiment(s)"));
    let (model_set, set_members) = model_set(study, &experiments, out, &mut files, &mut failures)?;
    let controller = match &study.controller {
        None => Outcome::Skipped {
            reason: "no [controller] in the study".into(),
        },
        Some(spec) => {
            progress("controller: PI by phase margin on the nominal SOPDT");
            controller(
                spec,
                &experiments,
                &model_set,
                set_members.as_deref(),
                out,
                &mut files,
                &mut failures,
                &mut warnings,
            )
        }
    };
    let commands = commands(study, loaded, &experiments, &model_set, &controller, out);
    Ok(RunReport {
        schema_version: SCHEMA_VERSION,
        canalid_version: env!("CARGO_PKG_VERSION"),
        study: StudyInfo {
            name: study.name.clone(),
            description: study.description.clone(),
            file: study.file.display().to_string(),
            out_dir: out.display().to_string(),
            identify: study.identify.clone(),
            uncertainty: study.uncertainty.clone(),
            controller: study.controller.clone(),
        },
        experiments,
        model_set,
        controller,
        failures,
        warnings,
        files,
        commands,
    })
}

#[allow(clippy::too_many_arguments)]
fn experiment(
    study: &Study,
    l: &Loaded,
    slug: &str,
    out: &Path,
    files: &mut Files,
    failures: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Result<ExperimentResult> {
    let e = &l.spec;
    let p = &l.prepared;
    let raw_u =
        l.ds.channel(&e.input)
            .map_err(crate::identify_cmd::data_error)?;
    let raw_y =
        l.ds.channel(&e.output)
            .map_err(crate::identify_cmd::data_error)?;
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len().max(1) as f64;
    let summary = DataSummary {
        samples: p.y.len(),
        sample_time_s: p.sample_time_s,
        duration_s: (p.y.len().saturating_sub(1)) as f64 * p.sample_time_s,
        n_estimation: p.n_estimation,
        n_validation: p.y.len() - p.n_estimation,
        detrend: study.identify.detrend.clone(),
        input: Stats::of(raw_u),
        output: Stats::of(raw_y),
        input_offset: mean(&p.u_offset),
        output_offset: mean(&p.y_offset),
    };
    let mut r = ExperimentResult {
        name: e.name.clone(),
        operating_point: e.operating_point.clone(),
        flow_m3s: e.flow_m3s,
        data: e.data_text.clone(),
        data_path: e.data.display().to_string(),
        input: e.input.clone(),
        output: e.output.clone(),
        summary,
        search: Outcome::Skipped {
            reason: String::new(),
        },
        model: None,
        continuous: Outcome::Skipped {
            reason: "the search failed".into(),
        },
        uncertainty: Outcome::Skipped {
            reason: "the search failed".into(),
        },
        figures: ExperimentFigures::default(),
        model_file: None,
    };
    let rec = Record {
        y: &p.y,
        u: &p.u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    };
    let g = grid(&l.args)?;
    let opts = options(&l.args);
    let mut sr = match search_ranked(&rec, &g.space, &opts, rank_by(&l.args)) {
        Ok(sr) => sr,
        Err(err) => {
            let reason = err.to_string();
            failures.push(format!(
                "experiment `{}`: the search failed: {reason}",
                e.name
            ));
            r.search = Outcome::Failed { reason };
            return Ok(r);
        }
    };
    // As `identify --search --continuous`.
    sr.best = attach_continuous(sr.best);
    let model = sr.best.clone();
    r.search = Outcome::Ok(SearchResult {
        ranked_by: sr.ranked_by.clone(),
        n_candidates: sr.candidates.len(),
        n_failed: sr.candidates.iter().filter(|c| c.error.is_some()).count(),
        candidates: sr.candidates.clone(),
    });
    let label = format!(
        "{} {}",
        model.structure.name().to_uppercase(),
        model.orders.label(model.structure)
    );
    if !model.estimation.converged {
        warnings.push(format!(
            "experiment `{}`: the estimate of the chosen {label} did not converge ({})",
            e.name, model.estimation.stop_description
        ));
    }
    if !model.residual_tests.pass {
        warnings.push(format!(
            "experiment `{}`: the chosen {label} fails the residual tests (whiteness {}, independence {})",
            e.name,
            if model.residual_tests.whiteness.pass { "pass" } else { "fail" },
            if model.residual_tests.independence.pass { "pass" } else { "fail" }
        ));
    }
    for w in &model.warnings {
        warnings.push(format!("experiment `{}`: {w}", e.name));
    }
    r.continuous = if model.continuous.is_some() {
        Outcome::Ok(Done {})
    } else {
        let reason = model
            .warnings
            .iter()
            .find_map(|w| w.strip_prefix("--continuous: "))
            .unwrap_or("no continuous equivalent")
            .to_string();
        failures.push(format!(
            "experiment `{}`: the chosen {label} has no continuous equivalent: {reason}",
            e.name
        ));
        Outcome::Failed { reason }
    };
    // The figures of `identify --plot`.
    let compare = out.join("figures").join(format!("compare-{slug}.svg"));
    let per = best_per_structure(&rec, &g.structures, &sr, &opts);
    match figures(&compare, p, &rec, &per, &model) {
        Ok(()) => {
            let res = crate::output::sibling(&compare, "residuals");
            r.figures.compare = Some(rel(out, &compare));
            r.figures.residuals = Some(rel(out, &res));
            files.figures.push(rel(out, &compare));
            files.figures.push(rel(out, &res));
        }
        Err(err) => warnings.push(format!(
            "experiment `{}`: no comparison figure: {err:#}",
            e.name
        )),
    }
    // As `canalid uncertainty --model`: the covariance must be finite and positive definite.
    let u = &study.uncertainty;
    let cov = model.covariance_matrix();
    r.uncertainty = if !(cov.iter().all(|v| v.is_finite()) && cov.nrows() == model.parameters.len())
    {
        Outcome::Failed {
            reason: "the model has no finite covariance (some parameters not identifiable), so no model set".into(),
        }
    } else {
        let pm = model.model();
        let horizon = (40.0 * pm.sample_time_s).max(14_400.0);
        match uncertainty(&pm, &cov, u.confidence, u.samples, horizon, &[], u.seed) {
            None => Outcome::Failed {
                reason: "the covariance is not positive definite".into(),
            },
            Some(ur) => {
                let path = out.join("figures").join(format!("step-band-{slug}.svg"));
                match band_figure(&path, &ur, &e.name) {
                    Ok(()) => {
                        r.figures.step_band = Some(rel(out, &path));
                        files.figures.push(rel(out, &path));
                    }
                    Err(err) => warnings.push(format!(
                        "experiment `{}`: no step-band figure: {err:#}",
                        e.name
                    )),
                }
                if ur.unstable_samples > 0 {
                    warnings.push(format!(
                        "experiment `{}`: {} of {} parameter vectors drawn from the ellipsoid give an unstable model (left out of the band)",
                        e.name, ur.unstable_samples, ur.samples
                    ));
                }
                Outcome::Ok(ur)
            }
        }
    };
    if let Outcome::Failed { reason } = &r.uncertainty {
        failures.push(format!("experiment `{}`: no uncertainty: {reason}", e.name));
    }
    let mfile = out.join("models").join(format!("{slug}.json"));
    emit_json(mfile.to_string_lossy().as_ref(), &model)?;
    r.model_file = Some(rel(out, &mfile));
    files.models.push(rel(out, &mfile));
    r.model = Some(model);
    Ok(r)
}

fn band_figure(path: &Path, r: &UncertaintyReport, name: &str) -> Result<()> {
    let pct = (100.0 * r.probability).round();
    let x = &r.step.x;
    let s = |label: &str, y: &[f64]| Series {
        label: label.into(),
        x: x.clone(),
        y: y.to_vec(),
    };
    line_plot(
        path,
        &LinePlot {
            title: format!("{name}: unit step response with its {pct} % band"),
            x_label: "Time (s)".into(),
            y_label: "Output per unit input".into(),
            series: vec![
                s("nominal step", &r.step.nominal),
                s("lower bound", &r.step.lower),
                s("upper bound", &r.step.upper),
            ],
            vlines: vec![],
        },
    )
    .with_context(|| format!("cannot draw {}", path.display()))
}

/// The model set of `canalid modelset` and the members of its box (centre and corners, as
/// `robust --modelset` takes them).
#[allow(clippy::type_complexity)]
fn model_set(
    study: &Study,
    experiments: &[ExperimentResult],
    out: &Path,
    files: &mut Files,
    failures: &mut Vec<String>,
) -> Result<(Outcome<ModelSetResult>, Option<Vec<(String, Tf)>>)> {
    let missing: Vec<&str> = experiments
        .iter()
        .filter(|e| e.model.as_ref().is_none_or(|m| m.continuous.is_none()))
        .map(|e| e.name.as_str())
        .collect();
    if !missing.is_empty() {
        let reason = format!(
            "no continuous reading for the experiment(s) {}: the ranges need every operating point",
            missing.join(", ")
        );
        failures.push(format!("model set: {reason}"));
        return Ok((Outcome::Skipped { reason }, None));
    }
    let points = experiments
        .iter()
        .filter_map(|e| {
            Some(OperatingPoint {
                label: e.name.clone(),
                data: e.data_path.clone(),
                model: e.model.clone()?,
            })
        })
        .collect();
    let set = match modelset::build(study.uncertainty.confidence, points) {
        Ok(set) => set,
        Err(err) => {
            let reason = err.to_string();
            failures.push(format!("model set: {reason}"));
            return Ok((Outcome::Failed { reason }, None));
        }
    };
    let path = out.join("models").join("modelset.json");
    emit_json(path.to_string_lossy().as_ref(), &set)?;
    files.models.push(rel(out, &path));
    let members: Vec<SetMember> = set
        .members
        .iter()
        .zip(experiments)
        .map(|(m, e)| {
            let sd = m.model.continuous.as_ref().and_then(|c| c.std.as_ref());
            SetMember {
                experiment: e.name.clone(),
                operating_point: e.operating_point.clone(),
                flow_m3s: e.flow_m3s,
                gain: m.gain,
                gain_std: sd.map(|s| s.gain),
                t1_s: m.t1_s,
                t1_std_s: sd.and_then(|s| s.pole_time_constants_s.first().copied()),
                t2_s: m.t2_s,
                t2_std_s: sd.and_then(|s| s.pole_time_constants_s.get(1).copied()),
                delay_s: m.delay_s,
            }
        })
        .collect();
    let r = &set.ranges;
    let b = SopdtBox {
        gain: r.gain,
        t1: r.t1_s,
        t2: r.t2_s,
        delay: r.delay_s,
    };
    let box_set = match box_members(&b, None) {
        Ok(v) => Some(v),
        Err(err) => {
            failures.push(format!(
                "model set: its ranges are not a box of K e^(-tau s)/((T1 s+1)(T2 s+1)) models: {err}"
            ));
            None
        }
    };
    let ranges = *r;
    Ok((
        Outcome::Ok(ModelSetResult {
            confidence: set.confidence,
            definition: set.definition.clone(),
            members,
            ranges,
            file: rel(out, &path),
        }),
        box_set,
    ))
}

/// `N(s)/D(s) e^{-tau s}` from descending coefficients.
fn tf_of(c: &canalid_ident::continuous::ContinuousTf) -> Option<Tf> {
    let pairs = |p: &[f64]| -> Vec<(f64, f64)> {
        let n = p.len();
        p.iter()
            .enumerate()
            .map(|(k, v)| (*v, (n - 1 - k) as f64))
            .collect()
    };
    Tf::from_pairs(&pairs(&c.num), &pairs(&c.den), c.delay_s).ok()
}

/// A horizon rounded up to two significant digits (so that it can be typed again).
fn round_up(t: f64) -> f64 {
    if !(t.is_finite() && t > 0.0) {
        return t;
    }
    let unit = 10f64.powf(t.log10().floor() - 1.0);
    (t / unit).ceil() * unit
}

#[allow(clippy::too_many_arguments)]
fn controller(
    spec: &ControllerSpec,
    experiments: &[ExperimentResult],
    model_set: &Outcome<ModelSetResult>,
    set: Option<&[(String, Tf)]>,
    out: &Path,
    files: &mut Files,
    failures: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> Outcome<ControllerResult> {
    let first = &experiments[0];
    let Some(sop) = first
        .model
        .as_ref()
        .and_then(|m| m.continuous.as_ref())
        .and_then(|c| c.sopdt.clone())
    else {
        let reason = format!(
            "the nominal experiment `{}` has no closest SOPDT (its search or its continuous reading failed, or the model is not stable with real dominant poles)",
            first.name
        );
        failures.push(format!("controller: {reason}"));
        return Outcome::Failed { reason };
    };
    let [t1, t2] = sop.time_constants_s;
    let g0 = match sopdt(sop.gain, t1, Some(t2), sop.delay_s) {
        Ok(g) => g,
        Err(err) => {
            let reason = format!("the nominal SOPDT is not a valid model: {err}");
            failures.push(format!("controller: {reason}"));
            return Outcome::Failed { reason };
        }
    };
    let nominal_plant = NominalPlant {
        experiment: first.name.clone(),
        gain: sop.gain,
        time_constants_s: sop.time_constants_s,
        delay_s: sop.delay_s,
        fit_error: sop.fit_error,
        expression: g0.to_expression(),
    };
    let band = spec.band;
    // `canalid tune pi`.
    let nominal_pi = match tune_pi(&g0, spec.phase_margin_deg, band, &spec.wcs) {
        Ok(t) => Outcome::Ok(PiResult {
            kp: t.best.kp,
            ki: t.best.ki,
            wc: t.best.wc,
            controller: t.best.tf().to_expression(),
            settling_time_s: t.metrics.settling_time_s,
            peak: t.metrics.peak,
            overshoot_percent: t.metrics.overshoot_percent,
            control_peak: t.metrics.control_peak,
            error_estimate: t.error_estimate,
            margins: LoopMargins::of(&t.best.tf().mul(&g0)),
            sweep: t.sweep,
        }),
        Err(err) => {
            let reason = format!("no PI on the nominal plant: {err}");
            failures.push(format!("controller: {reason}"));
            Outcome::Failed { reason }
        }
    };
    // `canalid tune pi --robust --modelset`.
    if spec.robust && set.is_some() {
        progress(&format!(
            "controller: robust PI, {} candidates on {} members",
            spec.wcs.len() * spec.design_pms_deg.len(),
            set.map_or(0, |s| s.len())
        ));
    }
    let robust_pi = if !spec.robust {
        Outcome::Skipped {
            reason: "robust = false in the study".into(),
        }
    } else if let Some(set) = set {
        let opts = RobustTuneOptions {
            phase_margin_deg: spec.phase_margin_deg,
            gain_margin: spec.gain_margin,
            band,
            wcs: spec.wcs.clone(),
            design_pms_deg: spec.design_pms_deg.clone(),
        };
        match robust_tune_pi(&g0, set, &opts) {
            Ok(t) => Outcome::Ok(RobustPiResult {
                kp: t.best.kp,
                ki: t.best.ki,
                wc: t.best.wc,
                design_pm_deg: t.design_pm_deg,
                worst_settling_time_s: t.worst_settling_time_s,
                peak: t.report.worst.peak,
                controller: t.best.tf().to_expression(),
                gain_margin: spec.gain_margin,
                n_candidates: t.candidates.len(),
                n_feasible: t
                    .candidates
                    .iter()
                    .filter(|c| c.status == CandidateStatus::Ok)
                    .count(),
                candidates: t.candidates,
            }),
            Err(err) => {
                let reason = format!("no robust PI over the model set: {err}");
                failures.push(format!("controller: {reason}"));
                Outcome::Failed { reason }
            }
        }
    } else {
        let reason = format!(
            "the model set is not available ({})",
            model_set.reason().unwrap_or("its ranges are not a box")
        );
        failures.push(format!("controller: robust PI skipped: {reason}"));
        Outcome::Skipped { reason }
    };
    // Each controller on the box of the ranges and on the operating points.
    let operating: Vec<(String, Tf)> = experiments
        .iter()
        .filter_map(|e| {
            let c = e.model.as_ref()?.continuous.as_ref()?;
            Some((e.name.clone(), tf_of(&c.transfer_function)?))
        })
        .collect();
    let mut controllers: Vec<(String, [f64; 2], f64, f64)> = Vec::new();
    if let Some(p) = nominal_pi.ok() {
        controllers.push((
            "nominal PI".into(),
            [p.kp, p.ki],
            p.wc,
            p.settling_time_s.unwrap_or(0.0),
        ));
    }
    if let Some(p) = robust_pi.ok() {
        controllers.push((
            "robust PI".into(),
            [p.kp, p.ki],
            p.wc,
            p.worst_settling_time_s,
        ));
    }
    progress("controller: evaluation over the model set and the operating points");
    let mut evaluations = Vec::new();
    let mut panels = Vec::new();
    for (cname, [kp, ki], wc, settling) in &controllers {
        let c = &canalid_design::tune::Pi {
            kp: *kp,
            ki: *ki,
            wc: *wc,
        }
        .tf();
        let mut sets: Vec<(&str, &[(String, Tf)])> = Vec::new();
        if let Some(s) = set {
            sets.push(("model set", s));
        }
        if !operating.is_empty() {
            sets.push(("operating points", operating.as_slice()));
        }
        let tau_max = sets
            .iter()
            .flat_map(|(_, s)| s.iter().map(|(_, g)| g.delay))
            .fold(0.0f64, f64::max);
        let t_end =
            round_up((6.0 * (tau_max + 2.0 * std::f64::consts::PI / wc)).max(3.0 * settling));
        for (what, members) in &sets {
            let result = match evaluate(c, members, t_end, band) {
                Ok(r) => {
                    let n_unstable = r.members.iter().filter(|m| m.rhp_poles != 0).count();
                    if n_unstable > 0 {
                        warnings.push(format!(
                            "the {cname} is unstable on {n_unstable} of the {} members of the {what}",
                            members.len()
                        ));
                    } else if !r.worst.all_settled {
                        warnings.push(format!(
                            "with the {cname}, some member of the {what} has not settled within {t_end} s"
                        ));
                    }
                    Outcome::Ok(EvalResult {
                        members: r
                            .members
                            .iter()
                            .map(|m| EvaluatedMember {
                                member: m.clone(),
                                stable: m.rhp_poles == 0,
                            })
                            .collect(),
                        worst: r.worst.clone(),
                        n_unstable,
                    })
                }
                Err(err) => {
                    let reason = err.to_string();
                    failures.push(format!("controller: the {cname} on the {what}: {reason}"));
                    Outcome::Failed { reason }
                }
            };
            evaluations.push(Evaluation {
                controller_name: cname.clone(),
                controller: c.to_expression(),
                kp: *kp,
                ki: *ki,
                set: what.to_string(),
                t_end_s: t_end,
                band,
                names: members.iter().map(|(n, _)| n.clone()).collect(),
                plants: members.iter().map(|(_, g)| g.to_expression()).collect(),
                result,
            });
        }
        let title = format!("{cname} {}", crate::run_report::pi_text(*kp, *ki));
        panels.push(step_panel(&title, c, set, &operating, t_end));
    }
    progress("controller: figures");
    let mut figs = Vec::new();
    if !panels.is_empty() {
        let path = out.join("figures").join("closed-loop.svg");
        match stacked_line_plots(&path, &panels) {
            Ok(()) => figs.push(rel(out, &path)),
            Err(err) => warnings.push(format!("no closed-loop figure: {err}")),
        }
    }
    if let Some(p) = nominal_pi.ok() {
        let pts: Vec<(f64, f64)> = p
            .sweep
            .iter()
            .filter_map(|s| s.settling_time_s.map(|v| (s.wc, v)))
            .collect();
        let path = out.join("figures").join("tune-sweep.svg");
        let plot = LinePlot {
            title: format!(
                "settling time ({} % band) against w_c, PM {}° on the nominal SOPDT",
                100.0 * band,
                spec.phase_margin_deg
            ),
            x_label: "w_c (rad/s)".into(),
            y_label: "settling time (s)".into(),
            series: vec![Series {
                label: String::new(),
                x: pts.iter().map(|p| p.0).collect(),
                y: pts.iter().map(|p| p.1).collect(),
            }],
            vlines: vec![(p.wc, "optimum".into())],
        };
        match line_plot(&path, &plot) {
            Ok(()) => figs.push(rel(out, &path)),
            Err(err) => warnings.push(format!("no tuning-sweep figure: {err}")),
        }
    }
    files.figures.extend(figs.iter().cloned());
    Outcome::Ok(ControllerResult {
        phase_margin_deg: spec.phase_margin_deg,
        band,
        wc: spec.wc,
        wc_step: spec.wc_step,
        nominal_plant,
        nominal_pi,
        robust_pi,
        evaluations,
        figures: figs,
    })
}

/// The unit steps of every member under one controller: the box members unlabelled but
/// the centre, the operating points by name; unstable loops are left out and counted in
/// the title.
fn step_panel(
    cname: &str,
    c: &Tf,
    set: Option<&[(String, Tf)]>,
    operating: &[(String, Tf)],
    t_end: f64,
) -> LinePlot {
    let mut series = Vec::new();
    let mut unstable = 0;
    let mut add = |label: String, g: &Tf| match closed_loop_step(g, c, t_end, t_end / 1000.0) {
        Ok(r) => series.push(Series {
            label,
            x: r.t,
            y: r.y,
        }),
        Err(_) => unstable += 1,
    };
    for (name, g) in set.unwrap_or(&[]) {
        let label = if name == "centre" {
            "model set: centre".to_string()
        } else {
            String::new()
        };
        add(label, g);
    }
    for (name, g) in operating {
        add(format!("operating point: {name}"), g);
    }
    let n = set.map_or(0, |s| s.len());
    LinePlot {
        title: format!(
            "{cname}: {n} model-set members, {} operating points{}",
            operating.len(),
            if unstable > 0 {
                format!(" ({unstable} unstable, not drawn)")
            } else {
                String::new()
            }
        ),
        x_label: "t (s)".into(),
        y_label: "y (unit reference step)".into(),
        series,
        vlines: vec![],
    }
}

fn quote(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=,+".contains(c))
    {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

/// The subcommands that redo each step on the same files.
fn commands(
    study: &Study,
    loaded: &[Loaded],
    experiments: &[ExperimentResult],
    model_set: &Outcome<ModelSetResult>,
    controller: &Outcome<ControllerResult>,
    out: &Path,
) -> Vec<CommandLine> {
    let i = &study.identify;
    let orders = |flags: &mut Vec<String>| {
        for (flag, v) in [
            ("--na", &i.na),
            ("--nb", &i.nb),
            ("--nc", &i.nc),
            ("--nd", &i.nd),
            ("--nf", &i.nf),
            ("--nk", &i.nk),
        ] {
            if let Some(v) = v {
                flags.push(format!("{flag} {v}"));
            }
        }
    };
    let time = |e: &ExperimentSpec| match (&e.time, e.ts) {
        (Some(t), _) => format!("--time {}", quote(t)),
        (None, Some(ts)) => format!("--ts {ts}"),
        _ => String::new(),
    };
    let mut v = Vec::new();
    for (l, r) in loaded.iter().zip(experiments) {
        let e = &l.spec;
        let mut f = vec![
            format!(
                "canalid identify --data {}",
                quote(&e.data.to_string_lossy())
            ),
            format!(
                "--input {} --output {} {}",
                quote(&e.input),
                quote(&e.output),
                time(e)
            ),
            format!("--structure {}", i.structures),
        ];
        orders(&mut f);
        f.push(format!(
            "--search --split {} --detrend {} --rank-by {} --max-iterations {}{} --continuous",
            i.split,
            i.detrend,
            i.rank_by,
            i.max_iterations,
            if e.resample { " --resample" } else { "" }
        ));
        v.push(CommandLine {
            step: format!("identify `{}`", e.name),
            command: f.join(" "),
        });
        if let Some(m) = &r.model_file {
            let u = &study.uncertainty;
            v.push(CommandLine {
                step: format!("uncertainty `{}`", e.name),
                command: format!(
                    "canalid uncertainty --model {} --probability {} --samples {} --seed {}",
                    quote(&out.join(m).to_string_lossy()),
                    u.confidence,
                    u.samples,
                    u.seed
                ),
            });
        }
    }
    // `modelset` takes one set of columns for every file.
    let e0 = &study.experiments[0];
    let same = study.experiments.iter().all(|e| {
        e.input == e0.input
            && e.output == e0.output
            && e.time == e0.time
            && e.ts == e0.ts
            && !e.resample
    });
    if same && model_set.ok().is_some() {
        let mut f = vec!["canalid modelset".to_string()];
        for e in &study.experiments {
            f.push(format!("--data {}", quote(&e.data.to_string_lossy())));
        }
        let labels: Vec<&str> = study.experiments.iter().map(|e| e.name.as_str()).collect();
        f.push(format!(
            "--label {} --input {} --output {} {} --structure {}",
            quote(&labels.join(",")),
            quote(&e0.input),
            quote(&e0.output),
            time(e0),
            i.structures
        ));
        orders(&mut f);
        f.push(format!(
            "--search --split {} --detrend {} --rank-by {} --confidence {}",
            i.split, i.detrend, i.rank_by, study.uncertainty.confidence
        ));
        v.push(CommandLine {
            step: "model set".into(),
            command: f.join(" "),
        });
    }
    if let Some(c) = controller.ok() {
        let grid = format!(
            "--band {} --wc {}..{} --wc-step {}",
            c.band, c.wc[0], c.wc[1], c.wc_step
        );
        let plant = quote(&c.nominal_plant.expression);
        if c.nominal_pi.ok().is_some() {
            v.push(CommandLine {
                step: "nominal PI".into(),
                command: format!(
                    "canalid tune pi --plant {plant} --phase-margin {} {grid}",
                    c.phase_margin_deg
                ),
            });
        }
        let set_file = model_set
            .ok()
            .map(|m| quote(&out.join(&m.file).to_string_lossy()));
        if let (Some(_), Some(set_file), Some(spec)) =
            (c.robust_pi.ok(), &set_file, study.controller.as_ref())
        {
            v.push(CommandLine {
                step: "robust PI".into(),
                command: format!(
                    "canalid tune pi --robust --modelset {set_file} --plant {plant} --phase-margin {}{} --design-pm {}..{} --design-pm-step {} {grid}",
                    c.phase_margin_deg,
                    spec.gain_margin.map(|g| format!(" --gain-margin {g}")).unwrap_or_default(),
                    spec.design_pm[0],
                    spec.design_pm[1],
                    spec.design_pm_step
                ),
            });
        }
        for ev in &c.evaluations {
            let set = match (ev.set.as_str(), &set_file) {
                ("model set", Some(f)) => format!("--modelset {f}"),
                _ => format!("--plants {}", quote(&ev.plants.join(";"))),
            };
            v.push(CommandLine {
                step: format!("{} on the {}", ev.controller_name, ev.set),
                command: format!(
                    "canalid robust --controller {} {set} --t-end {} --band {}",
                    quote(&ev.controller),
                    ev.t_end_s,
                    ev.band
                ),
            });
        }
    }
    v
}
