//! `canalid convert`: conversions of identified models.

use crate::bad_input;
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_ident::continuous::{continuous_report, ContinuousReport};
use canalid_ident::{Orders, PolyModel, Structure};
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

/// Reads a model JSON (identify schema, or a search with `best`). Missing or `null`
/// covariance entries give no covariance.
pub fn load_model(path: &Path) -> Result<(PolyModel, Option<DMatrix<f64>>)> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        bad_input(format!(
            "cannot read `{}`: {e}; check the path",
            path.display()
        ))
    })?;
    let root: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        bad_input(format!(
            "`{}` line {} column {}: not valid JSON ({e}); give the output of `canalid identify --json`",
            path.display(),
            e.line(),
            e.column()
        ))
    })?;
    let v = if root.get("best").is_some() {
        &root["best"]
    } else {
        &root
    };
    let file = path.display().to_string();
    let missing = |key: &str| {
        bad_input(format!("`{file}`: key `{key}` is missing or malformed; give the output of `canalid identify --json`"))
    };
    let structure: Structure = v
        .get("structure")
        .and_then(|s| s.as_str())
        .ok_or_else(|| missing("structure"))?
        .parse()
        .map_err(|e: String| bad_input(format!("`{file}`: key `structure`: {e}")))?;
    let ts = v
        .get("sample_time_s")
        .and_then(|x| x.as_f64())
        .filter(|t| *t > 0.0 && t.is_finite())
        .ok_or_else(|| missing("sample_time_s"))?;
    let arr = |key: &str| -> Result<Vec<f64>> {
        v.get(key)
            .and_then(|a| a.as_array())
            .ok_or_else(|| missing(key))?
            .iter()
            .map(|x| x.as_f64().ok_or_else(|| missing(key)))
            .collect()
    };
    let order = |key: &str| -> Result<usize> {
        v.get("orders")
            .and_then(|o| o.get(key))
            .and_then(|x| x.as_u64())
            .map(|x| x as usize)
            .ok_or_else(|| missing(&format!("orders.{key}")))
    };
    let o = Orders {
        na: order("na")?,
        nb: order("nb")?,
        nc: order("nc")?,
        nd: order("nd")?,
        nf: order("nf")?,
        nk: order("nk")?,
    };
    let (a, b, c, d, f) = (arr("A")?, arr("B")?, arr("C")?, arr("D")?, arr("F")?);
    let check = |key: &str, p: &[f64], n: usize, monic: bool| -> Result<()> {
        if p.len() != n || (monic && p.first() != Some(&1.0)) {
            return Err(bad_input(format!(
                "`{file}`: key `{key}` has {} coefficients, the orders say {n}{}",
                p.len(),
                if monic { " (with the leading 1)" } else { "" }
            )));
        }
        Ok(())
    };
    check("A", &a, o.na + 1, true)?;
    check("B", &b, o.nb, false)?;
    check("C", &c, o.nc + 1, true)?;
    check("D", &d, o.nd + 1, true)?;
    check("F", &f, o.nf + 1, true)?;
    o.validate(structure)
        .map_err(|e| bad_input(format!("`{file}`: {e}")))?;
    let m = PolyModel {
        structure,
        orders: o,
        sample_time_s: ts,
        a,
        b,
        c,
        d,
        f,
    };
    let p = o.n_params();
    let cov = v
        .get("covariance")
        .and_then(|c| c.as_array())
        .and_then(|rows| {
            if rows.len() != p {
                return None;
            }
            let mut mat = DMatrix::<f64>::zeros(p, p);
            for (i, r) in rows.iter().enumerate() {
                let r = r.as_array()?;
                if r.len() != p {
                    return None;
                }
                for (j, x) in r.iter().enumerate() {
                    mat[(i, j)] = x.as_f64()?;
                }
            }
            Some(mat)
        });
    Ok((m, cov))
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
