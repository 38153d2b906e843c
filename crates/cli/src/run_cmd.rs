//! `canalid run STUDY.toml`: the study of [`canalid_study`] behind a command line.
//!
//! The command checks its own arguments (the output folder, `--json FILE`) before anything
//! else, then reads the study ([`Study::from_toml`]), runs it ([`Study::run`]) with progress
//! lines on stderr, writes the report ([`StudyReport::write`]) and prints a summary. Exit
//! codes: 2 for a study or data file that is wrong (nothing is written), 1 when a step
//! failed (after the report is written). The study format and the keys of `report.json`
//! are in `crates/cli/STUDY.md`.

use crate::bad_input;
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_study::{Event, Observe, RunOptions, Study, StudyError, StudyReport};
use std::path::{Path, PathBuf};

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
    /// Write into an --out folder that holds files canalid did not write (or edited since):
    /// without it such a folder is refused, so that nothing of the user's is replaced.
    #[arg(long)]
    pub force: bool,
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

/// A study error as the command line reports it: the study or its data are bad input
/// (exit code 2); a report that cannot be written is a failure (exit code 1).
fn study_error(e: StudyError) -> anyhow::Error {
    if e.is_input_error() {
        bad_input(e.to_string())
    } else {
        anyhow::Error::new(e)
    }
}

/// `canalid run`.
pub fn run(a: RunArgs) -> Result<()> {
    let out = a.out.clone().unwrap_or_else(|| default_out(&a.study));
    let quiet = a.json.as_deref() == Some("-");
    check_folder(&out, &canalid_study::report::REPORT_NAMES, a.force, "--out")?;
    let report = run_study(&a.study, &out, a.json.as_deref(), quiet, &[])?;
    finish(&report, &out)
}

/// [`canalid_report::folder::check_folder`] with the flag's name and the way out.
pub(crate) fn check_folder(dir: &Path, own: &[&str], force: bool, flag: &str) -> Result<()> {
    use canalid_report::folder::FolderError;
    canalid_report::folder::check_folder(dir, own, force).map_err(|e| match e {
        FolderError::NotAFolder { .. } => bad_input(format!(
            "{flag} {}: is a file, not a folder, so canalid cannot create the folder there; choose another path",
            dir.display()
        )),
        e => bad_input(format!("{flag} {}: {e} (--force)", dir.display())),
    })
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
pub(crate) fn finish(report: &StudyReport, out: &Path) -> Result<()> {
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

/// Progress on stderr: on a terminal, a bar over the experiments (with the time spent and
/// the time left) and a spinner with the elapsed time through the steps after them, so that a
/// long robust tuning is never silent; elsewhere (a log, CI), plain lines with the time since
/// the process started.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
}

impl Progress {
    fn new() -> Progress {
        use std::io::IsTerminal;
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = indicatif::ProgressBar::new(0);
            b.enable_steady_tick(std::time::Duration::from_millis(200));
            b
        });
        Progress { bar }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

impl Observe for Progress {
    fn event(&mut self, e: &Event) {
        let Some(bar) = &self.bar else {
            // The end of an experiment is the start of the next line; it is not repeated.
            if !matches!(e, Event::ExperimentFinished { .. }) {
                progress(&e.to_string());
            }
            return;
        };
        match e {
            Event::ExperimentStarted { index, total, .. } => {
                bar.set_style(
                    indicatif::ProgressStyle::with_template(
                        "[{elapsed_precise}] {bar:30} {pos}/{len} experiments, {eta} left: {msg}",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                bar.set_length(*total as u64);
                bar.set_position(*index as u64 - 1);
                bar.set_message(e.to_string());
            }
            Event::ExperimentFinished { index, .. } => {
                bar.set_position(*index as u64);
                bar.println(e.to_string());
            }
            _ => {
                bar.set_style(
                    indicatif::ProgressStyle::with_template("[{elapsed_precise}] {spinner} {msg}")
                        .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
                );
                bar.set_message(e.to_string());
            }
        }
    }
}

fn progress(msg: &str) {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    let t0 = START.get_or_init(std::time::Instant::now);
    eprintln!("[{:6.1} s] {msg}", t0.elapsed().as_secs_f64());
}

/// Checks the arguments, runs the study, writes the report into `out` (and `json`), prints
/// a summary unless `quiet`, and returns the report.
pub(crate) fn run_study(
    study_file: &Path,
    out: &Path,
    json: Option<&str>,
    quiet: bool,
    also_own: &[&str],
) -> Result<StudyReport> {
    check_out_dir(out)?;
    if let Some(j) = json.filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    let t0 = std::time::Instant::now();
    let study = Study::from_toml(study_file).map_err(study_error)?;
    let options = RunOptions {
        out_dir: out.to_path_buf(),
    };
    let report = study
        .run(&options, &mut Progress::new())
        .map_err(study_error)?;
    progress("writing the report");
    report.write_owning(out, also_own).map_err(study_error)?;
    if let Some(j) = json {
        emit_json(j, &report)?;
    }
    if !quiet {
        crate::output::stdout(&canalid_study::html::summary(&report));
        say!(
            "Report: {} (every number in {}; {:.1} s)",
            out.join("report.html").display(),
            out.join("report.json").display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(report)
}
