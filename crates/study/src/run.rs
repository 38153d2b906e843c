//! The run of a study: every step of the user's path, from the data files to the
//! controller checked on the model set, computed in memory.
//!
//! Each step calls the library code that the matching `canalid` subcommand calls, so that
//! its numbers are those the subcommand prints on the same files: the search of `identify
//! --search --continuous` per experiment ([`canalid_ident::search_ranked`], the continuous
//! reading), `uncertainty` (eq. 2 of paper 000, [`canalid_ident::uncertainty`]), `modelset`
//! (eq. 20, [`canalid_ident::modelset::build`]), `tune pi` on the nominal (first)
//! experiment's closest SOPDT ([`canalid_design::tune::tune_pi`]), `tune pi --robust
//! --modelset` ([`canalid_design::robust::robust_tune_pi`]) and `robust` for the evaluation
//! of each controller over the set ([`canalid_design::robust::evaluate`]).
//!
//! Everything the user gave is checked before the long work: the study file (by
//! [`Study::from_toml`]) and every data file (columns, split, excitation), with errors that
//! name the study's keys. A step that fails later (a search without any model, a model
//! without a continuous equivalent, a tuning without a feasible PI) is written into the
//! report as failed, with its reason, and the steps that need it are marked as such.

use crate::figures::{
    best_per_structure, bode_band_figure, comparison, data_figure, label_compare, steps_figure,
};
use crate::html::pi_text;
use crate::observe::{Event, Observe};
use crate::report::*;
use crate::spec::{range_text, ControllerSpec, ExperimentSpec, Study};
use crate::StudyError;
use canalid_data::{
    prepare, read_csv, split_index, CsvOptions, DataError, Dataset, PrepareOptions, Prepared,
};
use canalid_design::closed_loop::closed_loop_step;
use canalid_design::reports::MarginsSummary;
use canalid_design::robust::{
    box_members, evaluate, robust_tune_pi, CandidateStatus, RobustTuneOptions, SopdtBox,
};
use canalid_design::tune::tune_pi;
use canalid_ident::identify::NO_CONTINUOUS_WARNING;
use canalid_ident::miso::{search_miso, Inputs, MisoRecord, MisoSearchSpace};
use canalid_ident::modelset::{self, OperatingPoint};
use canalid_ident::uncertainty::{uncertainty, UncertaintyReport};
use canalid_ident::{search_ranked, ModelReport, Record};
use canalid_lti::continuous::Tf;
use canalid_report::{render_svg, Figure, LinePlot, Series, TimeAxis};
use std::path::{Path, PathBuf};

/// How [`Study::run`] runs.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// The folder the report will be written to ([`StudyReport::write`]): `report.json`
    /// names it, and the command lines of [`StudyReport::commands`] name the model files in
    /// it. Nothing is written by the run.
    pub out_dir: PathBuf,
}

/// One experiment read and prepared.
struct Loaded {
    spec: ExperimentSpec,
    ds: Dataset,
    prepared: Prepared,
    /// The measured disturbances (the inputs after the first), prepared as the input is.
    others: Vec<Vec<f64>>,
    /// What the two-stage method did, when the experiment names a `reference`.
    note: Option<String>,
}

/// What the steps collect besides their own results.
#[derive(Default)]
struct Acc {
    failures: Vec<String>,
    warnings: Vec<String>,
    files: Files,
    artifacts: Vec<Artifact>,
}

impl Acc {
    /// Renders `figure` as the file `path` of the report (relative to its folder) and
    /// returns the path; a figure that cannot be drawn gives the reason, for a warning.
    fn figure(&mut self, path: String, figure: &Figure) -> Result<String, String> {
        match render_svg(figure) {
            Ok(svg) => {
                self.files.figures.push(path.clone());
                self.artifacts.push(Artifact {
                    path: path.clone(),
                    content: ArtifactContent::Svg(svg),
                });
                Ok(path)
            }
            Err(e) => Err(e.to_string()),
        }
    }

    /// Keeps a JSON model file at `path` (relative to the report folder).
    fn json<T: serde::Serialize>(&mut self, path: String, value: &T) -> Result<String, StudyError> {
        let text = serde_json::to_string_pretty(value).map_err(|e| StudyError::Serialize {
            what: path.clone(),
            message: e.to_string(),
        })?;
        self.files.models.push(path.clone());
        self.artifacts.push(Artifact {
            path: path.clone(),
            content: ArtifactContent::Json(format!("{text}\n")),
        });
        Ok(path)
    }
}

impl Study {
    /// Runs the study: reads and checks every data file, then identifies each experiment,
    /// builds the model set, tunes and evaluates the controllers, and returns the report.
    /// Nothing is written: [`StudyReport::write`] does that. `observer` hears of each step.
    ///
    /// Errors: a data file that does not fit the study ([`StudyError::MissingDataFile`],
    /// [`StudyError::Data`], [`StudyError::Split`]), before any long work. A step that fails
    /// is not an error: it is in [`StudyReport::failures`].
    pub fn run(
        &self,
        options: &RunOptions,
        observer: &mut impl Observe,
    ) -> Result<StudyReport, StudyError> {
        let loaded = load_experiments(self)?;
        observer.event(&Event::Checked {
            study: self.file.clone(),
            experiments: loaded.len(),
        });
        execute(self, &loaded, &options.out_dir, observer)
    }
}

/// How the data file of `e` is read: time column or sample time, the required channels.
fn csv_options(e: &ExperimentSpec) -> CsvOptions {
    match (&e.time, e.ts) {
        (Some(col), _) => {
            CsvOptions::with_time_column(col.clone()).with_time_format(e.time_format.clone())
        }
        (None, Some(ts)) => CsvOptions::with_sample_time(ts),
        // The parser asks for one of the two.
        (None, None) => CsvOptions::default(),
    }
    .require(
        [e.input.clone(), e.output.clone()]
            .into_iter()
            .chain(e.inputs.iter().skip(1).cloned())
            .chain(e.reference.clone()),
    )
    .with_resample(e.resample)
}

/// Reads every data file of the study, with errors naming the study file and key.
fn load_experiments(study: &Study) -> Result<Vec<Loaded>, StudyError> {
    let file = study.file.display().to_string();
    let mut out = Vec::new();
    for e in &study.experiments {
        let data_error =
            |key: &'static str, estimation: Option<(String, usize)>, source| StudyError::Data {
                file: file.clone(),
                line: e.line_of(key),
                experiment: e.name.clone(),
                key,
                estimation,
                source: Box::new(source),
            };
        if !e.data.is_file() {
            return Err(StudyError::MissingDataFile {
                file: file.clone(),
                line: e.line_of("data"),
                experiment: e.name.clone(),
                path: e.data.display().to_string(),
            });
        }
        let ds = read_csv(&e.data, &csv_options(e)).map_err(|err| {
            let key = match &err {
                DataError::MissingColumn { name, .. } if *name == e.input => "input",
                DataError::MissingColumn { name, .. } if e.inputs.contains(name) => "inputs",
                DataError::MissingColumn { name, .. } if *name == e.output => "output",
                DataError::MissingColumn { name, .. } if Some(name) == e.time.as_ref() => "time",
                DataError::InvalidTime { .. } => "time",
                _ => "data",
            };
            data_error(key, None, err)
        })?;
        let split = study.identify.split;
        let split_error = |source| StudyError::Split {
            file: file.clone(),
            split: split.to_string(),
            data: e.data.display().to_string(),
            samples: ds.len(),
            experiment: e.name.clone(),
            source: Box::new(source),
        };
        let ne = split_index(ds.len(), split).map_err(split_error)?;
        let opts = PrepareOptions {
            input: e.input.clone(),
            output: e.output.clone(),
            split,
            detrend: study.identify.detrend,
            u0: None,
            y0: None,
            initial_samples: None,
        };
        let prepared = prepare(&ds, &opts).map_err(|err| match err {
            DataError::InvalidSplit { .. } | DataError::SplitOutOfRange { .. } => split_error(err),
            DataError::NoExcitation { .. }
            | DataError::EmptyChannel { .. }
            | DataError::NonFiniteValue { .. } => {
                data_error("input", Some((e.data.display().to_string(), ne)), err)
            }
            _ => data_error("input", None, err),
        })?;
        let mut prepared = prepared;
        // The measured disturbances, prepared as the input is (same split and detrending).
        let mut others = Vec::new();
        for name in e.inputs.iter().skip(1) {
            let o = PrepareOptions {
                input: name.clone(),
                ..opts.clone()
            };
            let po = prepare(&ds, &o).map_err(|err| match err {
                DataError::NoExcitation { .. }
                | DataError::EmptyChannel { .. }
                | DataError::NonFiniteValue { .. } => {
                    data_error("inputs", Some((e.data.display().to_string(), ne)), err)
                }
                _ => data_error("inputs", None, err),
            })?;
            others.push(po.u);
        }
        let mut note = None;
        if let Some(rcol) = &e.reference {
            // Two-stage method (Van den Hof & Schrama 1993): the manipulated input projected
            // by causal FIRs of 50 taps fitted on the estimation part on the reference and on
            // the measured disturbances, which no controller moves.
            let ropts = PrepareOptions {
                input: rcol.clone(),
                ..opts.clone()
            };
            let pr = prepare(&ds, &ropts).map_err(|err| data_error("reference", None, err))?;
            let mut columns = vec![prepared.u.clone()];
            columns.extend(others.iter().cloned());
            let names: Vec<String> = if e.inputs.is_empty() {
                vec![e.input.clone()]
            } else {
                e.inputs.clone()
            };
            let ts = canalid_ident::feedback::two_stage_inputs(
                &columns,
                &names,
                &pr.u,
                rcol,
                &[0],
                prepared.n_estimation,
                REFERENCE_TAPS,
            )
            .map_err(|err| StudyError::Reference {
                file: file.clone(),
                line: e.line_of("reference"),
                experiment: e.name.clone(),
                source: Box::new(err),
            })?;
            prepared.u = ts.columns[0].clone();
            note = Some(format!("experiment `{}`: {}", e.name, ts.note));
        }
        out.push(Loaded {
            spec: e.clone(),
            ds,
            prepared,
            others,
            note,
        });
    }
    Ok(out)
}

/// FIR length of the two-stage projection of a study's `reference`, samples.
const REFERENCE_TAPS: usize = 50;

/// A file name from an experiment name.
/// The longest file-name part made of an experiment's name.
const MAX_SLUG: usize = 64;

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
    // File names are at most 255 bytes: `compare-NAME-residuals.svg` with a 300-character
    // name failed after the whole analysis. 64 characters keep names readable and unique
    // enough; a clash gets a number.
    let base: String = base.chars().take(MAX_SLUG).collect();
    let mut s = base.clone();
    let mut k = 2;
    while taken.contains(&s) {
        s = format!("{base}-{k}");
        k += 1;
    }
    taken.push(s.clone());
    s
}

fn execute(
    study: &Study,
    loaded: &[Loaded],
    out: &Path,
    observer: &mut impl Observe,
) -> Result<StudyReport, StudyError> {
    let mut acc = Acc {
        files: Files {
            report_html: "report.html".into(),
            report_json: "report.json".into(),
            ..Default::default()
        },
        ..Default::default()
    };
    let mut taken = Vec::new();
    let mut experiments = Vec::new();
    let n = loaded.len();
    for (i, l) in loaded.iter().enumerate() {
        let s = slug(&l.spec.name, &mut taken);
        observer.event(&Event::ExperimentStarted {
            index: i + 1,
            total: n,
            name: l.spec.name.clone(),
            data: l.spec.data.clone(),
        });
        let r = experiment(study, l, &s, &mut acc)?;
        observer.event(&Event::ExperimentFinished {
            index: i + 1,
            total: n,
            name: l.spec.name.clone(),
            model: r.model.as_ref().map(model_label),
        });
        experiments.push(r);
    }
    let models: Vec<(String, canalid_ident::PolyModel)> = experiments
        .iter()
        .filter_map(|e| e.model.as_ref().map(|m| (e.name.clone(), m.model())))
        .collect();
    let steps = steps_figure(&models).and_then(|fig| {
        acc.figure("figures/steps.svg".into(), &fig)
            .map_err(|err| acc.warnings.push(format!("no overlaid step figure: {err}")))
            .ok()
    });
    observer.event(&Event::Step {
        name: format!("model set over {n} experiment(s)"),
    });
    let (model_set, sets) = model_set(study, &experiments, &mut acc)?;
    let controller = match &study.controller {
        None => Outcome::Skipped {
            reason: "no [controller] in the study".into(),
        },
        Some(spec) => {
            observer.event(&Event::Step {
                name: "controller: PI by phase margin on the nominal identified model".into(),
            });
            controller(spec, &experiments, &model_set, &sets, &mut acc, observer)
        }
    };
    let closed_loop = virtual_canal_step(study, &mut acc, observer);
    let commands = commands(study, loaded, &experiments, &model_set, &controller, out);
    Ok(StudyReport {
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
        steps_figure: steps,
        model_set,
        controller,
        closed_loop,
        failures: acc.failures,
        warnings: acc.warnings,
        files: acc.files,
        commands,
        artifacts: acc.artifacts,
    })
}

/// `ARMAX na=2 nb=2 nc=2 nk=6`.
fn model_label(m: &ModelReport) -> String {
    format!(
        "{} {}",
        m.structure.name().to_uppercase(),
        m.orders.label(m.structure)
    )
}

fn experiment(
    study: &Study,
    l: &Loaded,
    slug: &str,
    acc: &mut Acc,
) -> Result<ExperimentResult, StudyError> {
    let e = &l.spec;
    let p = &l.prepared;
    let file = study.file.display().to_string();
    let channel = |key: &'static str, name: &str| {
        l.ds.channel(name).map_err(|source| StudyError::Data {
            file: file.clone(),
            line: e.line_of(key),
            experiment: e.name.clone(),
            key,
            estimation: None,
            source: Box::new(source),
        })
    };
    let raw_u = channel("input", &e.input)?;
    let raw_y = channel("output", &e.output)?;
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len().max(1) as f64;
    let summary = DataSummary {
        samples: p.y.len(),
        sample_time_s: p.sample_time_s,
        duration_s: (p.y.len().saturating_sub(1)) as f64 * p.sample_time_s,
        n_estimation: p.n_estimation,
        n_validation: p.y.len() - p.n_estimation,
        detrend: study.identify.detrend.name().to_string(),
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
        disturbances: None,
    };
    // The raw data first (issue 14): what the experiment was, before any model.
    if raw_u.len() == p.time_s.len() && raw_y.len() == p.time_s.len() {
        let split = p.time_s.get(p.n_estimation).copied();
        let fig = data_figure(
            &e.name,
            &p.time_s,
            (&e.input, raw_u),
            (&e.output, raw_y),
            split,
        );
        match acc.figure(format!("figures/data-{slug}.svg"), &fig) {
            Ok(path) => r.figures.data = Some(path),
            Err(err) => acc
                .warnings
                .push(format!("experiment `{}`: no data figure: {err}", e.name)),
        }
    }
    // Measured disturbances: identified jointly with the manipulated input, their effect
    // removed from the output, so that what follows is about the manipulated input.
    let compensated;
    let p = if l.others.is_empty() {
        p
    } else {
        match disturbances(study, l, slug, acc) {
            Ok((pc, info)) => {
                compensated = pc;
                r.disturbances = Some(info);
                &compensated
            }
            Err(reason) => {
                acc.failures.push(format!(
                    "experiment `{}`: the joint model of the inputs {} failed: {reason}",
                    e.name,
                    e.inputs.join(", ")
                ));
                r.search = Outcome::Failed { reason };
                return Ok(r);
            }
        }
    };
    let rec = Record {
        y: &p.y,
        u: &p.u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    };
    let spec = &study.identify;
    let opts = spec.options();
    let mut sr = match search_ranked(&rec, &spec.space, &opts, spec.rank_by) {
        Ok(sr) => sr,
        Err(err) => {
            let reason = err.to_string();
            acc.failures.push(format!(
                "experiment `{}`: the search failed: {reason}",
                e.name
            ));
            r.search = Outcome::Failed { reason };
            return Ok(r);
        }
    };
    if let Some(n) = &l.note {
        sr.best.warnings.push(n.clone());
        acc.warnings.push(n.clone());
    }
    // As `identify --search --continuous`.
    sr.best = sr.best.with_continuous_or_warning();
    if sr.best.continuous.is_none() {
        // The model set needs a continuous reading: fall back to the best admissible
        // candidate that has one, and say so.
        let chosen = format!(
            "{} {}",
            sr.best.structure.name().to_uppercase(),
            sr.best.orders.label(sr.best.structure)
        );
        let found = fallback_with_continuous(&sr, |c| {
            canalid_ident::identify(&rec, c.structure, c.orders, &opts)
                .ok()
                .map(ModelReport::with_continuous_or_warning)
                .filter(|m| m.continuous.is_some())
        });
        if let Some((m, rank)) = found {
            acc.warnings.push(format!(
                "experiment `{}`: the chosen {chosen} has no continuous equivalent; the study uses {} {} (rank {rank}), the best admissible model that has one",
                e.name,
                m.structure.name().to_uppercase(),
                m.orders.label(m.structure)
            ));
            sr.best = m;
            sr.best_rank = rank;
        }
    }
    // A model for control has a determined gain: the best admissible candidate that has
    // one (and a continuous reading), or no model at all.
    let mut gain_failure = None;
    if let Some(why) = sr.best.undetermined_gain_reason() {
        let chosen = format!(
            "{} {}",
            sr.best.structure.name().to_uppercase(),
            sr.best.orders.label(sr.best.structure)
        );
        let found = fallback_with_continuous(&sr, |c| {
            if c.free_response_dominates == Some(true) || !c.converged {
                return None;
            }
            canalid_ident::identify(&rec, c.structure, c.orders, &opts)
                .ok()
                .map(ModelReport::with_continuous_or_warning)
                .filter(|m| m.continuous.is_some() && m.undetermined_gain_reason().is_none())
        });
        match found {
            Some((m, rank)) => {
                acc.warnings.push(format!(
                    "experiment `{}`: the chosen {chosen} does not determine its gain ({why}); the study uses {} {} (rank {rank}), the best admissible candidate whose gain is determined",
                    e.name,
                    m.structure.name().to_uppercase(),
                    m.orders.label(m.structure)
                ));
                sr.best = m;
                sr.best_rank = rank;
            }
            None => {
                gain_failure = Some(format!(
                    "the record does not determine the gain: the chosen {chosen} has {why}, and no admissible candidate has a determined gain. {}",
                    gain_diagnosis(p, &sr.best)
                ));
            }
        }
    }
    sr.best = sr.best.with_preparation(
        study.identify.detrend.name(),
        mean(&p.u_offset[..p.n_estimation.min(p.u_offset.len()).max(1)]),
        mean(&p.y_offset[..p.n_estimation.min(p.y_offset.len()).max(1)]),
    );
    if gain_failure.is_some() {
        sr.best.continuous = None;
    }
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
        acc.warnings.push(format!(
            "experiment `{}`: the estimate of the chosen {label} did not converge ({})",
            e.name, model.estimation.stop_description
        ));
    }
    if !model.residual_tests.pass {
        acc.warnings.push(format!(
            "experiment `{}`: the chosen {label} fails the residual tests (whiteness {}, independence {})",
            e.name,
            if model.residual_tests.whiteness.pass { "pass" } else { "fail" },
            if model.residual_tests.independence.pass { "pass" } else { "fail" }
        ));
    }
    for w in &model.warnings {
        acc.warnings.push(format!("experiment `{}`: {w}", e.name));
    }
    r.continuous = if let Some(reason) = gain_failure {
        acc.failures
            .push(format!("experiment `{}`: {reason}", e.name));
        Outcome::Failed { reason }
    } else if model.continuous.is_some() {
        Outcome::Ok(Done {})
    } else {
        let reason = model
            .warnings
            .iter()
            .find_map(|w| w.strip_prefix(NO_CONTINUOUS_WARNING))
            .unwrap_or("no continuous equivalent")
            .to_string();
        acc.failures.push(format!(
            "experiment `{}`: the chosen {label} has no continuous equivalent: {reason}",
            e.name
        ));
        Outcome::Failed { reason }
    };
    // The figures of `identify --plot`, on the data less the offset the fit estimated.
    let per = best_per_structure(&rec, &spec.structures, &sr, &opts);
    let shifted_p;
    let (p, rec) = if model.fitted_output_offset() != 0.0 {
        shifted_p = model.shifted(p, false);
        let rec = Record {
            y: &shifted_p.y,
            ..rec
        };
        (&shifted_p, rec)
    } else {
        (p, rec)
    };
    let (mut compare, residuals) = comparison(p, &rec, &per, &model);
    label_compare(&mut compare, &e.output);
    match render_svg(&compare).and_then(|c| Ok((c, render_svg(&residuals)?))) {
        Ok((c, res)) => {
            for (path, svg) in [
                (format!("figures/compare-{slug}.svg"), c),
                (format!("figures/compare-{slug}-residuals.svg"), res),
            ] {
                acc.files.figures.push(path.clone());
                acc.artifacts.push(Artifact {
                    path,
                    content: ArtifactContent::Svg(svg),
                });
            }
            r.figures.compare = Some(format!("figures/compare-{slug}.svg"));
            r.figures.residuals = Some(format!("figures/compare-{slug}-residuals.svg"));
        }
        Err(err) => acc.warnings.push(format!(
            "experiment `{}`: no comparison figure: {err}",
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
        // From the model's own time scale: a lab canal settling in a minute does not get a
        // four-hour axis.
        let horizon = pm.step_horizon_s();
        match uncertainty(&pm, &cov, u.confidence, u.samples, horizon, &[], u.seed) {
            None => Outcome::Failed {
                reason: "the covariance is not positive definite".into(),
            },
            Some(ur) => {
                match acc.figure(
                    format!("figures/step-band-{slug}.svg"),
                    &band_figure(&ur, &e.name),
                ) {
                    Ok(path) => r.figures.step_band = Some(path),
                    Err(err) => acc.warnings.push(format!(
                        "experiment `{}`: no step-band figure: {err}",
                        e.name
                    )),
                }
                match acc.figure(
                    format!("figures/bode-band-{slug}.svg"),
                    &bode_band_figure(&ur, &e.name),
                ) {
                    Ok(path) => r.figures.bode_band = Some(path),
                    Err(err) => acc.warnings.push(format!(
                        "experiment `{}`: no Bode-band figure: {err}",
                        e.name
                    )),
                }
                if ur.unstable_samples > 0 {
                    acc.warnings.push(format!(
                        "experiment `{}`: {} of {} parameter vectors drawn from the ellipsoid give an unstable model (left out of the band)",
                        e.name, ur.unstable_samples, ur.samples
                    ));
                }
                Outcome::Ok(ur)
            }
        }
    };
    if let Outcome::Failed { reason } = &r.uncertainty {
        acc.failures
            .push(format!("experiment `{}`: no uncertainty: {reason}", e.name));
    }
    r.model_file = Some(acc.json(format!("models/{slug}.json"), &model)?);
    r.model = Some(model);
    Ok(r)
}

/// The joint model of an experiment's inputs ([`DisturbanceModel`]) and the prepared record
/// with the disturbances' simulated responses removed from the output. The error is the
/// reason, for the report.
fn disturbances(
    study: &Study,
    l: &Loaded,
    slug: &str,
    acc: &mut Acc,
) -> Result<(Prepared, DisturbanceModel), String> {
    let (e, p) = (&l.spec, &l.prepared);
    let mut columns = vec![p.u.clone()];
    columns.extend(l.others.iter().cloned());
    let u = Inputs::from_columns(columns).map_err(|err| err.to_string())?;
    let m = u.n_inputs();
    let rec = MisoRecord {
        y: &p.y,
        u: &u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    };
    let sp = &study.identify.space;
    // A disturbance enters where it is measured: its delay is searched from 0.
    let mut nk = vec![sp.nk.clone()];
    nk.extend(std::iter::repeat_n(0..=*sp.nk.end(), m - 1));
    let space = MisoSearchSpace {
        structures: sp.structures.clone(),
        na: sp.na.clone(),
        nb: vec![sp.nb.clone(); m],
        nc: sp.nc.clone(),
        nd: sp.nd.clone(),
        nf: vec![sp.nf.clone(); m],
        nk,
    };
    let sr = search_miso(&rec, &space, &e.inputs, 25, study.identify.max_iterations)
        .map_err(|err| err.to_string())?;
    let best = sr.best;
    let model = best.model();
    let mut y = p.y.clone();
    for i in 1..m {
        for (yt, v) in y.iter_mut().zip(model.channel_response(i, u.column(i))) {
            *yt -= v;
        }
    }
    let label = format!(
        "{} {}",
        best.structure.name().to_uppercase(),
        model.orders.label(best.structure)
    );
    let gains: Vec<f64> = (0..m).map(|i| model.channel(i).static_gain()).collect();
    acc.warnings.push(format!(
        "experiment `{}`: the measured disturbance(s) {} were identified jointly with `{}` ({label}, validation FIT {}); their simulated effect is removed from the output, and the model of `{}` is identified on what remains",
        e.name,
        e.inputs[1..]
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", "),
        e.input,
        best.fit_percent
            .validation
            .map_or("-".to_string(), |f| format!("{f:.1} %")),
        e.input
    ));
    let nk = best.orders.nk.clone();
    let fit_validation = best.fit_percent.validation;
    let n_candidates = sr.candidates.len();
    let model_file = acc
        .json(format!("models/{slug}-joint.json"), &best)
        .map_err(|err| err.to_string())?;
    Ok((
        Prepared { y, ..p.clone() },
        DisturbanceModel {
            inputs: e.inputs.clone(),
            label,
            nk,
            static_gains: gains,
            fit_validation,
            n_candidates,
            model_file: Some(model_file),
        },
    ))
}

/// The unit step of a model with its confidence band (as `canalid uncertainty --plot`).
fn band_figure(r: &UncertaintyReport, name: &str) -> Figure {
    let pct = (100.0 * r.probability).round();
    let x = &r.step.x;
    let s = |label: &str, y: &[f64]| Series {
        label: label.into(),
        x: x.clone(),
        y: y.to_vec(),
    };
    let axis = TimeAxis::for_times(x);
    Figure::Line(
        LinePlot {
            title: format!("{name}: unit step response with its {pct} % band"),
            x_label: "Time (s)".into(),
            y_label: "Output per unit input".into(),
            series: vec![
                s("nominal step", &r.step.nominal),
                s(&format!("lower {pct} % bound"), &r.step.lower),
                s(&format!("upper {pct} % bound"), &r.step.upper),
            ],
            vlines: vec![],
        }
        .with_time_axis(&axis),
    )
}

/// The sets a controller can be checked on: the identified set (every experiment's
/// identified model and the samples of its ellipsoid, [`modelset::identified_set`]) and the
/// box of eq. (20)'s ranges (centre and corners, as `robust --modelset --modelset-box`).
#[derive(Default)]
struct Sets {
    /// The identified set, when some experiment has a model.
    identified: Option<modelset::IdentifiedSet>,
    /// Its evaluated members in continuous time (the first experiment's model first).
    identified_members: Vec<(String, Tf)>,
    /// The members of the box, when the ranges are one.
    box_members: Option<Vec<(String, Tf)>>,
}

/// The model set of `canalid modelset`: the identified set and the eq. (20) reading with
/// the members of its box.
fn model_set(
    study: &Study,
    experiments: &[ExperimentResult],
    acc: &mut Acc,
) -> Result<(Outcome<ModelSetResult>, Sets), StudyError> {
    let mut sets = Sets::default();
    let with_model: Vec<OperatingPoint> = experiments
        .iter()
        .filter_map(|e| {
            Some(OperatingPoint {
                label: e.name.clone(),
                data: e.data_path.clone(),
                model: e.model.clone()?,
            })
        })
        .collect();
    let u = &study.uncertainty;
    let sampling = modelset::Sampling {
        samples_per_point: u.set_samples,
        confidence: u.confidence,
        seed: u.seed,
    };
    if !with_model.is_empty() {
        match modelset::identified_set(&with_model, &sampling) {
            Ok(id) => {
                for (name, c) in id.members() {
                    match c.to_tf() {
                        Ok(tf) => sets.identified_members.push((name.to_string(), tf)),
                        Err(err) => acc
                            .warnings
                            .push(format!("model set: `{name}` left out: {err}")),
                    }
                }
                if !id.excluded.is_empty() {
                    acc.warnings.push(format!(
                        "model set: {} of its {} models are not evaluated (no continuous equivalent, or unstable): {}",
                        id.excluded.len(),
                        id.models.len(),
                        id.excluded.join("; ")
                    ));
                }
                for w in &id.warnings {
                    acc.warnings.push(format!("model set: {w}"));
                }
                sets.identified = Some(id);
            }
            Err(err) => acc
                .failures
                .push(format!("model set: no identified set: {err}")),
        }
    }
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
        acc.failures.push(format!("model set: {reason}"));
        return Ok((Outcome::Skipped { reason }, sets));
    }
    let mut set = match modelset::build(study.uncertainty.confidence, with_model) {
        Ok(set) => set,
        Err(err) => {
            let reason = err.to_string();
            acc.failures.push(format!("model set: {reason}"));
            return Ok((Outcome::Failed { reason }, sets));
        }
    };
    set.identified = sets.identified.clone();
    let file = acc.json("models/modelset.json".into(), &set)?;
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
    sets.box_members = match box_members(&b, None) {
        Ok(v) => Some(v),
        Err(err) => {
            acc.warnings.push(format!(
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
            file,
        }),
        sets,
    ))
}

/// `N(s)/D(s) e^{-tau s}` from descending coefficients.
/// The first candidate after the chosen one, in rank order, that is admissible (or ranked
/// with `allow_unstable`) and for which `with_continuous` gives a model with a continuous
/// reading, with its rank. At most 50 candidates are tried (each is estimated again).
/// Why a record may not determine a model's gain, and the experiment that would: the
/// estimation part's length against the model's slowest time constant, the input's
/// excitation and the noise against the output's variation.
fn gain_diagnosis(p: &Prepared, m: &ModelReport) -> String {
    let ne = p.n_estimation.min(p.y.len()).max(1);
    let ts = p.sample_time_s;
    let var = |x: &[f64]| {
        let mu = x.iter().sum::<f64>() / x.len().max(1) as f64;
        x.iter().map(|v| (v - mu) * (v - mu)).sum::<f64>() / x.len().max(1) as f64
    };
    let u = &p.u[..ne];
    let switches = u.windows(2).filter(|w| w[0] != w[1]).count();
    let pm = m.model();
    let r = canalid_lti::poly::max_root_modulus(&pm.g_denominator());
    let tau = if r > 0.0 && r < 1.0 {
        -ts / r.ln()
    } else {
        f64::INFINITY
    };
    let duration = ne as f64 * ts;
    let snr = var(&p.y[..ne]) / m.noise_variance.max(f64::MIN_POSITIVE);
    let mut causes = Vec::new();
    if duration < 10.0 * tau {
        causes.push(format!(
            "the estimation part ({duration:.0} s) is shorter than 10 times the slowest time constant ({tau:.0} s)"
        ));
    }
    if switches < 10 {
        causes.push(format!("the input switches only {switches} times"));
    }
    if snr < 10.0 {
        causes.push(format!(
            "the output varies only {snr:.1} times its noise variance"
        ));
    }
    if causes.is_empty() {
        causes.push("the model's orders let a slow pole and a zero trade the gain".into());
    }
    format!(
        "Likely causes: {}. An experiment that would: a longer record (several times the settling time) with a PRBS whose longest hold covers the settling (`canalid design prbs`), at an amplitude well above the noise",
        causes.join("; ")
    )
}

fn fallback_with_continuous(
    sr: &canalid_ident::SearchReport,
    mut with_continuous: impl FnMut(&canalid_ident::search::Candidate) -> Option<ModelReport>,
) -> Option<(ModelReport, usize)> {
    sr.candidates
        .iter()
        .filter(|c| c.rank != sr.best_rank && c.error.is_none())
        .filter(|c| c.admissible == Some(true) || (sr.allow_unstable && c.admissible.is_some()))
        .take(50)
        .find_map(|c| with_continuous(c).map(|m| (m, c.rank)))
}

fn tf_of(c: &canalid_ident::continuous::ContinuousTf) -> Option<Tf> {
    c.to_tf().ok()
}

/// A horizon rounded up to two significant digits (so that it can be typed again).
fn round_up(t: f64) -> f64 {
    if !(t.is_finite() && t > 0.0) {
        return t;
    }
    let unit = 10f64.powf(t.log10().floor() - 1.0);
    (t / unit).ceil() * unit
}

fn controller(
    spec: &ControllerSpec,
    experiments: &[ExperimentResult],
    model_set: &Outcome<ModelSetResult>,
    sets: &Sets,
    acc: &mut Acc,
    observer: &mut impl Observe,
) -> Outcome<ControllerResult> {
    let first = &experiments[0];
    let Some((m, c)) = first
        .model
        .as_ref()
        .and_then(|m| Some((m, m.continuous.as_ref()?)))
    else {
        let reason = format!(
            "the nominal experiment `{}` has no identified model with a continuous equivalent (its search or its continuous reading failed)",
            first.name
        );
        acc.failures.push(format!("controller: {reason}"));
        return Outcome::Failed { reason };
    };
    // `canalid tune pi --model`: the identified model itself, zero and delay kept.
    let g0 = match c.transfer_function.to_tf() {
        Ok(g) => g,
        Err(err) => {
            let reason = format!("the nominal model's continuous equivalent is not valid: {err}");
            acc.failures.push(format!("controller: {reason}"));
            return Outcome::Failed { reason };
        }
    };
    let why = canalid_ident::continuous::sopdt_degenerate(c, m.sample_time_s);
    let nominal_plant = NominalPlant {
        experiment: first.name.clone(),
        model: model_label(m),
        kind: "the exact zero-order-hold continuous equivalent of the identified model, zeros and delay kept".into(),
        gain: c.gain,
        delay_s: c.delay_s,
        expression: g0.to_expression(),
        closest_sopdt: c.sopdt.as_ref().map(|s| SopdtReading {
            gain: s.gain,
            time_constants_s: s.time_constants_s,
            delay_s: s.delay_s,
            fit_error: s.fit_error,
            degenerate: why.is_some(),
            why_degenerate: why.clone(),
        }),
        time_constants_s: c.sopdt.as_ref().map(|s| s.time_constants_s),
        fit_error: c.sopdt.as_ref().map(|s| s.fit_error),
    };
    let band = spec.band;
    // `canalid tune pi --model`.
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
            margins: canalid_design::margins::margins(&t.best.tf().mul(&g0))
                .ok()
                .as_ref()
                .map(MarginsSummary::from),
            sweep: t.sweep,
        }),
        Err(err) => {
            let reason = format!("no PI on the nominal identified model: {err}");
            acc.failures.push(format!("controller: {reason}"));
            Outcome::Failed { reason }
        }
    };
    // The set of the checks and of the robust tuning.
    let (set, check_set): (Option<&[(String, Tf)]>, CheckSet) = if spec.modelset_box {
        let b = sets.box_members.as_deref();
        (
            b,
            CheckSet {
                kind: "box".into(),
                definition: "the centre and the corners of the box of eq. (20)'s ranges, K e^(-tau s)/((T1 s+1)(T2 s+1)) (modelset_box = true)".into(),
                n_models: b.map_or(0, |b| b.len()),
                n_evaluated: b.map_or(0, |b| b.len()),
                excluded: vec![],
                warnings: vec![],
            },
        )
    } else {
        let id = sets.identified.as_ref();
        let members = &sets.identified_members;
        (
            (!members.is_empty()).then_some(members.as_slice()),
            CheckSet {
                kind: "identified".into(),
                definition: id
                    .map(|i| i.definition.clone())
                    .unwrap_or_else(|| "no identified set".into()),
                n_models: id.map_or(0, |i| i.models.len()),
                n_evaluated: members.len(),
                excluded: id.map(|i| i.excluded.clone()).unwrap_or_default(),
                warnings: id.map(|i| i.warnings.clone()).unwrap_or_default(),
            },
        )
    };
    // `canalid tune pi --robust --modelset`.
    if spec.robust && set.is_some() {
        observer.event(&Event::Step {
            name: format!(
                "controller: robust PI, {} candidates on {} members",
                spec.wcs.len() * spec.design_pms_deg.len(),
                set.map_or(0, |s| s.len())
            ),
        });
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
                acc.failures.push(format!("controller: {reason}"));
                Outcome::Failed { reason }
            }
        }
    } else {
        let reason = if spec.modelset_box {
            format!(
                "the box of the model set is not available ({})",
                model_set.reason().unwrap_or("its ranges are not a box")
            )
        } else {
            "no identified model can be evaluated".to_string()
        };
        acc.failures
            .push(format!("controller: robust PI skipped: {reason}"));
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
    let mut pis: Vec<(String, String, f64, f64)> = Vec::new();
    if let Some(p) = nominal_pi.ok() {
        pis.push(("nominal_pi".into(), "nominal PI".into(), p.kp, p.ki));
    }
    if let Some(p) = robust_pi.ok() {
        pis.push(("robust_pi".into(), "robust PI".into(), p.kp, p.ki));
    }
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
    observer.event(&Event::Step {
        name: "controller: evaluation over the model set and the operating points".into(),
    });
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
                        acc.warnings.push(format!(
                            "the {cname} is unstable on {n_unstable} of the {} members of the {what}",
                            members.len()
                        ));
                    } else if !r.worst.all_settled {
                        acc.warnings.push(format!(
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
                    acc.failures
                        .push(format!("controller: the {cname} on the {what}: {reason}"));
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
        let title = format!("{cname} {}", pi_text(*kp, *ki));
        panels.push(step_panel(&title, c, set, &operating, t_end));
    }
    observer.event(&Event::Step {
        name: "controller: figures".into(),
    });
    let mut figs = Vec::new();
    if !panels.is_empty() {
        match acc.figure("figures/closed-loop.svg".into(), &Figure::Stacked(panels)) {
            Ok(path) => figs.push(path),
            Err(err) => acc.warnings.push(format!("no closed-loop figure: {err}")),
        }
    }
    if let Some(p) = nominal_pi.ok() {
        let pts: Vec<(f64, f64)> = p
            .sweep
            .iter()
            .filter_map(|s| s.settling_time_s.map(|v| (s.wc, v)))
            .collect();

        let plot = LinePlot {
            title: format!(
                "settling time ({} % band) against w_c, PM {}° on the nominal identified model",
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
        match acc.figure("figures/tune-sweep.svg".into(), &Figure::Line(plot)) {
            Ok(path) => figs.push(path),
            Err(err) => acc.warnings.push(format!("no tuning-sweep figure: {err}")),
        }
    }
    let verdict = crate::verdict::judge(
        crate::verdict::Specification {
            phase_margin_deg: spec.phase_margin_deg,
            gain_margin: spec.gain_margin,
        },
        &pis,
        &evaluations,
    );
    if verdict.recommended.is_none() {
        acc.failures.push(format!(
            "controller: no recommendation: {}",
            verdict.summary
        ));
    }
    // The loop of the recommended PI (else of the first PI, named as such): its control
    // signal on every identified model, its Bode and Nyquist diagrams on the nominal one.
    let shown = pis
        .iter()
        .find(|p| Some(&p.0) == verdict.recommended.as_ref())
        .or(pis.first());
    let shown = shown
        .and_then(|(_, name, kp, ki)| Some((name, canalid_design::tune::pi_tf(*kp, *ki).ok()?)));
    if let (Some((name, c)), false) = (shown, operating.is_empty()) {
        let t_end = evaluations
            .iter()
            .find(|e| &e.controller_name == name)
            .map_or(0.0, |e| e.t_end_s);
        let label = if verdict.recommended.is_some() {
            format!("recommended {name}")
        } else {
            format!("{name} (not recommended)")
        };
        match crate::figures::controller_figures(&label, &c, &operating, t_end.max(1.0)) {
            Ok((control, bode, nyquist)) => {
                let mut draw = |file: &str, fig: &Figure| match acc.figure(file.into(), fig) {
                    Ok(path) => figs.push(path),
                    Err(err) => acc.warnings.push(format!("no figure {file}: {err}")),
                };
                draw("figures/control.svg", &control);
                if let Some(b) = &bode {
                    draw("figures/loop-bode.svg", b);
                }
                draw("figures/loop-nyquist.svg", &nyquist);
            }
            Err(err) => acc
                .warnings
                .push(format!("no loop figures of the {label}: {err}")),
        }
    }
    Outcome::Ok(ControllerResult {
        phase_margin_deg: spec.phase_margin_deg,
        band,
        wc: spec.wc,
        wc_step: spec.wc_step,
        nominal_plant,
        nominal_pi,
        robust_pi,
        recommended: verdict.recommended.clone(),
        verdict,
        check_set,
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
                flags.push(format!("{flag} {}", range_text(v)));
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
            format!("--structure {}", i.structure_list()),
        ];
        orders(&mut f);
        f.push(format!(
            "--search --split {} --detrend {} --rank-by {} --max-iterations {}{} --continuous",
            i.split,
            i.detrend,
            i.rank_by_name(),
            i.max_iterations,
            if e.resample { " --resample" } else { "" }
        ));
        if let Some(d) = &r.disturbances {
            // The joint search first; the study's search is then on the output with the
            // disturbances' responses removed, which no single command reproduces.
            let nk_hi = *i.space.nk.end();
            let mut g = vec![
                format!(
                    "canalid identify --data {}",
                    quote(&e.data.to_string_lossy())
                ),
                format!(
                    "--input {} --output {} {}",
                    quote(&d.inputs.join(",")),
                    quote(&e.output),
                    time(e)
                ),
                format!("--structure {}", i.structure_list()),
            ];
            let mut per = Vec::new();
            orders(&mut per);
            for flag in per {
                if flag.starts_with("--nk") {
                    let mut nks = vec![range_text(&i.space.nk)];
                    nks.extend(std::iter::repeat_n(
                        format!("0..{nk_hi}"),
                        d.inputs.len() - 1,
                    ));
                    g.push(format!("--nk {}", nks.join(",")));
                } else {
                    g.push(flag);
                }
            }
            g.push(format!(
                "--search --split {} --detrend {} --max-iterations {}",
                i.split, i.detrend, i.max_iterations
            ));
            v.push(CommandLine {
                step: format!("joint model of `{}` and its measured disturbances", e.name),
                command: g.join(" "),
            });
        }
        v.push(CommandLine {
            step: if r.disturbances.is_some() {
                format!(
                    "identify `{}` (the study runs it on the output less the disturbances' simulated responses)",
                    e.name
                )
            } else {
                format!("identify `{}`", e.name)
            },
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
            i.structure_list()
        ));
        orders(&mut f);
        f.push(format!(
            "--search --split {} --detrend {} --rank-by {} --confidence {} --samples {} --seed {}",
            i.split,
            i.detrend,
            i.rank_by_name(),
            study.uncertainty.confidence,
            study.uncertainty.set_samples,
            study.uncertainty.seed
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
        let nominal_file = experiments[0]
            .model_file
            .as_ref()
            .map(|f| quote(&out.join(f).to_string_lossy()));
        if let (Some(_), Some(f)) = (c.nominal_pi.ok(), &nominal_file) {
            v.push(CommandLine {
                step: "nominal PI".into(),
                command: format!(
                    "canalid tune pi --model {f} --phase-margin {} {grid}",
                    c.phase_margin_deg
                ),
            });
        }
        let box_flag = if c.check_set.kind == "box" {
            " --modelset-box"
        } else {
            ""
        };
        let set_file = model_set
            .ok()
            .map(|m| quote(&out.join(&m.file).to_string_lossy()));
        if let (Some(_), Some(set_file), Some(spec)) =
            (c.robust_pi.ok(), &set_file, study.controller.as_ref())
        {
            v.push(CommandLine {
                step: "robust PI".into(),
                command: format!(
                    "canalid tune pi --robust --modelset {set_file}{box_flag} --plant {plant} --phase-margin {}{} --design-pm {}..{} --design-pm-step {} {grid}",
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
                ("model set", Some(f)) => format!("--modelset {f}{box_flag}"),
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

/// The `[closed_loop]` step ([`crate::closed_loop_step`]); its figure is kept as
/// `figures/canal-closed-loop.svg`.
fn virtual_canal_step(
    study: &Study,
    acc: &mut Acc,
    observer: &mut impl Observe,
) -> Outcome<crate::closed_loop_step::ClosedLoopResult> {
    let Some(spec) = &study.closed_loop else {
        return Outcome::Skipped {
            reason: "no [closed_loop] in the study".into(),
        };
    };
    observer.event(&Event::Step {
        name: format!(
            "closed loop: test `{}` on the virtual canal `{}` ({} tuning)",
            spec.test, spec.scenario, spec.tune
        ),
    });
    match crate::closed_loop_step::run(spec) {
        Ok((mut r, fig)) => {
            match acc.figure("figures/canal-closed-loop.svg".into(), &fig) {
                Ok(path) => r.figure = Some(path),
                Err(w) => acc.warnings.push(format!("closed loop: no figure ({w})")),
            }
            Outcome::Ok(r)
        }
        Err(reason) => {
            acc.failures.push(format!("closed loop: {reason}"));
            Outcome::Failed { reason }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::slug;

    #[test]
    fn slugs_are_file_names_of_bounded_length_and_unique() {
        let mut taken = Vec::new();
        let long = "x".repeat(300);
        let a = slug(&long, &mut taken);
        let b = slug(&long, &mut taken);
        assert_eq!(a.len(), 64);
        assert_eq!(b, format!("{a}-2"));
        assert_eq!(slug("Q = 3.5 m3/s", &mut taken), "Q---3-5-m3-s");
        // A multi-byte name is cut on characters, not bytes.
        let c = slug(&"é".repeat(100), &mut taken);
        assert_eq!(c.chars().count(), 64);
    }
}
