//! `canalid steptest`: the step-test analysis of paper 000, sec. 3.1.

use crate::bad_input;
use crate::output::{check_plot_path, check_writable, emit_json};
use anyhow::{Context, Result};
use canalid_data::{read_csv, CsvOptions};
use canalid_ident::steptest::{analyse_step, StepAnalysis};
use std::path::{Path, PathBuf};

/// Arguments of `canalid steptest`.
#[derive(clap::Args, Debug)]
pub struct SteptestArgs {
    /// Step-test CSV (a header row of channel names).
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// Input channel (one step of the gates).
    #[arg(long, value_name = "COL")]
    pub input: String,
    /// Output channel.
    #[arg(long, value_name = "COL")]
    pub output: String,
    /// Time column, seconds or ISO 8601.
    #[arg(
        long,
        value_name = "COL",
        required_unless_present = "ts",
        conflicts_with = "ts"
    )]
    pub time: Option<String>,
    /// Format of the time column's date-times in strftime notation, e.g. '%d/%m/%Y %H:%M:%S'
    /// for a SCADA export (with %z the zone of each row is applied); by default the column
    /// holds seconds or ISO 8601.
    #[arg(long, value_name = "FORMAT")]
    pub time_format: Option<String>,
    /// Sample time, s, when the file has no time column.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub ts: Option<f64>,
    /// Write the analysis as JSON to FILE or `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Figure of the measured step and the fitted responses (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Reads `input` and `output` of a CSV with a time column or a sample time: (t, u, y).
pub fn read_io(
    data: &Path,
    time: &Option<String>,
    time_format: &Option<String>,
    ts: Option<f64>,
    input: &str,
    output: &str,
) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let opts = match (time, ts) {
        (Some(c), _) => {
            CsvOptions::with_time_column(c.clone()).with_time_format(time_format.clone())
        }
        (None, Some(t)) if t.is_finite() && t > 0.0 => CsvOptions::with_sample_time(t),
        (None, Some(t)) => {
            return Err(bad_input(format!(
                "--ts {t}: the sample time must be a positive number of seconds"
            )))
        }
        (None, None) => return Err(bad_input("give --time COL or --ts SECONDS")),
    }
    .require([input.to_string(), output.to_string()]);
    if input == output {
        return Err(bad_input(format!(
            "--input and --output are both `{input}`: give two different channels"
        )));
    }
    let ds = read_csv(data, &opts).map_err(|e| crate::output::csv_error(e, false))?;
    let u = ds
        .channel(input)
        .map_err(|e| bad_input(e.to_string()))?
        .to_vec();
    let y = ds
        .channel(output)
        .map_err(|e| bad_input(e.to_string()))?
        .to_vec();
    Ok((ds.time_s(), u, y))
}

pub fn run(a: SteptestArgs) -> Result<()> {
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    if let Some(p) = &a.plot {
        check_plot_path(p)?;
    }
    let (t, u, y) = read_io(&a.data, &a.time, &a.time_format, a.ts, &a.input, &a.output)?;
    let r =
        analyse_step(&t, &u, &y).map_err(|e| bad_input(format!("{}: {e}", a.data.display())))?;
    if a.json.as_deref() != Some("-") {
        crate::output::stdout(&render(&r));
    }
    if let Some(j) = &a.json {
        #[derive(serde::Serialize)]
        struct Out<'a> {
            schema_version: u32,
            #[serde(flatten)]
            analysis: &'a StepAnalysis,
        }
        emit_json(
            j,
            &Out {
                schema_version: 1,
                analysis: &r,
            },
        )?;
    }
    if let Some(p) = &a.plot {
        let sims: Vec<(String, Vec<f64>)> = r
            .fits
            .iter()
            .map(|f| {
                let label = format!("{:?}", f.model).to_uppercase();
                let yhat = t
                    .iter()
                    .map(|&ti| f.response(r.step_time_s, r.step_size, ti))
                    .collect();
                (label, yhat)
            })
            .collect();
        canalid_report::compare_plot(p, "Step test: measured and fitted responses", &t, &y, &sims)
            .with_context(|| format!("cannot draw {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

fn render(r: &StepAnalysis) -> String {
    let mut s = format!(
        "Step of {:.4} at t = {} s; delay from the noise band {:.0} s (noise sd {:.3e})\n",
        r.step_size, r.step_time_s, r.delay_estimate_s, r.noise_std
    );
    for f in &r.fits {
        let mut parts = vec![format!("K = {:.5e} +/- {:.1e}", f.gain, f.std[0])];
        for (i, t) in f.time_constants_s.iter().enumerate() {
            parts.push(format!("T{} = {:.1} +/- {:.1} s", i + 1, t, f.std[1 + i]));
        }
        let k = f.time_constants_s.len() + 1;
        parts.push(format!("tau = {:.1} +/- {:.1} s", f.delay_s, f.std[k]));
        s.push_str(&format!(
            "  {:<6} {}  (FIT {:.2} %, AIC {:.3}{})\n",
            format!("{:?}", f.model).to_uppercase(),
            parts.join(", "),
            f.fit_percent,
            f.aic,
            if f.converged { "" } else { ", NOT converged" }
        ));
    }
    s.push_str(&format!(
        "Recommended: {:?} (lowest AIC); start the discrete search near nk = {}\n",
        r.recommended, r.recommended_nk
    ));
    s
}
