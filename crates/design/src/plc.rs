//! The sampled PI as PLC code: one description of the block (its parameters, inputs,
//! outputs and state, [`FIELDS`]), its reference step in Rust ([`PiBlock::step`]), and the
//! C99 ([`generate_c`]), IEC 61131-3 Structured Text ([`generate_st`]) and JSON
//! ([`generate_json`]) generated from that description.
//!
//! # The algorithm
//!
//! The PI in velocity (incremental) form (Åström & Hägglund, *Advanced PID Control*, 2006,
//! ch. 3, computer implementation and windup), every sample time `Ts`, with the error
//! `e_k = sp_k - pv_k`:
//!
//! ```text
//! I_k   = e_{k-1}                 (zoh / forward: Ki Ts/(z - 1))
//! I_k   = (e_k + e_{k-1})/2       (tustin)
//! raw_k = base_k + ff_k + (Kp (e_k - e_{k-1}) + Ki Ts I_k)
//! base_k = u_applied_k  when the read-back is tracked, else u_{k-1}
//! ```
//!
//! then the limits ([`limit_move`]), in this order: `raw` held in `[u_min, u_max]`; the move
//! from the previous output `u_{k-1}` held to `rate_max_per_s Ts`; a move smaller than
//! `min_move` not made (the minimum gate movement, a deadband). The output therefore always
//! lies in `[u_min, u_max]`.
//!
//! * **Anti-windup** is conditional integration by the velocity form: the increment is added
//!   to the *applied* (limited, or read back) previous output, so nothing integrates while
//!   the output is held at a limit.
//! * **Feedforward**: `ff` is an *increment* (a pulse): a scheduled flow change of `dQ` is
//!   given once, in the sample where it is to act, as canalid's canal loop does.
//! * **Manual mode** (`manual` true): the output is `u_manual` held in `[u_min, u_max]` (no
//!   rate limit or deadband: the operator moves the gate), and the block *tracks*:
//!   `u_{k-1} := u`, `e_{k-1} := e`. The first automatic sample then starts from the manual
//!   output with the last error, so the switch to automatic is bumpless (no proportional
//!   kick, no stored integral).
//! * **Reset** (`reset` true, and the C `init` function): `u_{k-1} := u_init` held in
//!   `[u_min, u_max]`, `e_{k-1} := 0`, the output `u_init`: the state canalid's simulations
//!   start from (at rest, with the error of the previous sample taken as zero).
//!
//! With `track_applied` false, `u_min = 0` and the default inputs this is exactly
//! [`crate::digital::digital_step`]'s controller; canalid's canal loop
//! (`canalid canal control`) computes its gate flow with [`velocity_increment`] added to the
//! flow the applied opening passes (the read-back), and limits the gate opening with
//! [`limit_move`].
//!
//! # What the block outputs
//!
//! The block computes the controller's own output quantity: for a PI tuned on a model from
//! gate to level (`tune`, a study), the gate value in the model's input units; for canalid's
//! canal controllers, a gate **flow** set point (m3/s). The canal loop then inverts the gate
//! law at the current levels to an opening and limits that opening (height, speed, minimum
//! movement); in a PLC this hydraulic step belongs to the gate's local flow or position
//! control. The generated C offers the same limiter (`canalid_pi_limit`) for that opening,
//! and the flow that the applied opening passes goes back into the block as `u_applied`
//! with `track_applied` true: that read-back is the canal loop's anti-windup.
//!
//! # Absent limits in the generated code
//!
//! An absent `u_min`/`u_max` is written as `-1.0e300`/`1.0e300`, an absent rate limit as
//! `0` (the code tests `rate_max_per_s > 0`), no minimum movement as `0`.

use serde::Serialize;

/// The value the generated code uses for an absent output limit (module docs).
pub const NO_LIMIT: f64 = 1.0e300;

/// Version of the JSON of [`generate_json`].
pub const SCHEMA_VERSION: u32 = 1;

/// What can be wrong with a block's parameters.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlcError {
    /// A parameter is out of range.
    #[error("{block}: parameter `{name}` = {value}: {reason}")]
    Parameter {
        /// Which block (e.g. `pool 2`).
        block: String,
        /// The parameter's name (as in [`FIELDS`]).
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        reason: String,
    },
    /// Nothing to export.
    #[error("no controller to export")]
    Empty,
}

/// The parameters of the block (the `param` fields of [`FIELDS`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PiParams {
    /// Proportional gain (output units per unit of error).
    pub kp: f64,
    /// Integral gain (output units per unit of error per second).
    pub ki: f64,
    /// Sample time (s): the block must be called every `ts_s`.
    pub ts_s: f64,
    /// Trapezoidal (Tustin) integral instead of the step-invariant (zoh) one.
    pub tustin: bool,
    /// Lowest output (`None`: none).
    pub u_min: Option<f64>,
    /// Highest output (`None`: none).
    pub u_max: Option<f64>,
    /// Largest output speed, output units per second (`None`: none).
    pub rate_max_per_s: Option<f64>,
    /// Minimum movement: a smaller move of the output is not made (0: none).
    pub min_move: f64,
}

impl PiParams {
    /// Checks the parameters of `block` (named in the error): finite gains `>= 0`, a sample
    /// time `> 0`, finite limits with `u_min < u_max`, a rate `> 0`, a movement `>= 0`.
    pub fn check(&self, block: &str) -> Result<(), PlcError> {
        let bad = |name: &'static str, value: f64, reason: &str| {
            Err(PlcError::Parameter {
                block: block.to_string(),
                name,
                value,
                reason: reason.to_string(),
            })
        };
        if !(self.kp.is_finite() && self.kp >= 0.0) {
            return bad("kp", self.kp, "a finite proportional gain >= 0");
        }
        if !(self.ki.is_finite() && self.ki >= 0.0) {
            return bad("ki", self.ki, "a finite integral gain >= 0");
        }
        if !(self.ts_s.is_finite() && self.ts_s > 0.0) {
            return bad("ts_s", self.ts_s, "a sample time > 0 s");
        }
        for (name, v) in [("u_min", self.u_min), ("u_max", self.u_max)] {
            if let Some(v) = v {
                if !(v.is_finite() && v.abs() < NO_LIMIT) {
                    return bad(name, v, "a finite output limit (below 1e300 in magnitude)");
                }
            }
        }
        if let (Some(lo), Some(hi)) = (self.u_min, self.u_max) {
            if lo >= hi {
                return bad("u_min", lo, &format!("below u_max = {hi}"));
            }
        }
        if let Some(r) = self.rate_max_per_s {
            if !(r.is_finite() && r > 0.0) {
                return bad("rate_max_per_s", r, "a rate > 0 per second");
            }
        }
        if !(self.min_move.is_finite() && self.min_move >= 0.0) {
            return bad("min_move", self.min_move, "a movement >= 0");
        }
        Ok(())
    }

    /// The limits of [`limit_move`] for the automatic mode.
    pub fn move_limits(&self) -> MoveLimits {
        MoveLimits {
            lo: self.u_min.unwrap_or(f64::NEG_INFINITY),
            hi: self.u_max.unwrap_or(f64::INFINITY),
            step_max: self.rate_max_per_s.map(|r| r * self.ts_s),
            min_move: self.min_move,
        }
    }
}

/// The inputs of one call of the block (the `input` fields of [`FIELDS`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PiInputs {
    /// Set point (e.g. the target level, m).
    pub sp: f64,
    /// Measurement (e.g. the level, m).
    pub pv: f64,
    /// Feedforward increment added to this sample's output (output units).
    pub ff: f64,
    /// Manual mode: the output is `u_manual`, the block tracks it.
    pub manual: bool,
    /// The manual output.
    pub u_manual: f64,
    /// Start the increment from `u_applied` (the read-back) instead of the last output.
    pub track_applied: bool,
    /// The output actually applied over the last sample (read back).
    pub u_applied: f64,
    /// Re-initialise: the output is `u_init`, the previous error 0.
    pub reset: bool,
    /// The output on reset.
    pub u_init: f64,
}

/// The outputs of one call (the `output` fields of [`FIELDS`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PiOutputs {
    /// The output (command) for the next sample.
    pub u: f64,
    /// The error `sp - pv`.
    pub err: f64,
    /// The output was held at `u_max`.
    pub limited_high: bool,
    /// The output was held at `u_min`.
    pub limited_low: bool,
    /// The move was held by the rate limit.
    pub rate_limited: bool,
    /// The move was smaller than `min_move` and not made.
    pub in_deadband: bool,
}

/// The state kept between calls (the `state` fields of [`FIELDS`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PiState {
    /// The last output.
    pub u_prev: f64,
    /// The last error.
    pub e_prev: f64,
}

/// The limits of one move ([`limit_move`]): the range, the largest step per sample, the
/// minimum movement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveLimits {
    /// Lowest value (`-inf`: none).
    pub lo: f64,
    /// Highest value (`inf`: none).
    pub hi: f64,
    /// Largest `|move|` per sample (`None`: none).
    pub step_max: Option<f64>,
    /// A smaller move is not made (0: none).
    pub min_move: f64,
}

/// Which limits held a move.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MoveFlags {
    /// Held at `hi`.
    pub high: bool,
    /// Held at `lo`.
    pub low: bool,
    /// Held by the step limit.
    pub rate: bool,
    /// Below the minimum movement: not made.
    pub deadband: bool,
}

/// The move from `prev` towards `target` under `limits`: `target` held in `[lo, hi]`, then
/// the move held to `step_max`, then not made when smaller than `min_move` (module docs).
pub fn limit_move(prev: f64, target: f64, limits: &MoveLimits) -> (f64, MoveFlags) {
    let mut f = MoveFlags::default();
    let mut u = target;
    if u > limits.hi {
        u = limits.hi;
        f.high = true;
    }
    if u < limits.lo {
        u = limits.lo;
        f.low = true;
    }
    if let Some(most) = limits.step_max {
        if (u - prev).abs() > most {
            u = prev + most * (u - prev).signum();
            f.rate = true;
        }
    }
    let d = u - prev;
    if d != 0.0 && d.abs() < limits.min_move {
        u = prev;
        f.deadband = true;
    }
    (u, f)
}

/// The increment of the velocity form, `Kp (e - e_prev) + Ki Ts I` with `I = e_prev` (zoh)
/// or `(e + e_prev)/2` (tustin).
pub fn velocity_increment(kp: f64, ki: f64, ts_s: f64, tustin: bool, e: f64, e_prev: f64) -> f64 {
    let i = if tustin { 0.5 * (e + e_prev) } else { e_prev };
    kp * (e - e_prev) + ki * ts_s * i
}

/// The block: its parameters and its state; [`PiBlock::step`] is the reference of the
/// generated code.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PiBlock {
    /// The parameters.
    pub params: PiParams,
    /// The state.
    pub state: PiState,
}

impl PiBlock {
    /// The block at rest with the output `u_init` (the C `canalid_pi_init`).
    pub fn new(params: PiParams, u_init: f64) -> PiBlock {
        let mut b = PiBlock {
            params,
            state: PiState::default(),
        };
        b.reset(u_init);
        b
    }

    fn range(&self, v: f64) -> (f64, MoveFlags) {
        let l = MoveLimits {
            step_max: None,
            min_move: 0.0,
            ..self.params.move_limits()
        };
        limit_move(v, v, &l)
    }

    /// Re-initialises the state: `u_prev = u_init` held in the range, `e_prev = 0`.
    pub fn reset(&mut self, u_init: f64) -> (f64, MoveFlags) {
        let (u, f) = self.range(u_init);
        self.state = PiState {
            u_prev: u,
            e_prev: 0.0,
        };
        (u, f)
    }

    /// One sample (module docs).
    pub fn step(&mut self, inp: &PiInputs) -> PiOutputs {
        let p = self.params;
        let err = inp.sp - inp.pv;
        let (u, f) = if inp.reset {
            self.reset(inp.u_init)
        } else if inp.manual {
            let (u, f) = self.range(inp.u_manual);
            self.state = PiState {
                u_prev: u,
                e_prev: err,
            };
            (u, f)
        } else {
            let base = if inp.track_applied {
                inp.u_applied
            } else {
                self.state.u_prev
            };
            let raw = base
                + inp.ff
                + velocity_increment(p.kp, p.ki, p.ts_s, p.tustin, err, self.state.e_prev);
            let (u, f) = limit_move(self.state.u_prev, raw, &p.move_limits());
            self.state = PiState {
                u_prev: u,
                e_prev: err,
            };
            (u, f)
        };
        PiOutputs {
            u,
            err,
            limited_high: f.high,
            limited_low: f.low,
            rate_limited: f.rate,
            in_deadband: f.deadband,
        }
    }
}

/// The role of a field of the block.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldKind {
    /// A parameter (set at initialisation).
    Param,
    /// An input of each call.
    Input,
    /// An output of each call.
    Output,
    /// State kept between calls.
    State,
}

/// The type of a field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldType {
    /// A real number (C `double`, ST `LREAL`).
    Real,
    /// A boolean (C `int`, 0 or 1; ST `BOOL`).
    Bool,
}

/// One field of the block: the C member `name` and the ST variable `NAME`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Field {
    /// Name (snake case; upper case in ST).
    pub name: &'static str,
    /// Role.
    pub kind: FieldKind,
    /// Type.
    #[serde(rename = "type")]
    pub ty: FieldType,
    /// What it is.
    pub doc: &'static str,
}

const fn field(name: &'static str, kind: FieldKind, ty: FieldType, doc: &'static str) -> Field {
    Field {
        name,
        kind,
        ty,
        doc,
    }
}

use FieldKind::{Input, Output, Param, State};
use FieldType::{Bool, Real};

/// Every field of the block, in the order of the generated structs and variable lists.
pub const FIELDS: &[Field] = &[
    field(
        "kp",
        Param,
        Real,
        "proportional gain (output units per unit of error)",
    ),
    field(
        "ki",
        Param,
        Real,
        "integral gain (output units per unit of error per second)",
    ),
    field(
        "ts_s",
        Param,
        Real,
        "sample time (s): call the block every ts_s",
    ),
    field(
        "tustin",
        Param,
        Bool,
        "1: trapezoidal integral (e + e_prev)/2; 0: zoh, e_prev",
    ),
    field("u_min", Param, Real, "lowest output (-1e300: none)"),
    field("u_max", Param, Real, "highest output (1e300: none)"),
    field(
        "rate_max_per_s",
        Param,
        Real,
        "largest output speed per second (0: none)",
    ),
    field(
        "min_move",
        Param,
        Real,
        "minimum movement: a smaller move is not made (0: none)",
    ),
    field("sp", Input, Real, "set point (e.g. target level)"),
    field("pv", Input, Real, "measurement (e.g. level)"),
    field(
        "ff",
        Input,
        Real,
        "feedforward increment added to this sample's output",
    ),
    field(
        "manual",
        Input,
        Bool,
        "manual mode: output u_manual, tracked (bumpless return)",
    ),
    field("u_manual", Input, Real, "the manual output"),
    field(
        "track_applied",
        Input,
        Bool,
        "1: start the increment from the read-back u_applied",
    ),
    field(
        "u_applied",
        Input,
        Real,
        "output actually applied over the last sample (read back)",
    ),
    field(
        "reset",
        Input,
        Bool,
        "re-initialise: output u_init, previous error 0",
    ),
    field("u_init", Input, Real, "the output on reset"),
    field(
        "u",
        Output,
        Real,
        "the output (command) for the next sample",
    ),
    field("err", Output, Real, "the error sp - pv"),
    field("limited_high", Output, Bool, "the output was held at u_max"),
    field("limited_low", Output, Bool, "the output was held at u_min"),
    field(
        "rate_limited",
        Output,
        Bool,
        "the move was held by the rate limit",
    ),
    field(
        "in_deadband",
        Output,
        Bool,
        "the move was below min_move and not made",
    ),
    field("u_prev", State, Real, "the last output"),
    field("e_prev", State, Real, "the last error"),
];

/// The fields of one kind, in order.
pub fn fields(kind: FieldKind) -> impl Iterator<Item = &'static Field> {
    FIELDS.iter().filter(move |f| f.kind == kind)
}

/// What a tuned controller was designed on, for the header comment and the JSON.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Design {
    /// How the gains were obtained.
    pub source: String,
    /// What the output `u` is (quantity and units).
    pub output: String,
    /// The design plant, when known.
    pub plant: Option<String>,
    /// The crossover designed for, rad/s.
    pub wc_rad_s: Option<f64>,
    /// Phase margin, degrees.
    pub phase_margin_deg: Option<f64>,
    /// Gain margin (ratio).
    pub gain_margin: Option<f64>,
    /// Delay margin, s.
    pub delay_margin_s: Option<f64>,
    /// Sensitivity peak.
    pub ms: Option<f64>,
    /// Anything else the engineer must know (e.g. the gate stage of a canal controller).
    pub notes: Vec<String>,
}

/// One exported controller: a name, its parameters and its design.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExportedPi {
    /// Name (`pool 1`, or `controller`).
    pub name: String,
    /// The parameters.
    pub params: PiParams,
    /// The design.
    pub design: Design,
}

/// Everything an export writes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Export {
    /// The version of canalid that wrote it.
    pub canalid_version: String,
    /// When (text, e.g. an ISO 8601 date and time in UTC).
    pub generated: String,
    /// The file the controllers were read from.
    pub source_file: String,
    /// What that file is (`study report`, `tune result`, `canal controllers`).
    pub source_kind: String,
    /// The controllers (one per pool).
    pub controllers: Vec<ExportedPi>,
}

impl Export {
    /// Checks every controller's parameters ([`PiParams::check`]).
    pub fn check(&self) -> Result<(), PlcError> {
        if self.controllers.is_empty() {
            return Err(PlcError::Empty);
        }
        self.controllers
            .iter()
            .try_for_each(|c| c.params.check(&c.name))
    }
}

/// The algorithm in words (the header comments and the JSON).
pub const ALGORITHM: &[&str] = &[
    "Digital PI in velocity form (Astrom & Hagglund, Advanced PID Control, 2006, ch. 3), called every ts_s:",
    "  err = sp - pv",
    "  reset:  u = u_init held in [u_min, u_max]; u_prev = u; e_prev = 0",
    "  manual: u = u_manual held in [u_min, u_max]; u_prev = u; e_prev = err (bumpless return)",
    "  auto:   base = track_applied ? u_applied : u_prev",
    "          I = tustin ? (err + e_prev)/2 : e_prev",
    "          u = base + ff + (kp (err - e_prev) + ki ts_s I)",
    "          u held in [u_min, u_max]; |u - u_prev| held to rate_max_per_s ts_s;",
    "          a move |u - u_prev| < min_move is not made; u_prev = u; e_prev = err",
    "Anti-windup: conditional integration through the velocity form (the increment is added to",
    "the applied, limited previous output). ff is an increment given once (a pulse).",
];

fn real(x: f64, exp: char) -> String {
    let s = format!("{x:?}");
    let (m, e) = match s.split_once('e') {
        Some((m, e)) => (m.to_string(), Some(e.to_string())),
        None => (s.clone(), None),
    };
    let m = if m.contains('.') { m } else { format!("{m}.0") };
    match e {
        Some(e) => format!("{m}{exp}{e}"),
        None => m,
    }
}

/// The parameter values of `p` as the generated code writes them (absent limits as
/// [`NO_LIMIT`], absent rate as 0), in the order of [`FIELDS`]: `(name, value, is_bool)`.
fn param_values(p: &PiParams) -> Vec<(&'static str, f64, bool)> {
    fields(Param)
        .map(|f| {
            let v = match f.name {
                "kp" => p.kp,
                "ki" => p.ki,
                "ts_s" => p.ts_s,
                "tustin" => f64::from(u8::from(p.tustin)),
                "u_min" => p.u_min.unwrap_or(-NO_LIMIT),
                "u_max" => p.u_max.unwrap_or(NO_LIMIT),
                "rate_max_per_s" => p.rate_max_per_s.unwrap_or(0.0),
                "min_move" => p.min_move,
                other => unreachable!("parameter {other} has no value"),
            };
            (f.name, v, f.ty == Bool)
        })
        .collect()
}

fn opt(v: Option<f64>) -> String {
    v.map(|v| format!("{v}")).unwrap_or_else(|| "-".into())
}

/// The header comment lines: the design of every controller.
fn header_lines(x: &Export) -> Vec<String> {
    let mut l = vec![
        format!(
            "Generated by canalid {} on {} from {} ({}).",
            x.canalid_version, x.generated, x.source_file, x.source_kind
        ),
        String::new(),
    ];
    l.extend(ALGORITHM.iter().map(|s| s.to_string()));
    for c in &x.controllers {
        let d = &c.design;
        l.push(String::new());
        l.push(format!("{}: {}", c.name, d.source));
        l.push(format!("  output u: {}", d.output));
        if let Some(p) = &d.plant {
            l.push(format!("  plant: {p}"));
        }
        l.push(format!(
            "  design: wc {} rad/s, phase margin {} deg, gain margin {}, delay margin {} s, Ms {}",
            opt(d.wc_rad_s),
            opt(d.phase_margin_deg),
            opt(d.gain_margin),
            opt(d.delay_margin_s),
            opt(d.ms)
        ));
        let p = &c.params;
        l.push(format!(
            "  kp {}, ki {}, ts_s {}, {}, u in [{}, {}], rate {}, min move {}",
            p.kp,
            p.ki,
            p.ts_s,
            if p.tustin { "tustin" } else { "zoh" },
            opt(p.u_min),
            opt(p.u_max),
            opt(p.rate_max_per_s),
            p.min_move
        ));
        l.extend(d.notes.iter().map(|n| format!("  note: {n}")));
    }
    l
}

fn c_comment(lines: &[String]) -> String {
    let mut s = String::from("/*\n");
    for l in lines {
        let l = l.replace("*/", "* /");
        if l.is_empty() {
            s.push_str(" *\n");
        } else {
            s.push_str(&format!(" * {l}\n"));
        }
    }
    s.push_str(" */\n");
    s
}

fn c_type(t: FieldType) -> &'static str {
    match t {
        Real => "double",
        Bool => "int",
    }
}

fn c_struct(kind: FieldKind, name: &str, doc: &str, extra_first: Option<&str>) -> String {
    let mut s = format!("/* {doc} */\ntypedef struct {{\n");
    if let Some(e) = extra_first {
        s.push_str(e);
    }
    for f in fields(kind) {
        s.push_str(&format!(
            "    {} {}; /* {} */\n",
            c_type(f.ty),
            f.name,
            f.doc
        ));
    }
    s.push_str(&format!("}} {name};\n\n"));
    s
}

/// The C99 code: `(canalid_pi.h, canalid_pi.c)`. One struct of parameters and state
/// (`canalid_pi_t`), inputs and outputs structs, `canalid_pi_init`, `canalid_pi_step` and
/// the limiter `canalid_pi_limit`; no allocation, no mutable global state; the parameters
/// of every controller in the constant array `canalid_pi_pools` (index 0 is the first).
/// Compiles with `cc -std=c99 -Wall -Wextra -Werror`; keep floating-point contraction off
/// (no `-ffast-math`) for results equal to canalid's.
pub fn generate_c(x: &Export) -> (String, String) {
    let n = x.controllers.len();
    let mut h = c_comment(&header_lines(x));
    h.push_str("#ifndef CANALID_PI_H\n#define CANALID_PI_H\n\n");
    h.push_str(&c_struct(
        Param,
        "canalid_pi_params_t",
        "Parameters of the block.",
        None,
    ));
    h.push_str(&c_struct(
        Input,
        "canalid_pi_inputs_t",
        "Inputs of one call (booleans: 0 or 1).",
        None,
    ));
    h.push_str(&c_struct(
        Output,
        "canalid_pi_outputs_t",
        "Outputs of one call.",
        None,
    ));
    h.push_str(&c_struct(
        State,
        "canalid_pi_t",
        "The block: its parameters and its state (one per controlled gate).",
        Some("    canalid_pi_params_t params; /* the parameters */\n"),
    ));
    h.push_str(&format!(
        "/* Number of controllers exported (canalid_pi_pools[0] is the first). */\n#define CANALID_PI_N_POOLS {n}\n\n"
    ));
    h.push_str("/* The parameters of every exported controller (constant data). */\nextern const canalid_pi_params_t canalid_pi_pools[CANALID_PI_N_POOLS];\n\n");
    h.push_str(
        "/* Sets the parameters and the state at rest with the output u_init (held in the range). */\n\
         void canalid_pi_init(canalid_pi_t *pi, const canalid_pi_params_t *params, double u_init);\n\n\
         /* One sample: call every params.ts_s seconds. */\n\
         void canalid_pi_step(canalid_pi_t *pi, const canalid_pi_inputs_t *in, canalid_pi_outputs_t *out);\n\n\
         /* The limiter of the block: target held in [lo, hi], the move from prev held to step_max\n\
         \x20* (<= 0: none), a move below min_move not made; sets out->u and the four flags. Also for\n\
         \x20* a gate opening computed from the block's flow (height, speed * ts_s, minimum movement). */\n\
         void canalid_pi_limit(double prev, double target, double lo, double hi, double step_max,\n\
         \x20                     double min_move, canalid_pi_outputs_t *out);\n\n\
         #endif /* CANALID_PI_H */\n",
    );

    let mut c = c_comment(&header_lines(x));
    c.push_str("#include \"canalid_pi.h\"\n\n");
    c.push_str("const canalid_pi_params_t canalid_pi_pools[CANALID_PI_N_POOLS] = {\n");
    for (k, e) in x.controllers.iter().enumerate() {
        c.push_str(&format!("    {{ /* {} */\n", e.name.replace("*/", "* /")));
        let vals = param_values(&e.params);
        for (j, (name, v, is_bool)) in vals.iter().enumerate() {
            let lit = if *is_bool {
                format!("{}", *v as i64)
            } else {
                real(*v, 'e')
            };
            let sep = if j + 1 < vals.len() { "," } else { "" };
            c.push_str(&format!("        {lit}{sep} /* {name} */\n"));
        }
        c.push_str(if k + 1 < n { "    },\n" } else { "    }\n" });
    }
    c.push_str("};\n\n");
    c.push_str(C_BODY);
    (h, c)
}

const C_BODY: &str = r#"void canalid_pi_limit(double prev, double target, double lo, double hi, double step_max,
                      double min_move, canalid_pi_outputs_t *out)
{
    double u = target;
    double d;
    out->limited_high = 0;
    out->limited_low = 0;
    out->rate_limited = 0;
    out->in_deadband = 0;
    if (u > hi) {
        u = hi;
        out->limited_high = 1;
    }
    if (u < lo) {
        u = lo;
        out->limited_low = 1;
    }
    d = u - prev;
    if (step_max > 0.0 && (d < 0.0 ? -d : d) > step_max) {
        u = d > 0.0 ? prev + step_max : prev - step_max;
        out->rate_limited = 1;
    }
    d = u - prev;
    if (d != 0.0 && (d < 0.0 ? -d : d) < min_move) {
        u = prev;
        out->in_deadband = 1;
    }
    out->u = u;
}

void canalid_pi_init(canalid_pi_t *pi, const canalid_pi_params_t *params, double u_init)
{
    canalid_pi_outputs_t out;
    pi->params = *params;
    canalid_pi_limit(u_init, u_init, params->u_min, params->u_max, 0.0, 0.0, &out);
    pi->u_prev = out.u;
    pi->e_prev = 0.0;
}

void canalid_pi_step(canalid_pi_t *pi, const canalid_pi_inputs_t *in, canalid_pi_outputs_t *out)
{
    const canalid_pi_params_t *p = &pi->params;
    double err = in->sp - in->pv;
    if (in->reset) {
        canalid_pi_limit(in->u_init, in->u_init, p->u_min, p->u_max, 0.0, 0.0, out);
        pi->u_prev = out->u;
        pi->e_prev = 0.0;
    } else if (in->manual) {
        canalid_pi_limit(in->u_manual, in->u_manual, p->u_min, p->u_max, 0.0, 0.0, out);
        pi->u_prev = out->u;
        pi->e_prev = err;
    } else {
        double base = in->track_applied ? in->u_applied : pi->u_prev;
        double integral = p->tustin ? 0.5 * (err + pi->e_prev) : pi->e_prev;
        double raw = base + in->ff + (p->kp * (err - pi->e_prev) + p->ki * p->ts_s * integral);
        double step_max = p->rate_max_per_s > 0.0 ? p->rate_max_per_s * p->ts_s : 0.0;
        canalid_pi_limit(pi->u_prev, raw, p->u_min, p->u_max, step_max, p->min_move, out);
        pi->u_prev = out->u;
        pi->e_prev = err;
    }
    out->err = err;
}
"#;

fn st_comment(lines: &[String]) -> String {
    let mut s = String::new();
    for l in lines {
        let l = l.replace("(*", "( *").replace("*)", "* )");
        s.push_str(&format!("(* {l} *)\n"));
    }
    s
}

fn st_type(t: FieldType) -> &'static str {
    match t {
        Real => "LREAL",
        Bool => "BOOL",
    }
}

fn st_vars(kind: FieldKind) -> String {
    fields(kind)
        .map(|f| {
            format!(
                "    {} : {}; (* {} *)\n",
                f.name.to_ascii_uppercase(),
                st_type(f.ty),
                f.doc
            )
        })
        .collect()
}

/// The IEC 61131-3 Structured Text: one `FUNCTION_BLOCK CANALID_PI` (parameters and inputs
/// in `VAR_INPUT`, outputs in `VAR_OUTPUT`, the state in `VAR`, scratch values in
/// `VAR_TEMP`), and the parameters of every controller as constants
/// `CANALID_<NAME>_<PARAM>` in a `VAR_GLOBAL CONSTANT` list, to be wired to the block's
/// inputs. Call the block every `TS_S` seconds; on the first call give `RESET := TRUE`.
pub fn generate_st(x: &Export) -> String {
    let mut s = st_comment(&header_lines(x));
    s.push('\n');
    s.push_str("VAR_GLOBAL CONSTANT\n");
    for e in &x.controllers {
        let tag: String = e
            .name
            .to_ascii_uppercase()
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .filter(|c| *c != '_')
            .collect();
        s.push_str(&format!("    (* {} *)\n", e.name.replace("*)", "* )")));
        for (name, v, is_bool) in param_values(&e.params) {
            let (ty, lit) = if is_bool {
                ("BOOL", if v != 0.0 { "TRUE" } else { "FALSE" }.to_string())
            } else {
                ("LREAL", real(v, 'E'))
            };
            s.push_str(&format!(
                "    CANALID_{tag}_{} : {ty} := {lit};\n",
                name.to_ascii_uppercase()
            ));
        }
    }
    s.push_str("END_VAR\n\n");
    s.push_str("FUNCTION_BLOCK CANALID_PI\n");
    s.push_str("VAR_INPUT\n    (* parameters *)\n");
    s.push_str(&st_vars(Param));
    s.push_str("    (* inputs of each call *)\n");
    s.push_str(&st_vars(Input));
    s.push_str("END_VAR\nVAR_OUTPUT\n");
    s.push_str(&st_vars(Output));
    s.push_str("END_VAR\nVAR\n");
    s.push_str(&st_vars(State));
    s.push_str("END_VAR\n");
    s.push_str(ST_BODY);
    s
}

const ST_BODY: &str = r#"VAR_TEMP
    TARGET : LREAL; (* the output before the limits *)
    PREV : LREAL; (* the reference of the move *)
    STEP_MAX : LREAL; (* the largest move of this sample (0: none) *)
    MIN_MV : LREAL; (* the minimum movement of this sample *)
    BASE : LREAL; (* the output the increment is added to *)
    INTEGRAL : LREAL; (* the integral term's error *)
    D : LREAL; (* the move *)
END_VAR

ERR := SP - PV;
IF RESET THEN
    TARGET := U_INIT;
    PREV := U_INIT;
    STEP_MAX := 0.0;
    MIN_MV := 0.0;
ELSIF MANUAL THEN
    TARGET := U_MANUAL;
    PREV := U_MANUAL;
    STEP_MAX := 0.0;
    MIN_MV := 0.0;
ELSE
    IF TRACK_APPLIED THEN
        BASE := U_APPLIED;
    ELSE
        BASE := U_PREV;
    END_IF;
    IF TUSTIN THEN
        INTEGRAL := 0.5 * (ERR + E_PREV);
    ELSE
        INTEGRAL := E_PREV;
    END_IF;
    TARGET := BASE + FF + (KP * (ERR - E_PREV) + KI * TS_S * INTEGRAL);
    PREV := U_PREV;
    IF RATE_MAX_PER_S > 0.0 THEN
        STEP_MAX := RATE_MAX_PER_S * TS_S;
    ELSE
        STEP_MAX := 0.0;
    END_IF;
    MIN_MV := MIN_MOVE;
END_IF;

(* the limits: range, rate, minimum movement *)
LIMITED_HIGH := FALSE;
LIMITED_LOW := FALSE;
RATE_LIMITED := FALSE;
IN_DEADBAND := FALSE;
U := TARGET;
IF U > U_MAX THEN
    U := U_MAX;
    LIMITED_HIGH := TRUE;
END_IF;
IF U < U_MIN THEN
    U := U_MIN;
    LIMITED_LOW := TRUE;
END_IF;
D := U - PREV;
IF STEP_MAX > 0.0 AND ABS(D) > STEP_MAX THEN
    IF D > 0.0 THEN
        U := PREV + STEP_MAX;
    ELSE
        U := PREV - STEP_MAX;
    END_IF;
    RATE_LIMITED := TRUE;
END_IF;
D := U - PREV;
IF D <> 0.0 AND ABS(D) < MIN_MV THEN
    U := PREV;
    IN_DEADBAND := TRUE;
END_IF;

U_PREV := U;
IF RESET THEN
    E_PREV := 0.0;
ELSE
    E_PREV := ERR;
END_IF;
END_FUNCTION_BLOCK
"#;

#[derive(Serialize)]
struct JsonExport<'a> {
    schema_version: u32,
    #[serde(flatten)]
    export: &'a Export,
    algorithm: &'static [&'static str],
    fields: &'static [Field],
    absent_limits: &'static str,
}

/// The JSON: `schema_version` ([`SCHEMA_VERSION`]), the export (every controller's
/// parameters and design), the algorithm in words and the fields of the block; pretty,
/// with a final newline.
pub fn generate_json(x: &Export) -> String {
    let j = JsonExport {
        schema_version: SCHEMA_VERSION,
        export: x,
        algorithm: ALGORITHM,
        fields: FIELDS,
        absent_limits: "null in `params`; the generated C and ST write -1e300/1e300 for u_min/u_max and 0 for rate_max_per_s",
    };
    let t = serde_json::to_string_pretty(&j).expect("the export is plain data");
    format!("{t}\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> PiParams {
        PiParams {
            kp: 2.0,
            ki: 0.01,
            ts_s: 60.0,
            tustin: false,
            u_min: Some(0.0),
            u_max: Some(3.0),
            rate_max_per_s: Some(0.001),
            min_move: 0.005,
        }
    }

    #[test]
    fn manual_to_auto_is_bumpless() {
        let p = PiParams {
            rate_max_per_s: None,
            ..params()
        };
        let mut b = PiBlock::new(p, 1.0);
        let m = PiInputs {
            sp: 1.0,
            pv: 0.8,
            manual: true,
            u_manual: 1.5,
            ..Default::default()
        };
        assert_eq!(b.step(&m).u, 1.5);
        // The first automatic sample with the same error: only the integral moves the output.
        let a = PiInputs { manual: false, ..m };
        let o = b.step(&a);
        assert!((o.u - (1.5 + 0.01 * 60.0 * 0.2)).abs() < 1e-12, "{o:?}");
    }

    #[test]
    fn the_limits_hold_in_order() {
        let l = params().move_limits();
        let (u, f) = limit_move(1.0, 10.0, &l);
        assert!(f.high && f.rate && !f.deadband);
        assert!((u - 1.06).abs() < 1e-15);
        let (u, f) = limit_move(1.0, 1.004, &l);
        assert_eq!(u, 1.0);
        assert!(f.deadband);
        let (u, f) = limit_move(0.01, -5.0, &l);
        assert!(f.low && !f.rate && u == 0.0);
    }

    #[test]
    fn bad_parameters_are_named() {
        let mut p = params();
        p.ki = f64::NAN;
        let e = p.check("pool 3").unwrap_err().to_string();
        assert!(e.contains("pool 3") && e.contains("`ki`"), "{e}");
        p.ki = 0.1;
        p.u_min = Some(4.0);
        assert!(p.check("x").is_err());
    }

    #[test]
    fn st_reals_have_a_point() {
        assert_eq!(real(1.0, 'E'), "1.0");
        assert_eq!(real(1e300, 'E'), "1.0E300");
        assert_eq!(real(-2.5e-7, 'E'), "-2.5E-7");
    }
}
