//! Cross structures: undershot gates and overshot weirs, with the flow regime reported.
//!
//! Heads are measured above the sill (gate) or crest (weir): `h1 = z_up - z_sill`,
//! `h2 = z_down - z_sill`. Flow goes from the higher level to the lower; a reversed head
//! gives the mirrored law with a negative flow.
//!
//! **Gate, orifice law** ([`GateLaw::Orifice`], the check gates of the ASCE canals,
//! Clemmens et al. 1998): with the effective opening `a = min(W, h1)` (a gate lifted out of
//! the water does not touch the flow),
//!
//! ```text
//! Q = Cd L a sqrt(2 g (h1 - max(h2, Cc a)))
//! ```
//!
//! free while the tailwater is below the contracted jet (`h2 < Cc a`), submerged above it.
//! The law is continuous across both the free/submerged switch and `W = h1`, which keeps
//! Newton's method of the solver on one smooth surface.
//!
//! **Gate, SIC CEM88(V)** ([`GateLaw::Cem88`], the SIC software's documentation,
//! <https://sic.g-eau.fr/CEM88-V-Weir-Undershot-gate-small?lang=en>): weir flow
//! `Q = k_F mu_F L sqrt(2g) h1^1.5` when `h1 < W` (`mu_F = mu0 - 0.08`); gate flow
//! `Q = L sqrt(2g) (k_F mu h1^1.5 - k_F1 mu1 (h1 - W)^1.5)` with
//! `mu = mu0 - 0.08/(h1/W)`, `mu1 = mu0 - 0.08/(h1/W - 1)`. The submergence factor is
//! `k_F = 1` while `h2/h1 <= alpha`, else with `x = sqrt(1 - h2/h1)`, `beta = 2.6 - 2 alpha`:
//! `k_F = 1 - (1 - x/sqrt(1 - alpha))^beta` for `x > 0.2`, `5x (1 - (1 - 0.2/sqrt(1-alpha))^beta)`
//! otherwise; `alpha = 0.75` for the weir, `alpha = 1 - 0.14 h2/W` bounded to `[0.4, 0.75]`
//! for the gate. Partly submerged (`h2 <= W`): `k_F1 = 1`. Totally submerged (`h2 > W`):
//! `k_F1` is the same factor for the heads `h1 - W`, `h2 - W` with
//! `alpha1 = 1 - 0.14 (h2 - W)/W` (our reading of the SIC page, which the reference does not
//! copy: unverified, check the original before quoting it).
//!
//! **Weir** ([`Structure::Weir`]): the CEM88(V) weir law with coefficient `mu`
//! (`Q = k_F mu L sqrt(2g) h1^1.5`, `alpha = 0.75`). Its control is the crest elevation
//! (an overshot gate).
//!
//! **Regularisation near zero head.** Every law above has a factor `sqrt(dh)` in the head
//! drop `dh` across the structure (`h1 - h2` submerged, `1 - h2/h1` in `k_F`), whose
//! derivative is unbounded as the levels meet: Newton's method then stalls (a pool seiching
//! against its tail level, a gate closing). Below the small head [`REGULAR_HEAD_M`] `d`,
//! `sqrt(dh)` is replaced by the odd cubic
//!
//! ```text
//! s(dh) = sqrt(d) (5/4 x - 1/4 x^3),   x = dh / d,   |dh| < d
//! ```
//!
//! equal to `sqrt(d)` with slope `1/(2 sqrt(d))` at `dh = d` (continuous with its
//! derivative), linear at `dh = 0` with the finite slope `5/(4 sqrt(d))`, and odd, so that
//! the flow reverses smoothly through zero when the downstream level rises above the upstream
//! one (the mirrored law). The flow changes only while the head drop is below `d` (1 mm);
//! [`regular_sqrt`] is the function.

use crate::error::{positive, CanalError};
use crate::section::G;

/// The discharge law of an undershot gate.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum GateLaw {
    /// `Q = Cd L a sqrt(2g (h1 - max(h2, Cc a)))`, `a = min(W, h1)`.
    Orifice {
        /// Discharge coefficient Cd (about 0.6; 0.61 is a common default).
        cd: f64,
        /// Contraction coefficient Cc of the jet (0.611 for a sharp edge, ISO 13550).
        cc: f64,
    },
    /// SIC CEM88(V) with base coefficient `mu0` (about 0.4).
    Cem88 {
        /// Base coefficient mu0.
        mu0: f64,
    },
}

/// A cross structure; its control value is the gate opening (m) or the weir crest
/// elevation (m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Structure {
    /// Undershot gate.
    Gate {
        /// Width L, metres.
        width_m: f64,
        /// Sill elevation, metres.
        sill_elevation_m: f64,
        /// Discharge law.
        law: GateLaw,
        /// Gate height: the largest opening the leaf can reach, metres (`None`: no limit
        /// checked). An opening above it is physically impossible and is an error
        /// ([`CanalError::OpeningAboveGateHeight`]); experiments saturate their input at it
        /// and report the saturated samples.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        height_m: Option<f64>,
    },
    /// Overshot weir (or overshot gate when the crest moves).
    Weir {
        /// Width L, metres.
        width_m: f64,
        /// Weir coefficient mu (0.4 sharp-crested; 0.32 matches CEM88's mu_F).
        mu: f64,
    },
}

/// The flow regime through a structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Regime {
    /// No flow (dry crest or closed gate).
    NoFlow,
    /// Free-surface flow over a weir (or under a gate lifted out of the water), free.
    WeirFree,
    /// The same, submerged by the tailwater.
    WeirSubmerged,
    /// Orifice flow under a gate, free (the tailwater is below the jet).
    GateFree,
    /// Partly submerged gate (CEM88: tailwater above the free limit, below the gate lip).
    GatePartlySubmerged,
    /// Submerged gate (orifice law: tailwater above the jet; CEM88: above the gate lip).
    GateSubmerged,
}

impl Regime {
    /// A short name (`gate_free`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Regime::NoFlow => "no_flow",
            Regime::WeirFree => "weir_free",
            Regime::WeirSubmerged => "weir_submerged",
            Regime::GateFree => "gate_free",
            Regime::GatePartlySubmerged => "gate_partly_submerged",
            Regime::GateSubmerged => "gate_submerged",
        }
    }
}

/// The head drop below which the `sqrt` of the structure laws is regularised, metres (see
/// the module docs): 1 mm, below the resolution of a level sensor in the field (paper 000
/// quantises to the millimetre) and 1/30 of the smallest drop of the built-in scenarios.
pub const REGULAR_HEAD_M: f64 = 1e-3;

/// `sqrt(x)` for `|x| >= d` (signed: `-sqrt(-x)` below `-d`), the odd cubic
/// `sqrt(d) (5/4 u - 1/4 u^3)`, `u = x/d`, between, with `d` = [`REGULAR_HEAD_M`]: continuous
/// with its first derivative everywhere, and with a finite slope `5/(4 sqrt(d))` at 0.
pub fn regular_sqrt(x: f64) -> f64 {
    let d = REGULAR_HEAD_M;
    if x.abs() >= d {
        x.signum() * x.abs().sqrt()
    } else {
        let u = x / d;
        d.sqrt() * (1.25 * u - 0.25 * u * u * u)
    }
}

/// The derivative of [`regular_sqrt`]: `1/(2 sqrt|x|)` for `|x| >= d`, `(5/4 - 3/4 u^2)/sqrt(d)`
/// between.
pub fn regular_sqrt_slope(x: f64) -> f64 {
    let d = REGULAR_HEAD_M;
    if x.abs() >= d {
        0.5 / x.abs().sqrt()
    } else {
        let u = x / d;
        (1.25 - 0.75 * u * u) / d.sqrt()
    }
}

/// The CEM88 submergence factor k_F for heads `h1 > 0`, `h2` and free-flow limit `alpha`.
fn k_f(h1: f64, h2: f64, alpha: f64) -> f64 {
    let r = h2 / h1;
    if r <= alpha {
        return 1.0;
    }
    // sqrt(1 - h2/h1) = sqrt(h1 - h2) / sqrt(h1), regularised in the head drop.
    let x = regular_sqrt((h1 - h2).max(0.0)) / h1.sqrt();
    let beta = -2.0 * alpha + 2.6;
    let s = (1.0 - alpha).sqrt();
    if x > 0.2 {
        1.0 - (1.0 - x / s).powf(beta)
    } else {
        5.0 * x * (1.0 - (1.0 - 0.2 / s).powf(beta))
    }
}

fn cem88_weir(mu: f64, l: f64, h1: f64, h2: f64) -> (f64, Regime) {
    let k = k_f(h1, h2, 0.75);
    let q = k * mu * l * (2.0 * G).sqrt() * h1.powf(1.5);
    (
        q,
        if k < 1.0 {
            Regime::WeirSubmerged
        } else {
            Regime::WeirFree
        },
    )
}

impl Structure {
    /// Checks the fields.
    pub fn validate(&self) -> Result<(), CanalError> {
        match *self {
            Structure::Gate {
                width_m,
                sill_elevation_m,
                law,
                height_m,
            } => {
                positive("gate width_m", width_m)?;
                crate::error::finite("gate sill_elevation_m", sill_elevation_m)?;
                if let Some(h) = height_m {
                    positive("gate height_m", h)?;
                }
                match law {
                    GateLaw::Orifice { cd, cc } => {
                        positive("gate cd", cd)?;
                        if !(cc > 0.0 && cc < 1.0) {
                            return Err(CanalError::InvalidParameter {
                                name: "gate cc".into(),
                                value: cc,
                                reason: "the contraction coefficient is between 0 and 1 (0.611 for a sharp edge)".into(),
                            });
                        }
                    }
                    GateLaw::Cem88 { mu0 } => {
                        if !(mu0 > 0.08 && mu0 < 1.0) {
                            return Err(CanalError::InvalidParameter {
                                name: "gate mu0".into(),
                                value: mu0,
                                reason: "CEM88 needs 0.08 < mu0 < 1 (about 0.4)".into(),
                            });
                        }
                    }
                }
            }
            Structure::Weir { width_m, mu } => {
                positive("weir width_m", width_m)?;
                positive("weir mu", mu)?;
            }
        }
        Ok(())
    }

    /// The gate height (largest opening), metres, when the structure is a gate with one.
    pub fn height_m(&self) -> Option<f64> {
        match *self {
            Structure::Gate { height_m, .. } => height_m,
            Structure::Weir { .. } => None,
        }
    }

    /// Whether the control value is a gate opening (true) or a crest elevation (false).
    pub fn is_gate(&self) -> bool {
        matches!(self, Structure::Gate { .. })
    }

    /// Flow (m3/s, positive downstream) and regime for the water levels `z_up_m`,
    /// `z_down_m` and the control value (gate opening, or weir crest elevation).
    pub fn flow(&self, z_up_m: f64, z_down_m: f64, control: f64) -> (f64, Regime) {
        if z_down_m > z_up_m {
            let (q, r) = self.flow(z_down_m, z_up_m, control);
            return (-q, r);
        }
        match *self {
            Structure::Weir { width_m, mu } => {
                let h1 = z_up_m - control;
                if h1 <= 0.0 {
                    return (0.0, Regime::NoFlow);
                }
                cem88_weir(mu, width_m, h1, (z_down_m - control).max(0.0))
            }
            Structure::Gate {
                width_m,
                sill_elevation_m,
                law,
                ..
            } => {
                let h1 = z_up_m - sill_elevation_m;
                let w = control;
                if h1 <= 0.0 || w <= 0.0 {
                    return (0.0, Regime::NoFlow);
                }
                let h2 = (z_down_m - sill_elevation_m).max(0.0);
                match law {
                    GateLaw::Orifice { cd, cc } => {
                        let a = w.min(h1);
                        let jet = cc * a;
                        let head = h1 - h2.max(jet);
                        let q = cd * width_m * a * (2.0 * G).sqrt() * regular_sqrt(head.max(0.0));
                        let regime = match (a < w, h2 > jet) {
                            (true, false) => Regime::WeirFree,
                            (true, true) => Regime::WeirSubmerged,
                            (false, false) => Regime::GateFree,
                            (false, true) => Regime::GateSubmerged,
                        };
                        (q, regime)
                    }
                    GateLaw::Cem88 { mu0 } => {
                        if h1 < w {
                            return cem88_weir(mu0 - 0.08, width_m, h1, h2);
                        }
                        let mu = mu0 - 0.08 * w / h1;
                        let d = h1 - w;
                        // mu1 (h1 - W)^1.5 = mu0 d^1.5 - 0.08 W d^0.5: no 0/0 at h1 = W.
                        let lower = mu0 * d.powf(1.5) - 0.08 * w * d.sqrt();
                        let alpha = (1.0 - 0.14 * h2 / w).clamp(0.4, 0.75);
                        let kf = k_f(h1, h2, alpha);
                        let (kf1, regime) = if h2 <= w {
                            (
                                1.0,
                                if kf < 1.0 {
                                    Regime::GatePartlySubmerged
                                } else {
                                    Regime::GateFree
                                },
                            )
                        } else {
                            let alpha1 = (1.0 - 0.14 * (h2 - w) / w).clamp(0.4, 0.75);
                            (k_f(d, h2 - w, alpha1), Regime::GateSubmerged)
                        };
                        let q = width_m * (2.0 * G).sqrt() * (kf * mu * h1.powf(1.5) - kf1 * lower);
                        (q.max(0.0), regime)
                    }
                }
            }
        }
    }

    /// The control value (opening or crest elevation) that passes `flow_m3s` between the
    /// levels `z_up_m` and `z_down_m`: the steady set-up of a scenario.
    ///
    /// Errors: [`CanalError::Structure`] when no control value passes the flow (a gate lifted
    /// out of the water passes too little: the head is too small);
    /// [`CanalError::OpeningAboveGateHeight`] when the opening that passes it is above the
    /// gate's height.
    pub fn control_for_flow(
        &self,
        name: &str,
        z_up_m: f64,
        z_down_m: f64,
        flow_m3s: f64,
    ) -> Result<f64, CanalError> {
        let fail = |reason: String| CanalError::Structure {
            structure: name.to_string(),
            reason,
        };
        if !(flow_m3s > 0.0) {
            return Err(fail(format!(
                "a steady flow of {flow_m3s} m3/s cannot be set up (give a flow > 0)"
            )));
        }
        if z_up_m <= z_down_m {
            return Err(fail(format!(
                "the upstream level {z_up_m:.3} m is not above the downstream level {z_down_m:.3} m: no flow downstream"
            )));
        }
        match *self {
            Structure::Gate {
                sill_elevation_m, ..
            } => {
                let h1 = z_up_m - sill_elevation_m;
                if h1 <= 0.0 {
                    return Err(fail(format!(
                        "the upstream level {z_up_m:.3} m is below the sill ({sill_elevation_m:.3} m)"
                    )));
                }
                let f = |w: f64| self.flow(z_up_m, z_down_m, w).0 - flow_m3s;
                if f(h1) < 0.0 {
                    return Err(fail(format!(
                        "cannot pass {flow_m3s} m3/s even lifted out of the water (at most {:.4} m3/s with the heads {:.3} m / {:.3} m above the sill): widen the gate or raise the upstream level",
                        self.flow(z_up_m, z_down_m, h1).0,
                        h1,
                        z_down_m - sill_elevation_m
                    )));
                }
                let w = crate::roots::brent(f, 0.0, h1, 1e-13)
                    .ok_or_else(|| fail("no opening found".into()))?;
                match self.height_m() {
                    Some(h) if w > h => Err(CanalError::OpeningAboveGateHeight {
                        structure: name.to_string(),
                        opening_m: w,
                        height_m: h,
                        context: format!(
                            "the steady set-up: passing {flow_m3s} m3/s between the levels {z_up_m:.3} m and {z_down_m:.3} m"
                        ),
                        fix: "lower the flow, raise the upstream level, widen the gate or give it a larger height_m".into(),
                    }),
                    _ => Ok(w),
                }
            }
            Structure::Weir { .. } => {
                let f = |p: f64| self.flow(z_up_m, z_down_m, p).0 - flow_m3s;
                // Crest between 50 m below the upstream level (any flow) and the level (none).
                let lo = z_up_m - 50.0;
                crate::roots::brent(f, lo, z_up_m, 1e-13)
                    .ok_or_else(|| fail("no crest elevation passes this flow".into()))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn orifice() -> Structure {
        Structure::Gate {
            width_m: 7.0,
            sill_elevation_m: 0.0,
            law: GateLaw::Orifice {
                cd: 0.61,
                cc: 0.611,
            },
            height_m: None,
        }
    }
    fn cem() -> Structure {
        Structure::Gate {
            width_m: 2.0,
            sill_elevation_m: 0.0,
            law: GateLaw::Cem88 { mu0: 0.4 },
            height_m: None,
        }
    }
    fn weir() -> Structure {
        Structure::Weir {
            width_m: 3.0,
            mu: 0.4,
        }
    }

    /// Continuity across a switch: values on both sides of `x0` with a relative step of 1e-9
    /// (reference sec. 4.5). The gate laws have square-root branches (`sqrt(h1 - W)` at the
    /// lip, `sqrt(1 - h2/h1)` in k_F), so the change over a step `d` is `O(sqrt d)` ~ 3e-5,
    /// not `O(d)`: 1e-4 relative separates that from a real jump (a mismatched coefficient
    /// gives percents).
    fn continuous(f: impl Fn(f64) -> f64, x0: f64) {
        let d = 1e-9 * x0.abs().max(1.0);
        let (a, b) = (f(x0 - d), f(x0 + d));
        assert!(
            (a - b).abs() <= 1e-4 * a.abs().max(1e-9),
            "{a} vs {b} at {x0}"
        );
    }

    #[test]
    fn orifice_law_by_hand_and_regimes() {
        let g = orifice();
        // Free: Q = Cd L W sqrt(2 g (h1 - Cc W)).
        let (q, r) = g.flow(2.0, 0.1, 0.5);
        let want = 0.61 * 7.0 * 0.5 * (2.0 * G * (2.0 - 0.611 * 0.5)).sqrt();
        assert!((q - want).abs() < 1e-12);
        assert_eq!(r, Regime::GateFree);
        // Submerged: Q = Cd L W sqrt(2 g (h1 - h2)) (reference sec. 4.3).
        let (q, r) = g.flow(2.0, 1.5, 0.5);
        assert!((q - 0.61 * 7.0 * 0.5 * (2.0 * G * 0.5).sqrt()).abs() < 1e-12);
        assert_eq!(r, Regime::GateSubmerged);
        // Reversed heads reverse the flow.
        assert_eq!(g.flow(1.5, 2.0, 0.5).0, -g.flow(2.0, 1.5, 0.5).0);
        assert_eq!(g.flow(2.0, 1.0, 0.0), (0.0, Regime::NoFlow));
        // Out of the water: a = h1.
        assert_eq!(g.flow(0.3, 0.0, 0.5).1, Regime::WeirFree);
        // Continuous at the jet (h2 = Cc W) and at W = h1.
        continuous(|h2| g.flow(2.0, h2, 0.5).0, 0.611 * 0.5);
        continuous(|w| g.flow(2.0, 0.1, w).0, 2.0);
    }

    #[test]
    fn cem88_is_continuous_at_every_switch() {
        let g = cem();
        // h1 = W (weir <-> gate), free.
        continuous(|w| g.flow(1.0, 0.0, w).0, 1.0);
        // Weir free -> submerged at h2/h1 = 0.75.
        continuous(|h2| g.flow(0.8, h2, 1.0).0, 0.6);
        // Gate free -> partly submerged at h2/h1 = alpha(h2) (below the lip: a wide opening).
        let (h1, w) = (2.0, 1.9);
        let edge = crate::roots::brent(
            |h2: f64| h2 / h1 - (1.0 - 0.14 * h2 / w).clamp(0.4, 0.75),
            0.01,
            1.99,
            1e-14,
        )
        .unwrap();
        assert_eq!(g.flow(h1, edge - 1e-6, w).1, Regime::GateFree);
        assert_eq!(g.flow(h1, edge + 1e-6, w).1, Regime::GatePartlySubmerged);
        continuous(|h2| g.flow(h1, h2, w).0, edge);
        // Partly -> totally submerged at h2 = W.
        let (h1, w) = (1.0, 0.8);
        assert_eq!(g.flow(h1, w - 1e-6, w).1, Regime::GatePartlySubmerged);
        assert_eq!(g.flow(h1, w + 1e-6, w).1, Regime::GateSubmerged);
        continuous(|h2| g.flow(h1, h2, w).0, w);
        // The free gate by hand: L sqrt(2g) (mu h1^1.5 - mu1 (h1 - W)^1.5).
        let (q, _) = g.flow(2.0, 0.0, 0.5);
        let mu = 0.4 - 0.08 / 4.0;
        let mu1 = 0.4 - 0.08 / 3.0;
        let want = 2.0 * (2.0 * G).sqrt() * (mu * 2f64.powf(1.5) - mu1 * 1.5f64.powf(1.5));
        assert!((q - want).abs() < 1e-12);
        // Flow vanishes as the levels meet.
        assert!(g.flow(1.0, 1.0 - 1e-9, 0.5).0 < 1e-3);
    }

    #[test]
    fn weir_by_hand() {
        let w = weir();
        let (q, r) = w.flow(10.5, 9.0, 10.0);
        assert!((q - 0.4 * 3.0 * (2.0 * G).sqrt() * 0.5f64.powf(1.5)).abs() < 1e-12);
        assert_eq!(r, Regime::WeirFree);
        assert_eq!(w.flow(9.5, 9.0, 10.0), (0.0, Regime::NoFlow));
        assert_eq!(w.flow(10.5, 10.45, 10.0).1, Regime::WeirSubmerged);
    }

    #[test]
    fn control_for_flow_inverts_the_law() {
        for s in [orifice(), cem(), weir()] {
            let (zu, zd) = if s.is_gate() { (2.0, 1.2) } else { (10.6, 9.0) };
            let c = s.control_for_flow("s", zu, zd, 1.3).unwrap();
            assert!((s.flow(zu, zd, c).0 - 1.3).abs() < 1e-9, "{s:?}");
        }
        assert!(orifice().control_for_flow("g", 2.0, 1.9, 1e4).is_err());
        assert!(orifice().control_for_flow("g", 1.0, 1.9, 1.0).is_err());
    }

    #[test]
    fn the_regularised_root_is_c1_and_odd() {
        let d = REGULAR_HEAD_M;
        // At |x| = d both sides agree in value and slope: sqrt(d) and 1/(2 sqrt d).
        for x0 in [d, -d] {
            let e = 1e-12;
            assert!((regular_sqrt(x0 - e) - regular_sqrt(x0 + e)).abs() < 1e-10);
            assert!((regular_sqrt_slope(x0 - e) - regular_sqrt_slope(x0 + e)).abs() < 1e-6);
        }
        assert!((regular_sqrt(d) - d.sqrt()).abs() < 1e-15);
        assert!((regular_sqrt_slope(0.5 * d) - (1.25 - 0.75 * 0.25) / d.sqrt()).abs() < 1e-12);
        assert_eq!(regular_sqrt(-0.3 * d), -regular_sqrt(0.3 * d));
        assert_eq!(regular_sqrt(0.0), 0.0);
        // The slope is the derivative (central differences, step 1e-9 d).
        for x in [0.1 * d, 0.7 * d, 3.0 * d] {
            let h = 1e-9 * d;
            let fd = (regular_sqrt(x + h) - regular_sqrt(x - h)) / (2.0 * h);
            assert!((fd - regular_sqrt_slope(x)).abs() < 1e-5 * fd, "{x}");
        }
        // Unchanged above d: the law by hand at a 1 cm drop.
        assert_eq!(regular_sqrt(0.01), 0.01f64.sqrt());
    }

    #[test]
    fn a_submerged_gate_reverses_smoothly_through_zero_head() {
        // Submerged orifice: Q = Cd L W sqrt(2g) s(z_up - z_down), odd in the drop; its
        // slope in z_down is finite at zero drop, -Cd L W sqrt(2g) 5/(4 sqrt d).
        for g in [orifice(), cem()] {
            let f = |zd: f64| g.flow(2.0, zd, 0.5).0;
            let h = 1e-7;
            let slope_at = |z: f64| (f(z + h) - f(z - h)) / (2.0 * h);
            assert!(f(2.0).abs() < 1e-12);
            assert!(f(2.0 - 1e-4) > 0.0 && f(2.0 + 1e-4) < 0.0);
            let s0 = slope_at(2.0);
            assert!(s0.is_finite() && s0 < 0.0);
            // Continuous slope across zero and across the regularisation edge.
            assert!((slope_at(2.0 - 1e-6) - s0).abs() < 1e-3 * s0.abs());
            assert!(
                (slope_at(2.0 - REGULAR_HEAD_M - 1e-6) - slope_at(2.0 - REGULAR_HEAD_M + 1e-6))
                    .abs()
                    < 1e-2 * s0.abs()
            );
        }
        let g = orifice();
        let h = 1e-7;
        let s0 = (g.flow(2.0, 2.0 + h, 0.5).0 - g.flow(2.0, 2.0 - h, 0.5).0) / (2.0 * h);
        let want = -0.61 * 7.0 * 0.5 * (2.0 * G).sqrt() * 1.25 / REGULAR_HEAD_M.sqrt();
        assert!((s0 - want).abs() < 1e-6 * want.abs(), "{s0} {want}");
    }
}
