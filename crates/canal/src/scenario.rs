//! Scenarios: a canal, the steady state it starts from, solver settings and the default
//! actuator and sensor of an experiment. Built in ([`builtin`]) or read from TOML
//! ([`from_toml`]).
//!
//! Built in:
//!
//! - `bocal`: a Bocal-like pool (paper 000 sec. 2-3), [`BocalDesign::CALIBRATED`]: 8 km,
//!   trapezoid 15 m wide at the bed, side slope 2 (so 28-29 m at the surface: the paper's
//!   15-30 m), bed slope 5e-5, n = 0.025, 3.1-3.5 m deep over 12-30 m3/s; fed from the Ebro
//!   (3.30 m at 12 m3/s, 3.50 m nominal at 20 m3/s, 3.90 m at 30 m3/s, paper sec. 4) through
//!   the ten head gates taken as one equivalent gate (10 x 3 m wide, 1.5 m high), closed by
//!   a submerged check gate 3 cm above the next pool (strong self-regulation). The level
//!   sensor is 2 km below the gates; see the crate docs for why (calibration to eq. (18)).
//! - `lab`: the UCLM laboratory canal (paper 001): 5 m long, 8 cm wide, a pump (0-9 m3/h)
//!   into a 0.5 m reservoir pool, an intermediate undershot gate, the 4.5 m main pool and a
//!   downstream overshot gate (a weir whose crest is the control).
//! - `asce1`, `asce2`: the ASCE test canals (WM and Corning, [`crate::asce`]) at their
//!   initial flows and target depths, check gates by the orifice law (Cd = 0.61), offtakes
//!   imposed at the downstream end of each pool. The reference gives no drops at the gates:
//!   the WM bed is taken continuous (its steep pools leave enough head at each check), the
//!   flat Corning bed drops 0.3 m at each check (an assumption: without a drop the 7 m
//!   check gates cannot pass the initial 12 m3/s with the target depths on both sides).
//!   Sills are at the bed of the upstream pool's end.
//!
//! A TOML scenario (every key is checked; an unknown key is an error that names it):
//!
//! ```toml
//! name = "my pool"
//! [solver]             # optional
//! dx_m = 100.0
//! theta = 0.6
//! [upstream]           # type = "flow" | "level" | "reservoir"
//! type = "reservoir"
//! level_m = 3.5        # reservoir level (reservoir), or omitted
//! gate = { width_m = 30.0, sill_elevation_m = 0.0, cd = 0.61, cc = 0.611, height_m = 1.5 }
//! [[pool]]
//! name = "bocal"
//! length_m = 8000.0
//! bottom_width_m = 20.0
//! side_slope = 1.5
//! bed_slope = 1e-4
//! manning_n = 0.025
//! upstream_bed_elevation_m = 0.0
//! target_depth_m = 3.3
//! offtakes = [ { name = "o1", position_m = 4000.0, flow_m3s = 0.5 } ]
//! [downstream]         # type = "level" | "flow" | "rating" | "gate" | "weir"
//! type = "gate"
//! gate = { width_m = 20.0, sill_elevation_m = -0.8, cd = 0.61, cc = 0.611 }
//! tail_level_m = 2.4
//! [steady]
//! inflow_m3s = 20.0
//! ```
//!
//! Between pools, `gate = {...}` or `weir = {...}` in the upstream pool's table is the
//! structure closing it. An orifice offtake is `{ name, position_m, cd, area_m2,
//! invert_elevation_m }` (its control, the open fraction, starts at 1). A gate's optional
//! `height_m` is its largest opening: a steady state or a step that needs more is an error
//! ([`CanalError::OpeningAboveGateHeight`]), an experiment saturates its input there.

use crate::error::CanalError;
use crate::model::{Canal, Downstream, Offtake, OfftakeKind, Pool, Upstream};
use crate::section::{Reach, Section};
use crate::solver::{SolverOptions, SteadySpec};
use crate::structures::{GateLaw, Structure};

/// A ready-to-run scenario.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Scenario {
    /// The canal.
    pub canal: Canal,
    /// The steady state it starts from.
    pub steady: SteadySpec,
    /// Solver settings.
    pub options: SolverOptions,
    /// Index (into [`Canal::structures`]) of the structure an experiment moves by default;
    /// `None` when the default actuator is the upstream flow (a pump).
    pub actuator: Option<usize>,
    /// Pool whose level is the default measured output.
    pub sensor_pool: usize,
    /// Position of the level sensor, metres from the upstream end of the sensor pool
    /// (`None`: its downstream end). The nearest grid node is read.
    pub sensor_position_m: Option<f64>,
    /// One line on what it is.
    pub description: String,
}

/// Names of the built-in scenarios.
pub const BUILTIN: [&str; 4] = ["bocal", "lab", "asce1", "asce2"];

fn orifice_gate(width_m: f64, sill_elevation_m: f64) -> Structure {
    Structure::Gate {
        width_m,
        sill_elevation_m,
        law: GateLaw::Orifice {
            cd: 0.61,
            cc: 0.611,
        },
        height_m: None,
    }
}

/// The design of the Bocal-like pool: geometry, structures and operating levels.
///
/// [`BocalDesign::CALIBRATED`] is the built-in `bocal` scenario (see the crate docs,
/// "Calibration of the Bocal-like pool", for how it was chosen and how close it gets to
/// paper 000's eq. (18)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BocalDesign {
    /// Bed width, metres.
    pub bottom_width_m: f64,
    /// Side slope, horizontal per vertical.
    pub side_slope: f64,
    /// Bed slope.
    pub bed_slope: f64,
    /// Manning n.
    pub manning_n: f64,
    /// Depth held at the downstream end (the regulated level), metres.
    pub target_depth_m: f64,
    /// Width of the equivalent head gate (the ten gates side by side), metres.
    pub head_gate_width_m: f64,
    /// Height of the equivalent head gate (its largest opening), metres.
    pub head_gate_height_m: f64,
    /// Width of the submerged end (check) gate, metres.
    pub end_gate_width_m: f64,
    /// Head drop across the end gate at steady state, metres (the next pool's level is
    /// this much below the end of the Bocal): it sets the self-regulation.
    pub end_head_drop_m: f64,
    /// Level sensor position, metres from the head gates (`None`: the downstream end).
    pub sensor_position_m: Option<f64>,
}

impl BocalDesign {
    /// The design of the built-in `bocal` scenario.
    pub const CALIBRATED: BocalDesign = BocalDesign {
        bottom_width_m: 15.0,
        side_slope: 2.0,
        bed_slope: 5e-5,
        manning_n: 0.025,
        target_depth_m: 3.5,
        head_gate_width_m: 30.0,
        head_gate_height_m: 1.5,
        end_gate_width_m: 20.0,
        end_head_drop_m: 0.03,
        sensor_position_m: Some(2000.0),
    };

    /// The Ebro level (metres above the head sill, which is the bed at the head) at flow
    /// `flow_m3s`: paper 000 sec. 4 gives 3.30 m at low flow (12 m3/s), 3.50 m as the usual
    /// value (nominal) and 3.90 m at high flow (30 m3/s); linear between these points,
    /// extended linearly outside.
    pub fn reservoir_level_m(flow_m3s: f64) -> f64 {
        if flow_m3s <= 20.0 {
            3.5 + (flow_m3s - 20.0) * (0.2 / 8.0)
        } else {
            3.5 + (flow_m3s - 20.0) * (0.4 / 10.0)
        }
    }

    /// The pool's geometry.
    pub fn reach(&self) -> Reach {
        Reach {
            length_m: 8000.0,
            section: Section {
                bottom_width_m: self.bottom_width_m,
                side_slope: self.side_slope,
            },
            bed_slope: self.bed_slope,
            manning_n: self.manning_n,
        }
    }

    /// The scenario at flow `flow_m3s`.
    pub fn scenario(&self, flow_m3s: f64) -> Scenario {
        let reach = self.reach();
        let bed_end = -reach.bed_slope * reach.length_m;
        let target = self.target_depth_m;
        let tail = bed_end + target - self.end_head_drop_m;
        let mut head = orifice_gate(self.head_gate_width_m, 0.0);
        if let Structure::Gate { height_m, .. } = &mut head {
            *height_m = Some(self.head_gate_height_m);
        }
        Scenario {
            canal: Canal {
                name: "bocal".into(),
                pools: vec![Pool {
                    name: "bocal".into(),
                    reach,
                    upstream_bed_elevation_m: 0.0,
                    offtakes: vec![Offtake {
                        name: "offtake".into(),
                        position_m: 7900.0,
                        kind: OfftakeKind::Imposed,
                    }],
                }],
                upstream: Upstream::Reservoir { structure: head },
                links: vec![],
                downstream: Downstream::Structure {
                    structure: orifice_gate(self.end_gate_width_m, bed_end),
                },
            },
            steady: SteadySpec {
                inflow_m3s: flow_m3s,
                offtakes: vec![0.0],
                target_depths_m: vec![target],
                reservoir_level_m: Some(Self::reservoir_level_m(flow_m3s)),
                tail_level_m: Some(tail),
            },
            options: SolverOptions {
                dx_m: 100.0,
                ..Default::default()
            },
            actuator: Some(0),
            sensor_pool: 0,
            sensor_position_m: self.sensor_position_m,
            description: format!(
                "Bocal-like pool (paper 000): 8 km, {} m bed width, Ebro at {:.2} m, {flow_m3s} m3/s",
                self.bottom_width_m,
                Self::reservoir_level_m(flow_m3s)
            ),
        }
    }
}

/// The Bocal-like pool at flow `flow_m3s` (nominal 20 m3/s): [`BocalDesign::CALIBRATED`].
pub fn bocal(flow_m3s: f64) -> Scenario {
    BocalDesign::CALIBRATED.scenario(flow_m3s)
}

/// The UCLM laboratory canal at pump flow `flow_m3h` (m3/h, 0-9).
pub fn lab(flow_m3h: f64) -> Scenario {
    let section = Section {
        bottom_width_m: 0.08,
        side_slope: 0.0,
    };
    let s = 1e-3;
    let n = 0.010;
    let r1 = Reach {
        length_m: 0.5,
        section,
        bed_slope: s,
        manning_n: n,
    };
    let r2 = Reach {
        length_m: 4.5,
        ..r1
    };
    let bed2 = -s * 0.5;
    Scenario {
        canal: Canal {
            name: "lab".into(),
            pools: vec![
                Pool {
                    name: "reservoir pool".into(),
                    reach: r1,
                    upstream_bed_elevation_m: 0.0,
                    offtakes: vec![],
                },
                Pool {
                    name: "main pool".into(),
                    reach: r2,
                    upstream_bed_elevation_m: bed2,
                    offtakes: vec![],
                },
            ],
            upstream: Upstream::Flow,
            links: vec![orifice_gate(0.08, bed2)],
            downstream: Downstream::Structure {
                structure: Structure::Weir {
                    width_m: 0.08,
                    mu: 0.4,
                },
            },
        },
        steady: SteadySpec {
            inflow_m3s: flow_m3h / 3600.0,
            offtakes: vec![],
            target_depths_m: vec![0.30, 0.20],
            reservoir_level_m: None,
            tail_level_m: None,
        },
        options: SolverOptions {
            dx_m: 0.1,
            ..Default::default()
        },
        actuator: None,
        sensor_pool: 1,
        sensor_position_m: None,
        description: format!("UCLM laboratory canal (paper 001), pump {flow_m3h} m3/h"),
    }
}

/// An ASCE test canal at its initial flows.
pub fn asce(c: &crate::asce::AsceCanal) -> Scenario {
    let mut pools = Vec::new();
    let mut links = Vec::new();
    let mut bed = 0.0;
    let mut targets = Vec::new();
    for k in 1..=8 {
        let (reach, target) = c.reach(k).expect("eight pools");
        let p = c.pools[k - 1];
        pools.push(Pool {
            name: format!("pool {k}"),
            reach,
            upstream_bed_elevation_m: bed,
            offtakes: vec![Offtake {
                name: format!("offtake {k}"),
                position_m: reach.length_m,
                kind: OfftakeKind::Imposed,
            }],
        });
        bed -= reach.bed_slope * reach.length_m;
        targets.push(target);
        if let Some((w, _h)) = p.gate_m {
            links.push(orifice_gate(w, bed));
            bed -= if c.name == "corning" { 0.3 } else { 0.0 };
        }
    }
    Scenario {
        canal: Canal {
            name: format!("asce {}", c.name),
            pools,
            upstream: Upstream::Flow,
            links,
            downstream: Downstream::Flow,
        },
        steady: SteadySpec {
            inflow_m3s: c.head_flow_m3s,
            offtakes: c.offtake_m3s.to_vec(),
            target_depths_m: targets,
            reservoir_level_m: None,
            tail_level_m: None,
        },
        options: SolverOptions {
            dx_m: if c.name == "wm" { 50.0 } else { 100.0 },
            ..Default::default()
        },
        actuator: Some(0),
        sensor_pool: 1,
        sensor_position_m: None,
        description: format!("ASCE test canal {} (Clemmens et al. 1998)", c.name),
    }
}

/// A built-in scenario by name (see [`BUILTIN`]), at its nominal flow.
pub fn builtin(name: &str) -> Option<Scenario> {
    match name {
        "bocal" => Some(bocal(20.0)),
        "lab" => Some(lab(5.0)),
        "asce1" => Some(asce(&crate::asce::WM)),
        "asce2" => Some(asce(&crate::asce::CORNING)),
        _ => None,
    }
}

// ---- TOML -------------------------------------------------------------------------------

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileScenario {
    name: Option<String>,
    solver: Option<FileSolver>,
    upstream: FileUpstream,
    pool: Vec<FilePool>,
    downstream: FileDownstream,
    steady: FileSteady,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSolver {
    dx_m: Option<f64>,
    theta: Option<f64>,
}

#[derive(serde::Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct FileGate {
    width_m: f64,
    sill_elevation_m: f64,
    cd: Option<f64>,
    cc: Option<f64>,
    mu0: Option<f64>,
    height_m: Option<f64>,
}

#[derive(serde::Deserialize, Clone, Copy)]
#[serde(deny_unknown_fields)]
struct FileWeir {
    width_m: f64,
    mu: Option<f64>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileUpstream {
    #[serde(rename = "type")]
    kind: String,
    level_m: Option<f64>,
    gate: Option<FileGate>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileOfftake {
    name: Option<String>,
    position_m: f64,
    flow_m3s: Option<f64>,
    cd: Option<f64>,
    area_m2: Option<f64>,
    invert_elevation_m: Option<f64>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePool {
    name: Option<String>,
    length_m: f64,
    bottom_width_m: f64,
    side_slope: Option<f64>,
    bed_slope: f64,
    manning_n: f64,
    upstream_bed_elevation_m: Option<f64>,
    target_depth_m: f64,
    #[serde(default)]
    offtakes: Vec<FileOfftake>,
    gate: Option<FileGate>,
    weir: Option<FileWeir>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileDownstream {
    #[serde(rename = "type")]
    kind: String,
    gate: Option<FileGate>,
    weir: Option<FileWeir>,
    tail_level_m: Option<f64>,
    coefficient: Option<f64>,
    exponent: Option<f64>,
    datum_elevation_m: Option<f64>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSteady {
    inflow_m3s: f64,
}

impl FileGate {
    fn structure(self) -> Structure {
        let law = match self.mu0 {
            Some(mu0) => GateLaw::Cem88 { mu0 },
            None => GateLaw::Orifice {
                cd: self.cd.unwrap_or(0.61),
                cc: self.cc.unwrap_or(0.611),
            },
        };
        Structure::Gate {
            width_m: self.width_m,
            sill_elevation_m: self.sill_elevation_m,
            law,
            height_m: self.height_m,
        }
    }
}

impl FileWeir {
    fn structure(self) -> Structure {
        Structure::Weir {
            width_m: self.width_m,
            mu: self.mu.unwrap_or(0.4),
        }
    }
}

/// Reads a scenario from TOML text; `file` names it in errors.
///
/// Errors: [`CanalError::ScenarioFile`] for TOML syntax, a missing key, a wrong type or an
/// unknown key (the message names the key and lists the known ones, with line and column);
/// [`CanalError::Scenario`] for an inconsistent canal; the validation errors of the canal.
///
/// ```
/// let text = r#"
/// name = "flume"
/// [upstream]
/// type = "flow"
/// [[pool]]
/// length_m = 10.0
/// bottom_width_m = 0.3
/// bed_slope = 1e-3
/// manning_n = 0.012
/// target_depth_m = 0.2
/// [downstream]
/// type = "level"
/// [steady]
/// inflow_m3s = 0.01
/// "#;
/// let s = canalid_canal::scenario::from_toml(text, "flume.toml")?;
/// assert_eq!(s.canal.pools.len(), 1);
/// let bad = text.replace("manning_n", "maning_n");
/// let e = canalid_canal::scenario::from_toml(&bad, "flume.toml").unwrap_err();
/// assert!(e.to_string().contains("maning_n"));
/// # Ok::<(), canalid_canal::CanalError>(())
/// ```
pub fn from_toml(text: &str, file: &str) -> Result<Scenario, CanalError> {
    let f: FileScenario = toml::from_str(text).map_err(|e| CanalError::ScenarioFile {
        file: file.to_string(),
        message: e.to_string().trim_end().replace('\n', " "),
    })?;
    let name = f.name.clone().unwrap_or_else(|| file.to_string());
    let bad = |reason: String| CanalError::Scenario {
        scenario: name.clone(),
        reason,
    };
    let np = f.pool.len();
    if np == 0 {
        return Err(bad("give at least one [[pool]]".into()));
    }
    let upstream = match f.upstream.kind.as_str() {
        "flow" => Upstream::Flow,
        "level" => Upstream::Level,
        "reservoir" => Upstream::Reservoir {
            structure: f
                .upstream
                .gate
                .ok_or_else(|| bad("[upstream] type = \"reservoir\" needs gate = { ... }".into()))?
                .structure(),
        },
        other => {
            return Err(bad(format!(
                "[upstream] type = \"{other}\": use \"flow\", \"level\" or \"reservoir\""
            )))
        }
    };
    if matches!(upstream, Upstream::Reservoir { .. }) && f.upstream.level_m.is_none() {
        return Err(bad("[upstream] type = \"reservoir\" needs level_m".into()));
    }
    let mut pools = Vec::new();
    let mut links = Vec::new();
    let mut offtake_values = Vec::new();
    let mut targets = Vec::new();
    let mut bed = 0.0;
    for (k, p) in f.pool.iter().enumerate() {
        let name = p.name.clone().unwrap_or_else(|| format!("pool {}", k + 1));
        // A value out of range names the file and the pool, not only the parameter.
        let in_pool = |e: CanalError| match e {
            CanalError::InvalidParameter { .. } => CanalError::Scenario {
                scenario: format!("{} (file {file})", f.name.as_deref().unwrap_or(file)),
                reason: format!("[[pool]] `{name}`: {e}"),
            },
            other => other,
        };
        let reach = Section::trapezoid(p.bottom_width_m, p.side_slope.unwrap_or(0.0))
            .and_then(|s| Reach::new(p.length_m, s, p.bed_slope, p.manning_n))
            .map_err(in_pool)?;
        let up_bed = p.upstream_bed_elevation_m.unwrap_or(bed);
        let mut offtakes = Vec::new();
        for (j, o) in p.offtakes.iter().enumerate() {
            let oname = o
                .name
                .clone()
                .unwrap_or_else(|| format!("{name} offtake {}", j + 1));
            let kind = match (o.flow_m3s, o.cd, o.area_m2, o.invert_elevation_m) {
                (Some(q), None, None, None) => {
                    offtake_values.push(q);
                    OfftakeKind::Imposed
                }
                (None, Some(cd), Some(area_m2), Some(invert_elevation_m)) => {
                    offtake_values.push(1.0);
                    OfftakeKind::Orifice {
                        cd,
                        area_m2,
                        invert_elevation_m,
                    }
                }
                _ => {
                    return Err(bad(format!(
                        "offtake `{oname}`: give flow_m3s (imposed) or cd, area_m2 and invert_elevation_m (orifice)"
                    )))
                }
            };
            offtakes.push(Offtake {
                name: oname,
                position_m: o.position_m,
                kind,
            });
        }
        if k + 1 < np {
            let s = match (p.gate, p.weir) {
                (Some(g), None) => g.structure(),
                (None, Some(w)) => w.structure(),
                _ => {
                    return Err(bad(format!(
                        "pool `{name}` is followed by another pool: give exactly one of gate = {{...}} or weir = {{...}} for the structure between them"
                    )))
                }
            };
            links.push(s);
        } else if p.gate.is_some() || p.weir.is_some() {
            return Err(bad(format!(
                "pool `{name}` is the last: put its end structure in [downstream]"
            )));
        }
        bed = up_bed - reach.bed_slope * reach.length_m;
        targets.push(p.target_depth_m);
        pools.push(Pool {
            name,
            reach,
            upstream_bed_elevation_m: up_bed,
            offtakes,
        });
    }
    let d = &f.downstream;
    let downstream = match d.kind.as_str() {
        "level" => Downstream::Level,
        "flow" => Downstream::Flow,
        "rating" => Downstream::Rating {
            coefficient: d
                .coefficient
                .ok_or_else(|| bad("[downstream] rating needs coefficient".into()))?,
            exponent: d.exponent.unwrap_or(1.5),
            datum_elevation_m: d
                .datum_elevation_m
                .ok_or_else(|| bad("[downstream] rating needs datum_elevation_m".into()))?,
        },
        "gate" => Downstream::Structure {
            structure: d
                .gate
                .ok_or_else(|| bad("[downstream] type = \"gate\" needs gate = { ... }".into()))?
                .structure(),
        },
        "weir" => Downstream::Structure {
            structure: d
                .weir
                .ok_or_else(|| bad("[downstream] type = \"weir\" needs weir = { ... }".into()))?
                .structure(),
        },
        other => {
            return Err(bad(format!(
                "[downstream] type = \"{other}\": use \"level\", \"flow\", \"rating\", \"gate\" or \"weir\""
            )))
        }
    };
    let solver = f.solver.as_ref();
    let options = SolverOptions {
        dx_m: solver.and_then(|s| s.dx_m).unwrap_or(100.0),
        theta: solver.and_then(|s| s.theta).unwrap_or(0.6),
        ..Default::default()
    };
    options.validate()?;
    let canal = Canal {
        name: name.clone(),
        pools,
        upstream,
        links,
        downstream,
    };
    canal.validate()?;
    let actuator = canal.structures().iter().position(|(s, _)| s.is_gate());
    Ok(Scenario {
        sensor_pool: np - 1,
        sensor_position_m: None,
        actuator: if matches!(upstream, Upstream::Flow) {
            None
        } else {
            actuator
        },
        description: format!("scenario file {file}"),
        canal,
        steady: SteadySpec {
            inflow_m3s: f.steady.inflow_m3s,
            offtakes: offtake_values,
            target_depths_m: targets,
            reservoir_level_m: f.upstream.level_m,
            tail_level_m: d.tail_level_m,
        },
        options,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::Simulation;

    #[test]
    fn every_builtin_starts_and_runs_at_rest() {
        for name in BUILTIN {
            let s = builtin(name).unwrap();
            let mut sim = Simulation::from_steady(s.canal.clone(), s.options, &s.steady)
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            let c = sim.controls().clone();
            let z0 = sim.downstream_level_m(s.sensor_pool);
            let dt = if name == "lab" { 1.0 } else { 60.0 };
            for _ in 0..30 {
                sim.step(dt, &c).unwrap_or_else(|e| panic!("{name}: {e}"));
            }
            assert!(
                (sim.downstream_level_m(s.sensor_pool) - z0).abs() < 1e-8,
                "{name}"
            );
        }
    }

    #[test]
    fn toml_errors_name_the_key() {
        let text = r#"
name = "x"
[upstream]
type = "flow"
[[pool]]
length_m = 100.0
bottom_width_m = 1.0
bed_slope = 1e-3
manning_n = 0.014
target_depth_m = 0.5
offtakes = [ { position_m = 50.0, flow_m3s = 0.01, colour = 3 } ]
[downstream]
type = "level"
[steady]
inflow_m3s = 0.2
"#;
        let e = from_toml(text, "x.toml").unwrap_err().to_string();
        assert!(e.contains("colour") && e.contains("x.toml"), "{e}");
        let e = from_toml(
            &text
                .replace(", colour = 3", "")
                .replace("[steady]", "[stedy]"),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("stedy"), "{e}");
        let ok = from_toml(&text.replace(", colour = 3", ""), "x.toml").unwrap();
        assert_eq!(ok.steady.offtakes, vec![0.01]);
        let e = from_toml(
            &text
                .replace(", colour = 3", "")
                .replace("\"flow\"", "\"pump\""),
            "x.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("pump"), "{e}");
    }

    #[test]
    fn the_documented_example_parses_and_runs() {
        let doc = include_str!("scenario.rs");
        let start = doc.find("//! ```toml").unwrap();
        let end = start + doc[start..].find("//! ```\n//!\n").unwrap();
        let text: String = doc[start..end]
            .lines()
            .skip(1)
            .map(|l| {
                l.strip_prefix("//! ")
                    .or_else(|| l.strip_prefix("//!"))
                    .unwrap_or(l)
            })
            .collect::<Vec<_>>()
            .join("\n");
        let s = from_toml(&text, "doc.toml").unwrap();
        let mut sim = Simulation::from_steady(s.canal.clone(), s.options, &s.steady).unwrap();
        let c = sim.controls().clone();
        sim.step(60.0, &c).unwrap();
    }
}
