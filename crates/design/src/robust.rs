//! A controller evaluated over a set of plants (operating points, samples of a model set):
//! margins, settling time and peak of every member and the worst case.
//!
//! For each member `G_i`: the stability of `C G_i` (Nyquist count), its margins
//! ([`crate::margins`]) and its closed-loop unit step ([`crate::closed_loop`], with the
//! halving error estimate) measured with [`crate::metrics`]. The worst case is the least gain,
//! phase and delay margins, the largest `M_s`, settling time and peak over the members; if any
//! member is unstable (or does not settle within the horizon) the set is reported as such,
//! and no worst-case figure is given for the quantity it lacks.
//!
//! Model sets: a list of plants, or the members of a parameter box of the
//! second-order-plus-delay form ([`SopdtBox`], [`box_members`]: the centre and the corners,
//! or a grid). [`robust_tune_pi`] chooses the PI of least worst-case settling time subject to
//! phase and gain margins on every member (method in its docs); [`refine_robust_pi`] refines
//! its optimum between the grid points.

use crate::closed_loop::closed_loop_metrics;
use crate::margins::margins;
use crate::stability::closed_loop_rhp_poles;
use crate::tune::Pi;
use crate::DesignError;
use canalid_lti::continuous::Tf;
use rayon::prelude::*;
use serde::Serialize;

/// One member of the set.
#[derive(Clone, Debug, Serialize)]
pub struct Member {
    /// Its name.
    pub name: String,
    /// Closed-loop poles in the right half-plane (0: stable).
    pub rhp_poles: i64,
    /// Gain margin (`None`: infinite, or unstable).
    pub gain_margin: Option<f64>,
    /// Phase margin, degrees.
    pub phase_margin_deg: Option<f64>,
    /// Delay margin, s.
    pub delay_margin_s: Option<f64>,
    /// Sensitivity peak.
    pub ms: Option<f64>,
    /// Settling time (s); `None` if unstable or not settled within the horizon.
    pub settling_time_s: Option<f64>,
    /// Peak of the unit step; `None` if unstable.
    pub peak: Option<f64>,
    /// Peak of the control signal; `None` if unstable.
    pub control_peak: Option<f64>,
}

/// The worst case over the set.
#[derive(Clone, Debug, Serialize)]
pub struct Worst {
    /// True when every member is stable.
    pub all_stable: bool,
    /// True when every member settled within the horizon.
    pub all_settled: bool,
    /// Least finite gain margin.
    pub gain_margin: Option<f64>,
    /// Least phase margin.
    pub phase_margin_deg: Option<f64>,
    /// Least delay margin.
    pub delay_margin_s: Option<f64>,
    /// Largest `M_s`.
    pub ms: Option<f64>,
    /// Largest settling time (only when all settled).
    pub settling_time_s: Option<f64>,
    /// Largest peak (only when all are stable).
    pub peak: Option<f64>,
}

/// The evaluation of a controller over a set.
#[derive(Clone, Debug, Serialize)]
pub struct RobustReport {
    /// Every member.
    pub members: Vec<Member>,
    /// The worst case.
    pub worst: Worst,
}

fn fold(v: impl Iterator<Item = Option<f64>>, min: bool) -> Option<f64> {
    v.flatten()
        .reduce(|a, b| if (b < a) == min { b } else { a })
}

/// Evaluates `controller` on every plant of `plants` with the horizon `t_end` (step
/// `t_end/2000` and its half) and the settling `band`.
pub fn evaluate(
    controller: &Tf,
    plants: &[(String, Tf)],
    t_end: f64,
    band: f64,
) -> Result<RobustReport, DesignError> {
    if plants.is_empty() {
        return Err(DesignError::InvalidArgument {
            name: "plants",
            value: 0.0,
            reason: "the set is empty".into(),
        });
    }
    let mut members = Vec::with_capacity(plants.len());
    for (name, g) in plants {
        let l = controller.mul(g);
        let z = closed_loop_rhp_poles(&l)?;
        let mut m = Member {
            name: name.clone(),
            rhp_poles: z,
            gain_margin: None,
            phase_margin_deg: None,
            delay_margin_s: None,
            ms: None,
            settling_time_s: None,
            peak: None,
            control_peak: None,
        };
        if z == 0 {
            if let Ok(mg) = margins(&l) {
                m.gain_margin = mg.gain_margin;
                m.phase_margin_deg = mg.phase_margin_deg;
                m.delay_margin_s = mg.delay_margin_s;
                m.ms = Some(mg.ms);
            }
            let (_, s) = closed_loop_metrics(g, controller, t_end, t_end / 2000.0, band)?;
            m.settling_time_s = s.settling_time_s;
            m.peak = Some(s.peak);
            m.control_peak = s.control_peak;
        }
        members.push(m);
    }
    let all_stable = members.iter().all(|m| m.rhp_poles == 0);
    let all_settled = members.iter().all(|m| m.settling_time_s.is_some());
    let worst = Worst {
        all_stable,
        all_settled,
        gain_margin: fold(members.iter().map(|m| m.gain_margin), true),
        phase_margin_deg: fold(members.iter().map(|m| m.phase_margin_deg), true),
        delay_margin_s: fold(members.iter().map(|m| m.delay_margin_s), true),
        ms: fold(members.iter().map(|m| m.ms), false),
        settling_time_s: if all_settled {
            fold(members.iter().map(|m| m.settling_time_s), false)
        } else {
            None
        },
        peak: if all_stable {
            fold(members.iter().map(|m| m.peak), false)
        } else {
            None
        },
    };
    Ok(RobustReport { members, worst })
}

/// A parameter box of the second-order-plus-delay form
/// `G(s) = K e^{-tau s}/((T_1 s + 1)(T_2 s + 1))` (paper 000, eq. 20:
/// `0.01 <= K <= 0.1`, `500 <= T_1 <= 15000`, `10 <= T_2 <= 300`, `300 <= tau <= 360`).
/// `t2: None` is the first-order form `K e^{-tau s}/(T_1 s + 1)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SopdtBox {
    /// `[low, high]` of the static gain `K`.
    pub gain: [f64; 2],
    /// `[low, high]` of `T_1` (s).
    pub t1: [f64; 2],
    /// `[low, high]` of `T_2` (s), or none (first order).
    pub t2: Option<[f64; 2]>,
    /// `[low, high]` of the delay `tau` (s).
    pub delay: [f64; 2],
}

/// `K e^{-tau s}/((T_1 s + 1)(T_2 s + 1))`, i.e. `K/(T_1 T_2 s^2 + (T_1 + T_2) s + 1)` with
/// the delay exact (`t2: None`: `K e^{-tau s}/(T_1 s + 1)`).
pub fn sopdt(k: f64, t1: f64, t2: Option<f64>, tau: f64) -> Result<Tf, DesignError> {
    let den: Vec<(f64, f64)> = match t2 {
        Some(t2) => vec![(1.0, 0.0), (t1 + t2, 1.0), (t1 * t2, 2.0)],
        None => vec![(1.0, 0.0), (t1, 1.0)],
    };
    Ok(Tf::from_pairs(&[(k, 0.0)], &den, tau)?)
}

/// `v` with 6 significant digits, trailing zeros dropped (member names).
fn sig6(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let decimals = (5 - v.abs().log10().floor() as i64).max(0) as usize;
    let t = format!("{v:.decimals$}");
    if t.contains('.') {
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        t
    }
}

fn axis(r: [f64; 2], n: usize) -> Vec<f64> {
    if r[0] == r[1] || n <= 1 {
        return if r[0] == r[1] {
            vec![r[0]]
        } else {
            vec![r[0], r[1]]
        };
    }
    (0..n)
        .map(|i| r[0] + (r[1] - r[0]) * i as f64 / (n - 1) as f64)
        .collect()
}

/// The members of a box: its centre first (named `centre`, the nominal plant), then the
/// members named `K=..,T1=..,T2=..,tau=..` (6 significant digits), the
/// corners (`grid: None`, `2^4 + 1 = 17` members for four non-degenerate axes) or the
/// `N` equally spaced values per axis, ends included (`grid: Some(N)`, `N >= 2`, `N^4`
/// members; the centre is added first unless it is a grid point). At most 20000 members.
pub fn box_members(b: &SopdtBox, grid: Option<usize>) -> Result<Vec<(String, Tf)>, DesignError> {
    let check = |name: &'static str, r: [f64; 2], positive: bool| {
        let ok = r[0].is_finite()
            && r[1].is_finite()
            && r[0] <= r[1]
            && if positive { r[0] > 0.0 } else { r[0] >= 0.0 };
        if ok {
            Ok(())
        } else {
            Err(DesignError::InvalidArgument {
                name,
                value: r[0],
                reason: format!(
                    "the range {}..{} must be finite with LO <= HI and LO {} 0",
                    r[0],
                    r[1],
                    if positive { ">" } else { ">=" }
                ),
            })
        }
    };
    check("K", b.gain, false)?;
    check("T1", b.t1, true)?;
    if let Some(t2) = b.t2 {
        check("T2", t2, true)?;
    }
    check("tau", b.delay, false)?;
    if b.gain[0] <= 0.0 && b.gain[1] >= 0.0 {
        return Err(DesignError::InvalidArgument {
            name: "K",
            value: b.gain[0],
            reason: "the gain range must not contain 0 (a sign change of the plant)".into(),
        });
    }
    let n = match grid {
        None => 2,
        Some(n) if n >= 2 => n,
        Some(n) => {
            return Err(DesignError::InvalidArgument {
                name: "grid",
                value: n as f64,
                reason: "at least 2 values per axis".into(),
            })
        }
    };
    let ks = axis(b.gain, n);
    let t1s = axis(b.t1, n);
    let t2s: Vec<Option<f64>> = match b.t2 {
        Some(r) => axis(r, n).into_iter().map(Some).collect(),
        None => vec![None],
    };
    let taus = axis(b.delay, n);
    let count = ks.len() * t1s.len() * t2s.len() * taus.len();
    if count > 20_000 {
        return Err(DesignError::InvalidArgument {
            name: "grid",
            value: n as f64,
            reason: format!("{count} members; at most 20000"),
        });
    }
    let mid = |r: [f64; 2]| 0.5 * (r[0] + r[1]);
    let name = |k: f64, t1: f64, t2: Option<f64>, tau: f64| {
        format!(
            "K={},T1={},{}tau={}",
            sig6(k),
            sig6(t1),
            t2.map(|v| format!("T2={},", sig6(v))).unwrap_or_default(),
            sig6(tau)
        )
    };
    let (ck, ct1, ct2, ctau) = (mid(b.gain), mid(b.t1), b.t2.map(mid), mid(b.delay));
    let mut out = vec![("centre".to_string(), sopdt(ck, ct1, ct2, ctau)?)];
    let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
    for &k in &ks {
        for &t1 in &t1s {
            for &t2 in &t2s {
                for &tau in &taus {
                    let is_centre = near(k, ck)
                        && near(t1, ct1)
                        && t2.zip(ct2).is_none_or(|(a, b)| near(a, b))
                        && near(tau, ctau);
                    if !is_centre {
                        out.push((name(k, t1, t2, tau), sopdt(k, t1, t2, tau)?));
                    }
                }
            }
        }
    }
    Ok(out)
}

/// What happened to one candidate PI of [`robust_tune_pi`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CandidateStatus {
    /// Every member stable, within the margins, and settled.
    Ok,
    /// No PI with `K_p >= 0`, `K_i > 0` meets the condition on the nominal plant.
    Infeasible,
    /// Some member's loop is unstable (or its stability or margins cannot be decided).
    Unstable,
    /// Stable on every member, but some member's phase or gain margin is below the bound.
    Margins,
    /// Some member did not settle within the longest horizon tried.
    NotSettled,
    /// Given up: one member's settling time already exceeds twice the best worst case so far.
    Pruned,
}

/// One candidate of the robust tuning: the PI of the phase-margin condition on the nominal
/// plant at `(wc, design_pm_deg)`, judged on every member.
#[derive(Clone, Debug, Serialize)]
pub struct Candidate {
    /// Crossover of the condition on the nominal plant (rad/s).
    pub wc: f64,
    /// Phase margin asked of the nominal plant (degrees).
    pub design_pm_deg: f64,
    /// Proportional gain (NaN when infeasible).
    pub kp: f64,
    /// Integral gain (NaN when infeasible).
    pub ki: f64,
    /// Outcome.
    pub status: CandidateStatus,
    /// Least phase margin over the members (degrees), when every loop is stable.
    pub min_phase_margin_deg: Option<f64>,
    /// Least gain margin over the members, when every loop is stable (`None`: infinite).
    pub min_gain_margin: Option<f64>,
    /// Largest settling time over the members (s), when all settled.
    pub worst_settling_time_s: Option<f64>,
    /// True when the worst case comes from the accurate re-simulation.
    pub refined: bool,
}

/// A member of the set that rejects candidates of [`robust_tune_pi`]: how many, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockingMember {
    /// The member's name.
    pub name: String,
    /// Candidates (with a PI that meets the nominal condition) whose loop on this member is
    /// unstable or below a margin.
    pub rejects: usize,
    /// Of those, unstable on it.
    pub unstable: usize,
    /// Of those, stable with a phase margin below the bound.
    pub phase_margin_below: usize,
    /// Of those, stable with a gain margin below the bound (phase margin kept).
    pub gain_margin_below: usize,
    /// Candidates that this member alone rejects (every other member within the margins):
    /// how many the grid would admit without it.
    pub alone: usize,
}

/// The text of the blocking members for [`DesignError::NoRobustCandidate`].
pub(crate) fn describe_blocking(b: &[BlockingMember], candidates: usize) -> String {
    if b.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = b
        .iter()
        .map(|m| {
            let mut why = Vec::new();
            for (n, what) in [
                (m.unstable, "unstable"),
                (m.phase_margin_below, "PM below"),
                (m.gain_margin_below, "GM below"),
            ] {
                if n > 0 {
                    why.push(format!("{what} on {n}"));
                }
            }
            format!(
                "`{}` rejects {} of {candidates} ({}; alone on {})",
                m.name,
                m.rejects,
                why.join(", "),
                m.alone
            )
        })
        .collect();
    format!("; the members that block most: {}", parts.join("; "))
}

/// Bounds and grids of [`robust_tune_pi`].
#[derive(Clone, Debug)]
pub struct RobustTuneOptions {
    /// Phase margin required on every member (degrees).
    pub phase_margin_deg: f64,
    /// Gain margin required on every member (ratio), if any.
    pub gain_margin: Option<f64>,
    /// Settling band (fraction of the step).
    pub band: f64,
    /// Crossovers of the condition on the nominal plant (rad/s).
    pub wcs: Vec<f64>,
    /// Phase margins asked of the nominal plant (degrees), e.g. `PM, PM + 5, ..., PM + 30`.
    pub design_pms_deg: Vec<f64>,
}

/// The result of [`robust_tune_pi`].
#[derive(Clone, Debug, Serialize)]
pub struct RobustTuning {
    /// The chosen PI (its `wc` is the crossover of the condition on the nominal plant).
    pub best: Pi,
    /// The phase margin it was designed for on the nominal plant (degrees).
    pub design_pm_deg: f64,
    /// Its worst-case settling time (s), accurate re-simulation.
    pub worst_settling_time_s: f64,
    /// Every candidate.
    pub candidates: Vec<Candidate>,
    /// The chosen PI evaluated over the set ([`evaluate`]).
    pub report: RobustReport,
    /// Per member, the horizon of the chosen PI's accurate simulation (s; step
    /// `horizon/2000`), reused by [`refine_robust_pi`].
    pub horizons_s: Vec<f64>,
}

/// Robust PI tuning: the least worst-case settling time over `plants` subject to a phase
/// margin `>= PM` (and a gain margin `>= GM`) on **every** member.
///
/// # Method
///
/// The search space is the two-parameter family of PIs given by the phase-margin condition
/// (paper 001, eq. 15; [`crate::tune::pi_at_crossover`]) on the `nominal` plant,
/// `C(j w_c) G_0(j w_c) = e^{j(-pi + phi)}`, over the grid `w_c in wcs` and
/// `phi in design_pms_deg` (asking the nominal plant for *more* margin than required, so
/// that the other members keep at least `PM`). Each candidate is judged on every member
/// `G_i`: stability (Nyquist count), `min_i PM_i >= PM - 1e-6°` and `min_i GM_i >= GM`
/// ([`crate::margins`], an absent crossover counts as infinite margin); then the settling
/// time of every member's closed-loop step (one run at `t_end/1000`, horizon
/// `3 (tau_i + 2 pi/w_c)` doubled up to 3 times), the objective being `max_i T_s,i`. The
/// best [`crate::tune::REFINED`] feasible candidates are re-simulated accurately on every
/// member (horizon `max(3 (tau_i + 2 pi/w_c), 3 T_s,i)`, the `t_end/4000` pass of
/// [`crate::closed_loop::closed_loop_step`] at `dt = t_end/2000`, whose settling time it
/// equals; the coarse pass only fed its error estimate) and the least worst case is chosen. With one member and `design_pms_deg = [PM]` this is
/// exactly [`crate::tune::tune_pi`] (plus the margin check). The optimum is a grid point;
/// [`refine_robust_pi`] searches between the neighbouring grid points.
pub fn robust_tune_pi(
    nominal: &Tf,
    plants: &[(String, Tf)],
    opts: &RobustTuneOptions,
) -> Result<RobustTuning, DesignError> {
    use crate::tune::{evaluate_checked as settle, horizon, pi_at_crossover, PointStatus, REFINED};
    if plants.is_empty() {
        return Err(DesignError::InvalidArgument {
            name: "plants",
            value: 0.0,
            reason: "the set is empty".into(),
        });
    }
    if opts.wcs.is_empty() || opts.design_pms_deg.is_empty() {
        return Err(DesignError::InvalidArgument {
            name: "wc grid",
            value: 0.0,
            reason: "no crossover frequencies or design phase margins to search".into(),
        });
    }
    if !(opts.band > 0.0 && opts.band < 1.0) {
        return Err(DesignError::InvalidArgument {
            name: "band",
            value: opts.band,
            reason: "a fraction of the step size in (0, 1), e.g. 0.05".into(),
        });
    }
    let pm_req = opts.phase_margin_deg;
    let gm_req = opts.gain_margin.unwrap_or(0.0);
    let mut cands: Vec<Candidate> = Vec::new();
    let mut fast_ts: Vec<Vec<f64>> = Vec::new();
    let mut best_fast = f64::INFINITY;
    // Per member: candidates it rejects (unstable, PM below, GM below) and rejects alone.
    let mut rejected = vec![[0usize; 4]; plants.len()];
    for &phi in &opts.design_pms_deg {
        for &wc in &opts.wcs {
            let mut cand = Candidate {
                wc,
                design_pm_deg: phi,
                kp: f64::NAN,
                ki: f64::NAN,
                status: CandidateStatus::Infeasible,
                min_phase_margin_deg: None,
                min_gain_margin: None,
                worst_settling_time_s: None,
                refined: false,
            };
            let mut ts_members = Vec::new();
            let pi = match pi_at_crossover(nominal, wc, phi) {
                Ok(p) => p,
                Err(DesignError::InfeasiblePi { .. }) => {
                    cands.push(cand);
                    fast_ts.push(ts_members);
                    continue;
                }
                Err(e) => return Err(e),
            };
            cand.kp = pi.kp;
            cand.ki = pi.ki;
            let c = pi.tf();
            // The members in parallel (rayon), the results read in the members' order: the
            // same decisions as one pass over them.
            let checks: Vec<Option<(f64, f64)>> = plants
                .par_iter()
                .map(|(_, g)| {
                    let l = c.mul(g);
                    if !matches!(closed_loop_rhp_poles(&l), Ok(0)) {
                        return None;
                    }
                    margins(&l).ok().map(|mg| {
                        (
                            mg.phase_margin_deg.unwrap_or(f64::INFINITY),
                            mg.gain_margin.unwrap_or(f64::INFINITY),
                        )
                    })
                })
                .collect();
            let verdicts: Vec<Option<usize>> = checks
                .iter()
                .map(|chk| match chk {
                    None => Some(0),
                    Some((pm, _)) if *pm < pm_req - 1e-6 => Some(1),
                    Some((_, gm)) if *gm < gm_req => Some(2),
                    Some(_) => None,
                })
                .collect();
            let n_reject = verdicts.iter().flatten().count();
            for (r, v) in rejected.iter_mut().zip(&verdicts) {
                if let Some(k) = v {
                    r[*k] += 1;
                    if n_reject == 1 {
                        r[3] += 1;
                    }
                }
            }
            let (mut min_pm, mut min_gm, mut stable) = (f64::INFINITY, f64::INFINITY, true);
            for chk in &checks {
                match chk {
                    Some((pm, gm)) => {
                        min_pm = min_pm.min(*pm);
                        min_gm = min_gm.min(*gm);
                    }
                    None => {
                        stable = false;
                        break;
                    }
                }
            }
            if !stable {
                cand.status = CandidateStatus::Unstable;
            } else {
                cand.min_phase_margin_deg = Some(min_pm).filter(|v| v.is_finite());
                cand.min_gain_margin = Some(min_gm).filter(|v| v.is_finite());
                if min_pm < pm_req - 1e-6 || min_gm < gm_req {
                    cand.status = CandidateStatus::Margins;
                } else {
                    cand.status = CandidateStatus::Ok;
                    let settled: Vec<_> = plants
                        .par_iter()
                        // Every loop is stable: counted by the check above.
                        .map(|(_, g)| settle(g, &pi, opts.band))
                        .collect();
                    for r in settled {
                        match r {
                            (PointStatus::Ok, Some(m)) => {
                                let ts = m.settling_time_s.unwrap_or(f64::INFINITY);
                                ts_members.push(ts);
                                if ts > 2.0 * best_fast {
                                    cand.status = CandidateStatus::Pruned;
                                    break;
                                }
                            }
                            (PointStatus::NotSettled, _) => {
                                cand.status = CandidateStatus::NotSettled;
                                break;
                            }
                            _ => {
                                cand.status = CandidateStatus::Unstable;
                                break;
                            }
                        }
                    }
                    if cand.status == CandidateStatus::Ok {
                        let w = ts_members.iter().cloned().fold(0.0, f64::max);
                        cand.worst_settling_time_s = Some(w);
                        best_fast = best_fast.min(w);
                    }
                }
            }
            cands.push(cand);
            fast_ts.push(ts_members);
        }
    }
    let mut order: Vec<usize> = (0..cands.len())
        .filter(|&i| cands[i].status == CandidateStatus::Ok)
        .collect();
    if order.is_empty() {
        let mut blocking: Vec<BlockingMember> = plants
            .iter()
            .zip(&rejected)
            .filter(|(_, r)| r[0] + r[1] + r[2] > 0)
            .map(|((name, _), r)| BlockingMember {
                name: name.clone(),
                rejects: r[0] + r[1] + r[2],
                unstable: r[0],
                phase_margin_below: r[1],
                gain_margin_below: r[2],
                alone: r[3],
            })
            .collect();
        blocking.sort_by(|a, b| b.rejects.cmp(&a.rejects).then(b.alone.cmp(&a.alone)));
        blocking.truncate(3);
        return Err(DesignError::NoRobustCandidate {
            candidates: cands.len(),
            phase_margin_deg: pm_req,
            gain_margin: opts.gain_margin,
            blocking,
        });
    }
    order.sort_by(|&a, &b| {
        cands[a]
            .worst_settling_time_s
            .partial_cmp(&cands[b].worst_settling_time_s)
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut chosen: Option<(f64, usize, f64, Vec<f64>)> = None;
    'cand: for &i in order.iter().take(REFINED) {
        let pi = Pi {
            kp: cands[i].kp,
            ki: cands[i].ki,
            wc: cands[i].wc,
        };
        let (mut worst, mut t_max) = (0.0f64, 0.0f64);
        let n = plants.len();
        let mut t_ends = vec![0.0; n];
        for (j, (_, g)) in plants.iter().enumerate() {
            t_ends[j] = horizon(g, pi.wc).max(3.0 * fast_ts[i][j]);
        }
        // The members slowest first (by the screening), a few at a time in parallel: a
        // candidate stops as soon as one member settles no sooner than the chosen one's
        // worst case, which it then cannot beat (`worst < chosen` below) — the optimum is
        // that of the full pass, found with far fewer accurate simulations.
        let mut by_slowest: Vec<usize> = (0..n).collect();
        by_slowest.sort_by(|&a, &b| fast_ts[i][b].total_cmp(&fast_ts[i][a]));
        let bound = chosen.as_ref().map(|c| c.0);
        let c = pi.tf();
        let batch = 2 * rayon::current_num_threads().max(1);
        for chunk in by_slowest.chunks(batch) {
            let runs: Vec<_> = chunk
                .par_iter()
                .map(|&j| {
                    let g = &plants[j].1;
                    // Stable on every member: checked by the screening above.
                    crate::closed_loop::settling_metrics_checked(
                        g,
                        &c,
                        t_ends[j],
                        t_ends[j] / 2000.0,
                        opts.band,
                    )
                })
                .collect();
            for (&j, run) in chunk.iter().zip(runs) {
                let m = run?;
                let Some(ts) = m.settling_time_s else {
                    continue 'cand;
                };
                if bound.is_some_and(|b| ts >= b) {
                    continue 'cand;
                }
                worst = worst.max(ts);
                t_max = t_max.max(t_ends[j]);
            }
        }
        cands[i].worst_settling_time_s = Some(worst);
        cands[i].refined = true;
        if chosen.as_ref().is_none_or(|c| worst < c.0) {
            chosen = Some((worst, i, t_max, t_ends));
        }
    }
    let (worst, i, t_max, horizons_s) = chosen.ok_or(DesignError::InvalidArgument {
        name: "wc grid",
        value: opts.wcs.len() as f64,
        reason: "no feasible candidate settles when simulated accurately".into(),
    })?;
    let best = Pi {
        kp: cands[i].kp,
        ki: cands[i].ki,
        wc: cands[i].wc,
    };
    let report = evaluate(&best.tf(), plants, t_max, opts.band)?;
    Ok(RobustTuning {
        best,
        design_pm_deg: cands[i].design_pm_deg,
        worst_settling_time_s: worst,
        candidates: cands,
        report,
        horizons_s,
    })
}

/// A point simulated by [`refine_robust_pi`].
#[derive(Clone, Debug, Serialize)]
pub struct RefinedCandidate {
    /// Crossover of the condition on the nominal plant (rad/s).
    pub wc: f64,
    /// Phase margin asked of the nominal plant (degrees).
    pub design_pm_deg: f64,
    /// Proportional gain (NaN when infeasible).
    pub kp: f64,
    /// Integral gain (NaN when infeasible).
    pub ki: f64,
    /// Outcome (never [`CandidateStatus::Pruned`]: every member is simulated).
    pub status: CandidateStatus,
    /// Least phase margin over the members (degrees), when every loop is stable.
    pub min_phase_margin_deg: Option<f64>,
    /// Least gain margin over the members, when every loop is stable (`None`: infinite).
    pub min_gain_margin: Option<f64>,
    /// Largest settling time over the members (s), when feasible and all settled.
    pub worst_settling_time_s: Option<f64>,
    /// Index of the member with the largest settling time.
    pub worst_member: Option<usize>,
}

/// The located change next to the refined robust optimum, along the axis of the last line
/// search that moved or confirmed it: a jump of the worst settling time, another member
/// becoming the worst, or a margin constraint becoming active.
#[derive(Clone, Debug, Serialize)]
pub struct RobustBoundary {
    /// `"wc"` or `"design_pm"`.
    pub axis: &'static str,
    /// The last point on the optimum's side, `[w_c, design PM]`.
    pub before: [f64; 2],
    /// The first point past it.
    pub after: [f64; 2],
    /// What is past it.
    pub status_after: CandidateStatus,
    /// Worst settling time past it (s), when feasible.
    pub worst_settling_time_after_s: Option<f64>,
}

/// The result of [`refine_robust_pi`].
#[derive(Clone, Debug, Serialize)]
pub struct RobustRefinement {
    /// The refined PI (its `wc` is the crossover of the condition on the nominal plant).
    pub best: Pi,
    /// The design phase margin of the refined PI (degrees).
    pub design_pm_deg: f64,
    /// Its worst-case settling time (s).
    pub worst_settling_time_s: f64,
    /// True when a feasible point of lower worst case than the grid optimum was found.
    pub improved: bool,
    /// The interval of `w_c` searched (the grid points next to the grid optimum).
    pub wc_interval: [f64; 2],
    /// The interval of design phase margins searched.
    pub design_pm_interval: [f64; 2],
    /// Tolerance on `w_c` (rad/s).
    pub wc_tolerance: f64,
    /// Tolerance on the design phase margin (degrees).
    pub design_pm_tolerance: f64,
    /// Points simulated on every member (the grid optimum included).
    pub evaluations: usize,
    /// Passes of the coordinate search (each a line along `w_c` then along the design PM).
    pub passes: usize,
    /// Ridge steps taken (moves along a boundary that runs obliquely in the plane).
    pub ridge_steps: usize,
    /// The change located next to the refined optimum, when it sits at one.
    pub boundary: Option<RobustBoundary>,
    /// Every point simulated, in the order of evaluation.
    pub points: Vec<RefinedCandidate>,
    /// The refined PI evaluated over the set ([`evaluate`]).
    pub report: RobustReport,
}

fn neighbours(grid: &[f64], x0: f64) -> [f64; 2] {
    let lo =
        grid.iter()
            .copied()
            .filter(|&v| v < x0)
            .fold(x0, |m, v| if m == x0 || v > m { v } else { m });
    let hi =
        grid.iter()
            .copied()
            .filter(|&v| v > x0)
            .fold(x0, |m, v| if m == x0 || v < m { v } else { m });
    [lo, hi]
}

/// Refinement of the optimum of [`robust_tune_pi`] between the neighbouring grid points, in
/// the plane `(w_c, design PM)`.
///
/// # Method
///
/// A coordinate search: a line search along `w_c` (design PM fixed) on the interval between
/// the grid's neighbours of the optimum's `w_c`, then along the design PM (`w_c` fixed) on
/// the interval between the neighbours of its design PM; repeated (the intervals stay the
/// grid's) until a pass leaves the design PM unchanged, at most 4 passes; then, if the point sits
/// on a located boundary, a *ridge step* (below) and the coordinate search again from its
/// result, at most 2 ridge steps. Each line search is the one of
/// [`crate::tune::refine_tune_pi`] (scan, bisection on the location of a change of piece,
/// golden section on the smooth part, tolerances `relative_tolerance` times the optimum's
/// `w_c` and design PM). The objective is the worst settling time over the members; it is
/// infinite where the PI is infeasible, some loop is unstable, some member's phase or gain
/// margin is below the bound (the same test as the grid), or some member has not settled.
/// A point's piece is the worst member and the number of band-edge crossings of its
/// response, so the search also locates where another member becomes the worst (a kink,
/// where min-max optima often sit) and where a margin constraint becomes active.
///
/// Such a boundary usually runs obliquely in the plane, and a coordinate search stalls on
/// it (each axis alone goes up). The ridge step locates the boundary again (a line search
/// along the axis it was found on) at the other coordinate `+- 1/8` of its interval, fits a
/// parabola to the worst case along the boundary against that coordinate, locates the
/// boundary at the vertex, and restarts from the best of these points if it is better.
///
/// Every point is simulated on every member with the step-halving simulation at the
/// horizon and step of that member's accurate simulation at the grid optimum
/// ([`RobustTuning::horizons_s`]), so the grid optimum's worst case is reproduced exactly
/// and the refined one is never above it. With one member and a single design PM it is
/// [`crate::tune::refine_tune_pi`] (plus the margin check).
pub fn refine_robust_pi(
    nominal: &Tf,
    plants: &[(String, Tf)],
    opts: &RobustTuneOptions,
    t: &RobustTuning,
    ropts: &crate::tune::RefineOptions,
) -> Result<RobustRefinement, DesignError> {
    use crate::tune::{band_crossings, pi_at_crossover, refine_line, Probe};
    ropts.check()?;
    if t.horizons_s.len() != plants.len() {
        return Err(DesignError::InvalidArgument {
            name: "plants",
            value: plants.len() as f64,
            reason: format!(
                "the tuning was done on {} members, not on this set",
                t.horizons_s.len()
            ),
        });
    }
    let pm_req = opts.phase_margin_deg;
    let gm_req = opts.gain_margin.unwrap_or(0.0);
    let band = opts.band;
    let wc_interval = neighbours(&opts.wcs, t.best.wc);
    let design_pm_interval = neighbours(&opts.design_pms_deg, t.design_pm_deg);
    let wc_tol = ropts.relative_tolerance * t.best.wc;
    let pm_tol = ropts.relative_tolerance * t.design_pm_deg;
    let mut points: Vec<(RefinedCandidate, Option<(usize, usize)>)> = Vec::new();
    let mut eval = |wc: f64, phi: f64| -> Result<Probe, DesignError> {
        let probe = |c: &RefinedCandidate, piece| Probe {
            value: c.worst_settling_time_s.unwrap_or(f64::INFINITY),
            piece,
        };
        if let Some((c, piece)) = points
            .iter()
            .find(|(c, _)| c.wc == wc && c.design_pm_deg == phi)
        {
            return Ok(probe(c, *piece));
        }
        let mut c = RefinedCandidate {
            wc,
            design_pm_deg: phi,
            kp: f64::NAN,
            ki: f64::NAN,
            status: CandidateStatus::Infeasible,
            min_phase_margin_deg: None,
            min_gain_margin: None,
            worst_settling_time_s: None,
            worst_member: None,
        };
        let mut piece = None;
        match pi_at_crossover(nominal, wc, phi) {
            Err(DesignError::InfeasiblePi { .. }) => {}
            Err(e) => return Err(e),
            Ok(pi) => {
                c.kp = pi.kp;
                c.ki = pi.ki;
                let ctf = pi.tf();
                let (mut min_pm, mut min_gm, mut stable) = (f64::INFINITY, f64::INFINITY, true);
                for (_, g) in plants {
                    let l = ctf.mul(g);
                    match (matches!(closed_loop_rhp_poles(&l), Ok(0)), margins(&l)) {
                        (true, Ok(mg)) => {
                            min_pm = min_pm.min(mg.phase_margin_deg.unwrap_or(f64::INFINITY));
                            min_gm = min_gm.min(mg.gain_margin.unwrap_or(f64::INFINITY));
                        }
                        _ => {
                            stable = false;
                            break;
                        }
                    }
                }
                if !stable {
                    c.status = CandidateStatus::Unstable;
                } else {
                    c.min_phase_margin_deg = Some(min_pm).filter(|v| v.is_finite());
                    c.min_gain_margin = Some(min_gm).filter(|v| v.is_finite());
                    if min_pm < pm_req - 1e-6 || min_gm < gm_req {
                        c.status = CandidateStatus::Margins;
                    } else {
                        c.status = CandidateStatus::Ok;
                        let mut worst: Option<(f64, usize, usize)> = None;
                        for (j, (_, g)) in plants.iter().enumerate() {
                            let h = t.horizons_s[j];
                            match closed_loop_metrics(g, &ctf, h, h / 2000.0, band) {
                                Ok((r, m)) => match m.settling_time_s {
                                    Some(ts) => {
                                        if worst.is_none_or(|w| ts > w.0) {
                                            let n = band_crossings(&r.y, r.final_value, band);
                                            worst = Some((ts, j, n));
                                        }
                                    }
                                    None => {
                                        c.status = CandidateStatus::NotSettled;
                                        break;
                                    }
                                },
                                Err(
                                    DesignError::Unstable { .. } | DesignError::Undecided { .. },
                                ) => {
                                    c.status = CandidateStatus::Unstable;
                                    break;
                                }
                                Err(e) => return Err(e),
                            }
                        }
                        if c.status == CandidateStatus::Ok {
                            if let Some((ts, j, n)) = worst {
                                c.worst_settling_time_s = Some(ts);
                                c.worst_member = Some(j);
                                piece = Some((j, n));
                            }
                        }
                    }
                }
            }
        }
        let p = probe(&c, piece);
        points.push((c, piece));
        Ok(p)
    };
    let (mut wc, mut phi) = (t.best.wc, t.design_pm_deg);
    let mut value = eval(wc, phi)?.value;
    let mut boundary: Option<RobustBoundary> = None;
    let (mut passes, mut ridge_steps) = (0, 0);
    let n = ropts.scan_intervals;
    loop {
        for _ in 0..4 {
            passes += 1;
            let before = (wc, phi);
            let line = refine_line(
                &mut |w| eval(w, phi),
                wc_interval[0],
                wc_interval[1],
                wc,
                wc_tol,
                n,
                true,
            )?;
            if line.value < value {
                wc = line.x;
                value = line.value;
            }
            let wc_jump = line
                .jump
                .filter(|_| line.x == wc)
                .map(|(a, b)| ("wc", [a, phi], [b, phi]));
            let line = refine_line(
                &mut |p| eval(wc, p),
                design_pm_interval[0],
                design_pm_interval[1],
                phi,
                pm_tol,
                n,
                true,
            )?;
            if line.value < value {
                phi = line.x;
                value = line.value;
            }
            let pm_jump = line
                .jump
                .filter(|_| line.x == phi)
                .map(|(a, b)| ("design_pm", [wc, a], [wc, b]));
            // The change next to the current point: the design-PM line's, else the w_c
            // line's if the design PM has not moved since.
            boundary =
                pm_jump
                    .or(wc_jump.filter(|j| j.1[1] == phi))
                    .map(|(axis, before, after)| RobustBoundary {
                        axis,
                        before,
                        after,
                        status_after: CandidateStatus::Infeasible,
                        worst_settling_time_after_s: None,
                    });
            // A w_c line at an unchanged design PM would repeat the one just done.
            if phi == before.1 {
                break;
            }
        }
        // Ridge step (see the docs): `i` is the axis the boundary was located along, `o`
        // the other one.
        let Some(i) = boundary.as_ref().map(|b| usize::from(b.axis != "wc")) else {
            break;
        };
        let o = 1 - i;
        let intervals = [wc_interval, design_pm_interval];
        let tols = [wc_tol, pm_tol];
        let width = intervals[o][1] - intervals[o][0];
        if ridge_steps >= 2 || width <= tols[o] || width.is_nan() {
            break;
        }
        ridge_steps += 1;
        let h = width / 8.0;
        let inner_half = (intervals[i][1] - intervals[i][0]) / 8.0;
        let x = [wc, phi];
        // The boundary at the outer coordinate q, searched within 1/8 of the inner interval
        // either side of the predicted location: (q, location, worst case), or None.
        let mut locate = |q: f64, centre: f64| -> Result<Option<(f64, f64, f64)>, DesignError> {
            let c = centre.clamp(intervals[i][0], intervals[i][1]);
            let line = refine_line(
                &mut |v| {
                    let mut y = [0.0; 2];
                    y[o] = q;
                    y[i] = v;
                    eval(y[0], y[1])
                },
                (c - inner_half).max(intervals[i][0]),
                (c + inner_half).min(intervals[i][1]),
                c,
                tols[i],
                4,
                false,
            )?;
            Ok(line.value.is_finite().then_some((q, line.x, line.value)))
        };
        let mut ridge = vec![(x[o], x[i], value)];
        let inside =
            |q: f64| q >= intervals[o][0] - 0.5 * tols[o] && q <= intervals[o][1] + 0.5 * tols[o];
        let mut dir = 0.0;
        for d in [-1.0, 1.0] {
            if inside(x[o] + d * h) {
                if let Some(r) = locate(x[o] + d * h, x[i])? {
                    if r.2 < ridge.iter().map(|r| r.2).fold(f64::INFINITY, f64::min) {
                        dir = d;
                    }
                    ridge.push(r);
                }
            }
        }
        // Walk along the improving direction while the worst case decreases (each location
        // predicted from the last two), at most 6 more points; where the boundary is lost
        // (infeasible, or not found near the prediction), halve the last step up to 4 times.
        if dir != 0.0 {
            let mut along: Vec<_> = ridge
                .iter()
                .copied()
                .filter(|r| (r.0 - x[o]) * dir >= 0.0)
                .collect();
            along.sort_by(|a, b| ((a.0 - x[o]) * dir).total_cmp(&((b.0 - x[o]) * dir)));
            let (mut prev, mut last) = (along[along.len() - 2], along[along.len() - 1]);
            let predict = |prev: (f64, f64, f64), last: (f64, f64, f64), q: f64| {
                last.1 + (last.1 - prev.1) / (last.0 - prev.0) * (q - last.0)
            };
            let mut lost = None;
            for _ in 0..6 {
                let q = last.0 + dir * h;
                if !inside(q) {
                    break;
                }
                match locate(q, predict(prev, last, q))? {
                    Some(r) => {
                        ridge.push(r);
                        if r.2 >= last.2 {
                            break;
                        }
                        (prev, last) = (last, r);
                    }
                    None => {
                        lost = Some(q);
                        break;
                    }
                }
            }
            if let Some(mut q_bad) = lost {
                for _ in 0..4 {
                    let q = 0.5 * (last.0 + q_bad);
                    match locate(q, predict(prev, last, q))? {
                        Some(r) if r.2 < last.2 => {
                            ridge.push(r);
                            (prev, last) = (last, r);
                        }
                        Some(r) => {
                            ridge.push(r);
                            q_bad = q;
                        }
                        None => q_bad = q,
                    }
                }
            }
        }
        // Parabola through the best ridge point and its neighbours in the outer coordinate.
        ridge.sort_by(|a, b| a.0.total_cmp(&b.0));
        let k = (0..ridge.len()).fold(0, |k, j| if ridge[j].2 < ridge[k].2 { j } else { k });
        if k > 0 && k + 1 < ridge.len() {
            let ((p0, b0, f0), (p1, b1, f1), (p2, _, f2)) = (ridge[k - 1], ridge[k], ridge[k + 1]);
            let den = (p1 - p0) * (f1 - f2) - (p1 - p2) * (f1 - f0);
            let v =
                p1 - 0.5 * ((p1 - p0).powi(2) * (f1 - f2) - (p1 - p2).powi(2) * (f1 - f0)) / den;
            if v.is_finite() && v > p0 && v < p2 && (v - p1).abs() > tols[o] {
                let predicted = b0 + (b1 - b0) / (p1 - p0) * (v - p0);
                if let Some(r) = locate(v, predicted)? {
                    ridge.push(r);
                }
            }
        }
        let best = ridge
            .iter()
            .copied()
            .fold(ridge[0], |b, r| if r.2 < b.2 { r } else { b });
        if best.2 < value {
            let mut y = [0.0; 2];
            y[o] = best.0;
            y[i] = best.1;
            (wc, phi, value) = (y[0], y[1], best.2);
        } else {
            break;
        }
    }
    let improved = value < t.worst_settling_time_s && (wc, phi) != (t.best.wc, t.design_pm_deg);
    let find = |w: f64, p: f64| {
        points
            .iter()
            .map(|(c, _)| c)
            .find(|c| c.wc == w && c.design_pm_deg == p)
    };
    if let Some(b) = boundary.as_mut() {
        if let Some(c) = find(b.after[0], b.after[1]) {
            b.status_after = c.status;
            b.worst_settling_time_after_s = c.worst_settling_time_s;
        }
    }
    let (best, design_pm_deg, worst_settling_time_s, report) = if improved {
        let c = find(wc, phi).expect("the refined point was evaluated");
        let best = Pi {
            kp: c.kp,
            ki: c.ki,
            wc,
        };
        let t_max = t.horizons_s.iter().copied().fold(0.0, f64::max);
        let report = evaluate(&best.tf(), plants, t_max, band)?;
        (best, phi, value, report)
    } else {
        (
            t.best,
            t.design_pm_deg,
            t.worst_settling_time_s,
            t.report.clone(),
        )
    };
    Ok(RobustRefinement {
        best,
        design_pm_deg,
        worst_settling_time_s,
        improved,
        wc_interval,
        design_pm_interval,
        wc_tolerance: wc_tol,
        design_pm_tolerance: pm_tol,
        evaluations: points.len(),
        passes,
        ridge_steps,
        boundary,
        points: points.into_iter().map(|(c, _)| c).collect(),
        report,
    })
}
