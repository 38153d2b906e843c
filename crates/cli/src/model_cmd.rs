//! `canalid simulate`, `canalid freq` and `canalid fit`: continuous and fractional-order
//! models with delay (paper 001).

use crate::bad_input;
use crate::design_loop_cmd::design_error;
use crate::output::{check_plot_path, check_writable, emit_json, sibling};
use anyhow::{Context, Result};
use canalid_data::{read_csv, CsvOptions};
use canalid_design::interconnect::System;
use canalid_design::reports::{
    interconnection_step, tito_channels, ElementResponse, FrequencyResponseReport,
    FrequencyResponsesReport, ResponseReport, TitoResponseReport, INTERCONNECTION_METHOD,
    SCHEMA_VERSION,
};
use canalid_ident::fit::{fit, Criterion, FitError, FitOptions, FitReport, FitStructure};
use canalid_lti::continuous::oustaloup::OustaloupSpec;
use canalid_lti::continuous::{
    builtin, freq_response, log_grid, parse, simulate, Excitation, Method, ModelError, SimOptions,
    Tf, Tito,
};
use canalid_lti::continuous::{parse_quasi, quasi_freq_response, QuasiTf};
use canalid_report::{line_plot, LinePlot, Series};
use std::path::{Path, PathBuf};

const MODEL_HELP: &str = "Models: a transfer function as in a paper, e.g. \
'2.056/(1+4.0*s^0.91)*exp(-1.05*s)', '0.8/((3*s+1)*(0.5*s+1))*exp(-0.337*s)', \
'(1.051*s+0.3175)/s', '2.056/(1+4 s^0.91) e^{-1.05 s}'; or a built-in two-input model \
paper001-table1, paper001-table2, paper001-table3-step5, paper001-table3-step6 (inputs u1 \
pump, u2 gate; outputs y1 = y_up, y2 = y_dwe), or one element of it, e.g. paper001-table2:G22.";

/// Arguments of `canalid simulate`.
#[derive(clap::Args, Debug)]
#[command(after_help = MODEL_HELP)]
pub struct SimulateArgs {
    /// The model (see below).
    #[arg(long, value_name = "EXPR|NAME")]
    pub model: String,
    /// Response to a unit step at t = 0.
    #[arg(long, conflicts_with_all = ["impulse", "input"])]
    pub step: bool,
    /// Response to a unit impulse at t = 0 (the impulse response).
    #[arg(long, conflicts_with = "input")]
    pub impulse: bool,
    /// Input samples from a CSV file (held constant between samples); the model starts at
    /// rest, so give the input as a deviation from its operating point or use --u0.
    #[arg(long, value_name = "FILE.csv")]
    pub input: Option<PathBuf>,
    /// Input column (two comma-separated columns u1,u2 for a two-input model).
    #[arg(long, value_name = "COL", requires = "input")]
    pub input_column: Option<String>,
    /// Time column of the input file (sets the step; otherwise --dt is the sample time).
    #[arg(long, value_name = "COL", requires = "input")]
    pub time: Option<String>,
    /// Operating point subtracted from the input samples.
    #[arg(
        long,
        allow_hyphen_values = true,
        default_value_t = 0.0,
        value_name = "VALUE"
    )]
    pub u0: f64,
    /// End of the simulation (s).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub t_end: f64,
    /// Time step (s); default t_end/1000 for --step and --impulse.
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub dt: Option<f64>,
    /// Fractional powers: `exact` (default) or `oustaloup` (the rational approximation on
    /// --band with --order).
    #[arg(long, default_value = "exact", value_parser = ["exact", "oustaloup"])]
    pub method: String,
    /// Band of the Oustaloup approximation, rad/s.
    #[arg(long, value_name = "WB,WH", default_value = "1e-3,1e3")]
    pub band: String,
    /// Order N of the Oustaloup approximation (2N+1 poles and zeros per power).
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub order: usize,
    /// Write {"t": [...], "y": [...]} to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Figure of the response (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Arguments of `canalid freq`.
#[derive(clap::Args, Debug)]
#[command(after_help = MODEL_HELP)]
pub struct FreqArgs {
    /// The model (see below).
    #[arg(long, value_name = "EXPR|NAME")]
    pub model: String,
    /// Lowest angular frequency (rad/s).
    #[arg(
        long,
        default_value_t = 1e-3,
        value_name = "RAD_S",
        allow_hyphen_values = true
    )]
    pub w_min: f64,
    /// Highest angular frequency (rad/s).
    #[arg(
        long,
        default_value_t = 1e2,
        value_name = "RAD_S",
        allow_hyphen_values = true
    )]
    pub w_max: f64,
    /// Number of frequencies (logarithmic spacing).
    #[arg(long, default_value_t = 400)]
    pub points: usize,
    /// Write {"w", "magnitude", "magnitude_db", "phase_deg"} to FILE, or to standard output
    /// with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Bode figure: magnitude to FILE, phase to FILE-phase.EXT (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Arguments of `canalid fit`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Structures: fopdt K e^{-tau s}/(1+T s); fractional-fopdt K e^{-tau s}/(1+T \
s^alpha); sopdt K e^{-tau s}/((1+T s)(1+T_B s)); lead-lag K (1+T_z s) e^{-tau s}/(1+T s); \
resonant K e^{-tau s}/((1+T s)(1+2 zeta s/w_n+s^2/w_n^2)); fractional-zero K s^beta \
e^{-tau s}/(1+T s^alpha).\n\nThe criterion E is eq. (3) of paper 001, normalised by the \
steady-state change (mean of the last 10 % of the record).\n\nExample:\n  canalid fit --data \
step6.csv --time t --input gate --output level --structure fractional-fopdt --json -"
)]
pub struct FitArgs {
    /// Experiment CSV file (a header row of channel names).
    #[arg(long, value_name = "FILE.csv")]
    pub data: PathBuf,
    /// Time column, in seconds or ISO 8601 (uniform sampling).
    #[arg(long, value_name = "COL")]
    pub time: String,
    /// Format of the time column's date-times in strftime notation, e.g. '%d/%m/%Y %H:%M:%S'
    /// for a SCADA export (with %z the zone of each row is applied); by default the column
    /// holds seconds or ISO 8601.
    #[arg(long, value_name = "FORMAT")]
    pub time_format: Option<String>,
    /// Input channel.
    #[arg(long, value_name = "COL")]
    pub input: String,
    /// Output channel.
    #[arg(long, value_name = "COL")]
    pub output: String,
    /// Model structure.
    #[arg(long, value_parser = ["fopdt", "fractional-fopdt", "sopdt", "lead-lag", "resonant", "fractional-zero"])]
    pub structure: String,
    /// What is minimised: the index E of eq. (3) or the RMS output error.
    #[arg(long, default_value = "e", value_parser = ["e", "output-error"])]
    pub criterion: String,
    /// Integer model for the improvement percentage (Table 2), or `none`.
    #[arg(long, default_value = "fopdt", value_parser = ["fopdt", "sopdt", "lead-lag", "resonant", "none"])]
    pub reference: String,
    /// Interpolate non-uniform or gapped time stamps onto a uniform grid.
    #[arg(long)]
    pub resample: bool,
    /// Write the result as JSON to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Figure of the data against the fitted and reference models (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// A model from the command line: one transfer function, an interconnection of delayed
/// blocks (a sum of differently delayed terms, `feedback(G, H)`), or a two-input model.
enum Model {
    Siso(Box<Tf>),
    Quasi(Box<QuasiTf>),
    Tito(Box<Tito>),
}

fn model_error(flag: &str, e: ModelError) -> anyhow::Error {
    bad_input(format!("{flag}: {e}"))
}

fn resolve_model(text: &str) -> Result<Model> {
    let t = text.trim();
    if t.starts_with("paper") {
        let (name, element) = match t.split_once(':') {
            Some((n, e)) => (n, Some(e)),
            None => (t, None),
        };
        let m = builtin(name).map_err(|e| model_error("--model", e))?;
        return match element {
            None => Ok(Model::Tito(Box::new(m))),
            Some(e) => m
                .element(e)
                .cloned()
                .map(|g| Model::Siso(Box::new(g)))
                .ok_or_else(|| {
                    bad_input(format!(
                        "--model {text}: `{e}` is not an element; use {name}:G11, :G12, :G21 or :G22"
                    ))
                }),
        };
    }
    match parse(text) {
        Ok(g) => Ok(Model::Siso(Box::new(g))),
        // Not one N/D e^{-tau s}: an interconnection when the wider grammar reads it (its
        // error is then the relevant one, it knows feedback(...) and delayed sums).
        Err(_) => parse_quasi(text)
            .map(|q| Model::Quasi(Box::new(q)))
            .map_err(|e| model_error("--model", e)),
    }
}

fn check_outputs(json: &Option<String>, plot: &Option<PathBuf>) -> Result<()> {
    if let Some(j) = json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    if let Some(p) = plot {
        check_plot_path(p)?;
    }
    Ok(())
}

fn positive(flag: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(bad_input(format!(
            "{flag} {v}: must be a positive number of seconds"
        )))
    }
}

fn method_of(a: &SimulateArgs) -> Result<Method> {
    if a.method == "exact" {
        return Ok(Method::Exact);
    }
    let parts: Vec<&str> = a.band.split(',').collect();
    let parsed: Vec<Option<f64>> = parts.iter().map(|p| p.trim().parse().ok()).collect();
    let (w_low, w_high) = match parsed.as_slice() {
        [Some(a), Some(b)] => (*a, *b),
        _ => {
            return Err(bad_input(format!(
                "--band {}: give two frequencies in rad/s, e.g. --band 1e-3,1e3",
                a.band
            )))
        }
    };
    let spec = OustaloupSpec {
        w_low,
        w_high,
        order: a.order,
    };
    spec.validate()
        .map_err(|e| model_error("--band/--order", e))?;
    Ok(Method::Oustaloup(spec))
}

/// Input samples read from the CSV: columns and the sample time.
fn read_inputs(a: &SimulateArgs, n_columns: usize) -> Result<(Vec<Vec<f64>>, f64)> {
    let path = a.input.as_ref().expect("checked by the caller");
    let cols: Vec<String> = match &a.input_column {
        Some(c) => c.split(',').map(|s| s.trim().to_string()).collect(),
        None => {
            return Err(bad_input(
                "--input needs --input-column COL (u1,u2 for a two-input model)",
            ))
        }
    };
    if cols.len() != n_columns {
        return Err(bad_input(format!(
            "--input-column {}: the model has {n_columns} input{}; give {n_columns} column name{}",
            a.input_column.as_deref().unwrap_or(""),
            if n_columns == 1 { "" } else { "s" },
            if n_columns == 1 {
                ""
            } else {
                "s separated by a comma"
            }
        )));
    }
    let opts = match (&a.time, a.dt) {
        (Some(t), None) => CsvOptions::with_time_column(t.clone()),
        (Some(_), Some(_)) => {
            return Err(bad_input(
                "--time and --dt both give the sample time; keep one",
            ))
        }
        (None, Some(dt)) => CsvOptions::with_sample_time(positive("--dt", dt)?),
        (None, None) => {
            return Err(bad_input(
                "--input needs the sample time: --time COL (a time column) or --dt SECONDS",
            ))
        }
    }
    .require(cols.clone());
    let ds = read_csv(path, &opts).map_err(|e| bad_input(e.to_string()))?;
    let mut out = Vec::new();
    for c in &cols {
        let v = ds.channel(c).map_err(|e| bad_input(e.to_string()))?;
        out.push(v.iter().map(|x| x - a.u0).collect());
    }
    Ok((out, ds.sample_time_s))
}

/// `canalid simulate`.
pub fn run_simulate(a: SimulateArgs) -> Result<()> {
    check_outputs(&a.json, &a.plot)?;
    let model = resolve_model(&a.model)?;
    if !(a.step || a.impulse || a.input.is_some()) {
        return Err(bad_input(
            "say what drives the model: --step, --impulse or --input FILE.csv --input-column COL",
        ));
    }
    if !(a.t_end.is_finite() && a.t_end >= 0.0) {
        return Err(bad_input(format!(
            "--t-end {}: the horizon must be a number of seconds >= 0",
            a.t_end
        )));
    }
    let method = method_of(&a)?;
    let n_inputs = match &model {
        Model::Siso(_) | Model::Quasi(_) => 1,
        Model::Tito(_) => 2,
    };
    if matches!(model, Model::Quasi(_)) {
        if a.impulse {
            return Err(bad_input(
                "--impulse: the impulse response of an interconnection of delayed blocks is not computed; use --step or --input",
            ));
        }
        if !matches!(method, Method::Exact) {
            return Err(bad_input(
                "--method oustaloup applies to one transfer function; an interconnection is simulated with its blocks exact",
            ));
        }
    }
    let (inputs, dt) = if a.input.is_some() {
        read_inputs(&a, n_inputs)?
    } else {
        let dt = match a.dt {
            Some(dt) => positive("--dt", dt)?,
            None if a.t_end > 0.0 => a.t_end / 1000.0,
            None => 1.0,
        };
        (Vec::new(), dt)
    };
    let opts = SimOptions { dt, method };
    let sim_err = |e: ModelError| model_error("simulate", e);
    let excitation = |k: usize| -> Excitation<'_> {
        if a.step {
            Excitation::Step
        } else if a.impulse {
            Excitation::Impulse
        } else {
            Excitation::Input(&inputs[k])
        }
    };
    let what = if a.step {
        "step"
    } else if a.impulse {
        "impulse"
    } else {
        "input"
    };
    let (value, series) = match &model {
        Model::Siso(g) => {
            let r = simulate(g, excitation(0), a.t_end, &opts).map_err(sim_err)?;
            for n in &r.notes {
                eprintln!("note: {n}");
            }
            let series = vec![Series {
                label: "y".into(),
                x: r.t.clone(),
                y: r.y.clone(),
            }];
            let v = serde_json::to_value(ResponseReport {
                schema_version: SCHEMA_VERSION,
                model: g.to_expression(),
                excitation: what.into(),
                dt,
                method: r.method.into(),
                error_estimate: None,
                notes: r.notes,
                t: r.t,
                y: r.y,
            })?;
            (v, series)
        }
        Model::Quasi(q) => {
            let sys = System::from_quasi(q).map_err(|e| design_error("--model", e))?;
            let (t, y, error_estimate) = if a.step {
                if a.t_end <= 0.0 {
                    return Err(bad_input(
                        "--t-end: must be positive for an interconnection",
                    ));
                }
                let (t, y, e) = interconnection_step(&sys, a.t_end, dt)
                    .map_err(|e| design_error("--model", e))?;
                (t, y, Some(e))
            } else {
                let y = sys
                    .input_response(&inputs[0], dt, None)
                    .map_err(|e| design_error("--input", e))?;
                let t = (0..y.len()).map(|k| k as f64 * dt).collect();
                (t, y, None)
            };
            let series = vec![Series {
                label: "y".into(),
                x: t.clone(),
                y: y.clone(),
            }];
            let v = serde_json::to_value(ResponseReport {
                schema_version: SCHEMA_VERSION,
                t,
                y,
                model: q.to_expression(),
                excitation: what.into(),
                dt,
                method: INTERCONNECTION_METHOD.into(),
                error_estimate: Some(error_estimate),
                notes: vec![],
            })?;
            (v, series)
        }
        Model::Tito(m) => {
            let n = canalid_lti::continuous::sim::sample_count(a.t_end, dt).map_err(sim_err)?;
            let mut series = Vec::new();
            let v = if a.input.is_some() {
                let r = m
                    .simulate(&inputs[0], &inputs[1], a.t_end, &opts)
                    .map_err(sim_err)?;
                for (label, y) in [("y1", &r.y1), ("y2", &r.y2)] {
                    series.push(Series {
                        label: label.into(),
                        x: r.t.clone(),
                        y: y.clone(),
                    });
                }
                serde_json::to_value(TitoResponseReport {
                    schema_version: SCHEMA_VERSION,
                    t: r.t,
                    y1: r.y1,
                    y2: r.y2,
                    model: m.name.clone(),
                    excitation: what.into(),
                    dt,
                    inputs: m.inputs.clone(),
                    outputs: m.outputs.clone(),
                    notes: r.notes,
                })?
            } else {
                // The response of each output to each input alone.
                let r = tito_channels(m, what, excitation(0), a.t_end, &opts).map_err(sim_err)?;
                debug_assert_eq!(r.t.len(), n);
                for j in 1..=2 {
                    for i in 1..=2 {
                        series.push(Series {
                            label: format!("y{i} ({what} on u{j})"),
                            x: r.t.clone(),
                            y: r.response(what, i, j).to_vec(),
                        });
                    }
                }
                serde_json::to_value(r)?
            };
            (v, series)
        }
    };
    if let Some(j) = &a.json {
        emit_json(j, &value)?;
    } else {
        // A table on standard output: time and the outputs, as CSV.
        let mut s = String::from("t");
        for sr in &series {
            s.push(',');
            s.push_str(&sr.label.replace(',', ";"));
        }
        s.push('\n');
        for k in 0..series[0].x.len() {
            s.push_str(&format!("{}", series[0].x[k]));
            for sr in &series {
                s.push_str(&format!(",{}", sr.y[k]));
            }
            s.push('\n');
        }
        crate::output::stdout(&s);
    }
    if let Some(p) = &a.plot {
        let plot = LinePlot {
            title: format!("{} response of {}", what, a.model),
            x_label: "Time (s)".into(),
            y_label: "Output".into(),
            series,
            vlines: vec![],
        }
        .with_auto_time_axis();
        line_plot(p, &plot).with_context(|| format!("cannot draw {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// `canalid freq`.
pub fn run_freq(a: FreqArgs) -> Result<()> {
    check_outputs(&a.json, &a.plot)?;
    let model = resolve_model(&a.model)?;
    let w = log_grid(a.w_min, a.w_max, a.points)
        .map_err(|e| model_error("--w-min/--w-max/--points", e))?;
    let elements: Vec<(String, Tf)> = match &model {
        Model::Siso(g) => vec![("G".into(), (**g).clone())],
        Model::Quasi(q) => {
            let f = quasi_freq_response(q, &w).map_err(|e| model_error("freq", e))?;
            return emit_freq(&a, vec![("G".into(), q.to_expression(), f)], &w);
        }
        Model::Tito(m) => {
            let mut v = Vec::new();
            for i in 0..2 {
                for j in 0..2 {
                    v.push((format!("G{}{}", i + 1, j + 1), m.g[i][j].clone()));
                }
            }
            v
        }
    };
    let mut responses = Vec::new();
    for (name, g) in &elements {
        let f = freq_response(g, &w).map_err(|e| model_error("freq", e))?;
        responses.push((name.clone(), g.to_expression(), f));
    }
    emit_freq(&a, responses, &w)
}

/// The JSON or table, and the Bode figures, of `canalid freq`.
fn emit_freq(
    a: &FreqArgs,
    responses: Vec<(String, String, canalid_lti::continuous::FreqResponse)>,
    w: &[f64],
) -> Result<()> {
    let value = if responses.len() == 1 {
        let (_, expr, f) = &responses[0];
        serde_json::to_value(FrequencyResponseReport {
            schema_version: SCHEMA_VERSION,
            response: f.clone(),
            model: expr.clone(),
        })?
    } else {
        serde_json::to_value(FrequencyResponsesReport {
            schema_version: SCHEMA_VERSION,
            w: w.to_vec(),
            elements: responses
                .iter()
                .map(|(name, expr, f)| {
                    (
                        name.clone(),
                        ElementResponse {
                            magnitude: f.magnitude.clone(),
                            magnitude_db: f.magnitude_db.clone(),
                            phase_deg: f.phase_deg.clone(),
                            model: expr.clone(),
                        },
                    )
                })
                .collect(),
        })?
    };
    match &a.json {
        Some(j) => emit_json(j, &value)?,
        None => {
            let mut s = String::from("w_rad_s");
            for (name, _, _) in &responses {
                s.push_str(&format!(",{name}_magnitude_db,{name}_phase_deg"));
            }
            s.push('\n');
            for (k, wk) in w.iter().enumerate() {
                s.push_str(&format!("{wk}"));
                for (_, _, f) in &responses {
                    s.push_str(&format!(",{},{}", f.magnitude_db[k], f.phase_deg[k]));
                }
                s.push('\n');
            }
            crate::output::stdout(&s);
        }
    }
    if let Some(p) = &a.plot {
        let lw: Vec<f64> = w.iter().map(|x| x.log10()).collect();
        let mk =
            |pick: &dyn Fn(&canalid_lti::continuous::FreqResponse) -> Vec<f64>| -> Vec<Series> {
                responses
                    .iter()
                    .map(|(name, _, f)| Series {
                        label: name.clone(),
                        x: lw.clone(),
                        y: pick(f),
                    })
                    .collect()
            };
        let mag = LinePlot {
            title: format!("Bode magnitude of {}", a.model),
            x_label: "log10 of the angular frequency (rad/s)".into(),
            y_label: "Magnitude (dB)".into(),
            series: mk(&|f| f.magnitude_db.clone()),
            vlines: vec![],
        };
        let phase = LinePlot {
            title: format!("Bode phase of {} (delay included)", a.model),
            x_label: "log10 of the angular frequency (rad/s)".into(),
            y_label: "Phase (degrees)".into(),
            series: mk(&|f| f.phase_deg.clone()),
            vlines: vec![],
        };
        let pp = sibling(p, "phase");
        line_plot(p, &mag).with_context(|| format!("cannot draw {}", p.display()))?;
        line_plot(&pp, &phase).with_context(|| format!("cannot draw {}", pp.display()))?;
        eprintln!("wrote {} and {}", p.display(), pp.display());
    }
    Ok(())
}

/// `canalid fit`.
pub fn run_fit(a: FitArgs) -> Result<()> {
    check_outputs(&a.json, &a.plot)?;
    if a.input == a.output {
        return Err(bad_input(format!(
            "--input and --output are both `{}`: a model needs two different channels",
            a.input
        )));
    }
    let structure: FitStructure = a.structure.parse().map_err(|e: String| bad_input(e))?;
    let reference = match a.reference.as_str() {
        "none" => None,
        r => Some(r.parse().map_err(|e: String| bad_input(e))?),
    };
    let opts = FitOptions {
        criterion: if a.criterion == "output-error" {
            Criterion::OutputError
        } else {
            Criterion::IndexE
        },
        reference,
    };
    let csv = CsvOptions::with_time_column(a.time.clone())
        .with_time_format(a.time_format.clone())
        .require([a.input.clone(), a.output.clone()])
        .with_resample(a.resample);
    let ds = read_csv(&a.data, &csv).map_err(|e| crate::output::csv_error(e, true))?;
    let u = ds.channel(&a.input).map_err(|e| bad_input(e.to_string()))?;
    let y = ds
        .channel(&a.output)
        .map_err(|e| bad_input(e.to_string()))?;
    let report = fit(u, y, ds.sample_time_s, structure, &opts).map_err(|e| match e {
        FitError::BadData { .. } => bad_input(format!("{}: {e}", a.data.display())),
        other => anyhow::Error::new(other).context(format!("fit on {} failed", a.data.display())),
    })?;
    match &a.json {
        Some(j) => emit_json(j, &report)?,
        None => crate::output::stdout(&render_fit(&report)),
    }
    if let Some(p) = &a.plot {
        fit_figure(p, &report, u, y, ds.sample_time_s)?;
    }
    Ok(())
}

fn fit_figure(path: &Path, r: &FitReport, u: &[f64], y: &[f64], dt: f64) -> Result<()> {
    let u0 = r.operating_point["u0"];
    let y0 = r.operating_point["y0"];
    let du: Vec<f64> = u.iter().map(|v| v - u0).collect();
    let t: Vec<f64> = (0..y.len()).map(|k| k as f64 * dt).collect();
    let mut series = vec![Series {
        label: "measured".into(),
        x: t.clone(),
        y: y.to_vec(),
    }];
    let opts = SimOptions {
        dt,
        method: Method::Exact,
    };
    for m in std::iter::once(&r.fitted).chain(r.reference.iter()) {
        let g = parse(&m.expression).map_err(|e| model_error("fit", e))?;
        let sim = simulate(&g, Excitation::Input(&du), t[t.len() - 1], &opts)
            .map_err(|e| model_error("fit", e))?;
        series.push(Series {
            label: format!("{} (E = {:.4})", m.structure.name(), m.e),
            x: t.clone(),
            y: sim.y.iter().map(|v| v + y0).collect(),
        });
    }
    let plot = LinePlot {
        title: "Measured response and fitted models".into(),
        x_label: "Time (s)".into(),
        y_label: "Output".into(),
        series,
        vlines: vec![],
    }
    .with_auto_time_axis();
    line_plot(path, &plot).with_context(|| format!("cannot draw {}", path.display()))?;
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// The fit as text.
pub fn render_fit(r: &FitReport) -> String {
    let f = &r.fitted;
    let mut s = format!(
        "{} fitted to {} samples (Ts = {} s, t_f = {} s), criterion {}:\n  {}\n",
        f.structure.name(),
        r.n_samples,
        r.sample_time_s,
        r.t_f,
        match r.criterion {
            Criterion::IndexE => "E (eq. 3)",
            Criterion::OutputError => "RMS output error",
        },
        f.expression
    );
    for p in &f.parameters {
        s.push_str(&format!(
            "  {:<20} = {:>12.6}  +/- {}{}\n",
            p.name,
            p.value,
            p.std
                .map(|v| format!("{v:.2e}"))
                .unwrap_or_else(|| "-".into()),
            if p.at_bound { "  (on its bound)" } else { "" }
        ));
    }
    s.push_str(&format!(
        "  E = {:.5}, RMS output error = {:.4e}, steady-state change {:.5} for an input change {:.5}\n",
        f.e, f.rms_output_error, r.steady_state, r.input_change
    ));
    if let (Some(rf), Some(imp)) = (&r.reference, r.improvement_percent) {
        s.push_str(&format!(
            "  reference {}: E = {:.5} ({}); improvement {:.1} %\n",
            rf.structure.name(),
            rf.e,
            rf.expression,
            imp
        ));
    }
    for n in &r.notes {
        s.push_str(&format!("  note: {n}\n"));
    }
    s
}
