//! `canalid modelset`: the model set of a canal pool over flow regimes (paper 000, eq. 20).

use crate::bad_input;
use crate::identify_cmd::{compute_best, IdentifyArgs};
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_ident::continuous::ContinuousReport;
use canalid_ident::ModelReport;
use serde::Serialize;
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
    /// Preprocessing: mean, linear or none.
    #[arg(long, default_value = "mean", value_parser = ["mean", "linear", "none"])]
    pub detrend: String,
    /// Ranking of a search: fit, aic or mdl.
    #[arg(long, default_value = "fit", value_parser = ["fit", "aic", "mdl"])]
    pub rank_by: String,
    /// Confidence level of the intervals that widen the ranges.
    #[arg(long, default_value_t = 0.95)]
    pub confidence: f64,
    /// Write the model set as JSON to FILE or `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
}

/// One operating point of the set.
#[derive(Serialize)]
pub(crate) struct Member {
    pub(crate) label: String,
    pub(crate) data: String,
    pub(crate) gain: f64,
    pub(crate) t1_s: f64,
    pub(crate) t2_s: Option<f64>,
    pub(crate) delay_s: f64,
    pub(crate) model: ModelReport,
}

/// `[low, high]` of a parameter over the set.
#[derive(Debug, Serialize)]
pub struct Ranges {
    pub(crate) gain: [f64; 2],
    pub(crate) t1_s: [f64; 2],
    pub(crate) t2_s: Option<[f64; 2]>,
    pub(crate) delay_s: [f64; 2],
}

/// The model set and its members, the JSON of `canalid modelset`.
#[derive(Serialize)]
pub(crate) struct ModelSet {
    pub(crate) schema_version: u32,
    pub(crate) confidence: f64,
    pub(crate) definition: String,
    pub(crate) members: Vec<Member>,
    pub(crate) ranges: Ranges,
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
            u0: None,
            y0: None,
            resample: false,
            ic: "estimate".into(),
            estimation_ic: "estimate".into(),
            horizon: 1,
            rank_by: a.rank_by.clone(),
            continuous: true,
            max_iterations: 100,
        };
        let m = compute_best(&args)?;
        let Some(c) = m.continuous.clone() else {
            return Err(bad_input(format!(
                "{}: the identified model has no continuous equivalent ({}); choose other orders",
                file.display(),
                m.warnings.join("; ")
            )));
        };
        members.push((label.clone(), file.display().to_string(), c, m));
    }
    let set = build(a.confidence, members);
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
    }
    if let Some(j) = &a.json {
        emit_json(j, &set)?;
    }
    Ok(())
}

/// The model set of eq. (20) from one identified model per operating point, each with its
/// continuous reading `(label, data file, continuous reading, model)`: the ranges are the
/// least and largest estimate -/+ z sd over the points (z the two-sided normal quantile of
/// `confidence`), the delay from (nk - 1) Ts to nk Ts.
pub(crate) fn build(
    confidence: f64,
    members: Vec<(String, String, ContinuousReport, ModelReport)>,
) -> ModelSet {
    let z = statrs_z(confidence);
    let mut lo = [f64::INFINITY; 4];
    let mut hi = [f64::NEG_INFINITY; 4];
    let mut has_t2 = true;
    let mut out = Vec::new();
    for (label, data, c, m) in members {
        let sd = c.std.clone();
        let t1 = c.pole_time_constants_s.first().copied().unwrap_or(f64::NAN);
        let t2 = c.pole_time_constants_s.get(1).copied();
        has_t2 &= t2.is_some();
        let sds = [
            sd.as_ref().map_or(0.0, |s| s.gain),
            sd.as_ref()
                .and_then(|s| s.pole_time_constants_s.first().copied())
                .unwrap_or(0.0),
            sd.as_ref()
                .and_then(|s| s.pole_time_constants_s.get(1).copied())
                .unwrap_or(0.0),
        ];
        let vals = [c.gain, t1, t2.unwrap_or(f64::NAN)];
        for i in 0..3 {
            lo[i] = lo[i].min(vals[i] - z * sds[i]);
            hi[i] = hi[i].max(vals[i] + z * sds[i]);
        }
        // The discrete delay nk Ts bounds the continuous one: between (nk-1) Ts and nk Ts.
        lo[3] = lo[3].min(c.delay_s);
        hi[3] = hi[3].max(c.delay_s + m.sample_time_s);
        out.push(Member {
            label,
            data,
            gain: c.gain,
            t1_s: t1,
            t2_s: t2,
            delay_s: c.delay_s,
            model: m,
        });
    }
    ModelSet {
        schema_version: 1,
        confidence,
        definition: format!(
            "ranges: min and max over the operating points of estimate -/+ {z:.3} sd (gain, T1, T2); delay from (nk-1) Ts to nk Ts"
        ),
        ranges: Ranges {
            gain: [lo[0], hi[0]],
            t1_s: [lo[1], hi[1]],
            t2_s: has_t2.then_some([lo[2], hi[2]]),
            delay_s: [lo[3], hi[3]],
        },
        members: out,
    }
}

/// Two-sided normal quantile for a confidence level.
fn statrs_z(confidence: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    Normal::standard().inverse_cdf(0.5 + confidence / 2.0)
}
