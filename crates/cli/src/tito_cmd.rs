//! `canalid tito`: the two-input models of paper 001, their steps and the pump loop closed
//! (eqs. 7-12, delays exact).

use crate::bad_input;
use crate::design_loop_cmd::{band_arg, check_outputs, design_error, metrics_json, model};
use crate::output::emit_json;
use anyhow::Result;
use serde_json::json;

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
    /// Built-in model name.
    #[arg(long, value_name = "NAME")]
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
    /// Write {"w", "magnitude", "magnitude_db", "phase_deg"} to FILE, or to standard output
    /// with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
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
    /// Built-in model name.
    #[arg(long, value_name = "NAME")]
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
}

/// `canalid tito`.
pub fn run_tito(a: TitoArgs) -> Result<()> {
    match a.what {
        TitoWhat::Step(s) => run_tito_step(s),
        TitoWhat::Freq(f) => run_tito_freq(f),
        TitoWhat::Fit(f) => crate::tito_fit_cmd::run(*f),
    }
}

fn run_tito_step(a: TitoStepArgs) -> Result<()> {
    use canalid_design::metrics::{disturbance_metrics, step_metrics};
    use canalid_design::tito::{paper_pid, pump_loop_step};
    use canalid_lti::continuous::{builtin, simulate, Excitation, Method, SimOptions};
    check_outputs(&a.json, &None)?;
    let m = builtin(a.model.trim()).map_err(|e| bad_input(format!("--model: {e}")))?;
    let band = band_arg(a.band)?;
    if !(a.t_end.is_finite() && a.t_end > 0.0) {
        return Err(bad_input(format!(
            "--t-end {}: must be a positive number of seconds",
            a.t_end
        )));
    }
    let dt = a.dt.unwrap_or(a.t_end / 1000.0);
    if !(dt.is_finite() && dt > 0.0 && dt <= a.t_end) {
        return Err(bad_input(format!(
            "--dt {dt}: must be positive and at most --t-end"
        )));
    }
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
        let (y, f) = if out_index == 0 {
            (s.y1, s.final_y1)
        } else {
            (s.y2, s.final_y2)
        };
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
    if !final_value.is_finite() {
        return Err(anyhow::anyhow!(
            "the response has no finite final value (an integrator); no step metrics"
        ));
    }
    let mut out = if final_value == 0.0 {
        let d = disturbance_metrics(&t, &y, 0.0, band).map_err(|e| design_error("--band", e))?;
        json!({
            "metric_kind": "disturbance",
            "final_value": d.final_value,
            "peak": d.peak,
            "peak_time_s": d.peak_time_s,
            "overshoot_percent": null,
            "settling_time_s": d.settling_time_s,
            "band": band,
            "iae": d.iae,
            "ise": d.ise,
        })
    } else {
        let s = step_metrics(&t, &y, 0.0, final_value, band, u1.as_deref())
            .map_err(|e| design_error("--band", e))?;
        let mut v = metrics_json(&s);
        v["metric_kind"] = json!("step");
        v
    };
    if out["settling_time_s"].is_null() {
        return Err(anyhow::anyhow!(
            "the response is still outside the band at --t-end {} s; give a longer --t-end",
            a.t_end
        ));
    }
    if let Some(u) = &u1 {
        out["control_peak"] = json!(u.iter().fold(0.0f64, |m, v| m.max(v.abs())));
    }
    out["model"] = json!(m.name);
    out["input"] = json!(a.input);
    out["output"] = json!(a.output);
    out["close_pump_loop"] = json!(a.close_pump_loop);
    out["controller"] = json!(controller);
    out["dt"] = json!(step_dt);
    out["error_estimate"] = json!(error_estimate);
    if a.with_response {
        out["t"] = json!(t);
        out["y"] = json!(y);
        out["u1"] = json!(u1);
    }
    match a.json.as_deref() {
        Some(target) => emit_json(target, &out)?,
        None => {
            for key in [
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
            ] {
                if let Some(v) = out.get(key) {
                    say!("{key:<18} {v}");
                }
            }
        }
    }
    Ok(())
}

fn run_tito_freq(a: TitoFreqArgs) -> Result<()> {
    use canalid_design::tito::{paper_pid, pump_loop_freq};
    use canalid_lti::continuous::{builtin, log_grid};
    check_outputs(&a.json, &None)?;
    let m = builtin(a.model.trim()).map_err(|e| bad_input(format!("--model: {e}")))?;
    let r = match &a.controller {
        Some(text) => model("--controller", text)?,
        None => paper_pid(),
    };
    let w = log_grid(a.w_min, a.w_max, a.points)
        .map_err(|e| bad_input(format!("--w-min/--w-max/--points: {e}")))?;
    let (mag, ph) = pump_loop_freq(&m, &r, &w).map_err(|e| design_error("--w-min", e))?;
    let db: Vec<f64> = mag.iter().map(|v| 20.0 * v.log10()).collect();
    match a.json.as_deref() {
        Some(target) => emit_json(
            target,
            &json!({
                "w": w,
                "magnitude": mag,
                "magnitude_db": db,
                "phase_deg": ph,
                "model": m.name,
                "controller": r.to_expression(),
            }),
        )?,
        None => {
            say!("w,magnitude,magnitude_db,phase_deg");
            for i in 0..w.len() {
                say!("{},{},{},{}", w[i], mag[i], db[i], ph[i]);
            }
        }
    }
    Ok(())
}
