//! `canalid canal control`: a digital PI on every pool of the virtual canal (distant
//! downstream control), the ASCE offtake tests and their indicators
//! (`canalid_study::canal_loop`).

use crate::bad_input;
use crate::output::{check_plot_path, check_writable, emit_json};
use anyhow::Result;
use canalid_canal::scenario;
use canalid_data::{write_csv, Dataset};
use canalid_report::{stacked_line_plots, LinePlot, Series};
use canalid_study::canal_loop::{
    self, ControlCanal, IdentifiedPool, LoopError, LoopOptions, LoopResult, PoolController,
    TestSpec,
};
use std::path::{Path, PathBuf};

/// How the controllers are tuned on the spot.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tune {
    /// On each pool's IDZ model at the test's low and high flows.
    Idz,
    /// Virtual PRBS experiment on each pool, identification, design on the identified
    /// models at the test's low and high flows.
    Identified,
}

/// Arguments of `canalid canal control`.
#[derive(clap::Args, Debug)]
#[command(
    after_help = "Example (ASCE canal 2, canalid's unscheduled test, PI tuned from virtual experiments):\n  \
canalid canal control --scenario asce2 --test unscheduled --tune identified --json - --out run.csv"
)]
pub struct ControlArgs {
    /// Built-in scenario (asce1, asce2, ...) or a TOML scenario file.
    #[arg(long, value_name = "NAME|FILE.toml")]
    pub scenario: String,
    /// Built-in test (scheduled, unscheduled; asce1 and asce2 only) or a TOML test file.
    #[arg(long, value_name = "NAME|FILE.toml")]
    pub test: String,
    /// Controllers from a TOML file (one [[pool]] with kp, ki, ts_s per pool).
    #[arg(
        long,
        value_name = "FILE.toml",
        conflicts_with = "tune",
        required_unless_present = "tune"
    )]
    pub controllers: Option<PathBuf>,
    /// Tune the controllers on the spot.
    #[arg(long, value_enum)]
    pub tune: Option<Tune>,
    /// Sample time of tuned controllers, seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 60.0)]
    pub ts: f64,
    /// Do not feed the scheduled offtake changes forward.
    #[arg(long)]
    pub no_feedforward: bool,
    /// Decouple each pool from the gate below it.
    #[arg(long)]
    pub decouple: bool,
    /// Run CSV (time_s, head_flow_m3s, level_<k>_m, target_<k>_m, gate_<k>_opening_m,
    /// gate_<k>_flow_m3s, offtake_<k>_m3s).
    #[arg(long, value_name = "FILE.csv")]
    pub out: Option<PathBuf>,
    /// Result (scenario, test, controllers, indicators, balance, saturation) as JSON, `-`
    /// for stdout.
    #[arg(long, value_name = "FILE|-")]
    pub json: Option<String>,
    /// Figure of the levels, gate flows and offtakes per pool (.svg or .png).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// Loads the scenario and the gate heights of the ASCE canals.
pub(crate) fn load(name: &str) -> Result<(scenario::Scenario, Option<Vec<f64>>)> {
    let heights = match name {
        "asce1" => Some(canal_loop::asce_gate_heights(&canalid_canal::asce::WM)),
        "asce2" => Some(canal_loop::asce_gate_heights(&canalid_canal::asce::CORNING)),
        _ => None,
    };
    if let Some(s) = scenario::builtin(name) {
        return Ok((s, heights));
    }
    let path = Path::new(name);
    if !path.is_file() {
        return Err(bad_input(format!(
            "--scenario {name}: not a built-in scenario ({}) nor a readable file",
            scenario::BUILTIN.join(", ")
        )));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("--scenario {name}: cannot read ({e})")))?;
    let s = scenario::from_toml(&text, name).map_err(|e| bad_input(e.to_string()))?;
    Ok((s, None))
}

pub(crate) fn loop_error(e: LoopError, flag: &str) -> anyhow::Error {
    match e {
        LoopError::Canal(c) => match c {
            canalid_canal::CanalError::Dry { .. }
            | canalid_canal::CanalError::NewtonNotConverged { .. }
            | canalid_canal::CanalError::Singular { .. }
            | canalid_canal::CanalError::NotSubcritical { .. } => anyhow::Error::new(c),
            other => bad_input(format!("{flag}: {other}")),
        },
        LoopError::File { .. } | LoopError::Scenario { .. } => bad_input(format!("{flag}: {e}")),
        other => anyhow::Error::new(other),
    }
}

#[derive(serde::Serialize)]
struct ScenarioJson<'a> {
    name: &'a str,
    description: &'a str,
    head: String,
    offtakes: String,
}

#[derive(serde::Serialize)]
struct TestJson<'a> {
    name: &'a str,
    description: &'a str,
    duration_s: f64,
    schedule: &'a [canal_loop::Change],
    indicator_window_s: [f64; 2],
    steady_window_s: f64,
    feedforward: bool,
    decouple: bool,
}

#[derive(serde::Serialize)]
struct ControllerJson<'a> {
    pool: usize,
    kp: f64,
    ki: f64,
    ts_s: f64,
    opening_max_m: Option<f64>,
    rate_max_m_per_s: Option<f64>,
    min_move_m: f64,
    how: &'a str,
    identified: Vec<&'a IdentifiedPool>,
}

#[derive(serde::Serialize)]
struct SaturationJson {
    pool: usize,
    time_s: f64,
}

#[derive(serde::Serialize)]
struct ControlJson<'a> {
    schema_version: u32,
    scenario: ScenarioJson<'a>,
    test: TestJson<'a>,
    controllers: Vec<ControllerJson<'a>>,
    indicators: &'a canal_loop::Indicators,
    balance: &'a canal_loop::RunBalance,
    saturation: Vec<SaturationJson>,
}

/// A progress bar on a TTY, shown once a run has taken 2 s.
struct Bar {
    bar: Option<indicatif::ProgressBar>,
    start: std::time::Instant,
    label: &'static str,
}

impl Bar {
    fn new(label: &'static str) -> Bar {
        Bar {
            bar: None,
            start: std::time::Instant::now(),
            label,
        }
    }
    fn set(&mut self, fraction: f64) {
        use std::io::IsTerminal;
        if self.bar.is_none()
            && self.start.elapsed().as_secs_f64() > 2.0
            && std::io::stderr().is_terminal()
        {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template(&format!(
                    "[{{elapsed_precise}}] {{bar:30}} {{percent}} % {}, {{eta}} left",
                    self.label
                ))
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            self.bar = Some(b);
        }
        if let Some(b) = &self.bar {
            b.set_position((fraction.clamp(0.0, 1.0) * 1000.0) as u64);
        }
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

fn load_test(a: &ControlArgs, cc: &ControlCanal) -> Result<TestSpec> {
    test_named(&a.test, &a.scenario, cc)
}

/// The test `test` (built-in or a TOML file) on the scenario `scenario`.
pub(crate) fn test_named(test: &str, scenario: &str, cc: &ControlCanal) -> Result<TestSpec> {
    if let Some(t) = canal_loop::builtin_test(test, &cc.initial_demand_m3s) {
        if !matches!(scenario, "asce1" | "asce2") {
            return Err(bad_input(format!(
                "--test {test}: the built-in tests run on the asce1 and asce2 scenarios; give a TOML test file for `{scenario}`"
            )));
        }
        return Ok(t);
    }
    let path = Path::new(test);
    if !path.is_file() {
        return Err(bad_input(format!(
            "--test {test}: not a built-in test ({}) nor a readable file",
            canal_loop::BUILTIN_TESTS.join(", ")
        )));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| bad_input(format!("--test {test}: cannot read ({e})")))?;
    canal_loop::test_from_toml(&text, test, cc.pools()).map_err(|e| loop_error(e, "--test"))
}

pub fn run(a: ControlArgs) -> Result<()> {
    if !(a.ts.is_finite() && a.ts > 0.0) {
        return Err(bad_input(format!(
            "--ts {}: give a sample time > 0 s",
            a.ts
        )));
    }
    if let Some(o) = &a.out {
        check_writable(o, "--out")?;
    }
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    if let Some(p) = &a.plot {
        check_plot_path(p)?;
    }
    let (sc, heights) = load(&a.scenario)?;
    let cc = canal_loop::control_canal(&sc, heights.as_deref())
        .map_err(|e| loop_error(e, "--scenario"))?;
    let test = load_test(&a, &cc)?;
    let mut identified: Vec<IdentifiedPool> = Vec::new();
    let controllers: Vec<PoolController> = match (&a.controllers, a.tune) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path).map_err(|e| {
                bad_input(format!(
                    "--controllers {}: cannot read ({e})",
                    path.display()
                ))
            })?;
            canal_loop::controllers_from_toml(&text, &path.display().to_string(), cc.pools())
                .map_err(|e| loop_error(e, "--controllers"))?
        }
        (None, Some(Tune::Idz)) => {
            canal_loop::tune_idz(&cc, &test, a.ts).map_err(|e| loop_error(e, "--tune idz"))?
        }
        (None, Some(Tune::Identified)) => {
            let mut bar = Bar::new("virtual experiments");
            let (c, m) = canal_loop::tune_identified(&cc, &test, a.ts, &mut |f| bar.set(f))
                .map_err(|e| loop_error(e, "--tune identified"))?;
            identified = m;
            c
        }
        (None, None) => {
            return Err(bad_input(
                "give --controllers FILE.toml or --tune idz|identified",
            ))
        }
    };
    let options = LoopOptions {
        feedforward: !a.no_feedforward,
        decouple: a.decouple,
    };
    let mut bar = Bar::new("closed loop");
    let result =
        canal_loop::run_closed_loop(&cc, &controllers, &test, options, &mut |f| bar.set(f));
    drop(bar);
    let result = match result {
        Ok(r) => r,
        Err(LoopError::Stopped {
            time_s,
            run,
            source,
        }) => {
            if let Some(o) = &a.out {
                write_run(o, &run)?;
            }
            return Err(anyhow::Error::new(*source).context(format!(
                "the closed loop stopped at t = {} s after {} samples{}",
                crate::output::num(time_s),
                run.time_s.len(),
                a.out
                    .as_ref()
                    .map(|o| format!("; the samples done are written to {}", o.display()))
                    .unwrap_or_default()
            )));
        }
        Err(e) => return Err(loop_error(e, "--scenario")),
    };
    if let Some(o) = &a.out {
        write_run(o, &result.run)?;
    }
    if let Some(p) = &a.plot {
        plot(p, &result)?;
    }
    let json = ControlJson {
        schema_version: canal_loop::SCHEMA_VERSION,
        scenario: ScenarioJson {
            name: &a.scenario,
            description: &sc.description,
            head: format!(
                "reservoir {} m above the steady level at the head, through a head gate (gate 1); canalid's assumption when the scenario's head is a flow",
                canal_loop::HEAD_GATE_DROP_M
            ),
            offtakes: "gravity orifices at the downstream end of each pool, half open at the initial demand at the target depth; canalid's assumption".into(),
        },
        test: TestJson {
            name: &test.name,
            description: &test.description,
            duration_s: test.duration_s,
            schedule: &test.schedule,
            indicator_window_s: [0.0, test.duration_s],
            steady_window_s: canal_loop::STEADY_WINDOW_S,
            feedforward: options.feedforward,
            decouple: options.decouple,
        },
        controllers: controllers
            .iter()
            .enumerate()
            .map(|(p, c)| ControllerJson {
                pool: p + 1,
                kp: c.kp,
                ki: c.ki,
                ts_s: c.ts_s,
                opening_max_m: c.opening_max_m.or(cc.gate_height_m[p]),
                rate_max_m_per_s: c.rate_max_m_per_s,
                min_move_m: c.min_move_m,
                how: &c.source,
                identified: identified.iter().filter(|m| m.pool == p + 1).collect(),
            })
            .collect(),
        indicators: &result.indicators,
        balance: &result.balance,
        saturation: result
            .saturation_s
            .iter()
            .enumerate()
            .map(|(p, s)| SaturationJson {
                pool: p + 1,
                time_s: *s,
            })
            .collect(),
    };
    if a.json.as_deref() != Some("-") {
        let i = &result.indicators;
        say!(
            "{} under test `{}` ({} h, {} changes), {} controllers",
            sc.description,
            test.name,
            test.duration_s / 3600.0,
            test.schedule.len(),
            match (a.tune, &a.controllers) {
                (_, Some(p)) => format!("from {}", p.display()),
                (Some(Tune::Idz), _) => "IDZ-tuned".into(),
                _ => "identified".into(),
            }
        );
        say!("pool  MAE %   IAE %   StE %   IAW m3/s  IAQ m3/s");
        for p in &i.pools {
            say!(
                "{:>4}  {:>6.2}  {:>6.3}  {:>6.3}  {:>8.4}  {:>8.5}",
                p.pool,
                p.mae_percent,
                p.iae_percent,
                p.ste_percent,
                p.iaw,
                p.iaq
            );
        }
        say!(
            " max  {:>6.2}  {:>6.3}  {:>6.3}  {:>8.4}  {:>8.5}",
            i.max.mae_percent,
            i.max.iae_percent,
            i.max.ste_percent,
            i.max.iaw,
            i.max.iaq
        );
        say!(
            "mean  {:>6.2}  {:>6.3}  {:>6.3}  {:>8.4}  {:>8.5}",
            i.mean.mae_percent,
            i.mean.iae_percent,
            i.mean.ste_percent,
            i.mean.iaw,
            i.mean.iaq
        );
        say!(
            "volume imbalance {:.2e} of the stored volume",
            result.balance.relative_imbalance
        );
    }
    if let Some(j) = &a.json {
        emit_json(j, &json)?;
    }
    Ok(())
}

fn write_run(path: &Path, run: &canal_loop::RunRecord) -> Result<()> {
    let (names, cols) = run.columns();
    let dt = if run.time_s.len() > 1 {
        run.time_s[1] - run.time_s[0]
    } else {
        1.0
    };
    let ds = Dataset::new(dt, names, cols).map_err(|e| anyhow::anyhow!(e))?;
    write_csv(path, &ds, Some("time_s")).map_err(|e| anyhow::anyhow!(e))
}

fn plot(path: &Path, r: &LoopResult) -> Result<()> {
    let t: Vec<f64> = r.run.time_s.iter().map(|t| t / 3600.0).collect();
    let panel = |title: &str, y_label: &str, data: &dyn Fn(usize) -> Vec<f64>| LinePlot {
        title: title.into(),
        x_label: "time (h)".into(),
        y_label: y_label.into(),
        series: (0..r.run.level_m.len())
            .map(|p| Series {
                label: format!("pool {}", p + 1),
                x: t.clone(),
                y: data(p),
            })
            .collect(),
        vlines: vec![],
    };
    let panels = [
        panel(
            "Level error at the downstream end of each pool",
            "level - target (m)",
            &|p| {
                r.run.level_m[p]
                    .iter()
                    .zip(&r.run.target_m[p])
                    .map(|(y, t)| y - t)
                    .collect()
            },
        ),
        panel("Flow through each pool's gate", "gate flow (m3/s)", &|p| {
            r.run.gate_flow_m3s[p].clone()
        }),
        panel("Offtake flows", "offtake (m3/s)", &|p| {
            r.run.offtake_m3s[p].clone()
        }),
    ];
    stacked_line_plots(path, &panels).map_err(|e| anyhow::anyhow!("--plot: {e}"))
}
