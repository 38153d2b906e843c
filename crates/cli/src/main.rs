//! `canalid`: identification for control of irrigation canals.
//!
//! Exit codes: 0 success, 1 the analysis failed, 2 bad usage or bad input.

/// `println!` that survives a closed pipe (see [`output::stdout`]).
macro_rules! say {
    ($($t:tt)*) => {
        $crate::output::stdout(&format!("{}\n", format!($($t)*)))
    };
}

mod canal_cmd;
mod canal_control_cmd;
mod canal_serve_cmd;
mod controller_cmd;
mod convert_cmd;
mod demo;
mod design_cmd;
mod design_loop_cmd;
mod identify_cmd;
mod limits;
mod loop_cmd;
mod miso_cmd;
mod model_cmd;
mod modelset_cmd;
mod output;
mod recursive_cmd;
mod robust_cmd;
mod run_cmd;
mod shell_cmd;
mod ss_cmd;
mod steptest_cmd;
mod tito_cmd;
mod tito_fit_cmd;
mod uncertainty_cmd;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

/// Identification for control of irrigation canals: from an experiment on a canal pool to a
/// validated model with its uncertainty.
#[derive(Parser, Debug)]
#[command(name = "canalid", version, about, long_about = None)]
pub(crate) struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Multiply every work and memory limit of the command (counts, sizes, durations
    /// checked before any allocation) by FACTOR, 1 to 1024 (default 1: about 1 GiB).
    #[arg(long, global = true, value_name = "FACTOR", default_value_t = 1.0)]
    budget: f64,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Identify a polynomial model (ARX, OE, ARMAX, BJ) from experiment data, or search
    /// structures, orders and delays.
    Identify(Box<identify_cmd::IdentifyArgs>),
    /// Design an experiment signal (paper 000's PRBS, maximum-length PRBS, step) and check its
    /// spectrum against a target model's bandwidth.
    Design(design_cmd::DesignArgs),
    /// Analyse a step test: delay, and FOPDT, SOPDT and integrator-delay models fitted by
    /// output error, with standard deviations (paper 000, sec. 3.1).
    Steptest(steptest_cmd::SteptestArgs),
    /// Identify one experiment per operating point (e.g. low, nominal and high flow) and give
    /// the ranges of K, T1, T2 and the delay: the model set of paper 000's eq. (20).
    Modelset(Box<modelset_cmd::ModelsetArgs>),
    /// The model set of an identified model (eq. 2 of paper 000): confidence bands on the
    /// step and frequency responses, ellipses of parameter pairs.
    Uncertainty(uncertainty_cmd::UncertaintyArgs),
    /// Convert identified models (d2c: discrete to continuous time).
    Convert(convert_cmd::ConvertArgs),
    /// The virtual canal: ID/IDZ models from geometry, steady profiles, and experiments on a
    /// simulated canal (Saint-Venant, Preissmann scheme) written in the format of `identify`.
    Canal(Box<canal_cmd::CanalArgs>),
    /// Simulate a continuous or fractional-order model with delay (step, impulse or input
    /// file), or a built-in two-input model of paper 001.
    Simulate(Box<model_cmd::SimulateArgs>),
    /// Frequency response (magnitude, unwrapped phase with the delay) and Bode figures.
    Freq(Box<model_cmd::FreqArgs>),
    /// Fit a continuous or fractional-order model with delay to a response by the index E of
    /// paper 001's eq. (3) or by output error.
    Fit(Box<model_cmd::FitArgs>),
    /// Closed-loop unit step of C(s) G(s) under unity feedback (delays exact): step metrics,
    /// margins.
    Step(Box<design_loop_cmd::StepArgs>),
    /// Frequency-domain analysis of the loop C(s) G(s) (delays exact): margins, crossovers,
    /// Ms, Mt, bandwidth, L, S, T, CS, Bode and Nyquist figures.
    Loop(Box<loop_cmd::LoopArgs>),
    /// Controller tuning: `tune pi`, the phase-margin condition swept over the crossover for
    /// the least settling time (paper 001, sec. 5).
    Tune(Box<design_loop_cmd::TuneArgs>),
    /// A tuned controller for the field: `controller export` writes the digital PI canalid
    /// simulates as C99, IEC 61131-3 Structured Text or JSON.
    Controller(Box<controller_cmd::ControllerArgs>),
    /// A controller over a model set (plants, a parameter box, or `canalid modelset`'s
    /// ranges): margins, Ms, settling time and peak per member and in the worst case.
    Robust(Box<robust_cmd::RobustArgs>),
    /// Two-input models of paper 001: `tito step`, optionally with the pump loop closed.
    Tito(Box<tito_cmd::TitoArgs>),
    /// Run a study (a TOML file): every experiment identified, its uncertainty, the model set
    /// over the operating points, a PI tuned and checked on the set, and a report (HTML and
    /// JSON). The format is in crates/cli/STUDY.md.
    Run(Box<run_cmd::RunArgs>),
    /// Run the embedded example: the 7-hour PRBS experiment of paper 000 on its eq. (17),
    /// the paper's search, the ranking and the figures; then the embedded study (two more
    /// synthetic operating points, the model set, a PI checked on it) and its report.
    Demo(demo::DemoArgs),
    /// Write a commented study template (`canalid init study.toml`), the input of `canalid
    /// run`.
    Init(shell_cmd::InitArgs),
    /// Print a shell completion script (`source <(canalid completions bash)`).
    Completions(shell_cmd::CompletionsArgs),
    /// Print the manual page (roff) of canalid and its subcommands (`canalid man | man -l -`).
    Man(shell_cmd::ManArgs),
}

/// An error caused by the user's input or usage (exit code 2), as opposed to an analysis
/// that failed (exit code 1).
#[derive(Debug)]
pub struct BadInput(pub String);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BadInput {}

/// Wraps a message as bad input.
pub fn bad_input(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(BadInput(msg.into()))
}

/// Whether the argument `id` names a file the command writes.
fn is_output_arg(id: &str) -> bool {
    matches!(id, "json" | "out" | "write_model" | "nyquist" | "bode") || id.starts_with("plot")
}

/// Where `p` leads after symlinks: the file itself when it exists, else its folder's real
/// path joined with its name (a file about to be created).
fn resolved(p: &std::path::Path) -> Option<std::path::PathBuf> {
    if let Ok(r) = std::fs::canonicalize(p) {
        return Some(r);
    }
    let name = p.file_name()?;
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => std::path::Path::new("."),
    };
    std::fs::canonicalize(dir).ok().map(|d| d.join(name))
}

/// Refuses, before any work, an output path of the command line that resolves to one of its
/// inputs (any other argument naming an existing file): `identify --data d.csv --json d.csv`
/// would replace the data with the model; and two outputs that resolve to one file
/// (`canal control --json run.csv --out run.csv` kept only one of them).
fn check_outputs_are_not_inputs(m: &clap::ArgMatches) -> anyhow::Result<()> {
    let mut m = m;
    while let Some((_, sub)) = m.subcommand() {
        m = sub;
    }
    let mut inputs = Vec::new();
    let mut outputs = Vec::new();
    for id in m.ids() {
        let id = id.as_str();
        let Ok(Some(values)) = m.try_get_raw(id) else {
            continue;
        };
        for v in values {
            let p = std::path::Path::new(v);
            if is_output_arg(id) {
                if v != "-" && !p.is_dir() {
                    outputs.push((id.replace('_', "-"), p.to_path_buf()));
                }
            } else if p.is_file() {
                if let Some(r) = resolved(p) {
                    inputs.push((id.replace('_', "-"), r));
                }
            }
        }
    }
    let mut written: Vec<(&str, std::path::PathBuf)> = Vec::new();
    for (flag, out) in &outputs {
        let Some(r) = resolved(out) else { continue };
        // Two outputs on one file: one of them would be lost.
        if let Some((other, _)) = written.iter().find(|(_, w)| *w == r) {
            return Err(bad_input(format!(
                "--{flag} {}: the same file as --{other}; one of the two outputs would be lost. \
                 Give each output its own path",
                out.display()
            )));
        }
        written.push((flag, r.clone()));
        if let Some((input, _)) = inputs.iter().find(|(_, i)| *i == r) {
            let what = if input == "study" || input == "file" {
                input.clone()
            } else {
                format!("--{input}")
            };
            return Err(bad_input(format!(
                "--{flag} {}: this is the input {what} of the same command; writing there would \
                 destroy it. Choose another output path",
                out.display()
            )));
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let matches = Cli::command().get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(c) => c,
        Err(e) => e.exit(),
    };
    if let Err(e) = check_outputs_are_not_inputs(&matches) {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    if let Err(e) = limits::set_factor(cli.budget) {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    let result = match cli.command {
        Command::Identify(a) => identify_cmd::run(*a),
        Command::Demo(a) => demo::run(a),
        Command::Run(a) => run_cmd::run(*a),
        Command::Simulate(a) => model_cmd::run_simulate(*a),
        Command::Freq(a) => model_cmd::run_freq(*a),
        Command::Fit(a) => model_cmd::run_fit(*a),
        Command::Convert(a) => convert_cmd::run(a),
        Command::Design(a) => design_cmd::run(a),
        Command::Steptest(a) => steptest_cmd::run(a),
        Command::Modelset(a) => modelset_cmd::run(*a),
        Command::Uncertainty(a) => uncertainty_cmd::run(a),
        Command::Canal(a) => canal_cmd::run(*a),
        Command::Step(a) => design_loop_cmd::run_step(*a),
        Command::Loop(a) => loop_cmd::run_loop(*a),
        Command::Tune(a) => design_loop_cmd::run_tune(*a),
        Command::Robust(a) => robust_cmd::run(*a),
        Command::Controller(a) => controller_cmd::run(*a),
        Command::Tito(a) => tito_cmd::run_tito(*a),
        Command::Init(a) => shell_cmd::run_init(a),
        Command::Completions(a) => shell_cmd::run_completions(a),
        Command::Man(a) => shell_cmd::run_man(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = if e.downcast_ref::<BadInput>().is_some() {
                2
            } else {
                1
            };
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(code)
        }
    }
}
