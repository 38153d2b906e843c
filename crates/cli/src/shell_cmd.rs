//! `canalid completions SHELL`, `canalid man` and `canalid init`: the command line's own
//! documentation and a commented study template.

use crate::bad_input;
use crate::output::write_atomic;
use anyhow::Result;
use clap::{Args, CommandFactory, ValueEnum};
use std::path::PathBuf;

/// Shells whose completion scripts `canalid completions` writes.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Shell {
    /// Bash (`source <(canalid completions bash)`).
    Bash,
    /// Zsh (write the script as `_canalid` into a folder of `$fpath`).
    Zsh,
    /// Fish (`canalid completions fish > ~/.config/fish/completions/canalid.fish`).
    Fish,
    /// PowerShell.
    Powershell,
    /// Elvish.
    Elvish,
}

/// Arguments of `canalid completions`.
#[derive(Args, Debug)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: Shell,
}

/// Arguments of `canalid man`.
#[derive(Args, Debug)]
pub struct ManArgs {
    /// Write the page to this file (roff) instead of standard output
    /// (`canalid man --out canalid.1; man ./canalid.1`).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

/// Arguments of `canalid init`.
#[derive(Args, Debug)]
pub struct InitArgs {
    /// The study file to write.
    #[arg(default_value = "study.toml")]
    pub file: PathBuf,
    /// Replace the file if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `canalid completions SHELL`: the completion script on standard output.
pub fn run_completions(a: CompletionsArgs) -> Result<()> {
    use clap_complete::Shell as S;
    let shell = match a.shell {
        Shell::Bash => S::Bash,
        Shell::Zsh => S::Zsh,
        Shell::Fish => S::Fish,
        Shell::Powershell => S::PowerShell,
        Shell::Elvish => S::Elvish,
    };
    let mut cmd = crate::Cli::command();
    let mut buf = Vec::new();
    clap_complete::generate(shell, &mut cmd, "canalid", &mut buf);
    crate::output::stdout(&String::from_utf8_lossy(&buf));
    Ok(())
}

/// `canalid man`: the manual page (roff) of `canalid` and of every subcommand, in one page.
pub fn run_man(a: ManArgs) -> Result<()> {
    if let Some(p) = &a.out {
        crate::output::check_writable(p, "--out")?;
    }
    let cmd = crate::Cli::command();
    let mut buf = Vec::new();
    clap_mangen::Man::new(cmd.clone()).render(&mut buf)?;
    // One section per subcommand, with its own options, after the main page.
    for sub in cmd.get_subcommands() {
        let name = format!("canalid-{}", sub.get_name());
        let version = cmd.get_version().unwrap_or("").to_string();
        let sub = sub.clone().name(name).version(version);
        let mut part = Vec::new();
        clap_mangen::Man::new(sub).render(&mut part)?;
        // Keep the body only (after the preamble and the .TH line): one header per page.
        let text = String::from_utf8_lossy(&part);
        let body = match text.find("\n.TH ") {
            Some(i) => text[i + 1..].split_once('\n').map(|(_, b)| b).unwrap_or(""),
            None => &text,
        };
        buf.extend_from_slice(body.as_bytes());
    }
    match &a.out {
        Some(p) => write_atomic(p, &buf),
        None => {
            crate::output::stdout(&String::from_utf8_lossy(&buf));
            Ok(())
        }
    }
}

/// The commented study template of `canalid init` (the format of `canalid run`, described in
/// the crate's STUDY.md). Every key is valid: only the data files have to be supplied.
pub const STUDY_TEMPLATE: &str = r#"# A canalid study: `canalid run study.toml --out report` identifies every experiment,
# reads each model in continuous time with its uncertainty, builds the model set over the
# operating points, tunes a PI and checks it on the set, and writes report.html and
# report.json. Paths are relative to this file's folder.

name = "My canal pool"
description = "PRBS experiments at three flows"   # optional, a line under the title

# One [[experiment]] per operating point; the first is the nominal one.
[[experiment]]
name = "nominal"                  # unique; names the report's sections and files
data = "data/nominal.csv"         # CSV with a header row of channel names
input = "gate_cm"                 # the input column (gate opening, pump flow, ...)
output = "level"                  # the output column (the controlled water level)
time = "time_s"                   # time column, seconds or ISO 8601 ...
# ts = 60                         # ... or the sample time in seconds, without a time column
operating_point = "nominal flow"  # optional label
flow_m3s = 3.5                    # optional, shown in the report
# resample = true                 # interpolate gapped or non-uniform time stamps

[[experiment]]
name = "low"
data = "data/low.csv"
input = "gate_cm"
output = "level"
time = "time_s"
operating_point = "low flow"
flow_m3s = 2.0

[[experiment]]
name = "high"
data = "data/high.csv"
input = "gate_cm"
output = "level"
time = "time_s"
operating_point = "high flow"
flow_m3s = 5.0

# The search of `canalid identify --search`: structures, orders and delays.
[identify]
structures = ["arx", "oe", "armax"]   # arx, oe, armax, bj
na = "1..3"                           # an order (2) or a range ("LO..HI")
nb = "1..3"
nc = "1..2"                           # ARMAX and BJ
nk = "3..12"                          # delays in samples: the paper's 180..720 s at 60 s
split = 300                           # estimation samples (300) or fraction (0.7)
detrend = "offset"                    # offset (estimated with the model), initial, mean, linear, none
rank_by = "fit"                       # fit (validation), aic or mdl
# max_iterations = 100                # of the prediction-error method

[uncertainty]
confidence = 0.95                     # of the ellipsoid (eq. 2 of paper 000) and the bands
# samples = 1000
# seed = 1

# The PI by phase margin and least settling time (paper 001, sec. 5).
[controller]
phase_margin_deg = 45
band = 0.05                           # settling band, fraction of the step
wc = [0.0004, 0.004]                  # crossover range of the sweep, rad/s
wc_step = 0.0002
robust = true                         # also tune a PI over the whole model set
gain_margin = 1.5                     # with robust: required of every member
design_pm = [55, 85]                  # with robust: phase margins tried on the nominal plant
design_pm_step = 10
"#;

/// `canalid init [FILE]`: writes [`STUDY_TEMPLATE`]; an existing file is kept unless
/// `--force` is given.
pub fn run_init(a: InitArgs) -> Result<()> {
    if a.file.is_dir() {
        return Err(bad_input(format!(
            "{} is a folder: give the name of the study file to write",
            a.file.display()
        )));
    }
    if a.file.exists() && !a.force {
        return Err(bad_input(format!(
            "{} exists and is kept; give another name, or --force to replace it",
            a.file.display()
        )));
    }
    crate::output::check_writable(&a.file, "FILE")?;
    write_atomic(&a.file, STUDY_TEMPLATE.as_bytes())?;
    crate::output::stdout(&format!(
        "wrote {}: put your data files where `data` says, then `canalid run {}`\n",
        a.file.display(),
        a.file.display()
    ));
    Ok(())
}
