//! `canalid convert`: conversions of identified models.

use crate::bad_input;
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_ident::continuous::{continuous_report, ContinuousReport};
use canalid_ident::{PolyModel, Structure};
use nalgebra::DMatrix;
use std::path::{Path, PathBuf};

/// Arguments of `canalid convert`.
#[derive(clap::Args, Debug)]
pub struct ConvertArgs {
    #[command(subcommand)]
    pub what: ConvertWhat,
}

/// The conversions.
#[derive(clap::Subcommand, Debug)]
pub enum ConvertWhat {
    /// Discrete to continuous time: the exact zero-order-hold equivalent of an identified
    /// model, its gain, time constants, delay, disturbance model and closest SOPDT, with
    /// standard deviations when the model carries a covariance.
    D2c {
        /// A model in the `canalid identify --json` schema (or a search result: its `best`).
        #[arg(long, value_name = "MODEL.json")]
        model: PathBuf,
        /// Write the result as JSON to FILE, or to standard output with `-`.
        #[arg(long, value_name = "FILE|-")]
        json: Option<String>,
    },
}

#[derive(serde::Serialize)]
struct D2cOutput {
    schema_version: u32,
    source: String,
    structure: Structure,
    sample_time_s: f64,
    continuous: ContinuousReport,
}

pub fn run(a: ConvertArgs) -> Result<()> {
    match a.what {
        ConvertWhat::D2c { model, json } => {
            if let Some(j) = json.as_deref().filter(|j| *j != "-") {
                check_writable(Path::new(j), "--json")?;
            }
            let (m, cov) = load_model(&model)?;
            let c = continuous_report(&m, cov.as_ref())
                .map_err(|e| bad_input(format!("{}: {e}", model.display())))?;
            if json.as_deref() != Some("-") {
                crate::output::stdout(&render_continuous(&c));
            }
            if let Some(j) = &json {
                emit_json(
                    j,
                    &D2cOutput {
                        schema_version: canalid_ident::identify::SCHEMA_VERSION,
                        source: model.display().to_string(),
                        structure: m.structure,
                        sample_time_s: m.sample_time_s,
                        continuous: c,
                    },
                )?;
            }
            Ok(())
        }
    }
}

/// Reads a model JSON (identify schema, or a search with `best`) through
/// [`canalid_ident::model_file::read_model_json`]; an absent or `null` covariance gives none.
pub fn load_model(path: &Path) -> Result<(PolyModel, Option<DMatrix<f64>>)> {
    if path.is_dir() {
        return Err(bad_input(format!(
            "`{}` is a folder: give the model file (the output of `canalid identify --json`)",
            path.display()
        )));
    }
    let text = std::fs::read_to_string(path).map_err(|e| {
        bad_input(format!(
            "cannot read `{}`: {e}; check the path",
            path.display()
        ))
    })?;
    let m = canalid_ident::model_file::read_model_json(&text, &path.display().to_string())
        .map_err(|e| bad_input(e.to_string()))?;
    Ok((m.model, m.covariance))
}

fn list(v: &[f64], sd: Option<&[f64]>) -> String {
    v.iter()
        .enumerate()
        .map(|(i, x)| match sd.and_then(|s| s.get(i)) {
            Some(s) => format!("{x:.4} +/- {s:.3}"),
            None => format!("{x:.4}"),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The continuous reading as text.
pub fn render_continuous(c: &ContinuousReport) -> String {
    let sd = c.std.as_ref();
    let mut s = String::new();
    s.push_str("Continuous time (exact zero-order-hold equivalent):\n");
    s.push_str(&format!(
        "  gain {:.6}{}\n",
        c.gain,
        sd.map(|d| format!(" +/- {:.2e}", d.gain))
            .unwrap_or_default()
    ));
    s.push_str(&format!(
        "  pole time constants (s): {}\n",
        list(
            &c.pole_time_constants_s,
            sd.map(|d| d.pole_time_constants_s.as_slice())
        )
    ));
    s.push_str(&format!(
        "  zero time constants (s): {}\n",
        list(
            &c.zero_time_constants_s,
            sd.map(|d| d.zero_time_constants_s.as_slice())
        )
    ));
    s.push_str(&format!("  delay {} s\n", c.delay_s));
    match c.transfer_function.to_tf() {
        Ok(g) => s.push_str(&format!("  G(s) = {g}\n")),
        Err(e) => s.push_str(&format!("  G(s): {e}\n")),
    }
    if let Some(p) = &c.sopdt {
        s.push_str(&format!(
            "  closest SOPDT: {:.5} e^(-{:.1} s) / (({:.2} s + 1)({:.2} s + 1)), RMS step error {:.2} % of the gain\n",
            p.gain,
            p.delay_s,
            p.time_constants_s[0],
            p.time_constants_s[1],
            100.0 * p.fit_error
        ));
    }
    s
}
