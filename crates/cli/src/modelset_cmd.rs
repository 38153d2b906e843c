//! `canalid modelset`: the model set of a canal pool over flow regimes (paper 000, eq. 20).

use crate::bad_input;
use crate::identify_cmd::{compute_best, IdentifyArgs};
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_ident::modelset::{self, OperatingPoint};
use std::path::{Path, PathBuf};

/// Arguments of `canalid modelset`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example (three flow regimes, the paper's model):\n  canalid modelset --data low.csv \
--data nominal.csv --data high.csv --label low,nominal,high --input gate_cm --output level --ts 60 \
--structure armax --na 2 --nb 2 --nc 2 --nk 6 --json modelset.json"
)]
pub struct ModelsetArgs {
    /// One experiment CSV per operating point (repeat the flag).
    #[arg(long, value_name = "FILE.csv", required = true)]
    pub data: Vec<PathBuf>,
    /// Names of the operating points, comma-separated, in the order of --data.
    #[arg(long, value_name = "LIST")]
    pub label: Option<String>,
    /// Input channel.
    #[arg(long, value_name = "COL")]
    pub input: String,
    /// Output channel.
    #[arg(long, value_name = "COL")]
    pub output: String,
    /// Time column.
    #[arg(
        long,
        value_name = "COL",
        required_unless_present = "ts",
        conflicts_with = "ts"
    )]
    pub time: Option<String>,
    /// Format of the time column's date-times in strftime notation, e.g. '%d/%m/%Y %H:%M:%S'
    /// (see `canalid identify --help`).
    #[arg(long, value_name = "FORMAT")]
    pub time_format: Option<String>,
    /// Sample time, s.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub ts: Option<f64>,
    /// Structure (a list with --search).
    #[arg(long, value_name = "LIST")]
    pub structure: String,
    /// Order of A.
    #[arg(long, allow_hyphen_values = true)]
    pub na: Option<String>,
    /// Number of B coefficients.
    #[arg(long, allow_hyphen_values = true)]
    pub nb: Option<String>,
    /// Order of C.
    #[arg(long, allow_hyphen_values = true)]
    pub nc: Option<String>,
    /// Order of D.
    #[arg(long, allow_hyphen_values = true)]
    pub nd: Option<String>,
    /// Order of F.
    #[arg(long, allow_hyphen_values = true)]
    pub nf: Option<String>,
    /// Delay in samples.
    #[arg(long, allow_hyphen_values = true)]
    pub nk: Option<String>,
    /// Search each experiment's structure, orders and delay (ranges allowed).
    #[arg(long)]
    pub search: bool,
    /// Estimation part of each experiment.
    #[arg(long, default_value = "0.7")]
    pub split: String,
    /// Preprocessing: offset (estimated with the model), initial, mean, linear or none.
    #[arg(long, default_value = "offset", value_parser = ["offset", "initial", "mean", "linear", "none"])]
    pub detrend: String,
    /// Ranking of a search: fit, aic or mdl.
    #[arg(long, default_value = "fit", value_parser = ["fit", "aic", "mdl"])]
    pub rank_by: String,
    /// Confidence level of the intervals that widen the ranges.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
    /// Samples of each operating point's eq. (2) ellipsoid (at --confidence) in the
    /// identified set that `robust --modelset` and `tune pi --robust --modelset` check
    /// (0: the identified models only).
    #[arg(long, default_value_t = 20, value_name = "N")]
    pub samples: usize,
    /// Seed of the first point's samples (point i uses SEED + i; the same seed gives the
    /// same set).
    #[arg(long, default_value_t = 1, value_name = "S")]
    pub seed: u64,
    /// Write the model set as JSON to FILE or `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
}

pub fn run(a: ModelsetArgs) -> Result<()> {
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    if !(a.confidence > 0.0 && a.confidence < 1.0) {
        return Err(bad_input(format!(
            "--confidence {}: give a probability strictly between 0 and 1",
            a.confidence
        )));
    }
    let labels: Vec<String> = match &a.label {
        Some(l) => l.split(',').map(|s| s.trim().to_string()).collect(),
        None => a
            .data
            .iter()
            .map(|p| {
                p.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect(),
    };
    if labels.len() != a.data.len() {
        return Err(bad_input(format!(
            "--label names {} operating points but --data gives {}",
            labels.len(),
            a.data.len()
        )));
    }
    let mut members = Vec::new();
    for (file, label) in a.data.iter().zip(&labels) {
        let args = IdentifyArgs {
            data: file.clone(),
            input: a.input.clone(),
            output: a.output.clone(),
            time: a.time.clone(),
            time_format: a.time_format.clone(),
            ts: a.ts,
            structure: a.structure.clone(),
            na: a.na.clone(),
            nb: a.nb.clone(),
            nc: a.nc.clone(),
            nd: a.nd.clone(),
            nf: a.nf.clone(),
            nk: a.nk.clone(),
            search: a.search,
            split: a.split.clone(),
            json: None,
            plot: None,
            detrend: a.detrend.clone(),
            initial_samples: None,
            allow_free_response: false,
            u0: None,
            y0: None,
            resample: false,
            offers_resample: false,
            ic: "carry".into(),
            allow_unstable: false,
            validation_data: None,
            estimation_ic: "estimate".into(),
            horizon: 1,
            rank_by: a.rank_by.clone(),
            continuous: true,
            max_iterations: 100,
            recursive: None,
            forgetting: None,
            random_walk: None,
            out: None,
            nx: None,
            block_rows: None,
            weighting: None,
            refine: None,
            reference: None,
            reference_taps: 50,
            reference_inputs: None,
        };
        let m = compute_best(&args)?;
        if m.continuous.is_none() {
            return Err(bad_input(format!(
                "{}: the identified model has no continuous equivalent ({}); choose other orders",
                file.display(),
                m.warnings.join("; ")
            )));
        }
        members.push(OperatingPoint {
            label: label.clone(),
            data: file.display().to_string(),
            model: m,
        });
    }
    // The confidence and every continuous reading are checked above.
    if a.samples > 5000 {
        return Err(bad_input(format!(
            "--samples {}: give at most 5000 samples per operating point (default 20)",
            a.samples
        )));
    }
    let sampling = modelset::Sampling {
        samples_per_point: a.samples,
        confidence: a.confidence,
        seed: a.seed,
    };
    let set = modelset::build_with_samples(a.confidence, members, &sampling)
        .map_err(|e| bad_input(e.to_string()))?;
    if a.json.as_deref() != Some("-") {
        for m in &set.members {
            say!(
                "{:<10} K = {:.5}, T1 = {:.1} s, T2 = {}, delay {} s  ({})",
                m.label,
                m.gain,
                m.t1_s,
                m.t2_s
                    .map(|t| format!("{t:.1} s"))
                    .unwrap_or_else(|| "-".into()),
                m.delay_s,
                m.data
            );
        }
        let r = &set.ranges;
        say!(
            "Model set ({:.0} % intervals): {:.4} <= K <= {:.4}; {:.0} <= T1 <= {:.0} s; {}{:.0} <= tau <= {:.0} s",
            100.0 * a.confidence,
            r.gain[0],
            r.gain[1],
            r.t1_s[0],
            r.t1_s[1],
            r.t2_s.map(|t| format!("{:.1} <= T2 <= {:.1} s; ", t[0], t[1])).unwrap_or_default(),
            r.delay_s[0],
            r.delay_s[1]
        );
        for w in &set.warnings {
            say!("warning: {w}");
        }
        if let Some(id) = &set.identified {
            say!(
                "Identified set: {} models ({} per point: the identified model and {} ellipsoid samples, seed {}), {} evaluated, {} excluded",
                id.models.len(),
                a.samples + 1,
                a.samples,
                a.seed,
                id.n_evaluated,
                id.excluded.len()
            );
            for x in &id.excluded {
                say!("  excluded: {x}");
            }
            for w in &id.warnings {
                say!("warning: {w}");
            }
        }
    }
    if let Some(j) = &a.json {
        emit_json(j, &set)?;
    }
    Ok(())
}
