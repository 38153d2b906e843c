//! `canalid identify`.

use crate::bad_input;
use crate::output::{check_plot_path, check_writable, emit_json, sibling};
use anyhow::{Context, Result};
use canalid_data::{
    prepare, prepare_with_validation, read_csv, resample_warnings, split_index, CsvOptions,
    DataError, Detrend, PrepareOptions, Prepared, Split,
};
use canalid_ident::error::IdentError;
use canalid_ident::model::MAX_ORDER;
use canalid_ident::{
    identify, search_ranked, IdentifyOptions, InitialCondition, ModelReport, Orders, RankBy,
    Record, SearchReport, SearchSpace, Structure,
};
use canalid_study::figures::best_per_structure;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

/// Arguments of `canalid identify`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Orders take a number, or a range LO..HI with --search. OE and BJ take nf \
from --nf, or from --na when --nf is absent; BJ takes nd from --nd, or from --nc; so one grid \
scans several structures, as in paper 000.\n\nExample (paper 000's search):\n  canalid identify \
--data bocal.csv --input gate --output level --ts 60 --structure arx,oe,armax --na 1..3 --nb 1..3 \
--nc 1..2 --nk 3..12 --search --split 300 --json result.json --plot compare.svg\n\nState space \
(N4SID), two inputs and two outputs, order chosen from 2..8:\n  canalid identify --data pools.csv \
--input gate_up,gate_mid --output level1,level2 --ts 60 --structure ss --nx 2..8 --nk 1,3\n\nData \
recorded under control: every model reports a feedback test; with the set point recorded, the \
two-stage method:\n  canalid identify --data loop.csv --input gate --output level --ts 60 \
--structure oe --nb 2 --nf 2 --nk 1 --reference setpoint"
)]
pub struct IdentifyArgs {
    /// Experiment CSV file (a header row of channel names).
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// Input channel (e.g. the gate opening); several, comma-separated, for a multi-input
    /// polynomial model or --structure ss.
    #[arg(long, value_name = "COL[,COL..]")]
    pub input: String,
    /// Output channel (e.g. the downstream water level); several, comma-separated, with
    /// --structure ss.
    #[arg(long, value_name = "COL[,COL..]")]
    pub output: String,
    /// Time column, in seconds or ISO 8601.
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
    /// Sample time in seconds, when the file has no time column.
    #[arg(long, allow_hyphen_values = true, value_name = "SECONDS")]
    pub ts: Option<f64>,
    /// Model structure: arx, oe, armax or bj (a comma-separated list with --search), or ss
    /// (a state-space model by N4SID, several inputs and outputs, order --nx).
    #[arg(long, value_name = "LIST")]
    pub structure: String,
    /// Order of A.
    #[arg(long, allow_hyphen_values = true, value_name = "N|LO..HI")]
    pub na: Option<String>,
    /// Number of B coefficients.
    #[arg(long, allow_hyphen_values = true, value_name = "N|LO..HI")]
    pub nb: Option<String>,
    /// Order of C.
    #[arg(long, allow_hyphen_values = true, value_name = "N|LO..HI")]
    pub nc: Option<String>,
    /// Order of D.
    #[arg(long, allow_hyphen_values = true, value_name = "N|LO..HI")]
    pub nd: Option<String>,
    /// Order of F.
    #[arg(long, allow_hyphen_values = true, value_name = "N|LO..HI")]
    pub nf: Option<String>,
    /// Input delay in samples.
    #[arg(long, allow_hyphen_values = true, value_name = "N|LO..HI")]
    pub nk: Option<String>,
    /// Scan every combination of the given structures and order ranges.
    #[arg(long)]
    pub search: bool,
    /// Estimation part: a fraction of the record (0.7), a sample count (300), or `all` (no
    /// validation: ranked by AIC); the rest validates, and must have at least
    /// max(20, 4 x parameters) samples.
    #[arg(long, default_value = "0.7", value_name = "FRACTION|COUNT")]
    pub split: String,
    /// Validate on this separate experiment (same channels and sampling) instead of a part
    /// of --data: the whole --data record estimates, and the initial state of the
    /// validation simulation is estimated on this record (as MATLAB compare).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "split")]
    pub validation_data: Option<PathBuf>,
    /// Write the result as JSON to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Figure of measured against simulated output on the validation data (.svg or .png);
    /// the residual correlations go to FILE-residuals.EXT beside it.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Preprocessing: `offset` estimates the output's operating point with the model (a
    /// constant in the predictor) and removes the input's mean; `initial` removes the means
    /// of the samples before the input first moves (a record that starts at rest); `mean`
    /// the estimation part's means; `linear` the output's line (estimated with the input's
    /// response) and the input's mean; `none` nothing.
    #[arg(long, default_value = "offset", value_parser = ["offset", "initial", "mean", "linear", "none"])]
    pub detrend: String,
    /// With --detrend initial: the number of samples at rest at the start of the record
    /// (default: those before the input first moves).
    #[arg(long, value_name = "N")]
    pub initial_samples: Option<usize>,
    /// Let a search choose a model whose validation FIT comes from its fitted initial state
    /// rather than from the input (carried FIT more than 5 points above the FIT from rest).
    #[arg(long)]
    pub allow_free_response: bool,
    /// Operating point of the input to subtract (overrides --detrend for the input).
    #[arg(long, allow_hyphen_values = true)]
    pub u0: Option<f64>,
    /// Operating point of the output to subtract (overrides --detrend for the output).
    #[arg(long, allow_hyphen_values = true)]
    pub y0: Option<f64>,
    /// Interpolate non-uniform or gapped time stamps onto a uniform grid.
    #[arg(long)]
    pub resample: bool,
    /// Whether the command offers --resample (`modelset`, which fills these arguments, does
    /// not): a gapped file's message then names the flag.
    #[arg(skip = true)]
    pub offers_resample: bool,
    /// Initial state of the simulation FIT: `carry` (one simulation from the start of the
    /// record, its state fitted on the estimation part only and carried on through the
    /// validation part; on a separate validation record the state is estimated there),
    /// `estimate` (fitted on each part by least squares, as MATLAB compare) or `zero`.
    #[arg(long, default_value = "carry", value_parser = ["carry", "estimate", "zero"])]
    pub ic: String,
    /// Let a search choose models that are not admissible: an unstable or integrating A F
    /// (an integrating pool), or a noise model with a root at the unit circle. They are
    /// simulated as they are (carried on from the record start).
    #[arg(long)]
    pub allow_unstable: bool,
    /// Initial state of the prediction-error estimate: `estimate` (the free response is
    /// estimated with the parameters) or `zero` (the record starts at rest).
    #[arg(long, default_value = "estimate", value_parser = ["estimate", "zero"])]
    pub estimation_ic: String,
    /// Horizon k of the k-step prediction FIT (1 to 10^6 samples).
    #[arg(long, default_value_t = 1, value_name = "K",
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1_000_000))]
    pub horizon: usize,
    /// Criterion that ranks a search and picks the best model: validation FIT (`fit`), or
    /// AIC, AICc or MDL on the estimation part (every estimated coefficient counted; the
    /// choice must pass the residual tests).
    #[arg(long, default_value = "fit", value_parser = ["fit", "aic", "aicc", "mdl"])]
    pub rank_by: String,
    /// Add the continuous-time reading (exact ZOH equivalent, gain, time constants, delay,
    /// closest SOPDT, with standard deviations) to the model (to `best` in a search).
    #[arg(long)]
    pub continuous: bool,
    /// Iteration limit of the prediction-error search (1 to 100 000).
    #[arg(long, default_value_t = 100,
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    pub max_iterations: usize,
    /// Track the parameters sample by sample over the estimation part (`--split all` for
    /// the whole record): `rls` (ARX), `rels` (ARMAX, extended least squares) or `rpem`
    /// (ARMAX, recursive prediction error). The final estimate is the model (--json).
    /// With `--detrend offset` the recursion runs on the data less the first (joint FIR)
    /// estimate of the output offset, which it does not track; with forgetting 1 and
    /// `--detrend mean`, `rls` ends at the batch ARX of the same data.
    #[arg(long, value_name = "rls|rels|rpem", conflicts_with = "search")]
    pub recursive: Option<String>,
    /// Forgetting factor of --recursive, in (0, 1]: memory about 1/(1 - F) samples.
    #[arg(long, value_name = "F", conflicts_with = "random_walk")]
    pub forgetting: Option<f64>,
    /// Instead of forgetting, a Kalman filter for parameters that drift as a random walk:
    /// the variance of their change per sample, in units of the noise variance.
    #[arg(long, value_name = "Q")]
    pub random_walk: Option<f64>,
    /// CSV of the parameter trajectories of --recursive: time_s, then each parameter and
    /// its standard deviation (<name>_std).
    #[arg(long, value_name = "FILE.csv", requires = "recursive")]
    pub out: Option<PathBuf>,
    /// State order of --structure ss: N, or LO..HI to choose it (the smallest order within
    /// 0.5 points of the best validation FIT; the largest singular-value gap without a
    /// validation part).
    #[arg(long, value_name = "N|LO..HI")]
    pub nx: Option<String>,
    /// Block rows i of the Hankel matrices of --structure ss (default max(10, 2 x the
    /// highest order)).
    #[arg(long, value_name = "I")]
    pub block_rows: Option<usize>,
    /// Weighting of --structure ss's subspace step (Van Overschee & De Moor 1996, Table
    /// 4.1): n4sid (W1 = W2 = I), moesp (PO-MOESP: W2 projects out the future inputs) or cva
    /// (canonical variate analysis: also W1 = (Y_f P Y_f^T/j)^(-1/2); needs noisy outputs).
    #[arg(long, value_name = "n4sid|moesp|cva")]
    pub weighting: Option<String>,
    /// Refinement of --structure ss's subspace estimate: pem minimises the one-step
    /// prediction error (weighted by the inverse of the subspace innovation covariance) over
    /// every matrix of the innovation form and x0, by Levenberg-Marquardt in data-driven
    /// local coordinates, keeping the predictor stable; never worse than the start.
    #[arg(long, value_name = "pem")]
    pub refine: Option<String>,
    /// The loop's reference (set point) column, for data recorded under control: the
    /// two-stage method (Van den Hof & Schrama 1993) projects the input on it (a causal FIR
    /// of --reference-taps coefficients) and identifies from the projected input, which the
    /// noise did not shape through the controller.
    #[arg(long, value_name = "COL")]
    pub reference: Option<String>,
    /// FIR length of the --reference projection, samples: cover the closed loop's settling
    /// and no more (the FIR fitted on the record keeps about L/N of the noise the loop fed
    /// into the input, a bias the reported sd does not carry).
    #[arg(long, value_name = "L", default_value_t = 50, requires = "reference")]
    pub reference_taps: usize,
    /// With several inputs and --reference: the inputs the loop moves (default the first
    /// of --input). They are projected on the reference and on the other inputs (measured
    /// signals no controller moves, e.g. an offtake); the other inputs are kept as they are.
    #[arg(long, value_name = "A,B", requires = "reference")]
    pub reference_inputs: Option<String>,
}

pub(crate) fn parse_range(
    flag: &str,
    text: &str,
    allow_range: bool,
) -> Result<RangeInclusive<usize>> {
    let num = |s: &str| -> Result<usize> {
        let v = s.trim().parse::<usize>().map_err(|_| {
            bad_input(format!(
                "--{flag} {text}: orders are whole numbers >= 0 (e.g. --{flag} 2{})",
                if allow_range { " or a range 1..3" } else { "" }
            ))
        })?;
        // Checked here, before the data are read, and for ranges too: the search would
        // otherwise drop the orders above the maximum without a word (or enumerate a range
        // such as 0..1000000000 for ever).
        if v > MAX_ORDER {
            return Err(bad_input(format!(
                "--{flag} {text}: {v} is above the supported maximum order {MAX_ORDER}; give \
                 orders from 0 to {MAX_ORDER}"
            )));
        }
        Ok(v)
    };
    if let Some((lo, hi)) = text.split_once("..") {
        if !allow_range {
            return Err(bad_input(format!(
                "--{flag} {text}: a range of orders needs --search; give one number without it"
            )));
        }
        let hi = hi.strip_prefix('=').unwrap_or(hi);
        let (lo, hi) = (num(lo)?, num(hi)?);
        if lo > hi {
            return Err(bad_input(format!(
                "--{flag} {text}: the range is empty (LO > HI)"
            )));
        }
        Ok(lo..=hi)
    } else {
        let v = num(text)?;
        Ok(v..=v)
    }
}

/// Maps identification errors to exit codes: problems with the user's data or orders are
/// bad input (2), the rest failed analyses (1).
pub(crate) fn ident_error(e: IdentError, a: &IdentifyArgs) -> anyhow::Error {
    let data: &Path = &a.data;
    if let (IdentError::ValidationTooShort { .. }, Some(v)) = (&e, &a.validation_data) {
        return bad_input(format!(
            "--validation-data {}: {e}. Give a longer validation record, or estimate on the \
             whole --data record without validation with --split all instead",
            v.display()
        ));
    }
    match e {
        IdentError::TooFewSamples { .. } => bad_input(format!(
            "{}: {e} (--split sets the estimation part)",
            data.display()
        )),
        IdentError::InvalidOrders { .. }
        | IdentError::LengthMismatch { .. }
        | IdentError::NonFiniteData { .. }
        | IdentError::RankDeficient { .. }
        | IdentError::NoExcitation { .. }
        | IdentError::DegenerateHankel { .. } => bad_input(format!("{}: {e}", data.display())),
        IdentError::OrderNotSupported { .. } => {
            bad_input(format!("{}: {e} (--nx, --block-rows)", data.display()))
        }
        IdentError::SingularWeighting { .. } => {
            bad_input(format!("{}: {e} (--weighting)", data.display()))
        }
        IdentError::ValidationTooShort { .. } => bad_input(format!(
            "--split: {}: {e}. Give a smaller --split, validate on another record with \
             --validation-data FILE, or estimate on the whole record with --split all",
            data.display()
        )),
        IdentError::NoAdmissibleCandidate { .. } => bad_input(format!(
            "{}: {e}. Widen --na/--nb/--nf/--nk, or give --allow-unstable to rank unstable and \
             integrating models too",
            data.display()
        )),
        other => anyhow::Error::new(other)
            .context(format!("identification on {} failed", data.display())),
    }
}

/// The prepared record of `a` (with its separate validation record, if any) and the
/// warnings about how it was read (resampling over gaps).
pub(crate) fn read_and_prepare(a: &IdentifyArgs) -> Result<(Prepared, Vec<String>)> {
    let opts = csv_options(a)?;
    let ds =
        read_csv(&a.data, &opts).map_err(|e| crate::output::csv_error(e, a.offers_resample))?;
    check_operating_point_scale(a, &ds)?;
    let mut warnings: Vec<String> = resample_warnings(&ds)
        .into_iter()
        .map(|w| format!("--resample, {}: {w}", a.data.display()))
        .collect();
    let Some(vpath) = &a.validation_data else {
        return Ok((prepare_from(a, &ds)?, warnings));
    };
    let vds = read_csv(vpath, &opts).map_err(|e| {
        let e = crate::output::csv_error(e, a.offers_resample);
        bad_input(format!("--validation-data {}: {e}", vpath.display()))
    })?;
    warnings.extend(
        resample_warnings(&vds)
            .into_iter()
            .map(|w| format!("--resample, {}: {w}", vpath.display())),
    );
    let popts = prepare_options(a)?;
    let p = prepare_with_validation(&ds, &vds, &popts).map_err(|e| match &e {
        DataError::SampleTimeMismatch { .. } => {
            bad_input(format!("--validation-data {}: {e}", vpath.display()))
        }
        DataError::InvalidOperatingPoint { channel, .. } => {
            let flag = if *channel == a.input { "u0" } else { "y0" };
            bad_input(format!("--{flag}: {e}"))
        }
        _ => bad_input(format!(
            "{e} (--data {} or --validation-data {})",
            a.data.display(),
            vpath.display()
        )),
    })?;
    Ok((p, warnings))
}

/// How the data file of `a` is read: time column or sample time, the required channels.
pub(crate) fn csv_options(a: &IdentifyArgs) -> Result<CsvOptions> {
    let opts = match (&a.time, a.ts) {
        (Some(col), _) => {
            CsvOptions::with_time_column(col.clone()).with_time_format(a.time_format.clone())
        }
        (None, Some(ts)) => {
            if !(ts.is_finite() && ts > 0.0) {
                return Err(bad_input(format!(
                    "--ts {ts}: the sample time must be a positive number of seconds"
                )));
            }
            CsvOptions::with_sample_time(ts)
        }
        (None, None) => return Err(bad_input("give --time COL or --ts SECONDS")),
    }
    .require(
        a.input
            .split(',')
            .map(|s| s.trim().to_string())
            .chain(a.output.split(',').map(|s| s.trim().to_string()))
            .chain(a.reference.clone()),
    )
    .with_resample(a.resample);
    if let Some(o) = a
        .output
        .split(',')
        .map(str::trim)
        .find(|o| a.input.split(',').any(|i| i.trim() == *o))
    {
        return Err(bad_input(format!(
            "--input and --output are both `{o}`: a model needs two different channels"
        )));
    }
    Ok(opts)
}

/// The preparation `a` asks for (channels, split, detrending, operating points).
pub(crate) fn prepare_options(a: &IdentifyArgs) -> Result<PrepareOptions> {
    let split: Split = a
        .split
        .parse()
        .map_err(|e: DataError| bad_input(format!("--split {}: {e}", a.split)))?;
    let detrend: Detrend = a
        .detrend
        .parse()
        .map_err(|e: DataError| bad_input(format!("--detrend {}: {e}", a.detrend)))?;
    Ok(PrepareOptions {
        input: a.input.clone(),
        output: a.output.clone(),
        split,
        detrend,
        u0: a.u0,
        y0: a.y0,
        initial_samples: a.initial_samples,
    })
}

/// The record of `a` from its data set `ds`: split, excitation check, detrending
/// ([`canalid_data::prepare`]), with the flags and the file in the messages.
pub(crate) fn prepare_from(a: &IdentifyArgs, ds: &canalid_data::Dataset) -> Result<Prepared> {
    let opts = prepare_options(a)?;
    prepare(ds, &opts).map_err(|e| match &e {
        DataError::InvalidSplit { .. } | DataError::SplitOutOfRange { .. } => bad_input(format!(
            "--split {} on {} ({} samples): {e}",
            a.split,
            a.data.display(),
            ds.len()
        )),
        DataError::NoExcitation { .. }
        | DataError::EmptyChannel { .. }
        | DataError::NonFiniteValue { .. } => {
            // The split succeeded before the excitation was checked.
            let ne = split_index(ds.len(), opts.split).unwrap_or(0);
            bad_input(format!(
                "{e} (file {}, estimation part: samples 1..{ne})",
                a.data.display()
            ))
        }
        DataError::InvalidOperatingPoint { channel, .. } => {
            let flag = if *channel == a.input { "u0" } else { "y0" };
            bad_input(format!("--{flag}: {e}"))
        }
        DataError::NotAtRest { .. } => bad_input(format!(
            "--detrend initial on {}: {e} (--initial-samples N)",
            a.data.display()
        )),
        DataError::InvalidInitialSamples { .. } => {
            bad_input(format!("--initial-samples on {}: {e}", a.data.display()))
        }
        _ => crate::output::csv_error(e, a.offers_resample),
    })
}

/// Completes a report's `preprocessing` with what `p` removed (`detrend` as named on the
/// command line; `given` when both operating points were given).
pub(crate) fn with_preparation(r: ModelReport, detrend: &str, p: &Prepared) -> ModelReport {
    let ne = p.n_estimation.min(p.y.len()).max(1);
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len().max(1) as f64;
    r.with_preparation(detrend, mean(&p.u_offset[..ne]), mean(&p.y_offset[..ne]))
}

/// Refuses `--u0`/`--y0` far outside the column's values: an operating point a thousand
/// times the data's span away is a unit or typing error, and its deviations (1e308 less
/// the data) overflow the estimator's sums, which then reported only "diverged".
fn check_operating_point_scale(a: &IdentifyArgs, ds: &canalid_data::Dataset) -> Result<()> {
    for (flag, value, column) in [("u0", a.u0, &a.input), ("y0", a.y0, &a.output)] {
        let Some(v) = value else { continue };
        // One column (with several inputs, --u0 does not apply: refused elsewhere).
        let Ok(data) = ds.channel(column.trim()) else {
            continue;
        };
        let (lo, hi) = data
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(*x), h.max(*x))
            });
        let scale = (hi - lo).max(lo.abs()).max(hi.abs()).max(f64::MIN_POSITIVE);
        if lo.is_finite() && (v < lo - 1e3 * scale || v > hi + 1e3 * scale) {
            return Err(bad_input(format!(
                "--{flag} {}: far outside the values of the column `{column}` ({} to {}); give the operating point in the column's units",
                crate::output::num(v),
                crate::output::num(lo),
                crate::output::num(hi)
            )));
        }
    }
    Ok(())
}

/// The structures and the order grid a command line (or a study) asks for.
pub(crate) struct Grid {
    pub structures: Vec<Structure>,
    pub space: SearchSpace,
}

pub(crate) fn grid(a: &IdentifyArgs) -> Result<Grid> {
    let mut structures = Vec::new();
    for s in a.structure.split(',') {
        let st: Structure = s
            .parse()
            .map_err(|e: String| bad_input(format!("--structure: {e}")))?;
        if !structures.contains(&st) {
            structures.push(st);
        }
    }
    if structures.len() > 1 && !a.search {
        return Err(bad_input(
            "--structure: a list of structures needs --search",
        ));
    }
    let get = |flag: &str, v: &Option<String>| -> Result<Option<RangeInclusive<usize>>> {
        v.as_deref()
            .map(|t| parse_range(flag, t, a.search))
            .transpose()
    };
    let na = get("na", &a.na)?;
    let nb = get("nb", &a.nb)?;
    let nc = get("nc", &a.nc)?;
    let nd = get("nd", &a.nd)?;
    let nf = get("nf", &a.nf)?;
    let nk = get("nk", &a.nk)?;
    let nf = nf.or_else(|| na.clone());
    let nd = nd.or_else(|| nc.clone());
    let need = |flag: &str,
                r: &Option<RangeInclusive<usize>>,
                why: &str|
     -> Result<RangeInclusive<usize>> {
        r.clone()
            .ok_or_else(|| bad_input(format!("--{flag} is required for {why}")))
    };
    let uses = |i: usize| structures.iter().any(|s| s.uses()[i]);
    let list = a.structure.as_str();
    let space = SearchSpace {
        structures: structures.clone(),
        na: if uses(0) {
            need("na", &na, list)?
        } else {
            0..=0
        },
        nb: need("nb", &nb, list)?,
        nc: if uses(2) {
            need("nc", &nc, list)?
        } else {
            0..=0
        },
        nd: if uses(3) {
            need("nd (or --nc)", &nd, list)?
        } else {
            0..=0
        },
        nf: if uses(4) {
            need("nf (or --na)", &nf, list)?
        } else {
            0..=0
        },
        nk: need("nk", &nk, list)?,
    };
    Ok(Grid { structures, space })
}

/// The model a command line names: the single model, or the best of a search; with the
/// continuous reading when `--continuous` is given.
pub fn compute_best(a: &IdentifyArgs) -> Result<ModelReport> {
    let g = grid(a)?;
    let opts = options(a);
    let (p, _) = read_and_prepare(a)?;
    let rec = Record {
        y: &p.y,
        u: &p.u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    };
    let report = if a.search {
        search_ranked(&rec, &g.space, &opts, rank_by(a))
            .map_err(|e| ident_error(e, a))?
            .best
    } else {
        identify(&rec, g.structures[0], single_orders(&g.space), &opts)
            .map_err(|e| ident_error(e, a))?
    };
    let report = with_preparation(report, &a.detrend, &p);
    Ok(if a.continuous {
        attach_continuous(report)
    } else {
        report
    })
}

pub(crate) fn rank_by(a: &IdentifyArgs) -> RankBy {
    match a.rank_by.as_str() {
        "aic" => RankBy::Aic,
        "aicc" => RankBy::Aicc,
        "mdl" => RankBy::Mdl,
        _ => RankBy::FitValidation,
    }
}

pub(crate) fn single_orders(s: &SearchSpace) -> Orders {
    Orders {
        na: *s.na.start(),
        nb: *s.nb.start(),
        nc: *s.nc.start(),
        nd: *s.nd.start(),
        nf: *s.nf.start(),
        nk: *s.nk.start(),
    }
}

pub(crate) fn options(a: &IdentifyArgs) -> IdentifyOptions {
    let ic = |s: &str| match s {
        "zero" => InitialCondition::Zero,
        "carry" => InitialCondition::Carry,
        _ => InitialCondition::Estimate,
    };
    IdentifyOptions {
        pem: canalid_ident::PemOptions {
            max_iterations: a.max_iterations,
            initial_condition: ic(&a.estimation_ic),
            // A given output operating point is not estimated again.
            estimate_offset: a.detrend == "offset" && a.y0.is_none(),
            ..Default::default()
        },
        initial_condition: ic(&a.ic),
        prediction_horizon: a.horizon.max(1),
        max_lag: 25,
        allow_unstable: a.allow_unstable,
        separate_validation: a.validation_data.is_some(),
        allow_free_response: a.allow_free_response,
    }
}

pub fn run(a: IdentifyArgs) -> Result<()> {
    if a.structure.trim().eq_ignore_ascii_case("ss") {
        return crate::ss_cmd::run(&a);
    }
    for (flag, given) in [
        ("--nx", a.nx.is_some()),
        ("--block-rows", a.block_rows.is_some()),
        ("--weighting", a.weighting.is_some()),
    ] {
        if given {
            return Err(bad_input(format!(
                "{flag} is the state order of --structure ss; polynomial models take --na, --nb, ..."
            )));
        }
    }
    if let Some(r) = &a.refine {
        return Err(bad_input(format!(
            "--refine {r} refines a --structure ss model; polynomial models (--structure {}) \
             are prediction-error estimates already",
            a.structure
        )));
    }
    if a.output.contains(',') {
        return Err(bad_input(format!(
            "--output {}: several outputs need --structure ss (a state-space model); \
             polynomial models have one output",
            a.output
        )));
    }
    if let Some(r) = &a.reference {
        for (flag, given) in [
            ("--recursive", a.recursive.is_some()),
            ("--validation-data", a.validation_data.is_some()),
        ] {
            if given {
                return Err(bad_input(format!(
                    "--reference {r} is not available with {flag} yet; identify without one of them"
                )));
            }
        }
        if a.input.split(',').any(|i| i.trim() == r) || r == &a.output {
            return Err(bad_input(format!(
                "--reference {r}: the reference must be a column other than the input and the output"
            )));
        }
        if a.reference_taps == 0 {
            return Err(bad_input(
                "--reference-taps: the FIR needs at least 1 coefficient",
            ));
        }
    }
    if a.recursive.is_some() {
        return crate::recursive_cmd::run(&a);
    }
    if a.input.contains(',') {
        return crate::miso_cmd::run(&a);
    }
    if let Some(list) = &a.reference_inputs {
        return Err(bad_input(format!(
            "--reference-inputs {list}: names the inputs under control among several (--input a,b); with one input, that input is projected"
        )));
    }
    // Everything the user typed is checked before the data are read and the work starts.
    let g = grid(&a)?;
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    if let Some(p) = &a.plot {
        check_plot_path(p)?;
    }
    for (flag, value, column) in [("u0", a.u0, &a.input), ("y0", a.y0, &a.output)] {
        if let Some(v) = value.filter(|v| !v.is_finite()) {
            return Err(bad_input(format!(
                "--{flag} {v}: the operating point must be a finite number, in the units of \
                 the column `{column}`"
            )));
        }
    }
    let opts = options(&a);
    let (mut p, mut read_warnings) = read_and_prepare(&a)?;
    if let Some(rcol) = &a.reference {
        read_warnings.push(two_stage(&a, rcol, &mut p)?);
    }
    let rec = Record {
        y: &p.y,
        u: &p.u,
        n_estimation: p.n_estimation,
        sample_time_s: p.sample_time_s,
    };
    let quiet_stdout = a.json.as_deref() == Some("-");
    if a.search {
        let mut report =
            search_ranked(&rec, &g.space, &opts, rank_by(&a)).map_err(|e| ident_error(e, &a))?;
        report.warnings.splice(0..0, read_warnings);
        report.best = with_preparation(report.best, &a.detrend, &p);
        if a.continuous {
            report.best = attach_continuous(report.best);
        }
        if !quiet_stdout {
            crate::output::stdout(&render_search(&report, 15));
        }
        if let Some(j) = &a.json {
            emit_json(j, &report)?;
        }
        if let Some(path) = &a.plot {
            let per_structure = best_per_structure(&rec, &g.structures, &report, &opts);
            let ps = report.best.shifted(&p, opts.separate_validation);
            let recs = Record { y: &ps.y, ..rec };
            figures(path, &ps, &recs, &per_structure, &report.best)?;
        }
    } else {
        let mut report = identify(&rec, g.structures[0], single_orders(&g.space), &opts)
            .map_err(|e| ident_error(e, &a))?;
        report.warnings.splice(0..0, read_warnings);
        report = with_preparation(report, &a.detrend, &p);
        if a.continuous {
            report = attach_continuous(report);
        }
        if !quiet_stdout {
            crate::output::stdout(&render_model(&report));
        }
        if let Some(j) = &a.json {
            emit_json(j, &report)?;
        }
        if let Some(path) = &a.plot {
            let ps = report.shifted(&p, opts.separate_validation);
            let recs = Record { y: &ps.y, ..rec };
            figures(path, &ps, &recs, std::slice::from_ref(&report), &report)?;
        }
    }
    Ok(())
}

/// Stage 1 of the two-stage method: replaces the input of `p` by its projection on the
/// reference column `rcol` and returns the warning that says so.
fn two_stage(a: &IdentifyArgs, rcol: &str, p: &mut Prepared) -> Result<String> {
    let ds = read_csv(&a.data, &csv_options(a)?)
        .map_err(|e| crate::output::csv_error(e, a.offers_resample))?;
    let mut po = prepare_options(a)?;
    po.input = rcol.to_string();
    po.u0 = None;
    let pr = prepare(&ds, &po).map_err(|e| {
        bad_input(format!(
            "--reference {rcol}: {e} (file {})",
            a.data.display()
        ))
    })?;
    let (ur, fit) = canalid_ident::feedback::project_on_reference(
        &p.u,
        &pr.u,
        p.n_estimation,
        a.reference_taps,
    )
    .map_err(|e| bad_input(format!("--reference {rcol}: {e}")))?;
    p.u = ur;
    Ok(format!(
        "two-stage method (Van den Hof & Schrama 1993): the model is estimated from the input \
         projected on the reference `{rcol}` (causal FIR of {} taps fitted on the estimation \
         part, FIT {fit:.1} % of the input); FIT and residual tests are on the projected input",
        a.reference_taps
    ))
}

/// Adds the continuous reading; a model without a continuous equivalent keeps a warning that
/// says why (and no `continuous` key).
pub(crate) fn attach_continuous(r: ModelReport) -> ModelReport {
    r.with_continuous_or_warning()
}

/// The compare figure and the residual figure ([`canalid_study::figures::comparison`]),
/// written to `path` and its `-residuals` sibling (SVG or PNG by the extension).
pub fn figures(
    path: &Path,
    p: &Prepared,
    rec: &Record<'_>,
    models: &[ModelReport],
    main: &ModelReport,
) -> Result<()> {
    let (compare, residuals) = canalid_study::figures::comparison(p, rec, models, main);
    canalid_report::save(path, &compare)
        .with_context(|| format!("cannot draw {}", path.display()))?;
    let rpath = sibling(path, "residuals");
    canalid_report::save(&rpath, &residuals)
        .with_context(|| format!("cannot draw {}", rpath.display()))?;
    eprintln!("wrote {} and {}", path.display(), rpath.display());
    Ok(())
}

/// `+/- sd`, or `not identifiable` for a standard deviation the data do not determine.
pub(crate) fn std_text(sd: f64) -> String {
    if sd.is_finite() {
        format!("+/- {sd:.2e}")
    } else {
        "not identifiable".into()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.2}")).unwrap_or_else(|| "-".into())
}

/// The ranked table as text.
pub fn render_search(r: &SearchReport, rows: usize) -> String {
    let mut s = String::new();
    let total = r.candidates.len();
    s.push_str(&format!(
        "{} candidates, ranked by {} (FIT by simulation, initial state {}):\n",
        total,
        r.ranked_by,
        r.best.fit_percent.initial_condition.name()
    ));
    s.push_str(" rank  structure  orders                      np  FIT val %  FIT est %   AIC rank  MDL rank  conv  admissible  resid\n");
    for c in r.candidates.iter().take(rows) {
        let o = c.orders;
        s.push_str(&format!(
            " {:>4}  {:<9}  {:<26}  {:>2}  {:>9}  {:>9}  {:>8}  {:>8}  {:<4}  {:<10}  {}\n",
            c.rank,
            c.structure.name(),
            o.label(c.structure),
            c.n_params,
            opt(c.fit_validation),
            opt(c.fit_estimation),
            c.rank_aic
                .map(|v| v.to_string())
                .unwrap_or_else(|| "-".into()),
            c.rank_mdl
                .map(|v| v.to_string())
                .unwrap_or_else(|| "-".into()),
            match (&c.error, c.converged) {
                (Some(_), _) => "-",
                (None, true) => "yes",
                (None, false) => "NO",
            },
            match c.admissible {
                Some(true) => "yes",
                Some(false) => "NO",
                None => "-",
            },
            match (&c.error, c.residual_tests_pass) {
                (Some(e), _) => format!("failed: {e}"),
                (None, Some(true)) => "pass".into(),
                (None, Some(false)) => "fail".into(),
                _ => "-".into(),
            }
        ));
    }
    if total > rows {
        s.push_str(&format!(" ... {} more (all in --json)\n", total - rows));
    }
    let not_admissible: Vec<&canalid_ident::search::Candidate> = r
        .candidates
        .iter()
        .filter(|c| c.admissible == Some(false))
        .collect();
    if !not_admissible.is_empty() {
        s.push_str(&format!(
            " {} candidates are not admissible{} (e.g. {} {}: {})\n",
            not_admissible.len(),
            if r.allow_unstable {
                ", ranked with the others (--allow-unstable)"
            } else {
                " and come last, unranked (--allow-unstable ranks them)"
            },
            not_admissible[0].structure.name(),
            not_admissible[0].orders.label(not_admissible[0].structure),
            not_admissible[0]
                .inadmissible_reason
                .as_deref()
                .unwrap_or("")
        ));
    }
    for w in &r.warnings {
        s.push_str(&format!(" warning: {w}\n"));
    }
    if let Some(sel) = &r.selection {
        for p in sel.passed_over.iter().take(5) {
            s.push_str(&format!(
                " passed over: {} ({}){}\n",
                p.candidate,
                p.rule.replace('_', " "),
                p.preferred
                    .as_deref()
                    .map(|b| format!(", for {b}"))
                    .unwrap_or_default()
            ));
        }
        if sel.passed_over.len() > 5 {
            s.push_str(&format!(
                " ... {} more passed over (all in --json selection)\n",
                sel.passed_over.len() - 5
            ));
        }
    }
    s.push_str(&format!("\nBest model (rank {}):\n", r.best_rank));
    s.push_str(&render_model(&r.best));
    s
}

/// One model as text.
pub fn render_model(r: &ModelReport) -> String {
    let m = r.model();
    let mut s = String::new();
    s.push_str(&format!(
        "{} {}  (Ts = {} s, delay {} s)\n",
        r.structure.name().to_uppercase(),
        m.orders.label(r.structure),
        r.sample_time_s,
        m.orders.nk as f64 * r.sample_time_s
    ));
    for p in &r.parameters {
        s.push_str(&format!(
            "  {:<4} = {:>13.6e}  {}\n",
            p.name,
            p.value,
            std_text(p.std)
        ));
    }
    if let Some(pp) = &r.preprocessing {
        s.push_str(&format!(
            "  operating point ({}): input {:.6e}, output {:.6e}{}\n",
            pp.detrend,
            pp.input_offset,
            pp.output_offset,
            match (pp.output_offset_std, pp.output_offset_fitted) {
                (Some(sd), Some(c)) => format!(
                    " {} (of which {c:.3e} estimated with the model)",
                    std_text(sd)
                ),
                _ => String::new(),
            }
        ));
    }
    let f = &r.fit_percent;
    s.push_str(&format!(
        "  FIT (simulation, initial state {}): estimation {:.2} %, validation {}\n",
        f.initial_condition.name(),
        f.estimation,
        f.validation
            .map(|v| format!("{v:.2} %"))
            .unwrap_or_else(|| "-".into())
    ));
    if let Some(v) = f.validation_from_rest {
        s.push_str(&format!(
            "  FIT from rest (the input alone): validation {v:.2} %{}\n",
            if r.free_response_dominates {
                " -- the free response dominates"
            } else {
                ""
            }
        ));
    }
    s.push_str(&format!(
        "  FIT ({}-step prediction): estimation {:.2} %, validation {}\n",
        f.prediction.horizon,
        f.prediction.estimation,
        f.prediction
            .validation
            .map(|v| format!("{v:.2} %"))
            .unwrap_or_else(|| "-".into())
    ));
    let rt = &r.residual_tests;
    s.push_str(&format!(
        "  residuals ({} data, {} lags, 99 %): whiteness {} (Ljung-Box p = {:.3}, {} lags outside), independence {} ({} lags outside)\n",
        rt.data,
        rt.max_lag,
        if rt.whiteness.pass { "pass" } else { "FAIL" },
        rt.ljung_box.p_value,
        rt.whiteness.lags_outside.len(),
        if rt.independence.pass { "pass" } else { "FAIL" },
        rt.independence.lags_outside.len()
    ));
    s.push_str(&format!(
        "  loss {:.4e}, noise variance {:.4e}, static gain {:.5}, AIC {:.3}, AICc {:.3}, MDL {:.4e} ({} coefficients with the initial state), {} ({} iterations)\n",
        r.loss,
        r.noise_variance,
        r.static_gain,
        r.information_criteria.aic,
        r.information_criteria.aicc,
        r.information_criteria.mdl,
        r.information_criteria.n_coefficients,
        r.estimation.stop_description,
        r.estimation.iterations
    ));
    if r.estimation.covariance_ar_order > 0 {
        s.push_str(&format!("  covariance: {}\n", r.estimation.covariance));
    }
    s.push_str(&format!(
        "  admissible: {}\n",
        match &r.inadmissible_reason {
            None => "yes".to_string(),
            Some(why) => format!("NO ({why})"),
        }
    ));
    if let Some(c) = &r.continuous {
        s.push_str(&crate::convert_cmd::render_continuous(c));
    }
    for w in &r.warnings {
        s.push_str(&format!("  warning: {w}\n"));
    }
    s
}
