//! `canalid canal`: the virtual canal (ID/IDZ from geometry, steady profiles, experiments).

use crate::bad_input;
use crate::output::{check_writable, emit_json};
use anyhow::Result;
use canalid_canal::experiment::{self, ExperimentSpec, OfftakeChange};
use canalid_canal::{idz, scenario, steady, CanalError, Reach, Section};
use canalid_data::{read_csv, write_csv, CsvOptions, PrbsSpec};
use std::path::{Path, PathBuf};

/// Arguments of `canalid canal`.
#[derive(clap::Args, Debug)]
pub struct CanalArgs {
    #[command(subcommand)]
    pub command: CanalCommand,
}

/// The `canal` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum CanalCommand {
    /// ID and IDZ parameters of a pool from its geometry and flow (Litrico and Fromion 2004).
    Idz(IdzArgs),
    /// Steady backwater profile of a pool (gradually varied flow from the downstream depth).
    Steady(SteadyArgs),
    /// Run an experiment on a virtual canal and write the CSV that `canalid identify` reads.
    Simulate(Box<SimulateArgs>),
    /// Closed loop: a digital PI on every pool (distant downstream control), an offtake test
    /// (the ASCE canals' or a TOML file) and its indicators MAE, IAE, StE, IAW, IAQ.
    Control(Box<crate::canal_control_cmd::ControlArgs>),
    /// The virtual canal as a PLC: Saint-Venant in accelerated time behind a Modbus TCP
    /// server, levels in input registers, gate set points in holding registers.
    Serve(Box<crate::canal_serve_cmd::ServeArgs>),
}

/// Pool geometry and operating point.
#[derive(clap::Args, Debug)]
pub struct Geometry {
    /// Pool length, metres.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub length: f64,
    /// Bottom width, metres.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub bottom_width: f64,
    /// Side slope, horizontal per vertical (0 for a rectangle).
    #[arg(
        long,
        value_name = "H_PER_V",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub side_slope: f64,
    /// Manning roughness n, s/m^(1/3).
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    pub manning: f64,
    /// Bed slope, m/m.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub bed_slope: f64,
    /// Depth at the downstream end, metres.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub downstream_depth: f64,
    /// Flow, m3/s.
    #[arg(long, value_name = "M3S", allow_hyphen_values = true)]
    pub flow: f64,
}

/// Arguments of `canalid canal idz`.
#[derive(clap::Args, Debug)]
pub struct IdzArgs {
    #[command(flatten)]
    pub geometry: Geometry,
    /// Write the result as JSON to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
}

/// Arguments of `canalid canal steady`.
#[derive(clap::Args, Debug)]
pub struct SteadyArgs {
    #[command(flatten)]
    pub geometry: Geometry,
    /// Node spacing, metres (the pool is cut into equal cells of at most this).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub dx: f64,
    /// Write the profile as JSON to FILE, or to standard output with `-`.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
}

/// Arguments of `canalid canal simulate`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example (paper 000's experiment on the Bocal-like pool):\n  canalid canal \
simulate --scenario bocal --prbs 0.10 --base-interval 600 --max-hold 3000 --duration 25200 --ts 60 \
--noise-std 0.002 --quantisation 0.001 --out bocal.csv\n  canalid identify --data bocal.csv --input \
gate_opening_m --output level_m --time time_s --structure armax --na 2 --nb 2 --nc 2 --nk 6 --split 300"
)]
pub struct SimulateArgs {
    /// Built-in scenario (bocal, lab, asce1, asce2) or a TOML scenario file.
    #[arg(long, value_name = "NAME|FILE.toml")]
    pub scenario: String,
    /// Flow of a built-in bocal (m3/s, default 20) or lab (m3/h, default 5) scenario.
    #[arg(long, value_name = "FLOW", allow_hyphen_values = true)]
    pub flow: Option<f64>,
    /// Output CSV (time_s column, the actuator, level_m, ...).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Sample time, seconds.
    #[arg(
        long,
        value_name = "SECONDS",
        default_value_t = 60.0,
        allow_hyphen_values = true
    )]
    pub ts: f64,
    /// Experiment length, seconds (not with --input-csv).
    #[arg(long, value_name = "SECONDS", allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// PRBS input of this amplitude around the steady value (metres of gate opening, or
    /// m3/s of pump flow).
    #[arg(long, value_name = "AMPLITUDE", allow_hyphen_values = true, conflicts_with_all = ["step", "input_csv"])]
    pub prbs: Option<f64>,
    /// PRBS base interval, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 600.0)]
    pub base_interval: f64,
    /// PRBS longest hold, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 3000.0)]
    pub max_hold: f64,
    /// Step input of this size at --step-time.
    #[arg(
        long,
        value_name = "AMPLITUDE",
        allow_hyphen_values = true,
        conflicts_with = "input_csv"
    )]
    pub step: Option<f64>,
    /// Time of the step, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 600.0)]
    pub step_time: f64,
    /// Input from a CSV file (deviation from the steady value, one row per sample).
    #[arg(long, value_name = "FILE.csv")]
    pub input_csv: Option<PathBuf>,
    /// Column of --input-csv.
    #[arg(long, value_name = "COL", default_value = "input")]
    pub input_column: String,
    /// Offtake change TIME_S:INDEX:VALUE (repeatable; INDEX 0-based).
    #[arg(long, value_name = "T:I:V")]
    pub offtake_change: Vec<String>,
    /// Level sensor noise standard deviation, metres.
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    pub noise_std: f64,
    /// Level sensor resolution, metres.
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    pub quantisation: f64,
    /// Solver steps per sample.
    #[arg(long, value_name = "K", default_value_t = 1)]
    pub substeps: usize,
    /// Level sensor position, metres from the upstream end of the measured pool (default:
    /// the scenario's; 2000 for bocal, the downstream end otherwise).
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub sensor_position: Option<f64>,
    /// Seed of the PRBS and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Summary (scenario, regimes, balance, IDZ of the measured pool) as JSON, `-` for stdout.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
}

/// User errors (impossible geometry, bad scenario) exit with 2; a failed simulation with 1.
fn canal_error(e: CanalError) -> anyhow::Error {
    match e {
        CanalError::Dry { .. }
        | CanalError::NewtonNotConverged { .. }
        | CanalError::Singular { .. } => anyhow::Error::new(e),
        other => bad_input(other.to_string()),
    }
}

/// The command-line flag of a library parameter name, so that a bad value is reported by
/// the flag the user typed.
fn flag_of(name: &str) -> Option<&'static str> {
    Some(match name {
        "length_m" => "--length",
        "bottom_width_m" => "--bottom-width",
        "side_slope" => "--side-slope",
        "manning_n" => "--manning",
        "bed_slope" => "--bed-slope",
        "downstream_depth_m" => "--downstream-depth",
        "flow_m3s" => "--flow",
        "dx_m" => "--dx",
        _ => return None,
    })
}

/// [`canal_error`] for the geometry commands: an invalid parameter is named by its flag.
fn geometry_error(e: CanalError) -> anyhow::Error {
    if let CanalError::InvalidParameter {
        name,
        value,
        reason,
    } = &e
    {
        if let Some(flag) = flag_of(name) {
            return bad_input(format!("{flag} {}: {reason}", crate::output::num(*value)));
        }
    }
    canal_error(e)
}

fn reach(g: &Geometry) -> Result<Reach> {
    let section = Section::trapezoid(g.bottom_width, g.side_slope).map_err(geometry_error)?;
    Reach::new(g.length, section, g.bed_slope, g.manning).map_err(geometry_error)
}

fn check_json(json: &Option<String>) -> Result<()> {
    if let Some(j) = json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    Ok(())
}

pub fn run(a: CanalArgs) -> Result<()> {
    match a.command {
        CanalCommand::Idz(a) => run_idz(a),
        CanalCommand::Steady(a) => run_steady(a),
        CanalCommand::Simulate(a) => run_simulate(*a),
        CanalCommand::Control(a) => crate::canal_control_cmd::run(*a),
        CanalCommand::Serve(a) => crate::canal_serve_cmd::run(*a),
    }
}

fn run_idz(a: IdzArgs) -> Result<()> {
    check_json(&a.json)?;
    let r = reach(&a.geometry)?;
    let m = idz::idz(&r, a.geometry.flow, a.geometry.downstream_depth).map_err(geometry_error)?;
    // Outside the approximation's validated domain: said on stderr whatever the output.
    for w in &m.warnings {
        eprintln!("warning: {w}");
    }
    if a.json.as_deref() != Some("-") {
        say!(
            "IDZ (Litrico and Fromion 2004), branch {:?}: delay {:.1} s, A_d {:.1} m2, p21 {:.4e} s/m2, p22 {:.4e} s/m2",
            m.branch, m.delay_s, m.area_m2, m.p21, m.p22
        );
        say!(
            "  normal depth {}, downstream surface slope {:.3e}, uniform part {:.1} m, Froude {:.3}",
            m.normal_depth_m
                .map(|y| format!("{y:.4} m"))
                .unwrap_or_else(|| "none (bed not falling)".into()),
            m.surface_slope,
            m.uniform_length_m,
            m.froude_downstream
        );
        say!(
            "ID: delay {:.1} s, storage area {:.1} m2",
            m.id.delay_s,
            m.id.storage_area_m2
        );
    }
    if let Some(j) = &a.json {
        emit_json(j, &m)?;
    }
    Ok(())
}

fn run_steady(a: SteadyArgs) -> Result<()> {
    check_json(&a.json)?;
    let r = reach(&a.geometry)?;
    let p = steady::backwater(&r, a.geometry.flow, a.geometry.downstream_depth, a.dx)
        .map_err(geometry_error)?;
    if a.json.as_deref() != Some("-") {
        say!(
            "steady profile, {} nodes: depth {:.4} m upstream, {:.4} m downstream (normal {}, critical {:.4} m)",
            p.x_m.len(),
            p.depth_m[0],
            p.depth_m[p.depth_m.len() - 1],
            p.normal_depth_m
                .map(|y| format!("{y:.4} m"))
                .unwrap_or_else(|| "none".into()),
            p.critical_depth_m
        );
    }
    if let Some(j) = &a.json {
        emit_json(j, &p)?;
    }
    Ok(())
}

fn load_scenario(a: &SimulateArgs) -> Result<scenario::Scenario> {
    let name = a.scenario.as_str();
    if let Some(f) = a.flow {
        if !(f.is_finite() && f > 0.0) {
            return Err(bad_input(format!("--flow {f}: give a flow > 0")));
        }
    }
    Ok(match name {
        "bocal" => scenario::bocal(a.flow.unwrap_or(20.0)),
        "lab" => scenario::lab(a.flow.unwrap_or(5.0)),
        _ => {
            if let Some(s) = scenario::builtin(name) {
                if a.flow.is_some() {
                    return Err(bad_input(format!(
                        "--flow applies to the bocal and lab scenarios; {name} starts at its published flows"
                    )));
                }
                s
            } else {
                let path = Path::new(name);
                if !path.is_file() {
                    return Err(bad_input(format!(
                        "--scenario {name}: not a built-in scenario ({}) nor a readable file",
                        scenario::BUILTIN.join(", ")
                    )));
                }
                let text = std::fs::read_to_string(path)
                    .map_err(|e| bad_input(format!("--scenario {name}: cannot read ({e})")))?;
                let mut s = scenario::from_toml(&text, name).map_err(canal_error)?;
                if let Some(f) = a.flow {
                    s.steady.inflow_m3s = f;
                }
                s
            }
        }
    })
}

fn input_signal(a: &SimulateArgs) -> Result<Vec<f64>> {
    if let Some(path) = &a.input_csv {
        if a.duration.is_some() {
            return Err(bad_input(
                "--duration: the length of --input-csv sets the duration; drop one of them",
            ));
        }
        let ds = read_csv(
            path,
            &CsvOptions::with_sample_time(a.ts).require([a.input_column.clone()]),
        )
        .map_err(|e| bad_input(e.to_string()))?;
        return Ok(ds
            .channel(&a.input_column)
            .map_err(|e| bad_input(e.to_string()))?
            .to_vec());
    }
    let duration = a
        .duration
        .ok_or_else(|| bad_input("give --duration SECONDS (or an input file with --input-csv)"))?;
    if !(duration.is_finite() && duration >= a.ts) {
        return Err(bad_input(format!(
            "--duration {}: give at least one sample time (--ts {} s)",
            crate::output::num(duration),
            crate::output::num(a.ts)
        )));
    }
    let n = (duration / a.ts).round();
    let max = canalid_canal::experiment::MAX_STEPS;
    if n * a.substeps as f64 > max as f64 {
        return Err(bad_input(format!(
            "--duration {}: {} samples of --ts {} s with --substeps {} make more than the {max} solver steps a run may take; shorten --duration or lengthen --ts",
            crate::output::num(duration),
            crate::output::num(n),
            crate::output::num(a.ts),
            a.substeps
        )));
    }
    let n = n as usize;
    if let Some(amp) = a.prbs {
        return PrbsSpec {
            amplitude: amp,
            base_interval_s: a.base_interval,
            max_hold_s: a.max_hold,
            duration_s: duration,
            sample_time_s: a.ts,
            seed: a.seed,
        }
        .generate()
        .map_err(|e| bad_input(format!("--prbs: {e}")));
    }
    if let Some(step) = a.step {
        return Ok((0..n)
            .map(|k| {
                if k as f64 * a.ts >= a.step_time {
                    step
                } else {
                    0.0
                }
            })
            .collect());
    }
    Ok(vec![0.0; n])
}

fn offtake_changes(a: &SimulateArgs) -> Result<Vec<OfftakeChange>> {
    a.offtake_change
        .iter()
        .map(|s| {
            let parts: Vec<&str> = s.split(':').collect();
            let bad = || {
                bad_input(format!(
                    "--offtake-change {s}: write TIME_S:INDEX:VALUE, e.g. 3600:0:1.5"
                ))
            };
            if parts.len() != 3 {
                return Err(bad());
            }
            Ok(OfftakeChange {
                time_s: parts[0].trim().parse().map_err(|_| bad())?,
                offtake: parts[1].trim().parse().map_err(|_| bad())?,
                value: parts[2].trim().parse().map_err(|_| bad())?,
            })
        })
        .collect()
}

#[derive(serde::Serialize)]
struct SimulateSummary<'a> {
    scenario: &'a str,
    description: &'a str,
    out: String,
    samples: usize,
    sample_time_s: f64,
    columns: &'a [String],
    actuator_regimes: &'a [String],
    final_regimes: &'a [String],
    relative_volume_imbalance: f64,
    saturated_samples: usize,
    sensor_position_m: f64,
    sensor_pool_idz: Option<idz::IdzModel>,
}

fn run_simulate(a: SimulateArgs) -> Result<()> {
    if !(a.ts.is_finite() && a.ts > 0.0) {
        return Err(bad_input(format!(
            "--ts {}: give a sample time > 0 s",
            a.ts
        )));
    }
    check_writable(&a.out, "--out")?;
    check_json(&a.json)?;
    let mut sc = load_scenario(&a)?;
    if let Some(x) = a.sensor_position {
        let pool = &sc.canal.pools[sc.sensor_pool];
        let length = pool.reach.length_m;
        if !(x >= 0.0 && x <= length) {
            return Err(bad_input(format!(
                "--sensor-position {x}: give a distance from 0 to {length} m along pool `{}`",
                pool.name
            )));
        }
        sc.sensor_position_m = Some(x);
    }
    // The sensor's noise and resolution: physical sizes of a level sensor (a noise of
    // 1e308 m wrote levels of 5.8e45 m).
    for (flag, v) in [
        ("--noise-std", a.noise_std),
        ("--quantisation", a.quantisation),
    ] {
        if !(v.is_finite() && (0.0..=10.0).contains(&v)) {
            return Err(bad_input(format!(
                "{flag} {}: give a level sensor's value in metres, from 0 to 10 (e.g. 0.002)",
                crate::output::num(v)
            )));
        }
    }
    let input = input_signal(&a)?;
    let spec = ExperimentSpec {
        sample_time_s: a.ts,
        input,
        substeps: a.substeps.max(1),
        offtake_changes: offtake_changes(&a)?,
        noise_std_m: a.noise_std,
        quantisation_m: a.quantisation,
        seed: a.seed ^ 0x5EED_0000_0000_0002,
    };
    let (rec, failure) = experiment::run_recording(&sc, &spec).map_err(canal_error)?;
    write_csv(&a.out, &rec.data, Some("time_s")).map_err(|e| anyhow::anyhow!(e))?;
    if let Some(e) = failure {
        return Err(anyhow::Error::new(e).context(format!(
            "the simulation stopped after {} of {} samples (the last at t = {} s); the samples done are written to {}",
            rec.data.len(),
            spec.input.len(),
            crate::output::num(rec.data.len().saturating_sub(1) as f64 * a.ts),
            a.out.display()
        )));
    }
    let p = sc.sensor_pool;
    let pool = &sc.canal.pools[p];
    // The IDZ model of the measured pool at its steady flow, for comparison.
    let (state, _) = canalid_canal::solver::steady_state(&sc.canal, sc.options.dx_m, &sc.steady)
        .map_err(canal_error)?;
    let grid =
        canalid_canal::solver::Grid::checked(&sc.canal, sc.options.dx_m).map_err(canal_error)?;
    // The pool's own flow: what enters it, before the offtakes along it and at its end.
    let (first, last) = (grid.pool_first[p], grid.pool_last[p]);
    let model = idz::idz(&pool.reach, state.flow_m3s[first], state.depth_m[last]).ok();
    let summary = SimulateSummary {
        scenario: &sc.canal.name,
        description: &sc.description,
        out: a.out.display().to_string(),
        samples: rec.data.len(),
        sample_time_s: a.ts,
        columns: &rec.data.names,
        actuator_regimes: &rec.actuator_regimes,
        final_regimes: &rec.final_regimes,
        relative_volume_imbalance: rec.relative_imbalance,
        saturated_samples: rec.saturated_samples,
        sensor_position_m: rec.sensor_node.1,
        sensor_pool_idz: model,
    };
    if a.json.as_deref() != Some("-") {
        say!(
            "{}: {} samples at {} s written to {} (columns time_s, {})",
            sc.description,
            rec.data.len(),
            a.ts,
            a.out.display(),
            rec.data.names.join(", ")
        );
        say!("  actuator regimes: {}", rec.actuator_regimes.join(" -> "));
        say!(
            "  level sensor {:.0} m from the upstream end of pool `{}`",
            rec.sensor_node.1,
            pool.name
        );
        if rec.saturated_samples > 0 {
            say!(
                "  warning: the actuator saturated (closed gate, gate height or pump at 0) in {} of {} samples; the CSV holds the applied values: lower the amplitude to stay linear",
                rec.saturated_samples,
                rec.data.len()
            );
        }
        say!(
            "  volume imbalance {:.2e} of the stored volume",
            rec.relative_imbalance
        );
        if let Some(m) = &summary.sensor_pool_idz {
            say!(
                "  IDZ of pool `{}`: delay {:.1} s, A_d {:.1} m2, p21 {:.4e}, p22 {:.4e}",
                pool.name,
                m.delay_s,
                m.area_m2,
                m.p21,
                m.p22
            );
            for w in &m.warnings {
                say!("  warning: IDZ of pool `{}`: {w}", pool.name);
            }
        }
    }
    if let Some(j) = &a.json {
        emit_json(j, &summary)?;
    }
    Ok(())
}
