//! `canalid controller export`: a tuned PI as PLC code (C99, IEC 61131-3 Structured Text) or
//! JSON, from a study's report, a tune result or a controllers TOML of `canal control`.

use crate::bad_input;
use crate::output::write_atomic;
use anyhow::{Context, Result};
use canalid_design::plc::{generate_c, generate_json, generate_st, Export};
use canalid_study::controller_file::{read_controllers, ControllerFileError, Overrides};
use std::path::{Path, PathBuf};

/// Arguments of `canalid controller`.
#[derive(clap::Args, Debug)]
pub struct ControllerArgs {
    /// What to do with the controller.
    #[command(subcommand)]
    pub what: ControllerWhat,
}

/// Subcommands of `canalid controller`.
#[derive(clap::Subcommand, Debug)]
pub enum ControllerWhat {
    /// Export a tuned PI as PLC code: the digital PI canalid simulates (velocity form, limits,
    /// rate limit, anti-windup, minimum movement, bumpless manual/auto, feedforward).
    Export(ExportArgs),
}

/// `--format`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum FormatArg {
    /// C99: canalid_pi.h and canalid_pi.c.
    C,
    /// IEC 61131-3 Structured Text: canalid_pi.st (FUNCTION_BLOCK CANALID_PI).
    St,
    /// JSON: canalid_pi.json (the parameters and the design).
    Json,
}

/// Arguments of `canalid controller export`.
#[derive(clap::Args, Debug)]
#[command(after_help = "The block, every ts_s: err = sp - pv; in automatic \
u = base + ff + (kp (err - e_prev) + ki ts_s I), base the last output (or the read-back u_applied \
with track_applied), I = e_prev (zoh) or (err + e_prev)/2 (tustin); u held in [u_min, u_max], \
its move held to rate_max_per_s ts_s, a move below min_move not made. In manual the output is \
u_manual and the block tracks it (bumpless return to automatic). The output of a study's or a \
tune's PI is the gate value (the model's input units); of canal control's controllers the gate \
flow set point (m3/s), the opening limits of the file being for the gate opening that passes it \
(see the header comment and README).\n\nExample:\n  canalid controller export --controller \
study-out/report.json --ts-s 60 --u-min 0 --u-max 80 --format c --out plc/")]
pub struct ExportArgs {
    /// The controller: a study's report.json (its controller.recommended), a `canalid tune
    /// ... --json` result, or a controllers TOML of `canalid canal control` ([[pool]] tables).
    #[arg(long, value_name = "FILE")]
    pub controller: PathBuf,
    /// The output format.
    #[arg(long, value_enum)]
    pub format: FormatArg,
    /// The output folder (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The PLC's sample time (s): required for a continuous PI (a study's, `tune pi` without
    /// --discrete); refused when it differs from the file's.
    #[arg(long, value_name = "SECONDS")]
    pub ts_s: Option<f64>,
    /// Lowest output (output units; replaces the file's).
    #[arg(long, value_name = "U", allow_hyphen_values = true)]
    pub u_min: Option<f64>,
    /// Highest output (output units; replaces the file's).
    #[arg(long, value_name = "U", allow_hyphen_values = true)]
    pub u_max: Option<f64>,
    /// Largest output speed (output units per second).
    #[arg(long, value_name = "U_PER_S")]
    pub rate_max: Option<f64>,
    /// Minimum movement of the output (output units): a smaller move is not made.
    #[arg(long, value_name = "U")]
    pub min_move: Option<f64>,
}

/// Runs `canalid controller`.
pub fn run(a: ControllerArgs) -> Result<()> {
    match a.what {
        ControllerWhat::Export(e) => run_export(e),
    }
}

fn check_out_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(bad_input(format!(
            "--out {}: is a file, give a folder",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| bad_input(format!("--out {}: cannot create it ({e})", dir.display())))?;
    let probe = dir.join(format!(".canalid-probe-{}", std::process::id()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(bad_input(format!(
            "--out {}: cannot write in it ({e}); choose a writable folder",
            dir.display()
        ))),
    }
}

/// `YYYY-MM-DD HH:MM:SS UTC` of `secs` since the Unix epoch (Hinnant's civil-from-days).
fn utc_text(secs: i64) -> String {
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// The generation time: `SOURCE_DATE_EPOCH` when set (reproducible output), else now.
fn generated() -> String {
    let secs = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.trim().parse::<i64>().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs() as i64)
                .unwrap_or(0)
        });
    utc_text(secs)
}

fn run_export(a: ExportArgs) -> Result<()> {
    let file = a.controller.display().to_string();
    for (flag, v) in [
        ("--ts-s", a.ts_s),
        ("--u-min", a.u_min),
        ("--u-max", a.u_max),
        ("--rate-max", a.rate_max),
        ("--min-move", a.min_move),
    ] {
        if let Some(v) = v.filter(|v| !v.is_finite()) {
            return Err(bad_input(format!("{flag} {v}: give a finite number")));
        }
    }
    check_out_dir(&a.out)?;
    let text = std::fs::read_to_string(&a.controller)
        .map_err(|e| bad_input(format!("--controller {file}: cannot read it ({e})")))?;
    let overrides = Overrides {
        ts_s: a.ts_s,
        u_min: a.u_min,
        u_max: a.u_max,
        rate_max_per_s: a.rate_max,
        min_move: a.min_move,
    };
    let read = read_controllers(&text, &file, &overrides).map_err(|e: ControllerFileError| {
        let hint = match &e {
            ControllerFileError::Parameters { .. } => {
                " (--ts-s, --u-min, --u-max, --rate-max, --min-move replace the file's values)"
            }
            _ => "",
        };
        bad_input(format!("--controller {e}{hint}"))
    })?;
    let export = Export {
        canalid_version: env!("CARGO_PKG_VERSION").to_string(),
        generated: generated(),
        source_file: file.clone(),
        source_kind: read.kind.label().to_string(),
        controllers: read.controllers,
    };
    export
        .check()
        .map_err(|e| bad_input(format!("--controller {file}: {e}")))?;
    let files: Vec<(&str, String)> = match a.format {
        FormatArg::C => {
            let (h, c) = generate_c(&export);
            vec![("canalid_pi.h", h), ("canalid_pi.c", c)]
        }
        FormatArg::St => vec![("canalid_pi.st", generate_st(&export))],
        FormatArg::Json => vec![("canalid_pi.json", generate_json(&export))],
    };
    for (name, text) in files {
        let path = a.out.join(name);
        write_atomic(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_text_by_hand() {
        assert_eq!(super::utc_text(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(super::utc_text(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(super::utc_text(1_798_243_199), "2026-12-25 23:59:59 UTC");
    }
}
