//! The study's closed-loop step (`[closed_loop]`): the controllers canalid recommends for a
//! virtual canal (by default from virtual PRBS experiments and identification, as
//! `canalid canal control --tune identified`), run on the Saint-Venant canal under a test,
//! with the indicators (MAE, IAE, StE, IAW, IAQ; [`crate::canal_loop`]) and a figure of the
//! levels, gate flows and offtakes. Kept apart from the other steps of the report: its result
//! ([`ClosedLoopResult`]), its run ([`run`]) and its section ([`section`]).

use crate::canal_loop::{self, Indicators, LoopOptions, PoolController, RunBalance, RunRecord};
use crate::report::{Outcome, StudyReport};
use crate::spec::ClosedLoopSpec;
use canalid_report::html::{Block, Cell, Section, Table, Tone};
use canalid_report::{Figure, LinePlot, Series};
use serde::Serialize;

/// What the closed-loop step gave.
#[derive(Clone, Debug, Serialize)]
pub struct ClosedLoopResult {
    /// The scenario.
    pub scenario: String,
    /// The test's name.
    pub test: String,
    /// What the test is (and whose schedule).
    pub test_description: String,
    /// The test's changes.
    pub schedule: Vec<canal_loop::Change>,
    /// The controllers, one per pool, with how they were obtained.
    pub controllers: Vec<PoolController>,
    /// The indicators.
    pub indicators: Indicators,
    /// The mass balance of the run.
    pub balance: RunBalance,
    /// Seconds at a gate limit, per pool.
    pub saturation_s: Vec<f64>,
    /// The figure, relative to the report folder.
    pub figure: Option<String>,
}

/// The figure of a run: level errors, gate flows and offtakes per pool, against time in h.
pub fn figure(run: &RunRecord) -> Figure {
    let t: Vec<f64> = run.time_s.iter().map(|t| t / 3600.0).collect();
    let panel = |title: &str, y_label: &str, data: &dyn Fn(usize) -> Vec<f64>| LinePlot {
        title: title.into(),
        x_label: "time (h)".into(),
        y_label: y_label.into(),
        series: (0..run.level_m.len())
            .map(|p| Series {
                label: format!("pool {}", p + 1),
                x: t.clone(),
                y: data(p),
            })
            .collect(),
        vlines: vec![],
    };
    Figure::Stacked(vec![
        panel(
            "Level error at the downstream end of each pool",
            "level - target (m)",
            &|p| {
                run.level_m[p]
                    .iter()
                    .zip(&run.target_m[p])
                    .map(|(y, t)| y - t)
                    .collect()
            },
        ),
        panel("Flow through each pool's gate", "gate flow (m3/s)", &|p| {
            run.gate_flow_m3s[p].clone()
        }),
        panel("Offtake flows", "offtake (m3/s)", &|p| {
            run.offtake_m3s[p].clone()
        }),
    ])
}

/// Runs the step: the scenario set up for control, the test, the tuning asked for, the loop.
/// Returns the result (its `figure` still `None`) and the figure to draw.
///
/// Errors: the reason, for the report's failures.
pub fn run(spec: &ClosedLoopSpec) -> Result<(ClosedLoopResult, Figure), String> {
    let (sc, heights) = match spec.scenario.as_str() {
        "asce1" => (
            canalid_canal::scenario::builtin("asce1"),
            canal_loop::asce_gate_heights(&canalid_canal::asce::WM),
        ),
        "asce2" => (
            canalid_canal::scenario::builtin("asce2"),
            canal_loop::asce_gate_heights(&canalid_canal::asce::CORNING),
        ),
        other => return Err(format!("scenario `{other}` is not an ASCE test canal")),
    };
    let sc = sc.ok_or("the built-in scenario is missing")?;
    let cc = canal_loop::control_canal(&sc, Some(&heights)).map_err(|e| e.to_string())?;
    let test = canal_loop::builtin_test(&spec.test, &cc.initial_demand_m3s)
        .ok_or_else(|| format!("test `{}` is not built in", spec.test))?;
    let controllers = if spec.tune == "idz" {
        canal_loop::tune_idz(&cc, &test, spec.ts_s).map_err(|e| e.to_string())?
    } else {
        canal_loop::tune_identified(&cc, &test, spec.ts_s, &mut |_| {})
            .map_err(|e| e.to_string())?
            .0
    };
    let options = LoopOptions {
        feedforward: true,
        decouple: false,
    };
    let r = canal_loop::run_closed_loop(&cc, &controllers, &test, options, &mut |_| {})
        .map_err(|e| e.to_string())?;
    let fig = figure(&r.run);
    Ok((
        ClosedLoopResult {
            scenario: spec.scenario.clone(),
            test: test.name.clone(),
            test_description: test.description.clone(),
            schedule: test.schedule.clone(),
            controllers,
            indicators: r.indicators,
            balance: r.balance,
            saturation_s: r.saturation_s,
            figure: None,
        },
        fig,
    ))
}

fn f(x: f64, digits: usize) -> String {
    format!("{x:.digits$}")
}

/// The report section of the step.
pub fn section(outcome: &Outcome<ClosedLoopResult>, report: &StudyReport) -> Section {
    let mut blocks = Vec::new();
    match outcome {
        Outcome::Skipped { reason } => blocks.push(Block::Paragraph(format!(
            "Not run: {reason}. Add a [closed_loop] table (scenario = \"asce2\", test = \"unscheduled\") to run the recommended controllers on a Saint-Venant canal."
        ))),
        Outcome::Failed { reason } => blocks.push(Block::Note(
            Tone::Bad,
            format!("The closed-loop step failed: {reason}"),
        )),
        Outcome::Ok(r) => {
            let i = &r.indicators;
            let ok = i.max.ste_percent <= 1.0;
            blocks.push(Block::Note(
                if ok { Tone::Good } else { Tone::Warning },
                format!(
                    "Recommended controllers on the Saint-Venant canal `{}` under test `{}`: MAE max {} %, IAE max {} %, StE max {} % ({}), mass balance {:.1e}.",
                    r.scenario,
                    r.test,
                    f(i.max.mae_percent, 2),
                    f(i.max.iae_percent, 3),
                    f(i.max.ste_percent, 3),
                    if ok { "every pool within 1 % at the end" } else { "some pool not within 1 % at the end" },
                    r.balance.relative_imbalance
                ),
            ));
            blocks.push(Block::Paragraph(format!(
                "Test: {}. Distant downstream control: the level at each pool's downstream end moves its upstream gate through a digital PI on the gate flow (canalid_study::canal_loop). Indicators after Clemmens et al. (1998), J. Irrig. Drain. Eng. 124(1):23-30, over the whole test; StE over its last 2 h.",
                r.test_description
            )));
            let mut rows = Vec::new();
            for (p, c) in i.pools.iter().zip(&r.controllers) {
                rows.push(vec![
                    Cell::new(p.pool.to_string()),
                    Cell::new(format!("{:.4e}", c.kp)),
                    Cell::new(format!("{:.4e}", c.ki)),
                    Cell::new(f(c.ts_s, 0)),
                    Cell::new(f(p.mae_percent, 2)),
                    Cell::new(f(p.iae_percent, 3)),
                    Cell::toned(
                        f(p.ste_percent, 3),
                        if p.ste_percent <= 1.0 { Tone::Good } else { Tone::Bad },
                    ),
                    Cell::new(f(p.iaw, 4)),
                    Cell::new(f(p.iaq, 5)),
                    Cell::new(f(r.saturation_s[p.pool - 1], 0)),
                ]);
            }
            blocks.push(Block::Table(Table {
                caption: Some("Controllers and indicators per pool (kp in m3/s per m, ki in m3/s per m per s)".into()),
                header: [
                    "pool", "kp", "ki", "Ts (s)", "MAE %", "IAE %", "StE %", "IAW (m3/s)",
                    "IAQ (m3/s)", "at a limit (s)",
                ]
                .iter()
                .map(|s| s.to_string())
                .collect(),
                rows,
            }));
            if let Some(c) = r.controllers.first() {
                blocks.push(Block::Paragraph(format!("How pool 1's controller was obtained: {}.", c.source)));
            }
            if let Some(file) = &r.figure {
                if let Some(svg) = report.figure_svg(file) {
                    blocks.push(Block::Figure {
                        svg: svg.to_string(),
                        caption: format!(
                            "Levels (error to target), gate flows and offtakes per pool ({file})"
                        ),
                    });
                }
            }
        }
    }
    Section {
        id: "closed-loop".into(),
        title: "Closed loop on the virtual canal".into(),
        blocks,
    }
}
