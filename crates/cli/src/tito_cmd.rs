//! `canalid tito`: the two-input models of paper 001, their steps and the pump loop closed
//! (eqs. 7-12, delays exact).

use crate::bad_input;
use crate::design_loop_cmd::{band_arg, check_outputs, design_error, horizon_step, model};
use crate::loop_cmd::parse_controllers;
use crate::output::emit_json;
use anyhow::{Context, Result};
use canalid_design::reports::{
    self, magnitude_db, ComparedPumpFreq, ComparedTitoReport, PadeComparison,
    ResponseMetricsReport, TitoFreqReport, TitoStepReport,
};
use canalid_design::tito::PumpLoopStep;
use canalid_design::DesignError;
use canalid_lti::continuous::{Tf, Tito};
use canalid_report::{stacked_line_plots, LinePlot, Series};
use std::path::PathBuf;

/// Arguments of `canalid tito`.
#[derive(clap::Args, Debug)]
pub struct TitoArgs {
    /// What to compute.
    #[command(subcommand)]
    pub what: TitoWhat,
}

/// `canalid tito` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum TitoWhat {
    /// Unit step of one input of a built-in two-input model of paper 001, optionally with
    /// the pump loop closed (eqs. 7-10, delays exact).
    Step(TitoStepArgs),
    /// Frequency response of the gate-to-y_dwe transfer with the pump loop closed
    /// (eq. 12 corrected, delays exact; Fig. 14).
    Freq(TitoFreqArgs),
    /// Fit a few parameters of the model (e.g. K22, TA22, tau22) to a measured gate step with
    /// the pump loop closed, the others fixed (paper 001, sec. 4).
    Fit(Box<crate::tito_fit_cmd::TitoFitArgs>),
}

/// Arguments of `canalid tito freq`.
#[derive(clap::Args, Debug)]
pub struct TitoFreqArgs {
    /// Built-in model name, or a TOML model file (tables g11, g12, g21, g22; see `canalid
    /// tito fit --help`).
    #[arg(long, value_name = "NAME|FILE")]
    pub model: String,
    /// The pump controller R (default: the paper's PID).
    #[arg(long, value_name = "EXPR")]
    pub controller: Option<String>,
    /// Lowest angular frequency (rad/s).
    #[arg(long, default_value_t = 1e-3, value_name = "RAD_S")]
    pub w_min: f64,
    /// Highest angular frequency (rad/s).
    #[arg(long, default_value_t = 10.0, value_name = "RAD_S")]
    pub w_max: f64,
    /// Number of frequencies (logarithmic spacing).
    #[arg(long, default_value_t = 400)]
    pub points: usize,
    /// Write {"w", "magnitude", "magnitude_db", "phase_deg", "bandwidth_rad_s"} to FILE, or
    /// to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Another pump controller (repeatable; Fig. 14 compares eqs. 17 and 18): the JSON gains
    /// "compare": [{"controller", "stable", "magnitude", "magnitude_db", "phase_deg",
    /// "bandwidth_rad_s"}]; an unstable pump loop is listed with "stable": false and no
    /// numbers.
    #[arg(long, value_name = "EXPR")]
    pub compare_controller: Vec<String>,
    /// Figure (.svg or .png), two panels: (a) |H| in dB, (b) its phase, for every controller
    /// (Fig. 14), with the bandwidths marked.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Arguments of `canalid tito step`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Models: paper001-table1, paper001-table2, paper001-table3-step5, \
paper001-table3-step6 (u1 pump, u2 gate, y1 = y_up, y2 = y_dwe). With --close-pump-loop, \
u1 = -R y1 and the input is the gate u2; R is the paper's PID (Kd s^2 + Kp s + Ki)/(s (mu s + 1)), \
Kp 0.2, Ki 0.08, Kd 0.02, mu 0.01, unless --controller is given. A response whose analytic final \
value is 0 (y1 under the loop, a zero-gain G22) is measured as a disturbance: peak deviation and \
settling into band x peak deviation."
)]
pub struct TitoStepArgs {
    /// Built-in model name, or a TOML model file (tables g11, g12, g21, g22; see `canalid
    /// tito fit --help`).
    #[arg(long, value_name = "NAME|FILE")]
    pub model: String,
    /// The input stepped.
    #[arg(long, value_parser = ["u1", "u2"])]
    pub input: String,
    /// The output measured.
    #[arg(long, value_parser = ["y1", "y2"])]
    pub output: String,
    /// Close the pump loop u1 = -R y1.
    #[arg(long)]
    pub close_pump_loop: bool,
    /// The pump controller R (default: the paper's PID).
    #[arg(long, value_name = "EXPR", requires = "close_pump_loop")]
    pub controller: Option<String>,
    /// End of the simulation (s).
    #[arg(long, value_name = "SECONDS")]
    pub t_end: f64,
    /// Settling band (fraction of the step size, or of the peak deviation).
    #[arg(long, value_name = "FRACTION")]
    pub band: f64,
    /// Time step (s); default t_end/1000 (the result is at dt/2).
    #[arg(long, value_name = "SECONDS")]
    pub dt: Option<f64>,
    /// Write the result as JSON to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Include the response {"t", "y", "u1"} in the JSON.
    #[arg(long)]
    pub with_response: bool,
    /// With --close-pump-loop: another pump controller (repeatable; Fig. 15 compares eqs. 17
    /// and 18): the JSON gains "compare": [{"controller", "stable", metrics}]; an unstable
    /// pump loop is listed with "stable": false and no numbers.
    #[arg(long, value_name = "EXPR", requires = "close_pump_loop")]
    pub compare_controller: Vec<String>,
    /// Figure (.svg or .png): the output of every controller, and with --close-pump-loop a
    /// second panel with the pump command u1 (Fig. 15).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// With --close-pump-loop and --output y2: also simulate eq. (14), the delays tau11 and
    /// tau12 + tau21 - tau22 replaced by their (N, N) Padé approximants (eq. 13 is N = 1),
    /// tau22 kept exact, and show the error: the JSON gains "pade": {"order", metrics,
    /// "error": {metric: Padé - exact}, "max_abs_difference"}.
    #[arg(long, value_name = "N", requires = "close_pump_loop")]
    pub pade: Option<usize>,
}

/// One controller's frequency response: its text, `|H|`, the phase (degrees) and the
/// bandwidth.
type ControllerFreq<'a> = (&'a str, &'a Vec<f64>, &'a Vec<f64>, Option<f64>);

/// `canalid tito`.
pub fn run_tito(a: TitoArgs) -> Result<()> {
    match a.what {
        TitoWhat::Step(s) => run_tito_step(s),
        TitoWhat::Freq(f) => run_tito_freq(f),
        TitoWhat::Fit(f) => crate::tito_fit_cmd::run(*f),
    }
}

/// The metrics of one response: step metrics, or disturbance metrics when the analytic final
/// value is 0 (see `canalid tito step --help`). `who` prefixes the errors.
fn response_metrics(
    t: &[f64],
    y: &[f64],
    u1: Option<&[f64]>,
    final_value: f64,
    band: f64,
    t_end: f64,
    who: &str,
) -> Result<ResponseMetricsReport> {
    if !final_value.is_finite() {
        return Err(anyhow::anyhow!(
            "{who}the response has no finite final value (an integrator); no step metrics"
        ));
    }
    let out = reports::response_metrics(t, y, u1, final_value, band)
        .map_err(|e| design_error("--band", e))?;
    if out.settling_time_s.is_none() {
        return Err(anyhow::anyhow!(
            "{who}the response is still outside the band at --t-end {t_end} s; give a longer --t-end"
        ));
    }
    Ok(out)
}

/// The chosen output of a pump-loop step and its analytic final value.
fn pick_output(s: &PumpLoopStep, out_index: usize) -> (Vec<f64>, f64) {
    if out_index == 0 {
        (s.y1.clone(), s.final_y1)
    } else {
        (s.y2.clone(), s.final_y2)
    }
}

/// A compared pump controller's gate step: `None` for an unstable pump loop.
struct ComparedTito {
    text: String,
    step: Option<PumpLoopStep>,
    report: ComparedTitoReport,
}

fn run_tito_step(a: TitoStepArgs) -> Result<()> {
    use canalid_design::tito::{paper_pid, pump_loop_step};
    use canalid_lti::continuous::tito::load;
    use canalid_lti::continuous::{simulate, Excitation, Method, SimOptions};
    check_outputs(&a.json, &a.plot)?;
    let m = load(&a.model).map_err(|e| bad_input(format!("--model: {e}")))?;
    let compared = parse_controllers("--compare-controller", &a.compare_controller)?;
    let band = band_arg(a.band)?;
    if let Some(n) = a.pade {
        if !(1..=10).contains(&n) {
            return Err(bad_input(format!("--pade {n}: the order is 1 to 10")));
        }
        if a.output != "y2" {
            return Err(bad_input(
                "--pade: eq. (14) is the gate-to-y_dwe transfer; give --output y2",
            ));
        }
    }
    let dt = horizon_step(a.t_end, a.dt)?;
    let out_index = if a.output == "y1" { 0 } else { 1 };
    let (t, y, u1, final_value, step_dt, error_estimate, controller) = if a.close_pump_loop {
        if a.input != "u2" {
            return Err(bad_input(
                "--input u1 with --close-pump-loop: u1 (the pump) is driven by the controller; step the gate, --input u2",
            ));
        }
        let r = match &a.controller {
            Some(text) => model("--controller", text)?,
            None => paper_pid(),
        };
        let s = pump_loop_step(&m, &r, a.t_end, dt).map_err(|e| design_error("--model", e))?;
        let (y, f) = pick_output(&s, out_index);
        (
            s.t,
            y,
            Some(s.u1),
            f,
            s.dt,
            s.error_estimate,
            Some(r.to_expression()),
        )
    } else {
        let in_index = if a.input == "u1" { 0 } else { 1 };
        let g = &m.g[out_index][in_index];
        if let Some(x) = g.high_frequency_excess().filter(|x| *x > 1e-12) {
            return Err(bad_input(format!(
                "--model {}: G{}{} is improper (grows like s^{x}); its step response is not a function",
                a.model,
                out_index + 1,
                in_index + 1
            )));
        }
        let opts = SimOptions {
            dt,
            method: Method::Exact,
        };
        let r = simulate(g, Excitation::Step, a.t_end, &opts)
            .map_err(|e| bad_input(format!("--model: {e}")))?;
        (r.t, r.y, None, g.static_gain(), dt, 0.0, None)
    };
    let metrics = response_metrics(&t, &y, u1.as_deref(), final_value, band, a.t_end, "")?;
    let pade = match (a.pade, a.close_pump_loop) {
        (Some(n), true) => {
            use canalid_design::tito::pump_loop_pade;
            let r = match &a.controller {
                Some(text) => model("--controller", text)?,
                None => paper_pid(),
            };
            let sys = pump_loop_pade(&m, &r, n).map_err(|e| design_error("--pade", e))?;
            let p = sys
                .step(a.t_end, dt)
                .map_err(|e| design_error("--pade", e))?;
            let v = response_metrics(&p.t, &p.y, None, p.final_value, band, a.t_end, "--pade: ")?;
            Some(PadeComparison::new(
                n,
                v,
                &metrics,
                &p.y,
                &y,
                p.error_estimate,
            ))
        }
        _ => None,
    };
    let mut compare = Vec::new();
    for c in &compared {
        let who = format!("--compare-controller {}: ", c.text);
        match pump_loop_step(&m, &c.tf, a.t_end, dt) {
            Ok(s) => {
                let (yc, f) = pick_output(&s, out_index);
                let v = response_metrics(&s.t, &yc, Some(&s.u1), f, band, a.t_end, &who)?;
                compare.push(ComparedTito {
                    text: c.text.clone(),
                    report: ComparedTitoReport {
                        controller: c.text.clone(),
                        stable: true,
                        metrics: Some(v),
                        dt: Some(s.dt),
                        error_estimate: Some(s.error_estimate),
                        closed_loop_rhp_poles: None,
                    },
                    step: Some(s),
                });
            }
            Err(DesignError::Unstable { rhp_poles }) => {
                eprintln!(
                    "note: {who}the pump loop is unstable ({rhp_poles} RHP pole(s)); listed \
                     without numbers"
                );
                compare.push(ComparedTito {
                    text: c.text.clone(),
                    step: None,
                    report: ComparedTitoReport {
                        controller: c.text.clone(),
                        stable: false,
                        metrics: None,
                        dt: None,
                        error_estimate: None,
                        closed_loop_rhp_poles: Some(rhp_poles),
                    },
                });
            }
            Err(e) => return Err(design_error(&format!("--compare-controller {}", c.text), e)),
        }
    }
    let report = TitoStepReport {
        schema_version: reports::SCHEMA_VERSION,
        metrics,
        pade,
        model: m.name.clone(),
        input: a.input.clone(),
        output: a.output.clone(),
        close_pump_loop: a.close_pump_loop,
        controller,
        dt: step_dt,
        error_estimate,
        t: a.with_response.then(|| t.clone()),
        y: a.with_response.then(|| y.clone()),
        u1: a.with_response.then(|| u1.clone()),
        compare: (!compared.is_empty()).then(|| compare.iter().map(|c| c.report.clone()).collect()),
    };
    const KEYS: [&str; 10] = [
        "metric_kind",
        "final_value",
        "peak",
        "peak_time_s",
        "overshoot_percent",
        "settling_time_s",
        "iae",
        "ise",
        "control_peak",
        "error_estimate",
    ];
    match a.json.as_deref() {
        Some(target) => emit_json(target, &report)?,
        None => {
            // The text shows the JSON's values.
            let out = serde_json::to_value(&report)?;
            for key in KEYS {
                if let Some(v) = out.get(key) {
                    say!("{key:<18} {v}");
                }
            }
            for c in &compare {
                match &c.step {
                    Some(_) => {
                        let v = serde_json::to_value(&c.report)?;
                        let cells: Vec<String> = KEYS[1..]
                            .iter()
                            .filter_map(|k| v.get(*k).map(|x| format!("{k} {x}")))
                            .collect();
                        say!("compare {}: {}", c.text, cells.join(", "));
                    }
                    None => say!(
                        "compare {}: unstable pump loop ({} RHP pole(s)), no numbers",
                        c.text,
                        c.report.closed_loop_rhp_poles.unwrap_or_default()
                    ),
                }
            }
        }
    }
    if let Some(p) = &a.plot {
        let main_label = a.controller.clone().unwrap_or_else(|| "paper's PID".into());
        let out_name = m.outputs[out_index].clone();
        let mut ys = vec![Series {
            label: if a.close_pump_loop {
                main_label.clone()
            } else {
                a.output.clone()
            },
            x: t.clone(),
            y: y.clone(),
        }];
        let mut us = Vec::new();
        if let Some(u) = &u1 {
            us.push(Series {
                label: main_label,
                x: t.clone(),
                y: u.clone(),
            });
        }
        for c in &compare {
            if let Some(s) = &c.step {
                ys.push(Series {
                    label: c.text.clone(),
                    x: s.t.clone(),
                    y: pick_output(s, out_index).0,
                });
                us.push(Series {
                    label: c.text.clone(),
                    x: s.t.clone(),
                    y: s.u1.clone(),
                });
            }
        }
        let mut panels = vec![LinePlot {
            title: format!(
                "(a) {out_name} after a unit step of {}{}, {}",
                a.input,
                if a.close_pump_loop {
                    ", pump loop closed"
                } else {
                    ""
                },
                m.name
            ),
            x_label: "t (s)".into(),
            y_label: a.output.clone(),
            series: ys,
            vlines: vec![],
        }];
        if !us.is_empty() {
            panels.push(LinePlot {
                title: "(b) pump command u1".into(),
                x_label: "t (s)".into(),
                y_label: "u1".into(),
                series: us,
                vlines: vec![],
            });
        }
        let panels: Vec<LinePlot> = panels
            .into_iter()
            .map(LinePlot::with_auto_time_axis)
            .collect();
        stacked_line_plots(p, &panels).with_context(|| format!("cannot draw {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}

/// A pump controller's response `H(jw)` and bandwidth; `None` for an unstable pump loop.
type FreqRun = Option<(Vec<f64>, Vec<f64>, Option<f64>)>;

/// `H(jw)` of the gate-to-y_dwe transfer under `r` and its bandwidth, or the RHP-pole count of
/// an unstable pump loop ([`pump_loop_frequency`]); errors name the flag they come from.
fn pump_freq(m: &Tito, r: &Tf, w: &[f64], flag: &str) -> Result<(FreqRun, i64)> {
    use canalid_design::tito::{pump_loop_frequency, PumpLoopFrequency};
    use canalid_design::DesignError;
    let f = pump_loop_frequency(m, r, w).map_err(|e| match &e {
        DesignError::InvalidArgument {
            name: "frequencies",
            ..
        } => design_error("--w-min", e),
        DesignError::InvalidArgument { name: "w_max", .. } => design_error("--w-max", e),
        _ => design_error(flag, e),
    })?;
    Ok(match f {
        PumpLoopFrequency::Stable {
            magnitude,
            phase_deg,
            bandwidth_rad_s,
        } => (Some((magnitude, phase_deg, bandwidth_rad_s)), 0),
        PumpLoopFrequency::Unstable { rhp_poles } => (None, rhp_poles),
    })
}

fn run_tito_freq(a: TitoFreqArgs) -> Result<()> {
    use canalid_design::tito::paper_pid;
    use canalid_lti::continuous::log_grid;
    check_outputs(&a.json, &a.plot)?;
    let m = canalid_lti::continuous::tito::load(&a.model)
        .map_err(|e| bad_input(format!("--model: {e}")))?;
    let r = match &a.controller {
        Some(text) => model("--controller", text)?,
        None => paper_pid(),
    };
    let compared = parse_controllers("--compare-controller", &a.compare_controller)?;
    crate::limits::check(
        "--points",
        "the frequency grid",
        a.points as f64,
        crate::limits::MAX_SAMPLES,
        "frequencies",
    )?;
    let w = log_grid(a.w_min, a.w_max, a.points)
        .map_err(|e| bad_input(format!("--w-min/--w-max/--points: {e}")))?;
    let (main, z) = pump_freq(&m, &r, &w, "--controller")?;
    let Some((mag, ph, bw)) = main else {
        return Err(anyhow::anyhow!(
            "the pump loop G11 R is unstable: {z} closed-loop pole(s) in the right half-plane \
             (Nyquist count); the gate-to-y_dwe frequency response is not a response"
        ));
    };
    let db = magnitude_db;
    let mut runs = Vec::new();
    for c in &compared {
        let flag = format!("--compare-controller {}", c.text);
        let (run, z) = pump_freq(&m, &c.tf, &w, &flag)?;
        if run.is_none() {
            eprintln!(
                "note: {flag}: the pump loop is unstable ({z} RHP pole(s)); listed without numbers"
            );
        }
        runs.push((c.text.clone(), run, z));
    }
    let report = TitoFreqReport {
        schema_version: reports::SCHEMA_VERSION,
        w: w.clone(),
        magnitude: mag.clone(),
        magnitude_db: db(&mag),
        phase_deg: ph.clone(),
        bandwidth_rad_s: bw,
        model: m.name.clone(),
        controller: r.to_expression(),
        compare: (!compared.is_empty()).then(|| {
            runs.iter()
                .map(|(text, run, z)| match run {
                    Some((cm, cp, cb)) => ComparedPumpFreq::stable(text, cm, cp, *cb),
                    None => ComparedPumpFreq::unstable(text, *z),
                })
                .collect()
        }),
    };
    let stable_runs: Vec<ControllerFreq<'_>> = runs
        .iter()
        .filter_map(|(t, run, _)| run.as_ref().map(|(m, p, b)| (t.as_str(), m, p, *b)))
        .collect();
    match a.json.as_deref() {
        Some(target) => emit_json(target, &report)?,
        None => {
            let mut head = String::from("w,magnitude,magnitude_db,phase_deg");
            for k in 0..stable_runs.len() {
                head.push_str(&format!(
                    ",compare{}_magnitude_db,compare{}_phase_deg",
                    k + 1,
                    k + 1
                ));
            }
            say!("{head}");
            let dbm = db(&mag);
            for i in 0..w.len() {
                let mut line = format!("{},{},{},{}", w[i], mag[i], dbm[i], ph[i]);
                for (_, cm, cp, _) in &stable_runs {
                    line.push_str(&format!(",{},{}", 20.0 * cm[i].log10(), cp[i]));
                }
                say!("{line}");
            }
            let fmt = |b: Option<f64>| b.map(|v| format!("{v:.6} rad/s")).unwrap_or("none".into());
            eprintln!(
                "bandwidth (first fall of |H| below |H(0)|/sqrt 2): {}",
                fmt(bw)
            );
            for (t, _, _, b) in &stable_runs {
                eprintln!("bandwidth with {t}: {}", fmt(*b));
            }
        }
    }
    if let Some(p) = &a.plot {
        let lw: Vec<f64> = w.iter().map(|x| x.log10()).collect();
        let main_label = a.controller.clone().unwrap_or_else(|| "paper's PID".into());
        let all: Vec<ControllerFreq<'_>> = std::iter::once((main_label.as_str(), &mag, &ph, bw))
            .chain(stable_runs.iter().copied())
            .collect();
        let vlines: Vec<(f64, String)> = all
            .iter()
            .filter_map(|(t, _, _, b)| b.map(|b| (b.log10(), format!("w_b {t}"))))
            .collect();
        let vlines = canalid_study::figures::merge_close_labels(vlines, lw[lw.len() - 1] - lw[0]);
        let x_label = "log10 of the angular frequency (rad/s)".to_string();
        let mag_panel = LinePlot {
            title: format!(
                "(a) |H| of gate u2 -> y_dwe, pump loop closed (eq. 12 corrected), {}",
                m.name
            ),
            x_label: x_label.clone(),
            y_label: "Magnitude (dB)".into(),
            series: all
                .iter()
                .map(|(t, mg, _, _)| Series {
                    label: t.to_string(),
                    x: lw.clone(),
                    y: db(mg),
                })
                .collect(),
            vlines: vlines.clone(),
        };
        let phase_panel = LinePlot {
            title: "(b) phase of H (delays included)".into(),
            x_label,
            y_label: "Phase (degrees)".into(),
            series: all
                .iter()
                .map(|(t, _, pp, _)| Series {
                    label: t.to_string(),
                    x: lw.clone(),
                    y: pp.to_vec(),
                })
                .collect(),
            vlines,
        };
        stacked_line_plots(p, &[mag_panel, phase_panel])
            .with_context(|| format!("cannot draw {}", p.display()))?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
