//! The Saint-Venant solver: the Preissmann four-point implicit scheme with Newton iterations
//! and a banded solve, and the steady state it starts from.
//!
//! **Equations** (reference sec. 1, conservative form, `z = z_bed + h`):
//!
//! ```text
//! dA/dt + dQ/dx = q_l
//! dQ/dt + d(Q^2/A)/dx + g A dz/dx + g A S_f = q_l V
//! ```
//!
//! `q_l <= 0` is the withdrawal of the offtakes of a cell spread over it; the water leaves
//! with the velocity of the main flow, hence the `q_l V` momentum term.
//!
//! **Scheme** (Cunge, Holly and Verwey 1980; reference sec. 3). On the cell
//! `[x_j, x_j+1] x [t^n, t^n+1]` with space weight `psi = 1/2` and time weight `theta`:
//!
//! ```text
//! f~      = psi [theta f_j+1 + (1-theta) f_j+1^n] + (1-psi) [theta f_j + (1-theta) f_j^n]
//! df/dt  ~= [psi (f_j+1 - f_j+1^n) + (1-psi) (f_j - f_j^n)] / dt
//! df/dx  ~= [theta (f_j+1 - f_j) + (1-theta) (f_j+1^n - f_j^n)] / dx
//! ```
//!
//! with `A~ dz/dx` and `A~ S_f~` formed from the weighted values. Each cell gives two
//! equations in `(Q_j, h_j, Q_j+1, h_j+1)`; a structure between two pools gives
//! `Q_last = Q_first` and `Q_first = f(z_last, z_first, W)` (reference sec. 3, "gate as an
//! internal boundary"), evaluated at the new time. With the unknowns ordered
//! `[Q_0, h_0, Q_1, h_1, ...]` and the upstream condition first, the Jacobian is banded
//! with two sub- and two super-diagonals, solved by [`crate::band`]. Newton's method
//! iterates on the full nonlinear equations (analytic Jacobian for the cells, central
//! differences for the structure laws, which switch branch) until the largest update is
//! below [`SolverOptions::tolerance`].
//!
//! **Mass.** Summed over the cells, the discrete continuity equations telescope: with
//! `psi = 1/2` the stored volume is the trapezoidal sum `V = sum dx (A_j + A_j+1)/2` and
//! `V^n+1 - V^n = dt [theta (Q_in - Q_out - Q_off)^n+1 + (1-theta) (...)^n]`. The
//! simulation accumulates the right-hand side ([`Simulation::balance`]) so that the balance
//! can be checked; it holds to the Newton tolerance.
//!
//! **Steady state.** The initial condition is the steady solution *of the scheme* (the
//! cell equations without time terms), integrated upstream cell by cell from the target
//! depths: the scheme then starts exactly at rest, and it is the `O(dx^2)` approximation of
//! the gradually-varied-flow profile of [`crate::steady`] (tested).

use crate::band::Band;
use crate::error::{positive, CanalError};
use crate::model::{Canal, Controls, Downstream, OfftakeKind, Place, Upstream};
use crate::section::{Reach, G};
use crate::structures::{Regime, Structure};

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolverOptions {
    /// Target cell length, metres (each pool gets equal cells of at most this).
    pub dx_m: f64,
    /// Time weight theta, in [0.5, 1] (0.6-0.7 customary).
    pub theta: f64,
    /// Newton stops when the largest update is below this (metres of depth; flows are
    /// scaled by the largest flow).
    pub tolerance: f64,
    /// Newton iteration limit per step.
    pub max_iterations: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            dx_m: 100.0,
            theta: 0.6,
            tolerance: 1e-10,
            max_iterations: 30,
        }
    }
}

impl SolverOptions {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), CanalError> {
        positive("dx_m", self.dx_m)?;
        if !(self.theta >= 0.5 && self.theta <= 1.0) {
            return Err(CanalError::InvalidParameter {
                name: "theta".into(),
                value: self.theta,
                reason: "the Preissmann time weight must be in [0.5, 1] (0.6 is customary)".into(),
            });
        }
        positive("tolerance", self.tolerance)?;
        if self.max_iterations == 0 {
            return Err(CanalError::InvalidParameter {
                name: "max_iterations".into(),
                value: 0.0,
                reason: "at least one Newton iteration".into(),
            });
        }
        Ok(())
    }
}

const PSI: f64 = 0.5;

/// The most times a Newton update is halved by the line search of [`Simulation::step`].
pub const LINE_SEARCH_HALVINGS: usize = 8;

/// The most times a failing step is split in two by [`Simulation::step`] (down to
/// `dt / 64`).
pub const STEP_HALVINGS: u32 = 6;

/// What a stretch between consecutive nodes is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Segment {
    /// A cell of pool `pool` of length `dx`.
    Cell { pool: usize, dx: f64 },
    /// Structure `index` (into [`Canal::structures`]) between two pools.
    Link { index: usize },
}

/// The computational grid of a canal.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Pool of each node.
    pub node_pool: Vec<usize>,
    /// Distance of each node from the upstream end of its pool, metres.
    pub node_x_m: Vec<f64>,
    /// Bed elevation of each node, metres.
    pub bed_m: Vec<f64>,
    /// First node of each pool.
    pub pool_first: Vec<usize>,
    /// Last node of each pool.
    pub pool_last: Vec<usize>,
    segments: Vec<Segment>,
    /// Offtakes (indices into [`Canal::offtakes`]) withdrawing in each segment.
    segment_offtakes: Vec<Vec<usize>>,
}

impl Grid {
    /// [`Grid::new`], refused when the canal would need more than
    /// [`crate::steady::MAX_CELLS`] cells in all (memory stays bounded whatever `dx_m`).
    pub fn checked(canal: &Canal, dx_m: f64) -> Result<Grid, CanalError> {
        let mut total = 0usize;
        for pool in &canal.pools {
            total += crate::steady::checked_cells(pool.reach.length_m, dx_m)?;
        }
        crate::steady::checked_cells(total as f64 * dx_m, dx_m)?;
        Ok(Grid::new(canal, dx_m))
    }

    /// The grid of `canal` with cells of at most `dx_m`.
    pub fn new(canal: &Canal, dx_m: f64) -> Grid {
        let mut g = Grid {
            node_pool: vec![],
            node_x_m: vec![],
            bed_m: vec![],
            pool_first: vec![],
            pool_last: vec![],
            segments: vec![],
            segment_offtakes: vec![],
        };
        let head = usize::from(matches!(canal.upstream, Upstream::Reservoir { .. }));
        let offtakes = canal.offtakes();
        for (p, pool) in canal.pools.iter().enumerate() {
            if p > 0 {
                g.segments.push(Segment::Link {
                    index: head + p - 1,
                });
                g.segment_offtakes.push(vec![]);
            }
            let n = crate::steady::cells_for(pool.reach.length_m, dx_m);
            let dx = pool.reach.length_m / n as f64;
            let first = g.node_pool.len();
            g.pool_first.push(first);
            for j in 0..=n {
                let x = j as f64 * dx;
                g.node_pool.push(p);
                g.node_x_m.push(x);
                g.bed_m.push(pool.bed_elevation_m(x));
                if j < n {
                    g.segments.push(Segment::Cell { pool: p, dx });
                    g.segment_offtakes.push(vec![]);
                }
            }
            g.pool_last.push(g.node_pool.len() - 1);
            for (k, (op, o)) in offtakes.iter().enumerate() {
                if *op == p {
                    let cell = ((o.position_m / dx).floor() as usize).min(n - 1);
                    g.segment_offtakes[first + cell].push(k);
                }
            }
        }
        g
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.node_pool.len()
    }

    /// Whether the grid is empty (never, for a validated canal).
    pub fn is_empty(&self) -> bool {
        self.node_pool.is_empty()
    }
}

/// The state: flow and depth at every node.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct State {
    /// Flow, m3/s.
    pub flow_m3s: Vec<f64>,
    /// Depth, metres.
    pub depth_m: Vec<f64>,
}

/// What to hold in a steady state: the flows and the target depth at the downstream end of
/// every pool. The structures' control values follow.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SteadySpec {
    /// Flow entering the first pool, m3/s.
    pub inflow_m3s: f64,
    /// Offtake control values (imposed flows, or orifice open fractions).
    pub offtakes: Vec<f64>,
    /// Depth at the downstream end of each pool, metres (for a rating-curve boundary, the
    /// last is computed from the rating and this entry is ignored).
    pub target_depths_m: Vec<f64>,
    /// Reservoir level, metres (needed for [`Upstream::Reservoir`]).
    pub reservoir_level_m: Option<f64>,
    /// Tailwater level below an end structure, metres (default: below its sill, free flow).
    pub tail_level_m: Option<f64>,
}

/// Lateral withdrawal of the offtakes of one segment at one state: (flow, d flow / d h of
/// the downstream node of the cell).
fn withdrawal(
    kinds: &[OfftakeKind],
    offtakes: &[usize],
    controls: &Controls,
    z_m: f64,
) -> (f64, f64) {
    let mut q = 0.0;
    let mut dq = 0.0;
    for &k in offtakes {
        let c = controls.offtakes[k];
        match kinds[k] {
            OfftakeKind::Imposed => q += c,
            OfftakeKind::Orifice {
                cd,
                area_m2,
                invert_elevation_m,
            } => {
                let head = z_m - invert_elevation_m;
                if head > 0.0 {
                    // sqrt(2 g head), regularised below 1 mm of head (finite derivative).
                    let r = (2.0 * G).sqrt();
                    let s = r * crate::structures::regular_sqrt(head);
                    let ds = r * crate::structures::regular_sqrt_slope(head);
                    q += c * cd * area_m2 * s;
                    dq += c * cd * area_m2 * ds;
                }
            }
        }
    }
    (q, dq)
}

/// Node quantities used by the cell equations.
#[derive(Debug, Clone, Copy, Default)]
struct NodeVals {
    q: f64,
    a: f64,
    t: f64,
    m: f64,
    dm_dq: f64,
    dm_dh: f64,
    sf: f64,
    dsf_dq: f64,
    dsf_dh: f64,
    z: f64,
}

fn node_vals(reach: &Reach, q: f64, h: f64, bed: f64) -> NodeVals {
    let s = &reach.section;
    let a = s.area_m2(h);
    let t = s.top_width_m(h);
    let p = s.wetted_perimeter_m(h);
    let r = a / p;
    let n2 = reach.manning_n * reach.manning_n;
    let k = n2 / (a * a * r.powf(4.0 / 3.0));
    let sf = k * q * q.abs();
    NodeVals {
        q,
        a,
        t,
        m: q * q / a,
        dm_dq: 2.0 * q / a,
        dm_dh: -q * q * t / (a * a),
        sf,
        dsf_dq: 2.0 * k * q.abs(),
        // S_f ~ A^-2 R^-4/3: dlnS/dh = -2T/A - 4/3 (T/A - P'/P).
        dsf_dh: sf * (-(10.0 / 3.0) * t / a + (4.0 / 3.0) * s.perimeter_slope() / p),
        z: bed + h,
    }
}

/// Residuals (continuity, momentum) of one cell and their derivatives with respect to
/// `(Q_j, h_j, Q_j+1, h_j+1)` at the new time.
#[allow(clippy::too_many_arguments)]
fn cell_equations(
    n1: &NodeVals,
    n2: &NodeVals,
    o1: &NodeVals,
    o2: &NodeVals,
    off_new: f64,
    doff_dh2: f64,
    off_old: f64,
    dx: f64,
    dt: f64,
    theta: f64,
) -> ([f64; 2], [[f64; 4]; 2]) {
    let (th, ps) = (theta, PSI);
    let ql = -(th * off_new + (1.0 - th) * off_old) / dx;
    let dql_dh2 = -th * doff_dh2 / dx;
    let rc = (ps * (n2.a - o2.a) + (1.0 - ps) * (n1.a - o1.a)) / dt
        + (th * (n2.q - n1.q) + (1.0 - th) * (o2.q - o1.q)) / dx
        - ql;
    let jc = [
        -th / dx,
        (1.0 - ps) * n1.t / dt,
        th / dx,
        ps * n2.t / dt - dql_dh2,
    ];
    let w = |new2: f64, old2: f64, new1: f64, old1: f64| {
        ps * (th * new2 + (1.0 - th) * old2) + (1.0 - ps) * (th * new1 + (1.0 - th) * old1)
    };
    let abar = w(n2.a, o2.a, n1.a, o1.a);
    let sbar = w(n2.sf, o2.sf, n1.sf, o1.sf);
    let qbar = w(n2.q, o2.q, n1.q, o1.q);
    let dz = (th * (n2.z - n1.z) + (1.0 - th) * (o2.z - o1.z)) / dx;
    let lat = ql * qbar / abar;
    let rm = (ps * (n2.q - o2.q) + (1.0 - ps) * (n1.q - o1.q)) / dt
        + (th * (n2.m - n1.m) + (1.0 - th) * (o2.m - o1.m)) / dx
        + G * abar * (dz + sbar)
        - lat;
    let (w1, w2) = ((1.0 - ps) * th, ps * th);
    let jm = [
        (1.0 - ps) / dt - th * n1.dm_dq / dx + G * abar * w1 * n1.dsf_dq - ql * w1 / abar,
        -th * n1.dm_dh / dx
            + G * w1 * n1.t * (dz + sbar)
            + G * abar * (-th / dx + w1 * n1.dsf_dh)
            + lat * w1 * n1.t / abar,
        ps / dt + th * n2.dm_dq / dx + G * abar * w2 * n2.dsf_dq - ql * w2 / abar,
        th * n2.dm_dh / dx
            + G * w2 * n2.t * (dz + sbar)
            + G * abar * (th / dx + w2 * n2.dsf_dh)
            + lat * w2 * n2.t / abar
            - dql_dh2 * qbar / abar,
    ];
    ([rc, rm], [jc, jm])
}

/// The volume balance of a run since its start, m3.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Balance {
    /// Stored volume at the start.
    pub initial_volume_m3: f64,
    /// Water that entered at the upstream boundary.
    pub inflow_m3: f64,
    /// Water that left at the downstream boundary.
    pub outflow_m3: f64,
    /// Water withdrawn by the offtakes.
    pub offtake_m3: f64,
}

/// A running simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    canal: Canal,
    grid: Grid,
    options: SolverOptions,
    state: State,
    controls: Controls,
    time_s: f64,
    regimes: Vec<Regime>,
    balance: Balance,
    iterations: usize,
    node_reach: Vec<Reach>,
    kinds: Vec<OfftakeKind>,
    structure_list: Vec<Structure>,
}

impl Simulation {
    /// A simulation of `canal` starting at time 0 from `state` with the inputs `controls`.
    ///
    /// Errors: the validation errors of the canal, the options and the controls;
    /// [`CanalError::Experiment`] when the state does not fit the grid.
    pub fn new(
        canal: Canal,
        options: SolverOptions,
        state: State,
        controls: Controls,
    ) -> Result<Simulation, CanalError> {
        canal.validate()?;
        options.validate()?;
        canal.check_controls(&controls)?;
        let grid = Grid::checked(&canal, options.dx_m)?;
        if state.flow_m3s.len() != grid.len() || state.depth_m.len() != grid.len() {
            return Err(CanalError::Experiment(format!(
                "the state has {} nodes, the grid {}",
                state.flow_m3s.len(),
                grid.len()
            )));
        }
        let node_reach = grid
            .node_pool
            .iter()
            .map(|&p| canal.pools[p].reach)
            .collect();
        let kinds = canal.offtakes().iter().map(|(_, o)| o.kind).collect();
        let structure_list = canal.structures().iter().map(|(s, _)| **s).collect();
        let mut sim = Simulation {
            regimes: vec![Regime::NoFlow; canal.structures().len()],
            canal,
            grid,
            options,
            state,
            controls,
            time_s: 0.0,
            balance: Balance::default(),
            iterations: 0,
            node_reach,
            kinds,
            structure_list,
        };
        sim.check_state()?;
        sim.balance.initial_volume_m3 = sim.volume_m3();
        sim.update_regimes();
        Ok(sim)
    }

    /// Sets up the steady state of `spec` (see [`steady_state`]) and starts from it.
    pub fn from_steady(
        canal: Canal,
        options: SolverOptions,
        spec: &SteadySpec,
    ) -> Result<Simulation, CanalError> {
        let (state, controls) = steady_state(&canal, options.dx_m, spec)?;
        Simulation::new(canal, options, state, controls)
    }

    /// The canal.
    pub fn canal(&self) -> &Canal {
        &self.canal
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The inputs of the last step (or the initial ones).
    pub fn controls(&self) -> &Controls {
        &self.controls
    }

    /// Simulated time, seconds.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Flow regime of each structure, in [`Canal::structures`] order.
    pub fn regimes(&self) -> &[Regime] {
        &self.regimes
    }

    /// Newton iterations of the last step.
    pub fn last_iterations(&self) -> usize {
        self.iterations
    }

    /// The running volume balance.
    pub fn balance(&self) -> Balance {
        self.balance
    }

    /// Water level at node `i`, metres.
    pub fn level_m(&self, i: usize) -> f64 {
        self.grid.bed_m[i] + self.state.depth_m[i]
    }

    /// Water level at the downstream end of pool `p`, metres.
    pub fn downstream_level_m(&self, p: usize) -> f64 {
        self.level_m(self.grid.pool_last[p])
    }

    /// Water level at the upstream end of pool `p`, metres.
    pub fn upstream_level_m(&self, p: usize) -> f64 {
        self.level_m(self.grid.pool_first[p])
    }

    /// Stored volume `sum dx (A_j + A_j+1)/2`, m3.
    pub fn volume_m3(&self) -> f64 {
        let mut v = 0.0;
        for (i, seg) in self.grid.segments.iter().enumerate() {
            if let Segment::Cell { pool, dx } = *seg {
                let s = &self.canal.pools[pool].reach.section;
                v += 0.5
                    * dx
                    * (s.area_m2(self.state.depth_m[i]) + s.area_m2(self.state.depth_m[i + 1]));
            }
        }
        v
    }

    fn location(&self, i: usize) -> String {
        let p = self.grid.node_pool[i];
        format!(
            "pool `{}` x = {:.1} m",
            self.canal.pools[p].name, self.grid.node_x_m[i]
        )
    }

    fn check_state(&self) -> Result<(), CanalError> {
        for i in 0..self.grid.len() {
            let h = self.state.depth_m[i];
            let q = self.state.flow_m3s[i];
            if !(h.is_finite() && h > 1e-4) {
                return Err(CanalError::Dry {
                    location: self.location(i),
                    time_s: self.time_s,
                    depth_m: h,
                });
            }
            let f = self.node_reach[i].section.froude(q, h);
            if !(f < 1.0) {
                return Err(CanalError::NotSubcritical {
                    location: format!("{} at t = {} s", self.location(i), self.time_s),
                    depth_m: h,
                    flow_m3s: q,
                    froude: f,
                });
            }
        }
        Ok(())
    }

    fn structure(&self, index: usize) -> Structure {
        self.structure_list[index]
    }

    fn update_regimes(&mut self) {
        let structures: Vec<(Structure, Place)> = self
            .canal
            .structures()
            .into_iter()
            .map(|(s, p)| (*s, p))
            .collect();
        let n = self.grid.len();
        for (k, (s, place)) in structures.iter().enumerate() {
            let (zu, zd) = match place {
                Place::Head => (self.controls.upstream, self.level_m(0)),
                Place::Link(p) => (self.downstream_level_m(*p), self.upstream_level_m(p + 1)),
                Place::End => (self.level_m(n - 1), self.controls.downstream),
            };
            self.regimes[k] = s.flow(zu, zd, self.controls.structures[k]).1;
        }
    }

    /// Advances by `dt_s` to the inputs `next` (held at the end of the step; the scheme
    /// weights old and new inputs by `theta` where they enter the cell equations).
    ///
    /// Newton's method is damped by a backtracking line search on the residual norm
    /// `|F|_2` (the step is halved until `|F|` falls by the Armijo factor `1 - 1e-4 lambda`
    /// and every depth stays positive, at most [`LINE_SEARCH_HALVINGS`] times; Dennis and
    /// Schnabel 1996, *Numerical Methods for Unconstrained Optimization and Nonlinear
    /// Equations*, sec. 6.3). It stops when the largest update is below the tolerance, or
    /// when it is below 100 times the tolerance and the residual no longer halves (the
    /// rounding floor of the step equations). When a step still fails, it is split in two
    /// halves with the same inputs, recursively, down to `dt_s / 2^`[`STEP_HALVINGS`].
    ///
    /// Errors: [`CanalError::NewtonNotConverged`] (naming where the largest update was and
    /// the structure next to it), [`CanalError::Singular`], [`CanalError::Dry`],
    /// [`CanalError::NotSubcritical`], and the control checks. On error the state is left as
    /// it was before the step.
    pub fn step(&mut self, dt_s: f64, next: &Controls) -> Result<(), CanalError> {
        positive("dt_s", dt_s)?;
        self.canal.check_controls(next)?;
        let saved = (
            self.state.clone(),
            self.time_s,
            self.balance,
            self.controls.clone(),
            self.iterations,
            self.regimes.clone(),
        );
        let result = self.advance(dt_s, next, 0);
        if result.is_err() {
            (
                self.state,
                self.time_s,
                self.balance,
                self.controls,
                self.iterations,
                self.regimes,
            ) = saved;
        }
        result
    }

    fn advance(&mut self, dt_s: f64, next: &Controls, depth: u32) -> Result<(), CanalError> {
        match self.newton_step(dt_s, next) {
            Err(
                CanalError::NewtonNotConverged { .. }
                | CanalError::Singular { .. }
                | CanalError::Dry { .. },
            ) if depth < STEP_HALVINGS => {
                self.advance(0.5 * dt_s, next, depth + 1)?;
                self.advance(0.5 * dt_s, next, depth + 1)
            }
            other => other,
        }
    }

    /// Where Newton's largest update was: the node, its state, and the structure next to it
    /// when there is one (its levels, control and flow at the guess).
    fn newton_detail(&self, node: usize, q: &[f64], h: &[f64], next: &Controls) -> String {
        let mut s = format!(
            "largest update at {} (depth {:.4} m, flow {:.4} m3/s)",
            self.location(node),
            h[node],
            q[node]
        );
        let p = self.grid.node_pool[node];
        let n = self.grid.len();
        let names = self.canal.structure_names();
        for (k, (st, place)) in self.canal.structures().into_iter().enumerate() {
            let (near, zu, zd) = match place {
                Place::Head => (
                    p == 0 && node <= self.grid.pool_first[0] + 1,
                    next.upstream,
                    self.grid.bed_m[0] + h[0],
                ),
                Place::Link(a) => {
                    let (i, j) = (self.grid.pool_last[a], self.grid.pool_first[a + 1]);
                    (
                        node + 1 >= i && node <= j + 1,
                        self.grid.bed_m[i] + h[i],
                        self.grid.bed_m[j] + h[j],
                    )
                }
                Place::End => (
                    node + 2 >= n,
                    self.grid.bed_m[n - 1] + h[n - 1],
                    next.downstream,
                ),
            };
            if near {
                let c = next.structures[k];
                let (f, r) = st.flow(zu, zd, c);
                s.push_str(&format!(
                    ", next to {} (levels {zu:.4} m upstream, {zd:.4} m downstream, head drop {:.2e} m, {} {c:.4} m, flow {f:.4} m3/s, {})",
                    names[k],
                    zu - zd,
                    if st.is_gate() { "opening" } else { "crest" },
                    r.name()
                ));
            }
        }
        s
    }

    /// One Preissmann step by damped Newton iterations (no time-step halving).
    fn newton_step(&mut self, dt_s: f64, next: &Controls) -> Result<(), CanalError> {
        let n = self.grid.len();
        let nu = 2 * n;
        let old: Vec<NodeVals> = (0..n)
            .map(|i| {
                node_vals(
                    &self.node_reach[i],
                    self.state.flow_m3s[i],
                    self.state.depth_m[i],
                    self.grid.bed_m[i],
                )
            })
            .collect();
        let old_off: Vec<f64> = (0..self.grid.segments.len())
            .map(|s| {
                withdrawal(
                    &self.kinds,
                    &self.grid.segment_offtakes[s],
                    &self.controls,
                    old[s + 1].z,
                )
                .0
            })
            .collect();
        let mut q = self.state.flow_m3s.clone();
        let mut h = self.state.depth_m.clone();
        let mut band = Band::new(nu, 2, 2);
        let mut rhs = vec![0.0; nu];
        let mut band_t = Band::new(nu, 2, 2);
        let mut rhs_t = vec![0.0; nu];
        let mut q_t = q.clone();
        let mut h_t = h.clone();
        let qscale = q.iter().fold(1e-3f64, |m, v| m.max(v.abs()));
        let norm = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>().sqrt();
        let tol = self.options.tolerance;
        let mut last = f64::INFINITY;
        let mut worst_node = 0;
        let mut converged = false;
        let mut iterations = 0;
        self.assemble(&q, &h, &old, &old_off, next, dt_s, &mut band, &mut rhs);
        let mut fnorm = norm(&rhs);
        for it in 0..self.options.max_iterations {
            iterations = it + 1;
            band.solve(&mut rhs).map_err(|row| CanalError::Singular {
                time_s: self.time_s,
                row,
            })?;
            let mut worst = 0.0f64;
            for i in 0..n {
                let u = rhs[2 * i + 1].abs().max(rhs[2 * i].abs() / qscale);
                if u > worst {
                    worst = u;
                    worst_node = i;
                }
            }
            if worst < tol {
                for i in 0..n {
                    q[i] -= rhs[2 * i];
                    h[i] -= rhs[2 * i + 1];
                }
                if let Some(i) = (0..n).find(|&i| !(h[i] > 0.0 && h[i].is_finite())) {
                    return Err(CanalError::Dry {
                        location: self.location(i),
                        time_s: self.time_s + dt_s,
                        depth_m: h[i],
                    });
                }
                last = worst;
                converged = true;
                break;
            }
            // Backtracking line search on |F|.
            let mut lambda = 1.0;
            let mut halvings = 0;
            loop {
                for i in 0..n {
                    q_t[i] = q[i] - lambda * rhs[2 * i];
                    h_t[i] = h[i] - lambda * rhs[2 * i + 1];
                }
                let dry = (0..n).find(|&i| !(h_t[i] > 0.0 && h_t[i].is_finite()));
                let last_try = halvings == LINE_SEARCH_HALVINGS;
                if let Some(i) = dry {
                    if last_try {
                        return Err(CanalError::Dry {
                            location: self.location(i),
                            time_s: self.time_s + dt_s,
                            depth_m: h_t[i],
                        });
                    }
                } else {
                    self.assemble(
                        &q_t,
                        &h_t,
                        &old,
                        &old_off,
                        next,
                        dt_s,
                        &mut band_t,
                        &mut rhs_t,
                    );
                    let fn_t = norm(&rhs_t);
                    if fn_t <= (1.0 - 1e-4 * lambda) * fnorm || last_try {
                        std::mem::swap(&mut q, &mut q_t);
                        std::mem::swap(&mut h, &mut h_t);
                        std::mem::swap(&mut band, &mut band_t);
                        std::mem::swap(&mut rhs, &mut rhs_t);
                        let stalled = fn_t > 0.5 * fnorm;
                        fnorm = fn_t;
                        last = worst * lambda;
                        if stalled && last < 100.0 * tol {
                            converged = true;
                        }
                        break;
                    }
                }
                lambda *= 0.5;
                halvings += 1;
            }
            if converged {
                break;
            }
        }
        if !converged {
            return Err(CanalError::NewtonNotConverged {
                time_s: self.time_s,
                iterations,
                last_update: last,
                detail: self.newton_detail(worst_node, &q, &h, next),
            });
        }
        let previous = std::mem::replace(
            &mut self.state,
            State {
                flow_m3s: q,
                depth_m: h,
            },
        );
        let prev_time = self.time_s;
        self.time_s += dt_s;
        if let Err(e) = self.check_state() {
            self.state = previous;
            self.time_s = prev_time;
            return Err(e);
        }
        // Volume balance with the scheme's own time weights.
        let th = self.options.theta;
        let new_off: f64 = (0..self.grid.segments.len())
            .map(|s| {
                withdrawal(
                    &self.kinds,
                    &self.grid.segment_offtakes[s],
                    next,
                    self.level_m(s + 1),
                )
                .0
            })
            .sum();
        let old_off_sum: f64 = old_off.iter().sum();
        self.balance.inflow_m3 +=
            dt_s * (th * self.state.flow_m3s[0] + (1.0 - th) * previous.flow_m3s[0]);
        self.balance.outflow_m3 +=
            dt_s * (th * self.state.flow_m3s[n - 1] + (1.0 - th) * previous.flow_m3s[n - 1]);
        self.balance.offtake_m3 += dt_s * (th * new_off + (1.0 - th) * old_off_sum);
        self.controls = next.clone();
        self.iterations = iterations;
        self.update_regimes();
        Ok(())
    }

    /// Residual `F` (into `rhs`) and Jacobian (into `band`) of the step equations at the
    /// guess `(q, h)`.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        &self,
        q: &[f64],
        h: &[f64],
        old: &[NodeVals],
        old_off: &[f64],
        next: &Controls,
        dt: f64,
        band: &mut Band,
        rhs: &mut [f64],
    ) {
        band.clear();
        let n = self.grid.len();
        let th = self.options.theta;
        let bed = &self.grid.bed_m;
        let new: Vec<NodeVals> = (0..n)
            .map(|i| node_vals(&self.node_reach[i], q[i], h[i], bed[i]))
            .collect();
        // Upstream boundary: row 0.
        match self.canal.upstream {
            Upstream::Flow => {
                rhs[0] = q[0] - next.upstream;
                band.add(0, 0, 1.0);
            }
            Upstream::Level => {
                rhs[0] = bed[0] + h[0] - next.upstream;
                band.add(0, 1, 1.0);
            }
            Upstream::Reservoir { structure } => {
                let c = next.structures[0];
                let f = |zd: f64| structure.flow(next.upstream, zd, c).0;
                let z = bed[0] + h[0];
                let d = fd_step(h[0]);
                rhs[0] = q[0] - f(z);
                band.add(0, 0, 1.0);
                band.add(0, 1, -(f(z + d) - f(z - d)) / (2.0 * d));
            }
        }
        // Segments: rows 2i+1, 2i+2 on nodes i, i+1.
        for (i, seg) in self.grid.segments.iter().enumerate() {
            let (r1, r2) = (2 * i + 1, 2 * i + 2);
            match *seg {
                Segment::Cell { dx, .. } => {
                    let (off_new, doff) = withdrawal(
                        &self.kinds,
                        &self.grid.segment_offtakes[i],
                        next,
                        new[i + 1].z,
                    );
                    let (r, j) = cell_equations(
                        &new[i],
                        &new[i + 1],
                        &old[i],
                        &old[i + 1],
                        off_new,
                        doff,
                        old_off[i],
                        dx,
                        dt,
                        th,
                    );
                    rhs[r1] = r[0];
                    rhs[r2] = r[1];
                    for (k, col) in (2 * i..2 * i + 4).enumerate() {
                        band.add(r1, col, j[0][k]);
                        band.add(r2, col, j[1][k]);
                    }
                }
                Segment::Link { index } => {
                    let s = self.structure(index);
                    let c = next.structures[index];
                    let (zu, zd) = (new[i].z, new[i + 1].z);
                    rhs[r1] = q[i] - q[i + 1];
                    band.add(r1, 2 * i, 1.0);
                    band.add(r1, 2 * i + 2, -1.0);
                    let f = |a: f64, b: f64| s.flow(a, b, c).0;
                    let (du, dd) = (fd_step(h[i]), fd_step(h[i + 1]));
                    rhs[r2] = q[i + 1] - f(zu, zd);
                    band.add(r2, 2 * i + 2, 1.0);
                    band.add(
                        r2,
                        2 * i + 1,
                        -(f(zu + du, zd) - f(zu - du, zd)) / (2.0 * du),
                    );
                    band.add(
                        r2,
                        2 * i + 3,
                        -(f(zu, zd + dd) - f(zu, zd - dd)) / (2.0 * dd),
                    );
                }
            }
        }
        // Downstream boundary: last row.
        let r = 2 * n - 1;
        let last = n - 1;
        let z = bed[last] + h[last];
        match self.canal.downstream {
            Downstream::Level => {
                rhs[r] = z - next.downstream;
                band.add(r, 2 * last + 1, 1.0);
            }
            Downstream::Flow => {
                rhs[r] = q[last] - next.downstream;
                band.add(r, 2 * last, 1.0);
            }
            Downstream::Rating {
                coefficient,
                exponent,
                datum_elevation_m,
            } => {
                let head = (z - datum_elevation_m).max(0.0);
                rhs[r] = q[last] - coefficient * head.powf(exponent);
                band.add(r, 2 * last, 1.0);
                if head > 0.0 {
                    band.add(
                        r,
                        2 * last + 1,
                        -coefficient * exponent * head.powf(exponent - 1.0),
                    );
                }
            }
            Downstream::Structure { structure } => {
                let c = *next.structures.last().expect("end structure");
                let f = |zu: f64| structure.flow(zu, next.downstream, c).0;
                let d = fd_step(h[last]);
                rhs[r] = q[last] - f(z);
                band.add(r, 2 * last, 1.0);
                band.add(r, 2 * last + 1, -(f(z + d) - f(z - d)) / (2.0 * d));
            }
        }
    }
}

/// Central-difference step for a structure law at depth `h`: small against the depth, large
/// against rounding (the laws are smooth away from their switches).
fn fd_step(h: f64) -> f64 {
    1e-7 * h.abs().max(0.01)
}

/// Depth at node `j` of a cell from the depth at node `j+1`, with the steady cell equation
/// of the scheme: `(M2 - M1)/dx + g A~ ((z2 - z1)/dx + S~) - q_l Q~/A~ = 0`, the subcritical
/// root.
#[allow(clippy::too_many_arguments)]
fn steady_cell(
    reach: &Reach,
    q1: f64,
    q2: f64,
    h2: f64,
    bed1: f64,
    bed2: f64,
    dx: f64,
    where_: &dyn Fn() -> String,
) -> Result<f64, CanalError> {
    let s = &reach.section;
    let n2 = node_vals(reach, q2, h2, bed2);
    let ql = (q2 - q1) / dx;
    let phi = |h1: f64| {
        let n1 = node_vals(reach, q1, h1, bed1);
        let abar = 0.5 * (n1.a + n2.a);
        let qbar = 0.5 * (q1 + q2);
        (n2.m - n1.m) / dx + G * abar * ((n2.z - n1.z) / dx + 0.5 * (n1.sf + n2.sf))
            - ql * qbar / abar
    };
    // phi < 0 for deep h1, and rises to a maximum near critical depth as h1 falls: the
    // subcritical root lies between.
    let yc = reach.critical_depth_m(q1.abs().max(1e-9))?;
    let mut lo = None;
    for f in [1.0, 1.1, 1.25, 1.5, 2.0, 0.9] {
        let y = yc * f;
        if phi(y) > 0.0 {
            lo = Some(y);
            break;
        }
    }
    let lo = lo.ok_or_else(|| CanalError::NotSubcritical {
        location: where_(),
        depth_m: yc,
        flow_m3s: q1,
        froude: 1.0,
    })?;
    let mut hi = h2.max(lo) + reach.bed_slope.abs() * dx + 1.0;
    while phi(hi) > 0.0 {
        hi *= 2.0;
        if hi > 1e4 {
            return Err(CanalError::NotSubcritical {
                location: where_(),
                depth_m: hi,
                flow_m3s: q1,
                froude: f64::NAN,
            });
        }
    }
    let h1 = crate::roots::brent(phi, lo, hi, 1e-13).ok_or_else(|| CanalError::NotSubcritical {
        location: where_(),
        depth_m: lo,
        flow_m3s: q1,
        froude: f64::NAN,
    })?;
    let f = s.froude(q1, h1);
    if f >= 1.0 {
        return Err(CanalError::NotSubcritical {
            location: where_(),
            depth_m: h1,
            flow_m3s: q1,
            froude: f,
        });
    }
    Ok(h1)
}

/// The steady state of the scheme holding `spec`, and the controls that hold it: the head
/// structure's opening for the reservoir level, each link's opening (or crest) for the
/// target depths on both sides, the end structure's, the boundary values.
///
/// Errors: [`CanalError::Scenario`] for a spec that does not fit the canal or flows that
/// do not stay positive; [`CanalError::Structure`] when a structure cannot pass its flow;
/// [`CanalError::NotSubcritical`] when a profile chokes.
pub fn steady_state(
    canal: &Canal,
    dx_m: f64,
    spec: &SteadySpec,
) -> Result<(State, Controls), CanalError> {
    canal.validate()?;
    positive("dx_m", dx_m)?;
    let bad = |reason: String| CanalError::Scenario {
        scenario: canal.name.clone(),
        reason,
    };
    let np = canal.pools.len();
    if spec.target_depths_m.len() != np {
        return Err(bad(format!(
            "{} target depths given for {} pools",
            spec.target_depths_m.len(),
            np
        )));
    }
    if spec.offtakes.len() != canal.offtakes().len() {
        return Err(bad(format!(
            "{} offtake values given for {} offtakes",
            spec.offtakes.len(),
            canal.offtakes().len()
        )));
    }
    positive("inflow_m3s", spec.inflow_m3s)?;
    let grid = Grid::checked(canal, dx_m)?;
    let n = grid.len();
    let names = canal.structure_names();
    let kinds: Vec<OfftakeKind> = canal.offtakes().iter().map(|(_, o)| o.kind).collect();
    let mut controls = Controls {
        upstream: 0.0,
        structures: vec![0.0; canal.structures().len()],
        offtakes: spec.offtakes.clone(),
        downstream: 0.0,
    };
    let mut h = vec![0.0; n];
    let mut q = vec![0.0; n];
    // Orifice offtakes depend on the levels: fixed-point iteration (a few sweeps; the flows
    // depend weakly on the levels).
    let mut seg_off = vec![0.0; grid.segments.len()];
    for sweep in 0..60 {
        // Flows from the head down.
        q[0] = spec.inflow_m3s;
        for i in 0..grid.segments.len() {
            q[i + 1] = match grid.segments[i] {
                Segment::Cell { .. } => q[i] - seg_off[i],
                Segment::Link { .. } => q[i],
            };
            if !(q[i + 1] > 0.0) {
                return Err(bad(format!(
                    "the offtakes withdraw more than the inflow of {} m3/s: the flow at {} would be {:.4} m3/s",
                    spec.inflow_m3s,
                    format_node(canal, &grid, i + 1),
                    q[i + 1]
                )));
            }
        }
        // Depths from the end of each pool up.
        for p in (0..np).rev() {
            let last = grid.pool_last[p];
            let reach = &canal.pools[p].reach;
            h[last] = if p == np - 1 {
                match canal.downstream {
                    Downstream::Rating {
                        coefficient,
                        exponent,
                        datum_elevation_m,
                    } => {
                        datum_elevation_m + (q[last] / coefficient).powf(1.0 / exponent)
                            - grid.bed_m[last]
                    }
                    _ => spec.target_depths_m[p],
                }
            } else {
                spec.target_depths_m[p]
            };
            positive("target depth_m", h[last])?;
            for i in (grid.pool_first[p]..last).rev() {
                let Segment::Cell { dx, .. } = grid.segments[i] else {
                    unreachable!("inside a pool")
                };
                let where_ = || format!("the steady profile of {}", format_node(canal, &grid, i));
                h[i] = steady_cell(
                    reach,
                    q[i],
                    q[i + 1],
                    h[i + 1],
                    grid.bed_m[i],
                    grid.bed_m[i + 1],
                    dx,
                    &where_,
                )?;
            }
        }
        let mut change = 0.0f64;
        for s in 0..grid.segments.len() {
            let v = withdrawal(
                &kinds,
                &grid.segment_offtakes[s],
                &controls,
                grid.bed_m[s + 1] + h[s + 1],
            )
            .0;
            change = change.max((v - seg_off[s]).abs());
            seg_off[s] = v;
        }
        if change < 1e-13 * spec.inflow_m3s.max(1.0) && sweep > 0 {
            break;
        }
        if sweep == 59 {
            return Err(bad(
                "the orifice offtakes did not settle in 60 sweeps".into()
            ));
        }
    }
    // Structures and boundaries.
    let level = |i: usize| grid.bed_m[i] + h[i];
    for (k, (s, place)) in canal.structures().into_iter().enumerate() {
        let (zu, zd, flow) = match place {
            Place::Head => {
                let zr = spec.reservoir_level_m.ok_or_else(|| {
                    bad("the head is a reservoir: give its level (reservoir_level_m)".into())
                })?;
                (zr, level(0), q[0])
            }
            Place::Link(p) => {
                let a = grid.pool_last[p];
                (level(a), level(a + 1), q[a])
            }
            Place::End => {
                let tail = spec.tail_level_m.unwrap_or(f64::NEG_INFINITY);
                (level(n - 1), tail.max(level(n - 1) - 1e3), q[n - 1])
            }
        };
        controls.structures[k] = s.control_for_flow(&names[k], zu, zd, flow)?;
    }
    controls.upstream = match canal.upstream {
        Upstream::Flow => q[0],
        Upstream::Level => level(0),
        Upstream::Reservoir { .. } => spec.reservoir_level_m.expect("checked"),
    };
    controls.downstream = match canal.downstream {
        Downstream::Level => level(n - 1),
        Downstream::Flow => q[n - 1],
        Downstream::Rating { .. } => 0.0,
        Downstream::Structure { .. } => spec
            .tail_level_m
            .unwrap_or(level(n - 1) - 1e3)
            .max(level(n - 1) - 1e3),
    };
    Ok((
        State {
            flow_m3s: q,
            depth_m: h,
        },
        controls,
    ))
}

fn format_node(canal: &Canal, grid: &Grid, i: usize) -> String {
    format!(
        "pool `{}` x = {:.1} m",
        canal.pools[grid.node_pool[i]].name, grid.node_x_m[i]
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Offtake, Pool};
    use crate::section::Section;
    use crate::structures::GateLaw;

    fn canal() -> Canal {
        let reach = Reach::new(2000.0, Section::trapezoid(5.0, 1.5).unwrap(), 2e-4, 0.02).unwrap();
        let gate = |sill: f64| Structure::Gate {
            width_m: 5.0,
            sill_elevation_m: sill,
            law: GateLaw::Cem88 { mu0: 0.4 },
            height_m: None,
        };
        Canal {
            name: "jacobian".into(),
            pools: vec![
                Pool {
                    name: "a".into(),
                    reach,
                    upstream_bed_elevation_m: 10.0,
                    offtakes: vec![Offtake {
                        name: "o".into(),
                        position_m: 1000.0,
                        kind: OfftakeKind::Orifice {
                            cd: 0.6,
                            area_m2: 0.2,
                            invert_elevation_m: 10.0,
                        },
                    }],
                },
                Pool {
                    name: "b".into(),
                    reach,
                    upstream_bed_elevation_m: 9.4,
                    offtakes: vec![Offtake {
                        name: "i".into(),
                        position_m: 500.0,
                        kind: OfftakeKind::Imposed,
                    }],
                },
            ],
            upstream: Upstream::Reservoir {
                structure: gate(10.0),
            },
            links: vec![gate(9.5)],
            downstream: Downstream::Rating {
                coefficient: 8.0,
                exponent: 1.5,
                datum_elevation_m: 9.0,
            },
        }
    }

    #[test]
    fn the_jacobian_matches_central_differences() {
        let c = canal();
        let spec = SteadySpec {
            inflow_m3s: 6.0,
            offtakes: vec![1.0, 0.5],
            target_depths_m: vec![2.0, 0.0],
            reservoir_level_m: Some(13.0),
            tail_level_m: None,
        };
        let opts = SolverOptions {
            dx_m: 250.0,
            ..Default::default()
        };
        let mut sim = Simulation::from_steady(c, opts, &spec).unwrap();
        let mut next = sim.controls().clone();
        next.structures[0] *= 1.1;
        next.offtakes[1] = 0.8;
        // Advance once so that the old state is not at rest, then perturb the guess.
        sim.step(60.0, &next).unwrap();
        let n = sim.grid.len();
        let old: Vec<NodeVals> = (0..n)
            .map(|i| {
                node_vals(
                    &sim.node_reach[i],
                    sim.state.flow_m3s[i],
                    sim.state.depth_m[i],
                    sim.grid.bed_m[i],
                )
            })
            .collect();
        let old_off: Vec<f64> = (0..sim.grid.segments.len())
            .map(|s| {
                withdrawal(
                    &sim.kinds,
                    &sim.grid.segment_offtakes[s],
                    &sim.controls,
                    old[s + 1].z,
                )
                .0
            })
            .collect();
        let q: Vec<f64> = (0..n)
            .map(|i| sim.state.flow_m3s[i] * (1.0 + 0.01 * (i as f64).sin()))
            .collect();
        let h: Vec<f64> = (0..n)
            .map(|i| sim.state.depth_m[i] + 0.02 * (i as f64).cos())
            .collect();
        let mut band = Band::new(2 * n, 2, 2);
        let mut f0 = vec![0.0; 2 * n];
        sim.assemble(&q, &h, &old, &old_off, &next, 60.0, &mut band, &mut f0);
        let mut scratch = Band::new(2 * n, 2, 2);
        for col in 0..2 * n {
            let (mut qp, mut hp, mut qm, mut hm) = (q.clone(), h.clone(), q.clone(), h.clone());
            let d = 1e-6;
            if col % 2 == 0 {
                qp[col / 2] += d;
                qm[col / 2] -= d;
            } else {
                hp[col / 2] += d;
                hm[col / 2] -= d;
            }
            let (mut fp, mut fm) = (vec![0.0; 2 * n], vec![0.0; 2 * n]);
            sim.assemble(&qp, &hp, &old, &old_off, &next, 60.0, &mut scratch, &mut fp);
            sim.assemble(&qm, &hm, &old, &old_off, &next, 60.0, &mut scratch, &mut fm);
            for row in 0..2 * n {
                let fd = (fp[row] - fm[row]) / (2.0 * d);
                let an = band.get(row, col);
                // Central differences are accurate to ~1e-8 relative here; the structure
                // rows are themselves differences (step 1e-7 h), hence 1e-5.
                assert!(
                    (fd - an).abs() <= 1e-5 * (fd.abs() + an.abs()) + 1e-8,
                    "row {row} col {col}: analytic {an}, differences {fd}"
                );
            }
        }
    }

    #[test]
    fn options_and_controls_are_checked() {
        assert!(SolverOptions {
            theta: 0.4,
            ..Default::default()
        }
        .validate()
        .is_err());
        assert!(SolverOptions {
            dx_m: 0.0,
            ..Default::default()
        }
        .validate()
        .is_err());
        let c = canal();
        let spec = SteadySpec {
            inflow_m3s: 6.0,
            offtakes: vec![1.0],
            target_depths_m: vec![2.0, 0.0],
            reservoir_level_m: Some(13.0),
            tail_level_m: None,
        };
        assert!(matches!(
            steady_state(&c, 100.0, &spec),
            Err(CanalError::Scenario { .. })
        ));
        let spec = SteadySpec {
            offtakes: vec![1.0, 9.0],
            ..spec
        };
        assert!(matches!(
            steady_state(&c, 100.0, &spec),
            Err(CanalError::Scenario { .. })
        ));
    }

    #[test]
    fn draining_the_pool_is_an_error_not_a_number() {
        let c = canal();
        let spec = SteadySpec {
            inflow_m3s: 6.0,
            offtakes: vec![1.0, 0.5],
            target_depths_m: vec![2.0, 0.0],
            reservoir_level_m: Some(13.0),
            tail_level_m: None,
        };
        let mut sim = Simulation::from_steady(c, SolverOptions::default(), &spec).unwrap();
        let mut next = sim.controls().clone();
        next.structures = vec![0.0, 0.0]; // close the gates: pool b drains through its rating
        next.offtakes[1] = 30.0; // and an absurd imposed withdrawal
        let mut err = None;
        for _ in 0..600 {
            if let Err(e) = sim.step(60.0, &next) {
                err = Some(e);
                break;
            }
        }
        let e = err.expect("the pool must run dry");
        assert!(
            matches!(
                e,
                CanalError::Dry { .. }
                    | CanalError::NotSubcritical { .. }
                    | CanalError::NewtonNotConverged { .. }
            ),
            "{e}"
        );
        // The state stays finite after the failure.
        assert!(sim
            .state()
            .depth_m
            .iter()
            .all(|h| h.is_finite() && *h > 0.0));
    }
}
