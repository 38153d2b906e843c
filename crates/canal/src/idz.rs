//! Physical low-order pool models from geometry and flow: Integrator-Delay (ID) and
//! Integrator-Delay-Zero (IDZ, Litrico and Fromion 2004).
//!
//! IDZ, downstream end, in Laplace form (Litrico X., Fromion V., "Simplified modeling of
//! irrigation canals for controller design", *J. Irrig. Drain. Eng.* 130(5):373-383, 2004,
//! Eqs. 3, 4, 11, 12, 43-46):
//!
//! ```text
//! y(X, s) = (1/(A_d s) + p21) e^(-tau_d s) q(0, s) - (1/(A_d s) + p22) q(X, s)
//! ```
//!
//! **Construction** (the reference's sec. 5.2). With the normal depth `y_n`, the downstream
//! depth `y_X` and the surface slope there `S_X = (S_b - S_f(y_X)) / (1 - F(y_X)^2)`, the
//! pool splits at `x1 = min(L, max(0, L - (y_X - y_n)/S_X))` into a uniform part `[0, x1]`
//! (depth `y_n`, `dY/dx = 0`) and a backwater part `[x1, L]`, evaluated at its midpoint
//! `x2 = (L + x1)/2`, `y2 = y_n + (x2 - x1) S_X` (or `y_X - (L - x2) S_X` when `x1 = 0`), with
//! `dY/dx = S_X`. Each part of length `x`, depth `Y0`, velocity `V0`, celerity `C0`, Froude
//! number `F` gives, with `kappa = 7/3 - 4A/(3TP) dP/dy`, `dT/dx = 2m dY/dx`:
//!
//! ```text
//! gamma = V0^2 dT/dx + g T [(1+kappa) S_b - (1 + kappa - (kappa-2) F^2) dY/dx]
//! alpha = T/(A F (1-F^2)) [(2 + (kappa-1)F^2) S_b
//!                          - (2 + (kappa-1)F^2 - (A/T^2 dT/dy + kappa - 2) F^4) dY/dx]
//! tau_d = x/(C0 + V0),  tau_u = x/(C0 - V0),  w = T (C0^2 - V0^2),  u = gamma x / w
//! A_d = T x (1 - e^-u)/u,   A_u = T x (e^u - 1)/u          (both -> T x as gamma -> 0)
//! E = e^(alpha x)
//! p11 = 1/(T C0 (1-F)) sqrt[(1 + ((1-F)/(1+F))^2 E)/(1+E)]
//! p12 = 2/(T C0 (1-F^2)) e^(-u/2) / sqrt(1+E)
//! p21 = 2/(T C0 (1-F^2)) e^(+u/2) / sqrt(1+E)
//! p22 = 1/(T C0 (1+F)) sqrt[(1 + ((1+F)/(1-F))^2 E)/(1+E)]
//! ```
//!
//! and the two parts (u upstream, b downstream) combine in series:
//! `tau_d = tau_d,u + tau_d,b`, `A_d = A_d,b (1 + A_d,u/A_u,b)`, `A_u = A_u,u (1 + A_u,b/A_d,u)`,
//! `p21 = p21,u p21,b/(p11,b + p22,u)`, `p22 = p22,b + p12,b p21,b/(p11,b + p22,u)`. A part of
//! zero length is dropped instead of combined (the gains jump as `x1 -> 0+`; the branch used
//! is reported). `(T x)(1 - e^-u)/u` is computed with `expm1` and the `E` factors through
//! `ln(1 + E)` so that long steep pools (WM pool 2: `A_u,u ~ 1e20 m^2`) do not overflow.
//!
//! **ID** (Schuurmans et al. 1995, with the Litrico-Fromion split): delay
//! `tau = x1/(c0 + v0)` at normal depth and storage area `A_s = T(y_X) (L - x1)`.

use crate::error::{positive, CanalError};
use crate::section::{Reach, G};

/// The four high-frequency gains and the delays and areas of one homogeneous part.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Part {
    tau_d: f64,
    tau_u: f64,
    a_d: f64,
    a_u: f64,
    p11: f64,
    p12: f64,
    p21: f64,
    p22: f64,
}

/// `ln(1 + e^x)` without overflow.
fn softplus(x: f64) -> f64 {
    if x > 30.0 {
        x + (-x).exp().ln_1p()
    } else {
        x.exp().ln_1p()
    }
}

/// `(e^u - 1)/u`, 1 at 0.
fn expm1_over(u: f64) -> f64 {
    if u.abs() < 1e-12 {
        1.0 + 0.5 * u
    } else {
        u.exp_m1() / u
    }
}

fn part(reach: &Reach, q: f64, y0: f64, dydx: f64, x: f64) -> Part {
    let s = &reach.section;
    let m = s.side_slope;
    let a = s.area_m2(y0);
    let t = s.top_width_m(y0);
    let v0 = q / a;
    let c0 = s.celerity_ms(y0);
    let f = v0 / c0;
    let kappa = s.kappa(y0);
    let sb = reach.bed_slope;
    let dtdx = 2.0 * m * dydx;
    let dtdy = 2.0 * m;
    let gamma = v0 * v0 * dtdx
        + G * t * ((1.0 + kappa) * sb - (1.0 + kappa - (kappa - 2.0) * f * f) * dydx);
    let f2 = f * f;
    let alpha = t / (a * f * (1.0 - f2))
        * ((2.0 + (kappa - 1.0) * f2) * sb
            - (2.0 + (kappa - 1.0) * f2 - (a / (t * t) * dtdy + kappa - 2.0) * f2 * f2) * dydx);
    let w = t * (c0 * c0 - v0 * v0);
    let u = gamma * x / w;
    let tx = t * x;
    let a_d = tx * (-u).exp() * expm1_over(u);
    let a_u = tx * expm1_over(u);
    let ax = alpha * x;
    let lse = softplus(ax); // ln(1 + E)
                            // (1 + r^2 E)/(1 + E) = (e^-ax + r^2)/(e^-ax + 1), stable for large ax.
    let ratio = |r: f64| {
        if ax > 0.0 {
            let e = (-ax).exp();
            (e + r * r) / (e + 1.0)
        } else {
            let e = ax.exp();
            (1.0 + r * r * e) / (1.0 + e)
        }
    };
    let p11 = 1.0 / (t * c0 * (1.0 - f)) * ratio((1.0 - f) / (1.0 + f)).sqrt();
    let p22 = 1.0 / (t * c0 * (1.0 + f)) * ratio((1.0 + f) / (1.0 - f)).sqrt();
    let k = 2.0 / (t * c0 * (1.0 - f2));
    let p12 = k * (-0.5 * u - 0.5 * lse).exp();
    let p21 = k * (0.5 * u - 0.5 * lse).exp();
    Part {
        tau_d: x / (c0 + v0),
        tau_u: x / (c0 - v0),
        a_d,
        a_u,
        p11,
        p12,
        p21,
        p22,
    }
}

/// Which parts the pool was split into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Branch {
    /// The whole pool is in uniform flow (`x1 = L`).
    Uniform,
    /// The whole pool is under backwater (`x1 = 0`): single-part formulas.
    Backwater,
    /// A uniform part upstream of a backwater part, combined in series.
    UniformAndBackwater,
}

/// The Integrator-Delay parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct IdModel {
    /// Delay `x1/(c0 + v0)`, seconds.
    pub delay_s: f64,
    /// Storage area `T(y_X) (L - x1)`, m^2.
    pub storage_area_m2: f64,
}

/// The IDZ model of a pool (downstream end) with the quantities it was built from.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct IdzModel {
    /// Downstream delay tau_d, seconds.
    pub delay_s: f64,
    /// Downstream backwater area A_d, m^2.
    pub area_m2: f64,
    /// High-frequency gain from the inflow, s/m^2.
    pub p21: f64,
    /// High-frequency gain from the outflow, s/m^2.
    pub p22: f64,
    /// Upstream delay tau_u, seconds.
    pub upstream_delay_s: f64,
    /// Upstream area A_u, m^2.
    pub upstream_area_m2: f64,
    /// The inflow zero `-1/(A_d p21)`, rad/s.
    pub zero_rad_s: f64,
    /// Normal depth, metres (`None` when the bed does not fall).
    pub normal_depth_m: Option<f64>,
    /// Downstream depth y_X, metres.
    pub downstream_depth_m: f64,
    /// Surface (depth) slope at the downstream end S_X.
    pub surface_slope: f64,
    /// Length of the uniform part x1, metres.
    pub uniform_length_m: f64,
    /// Which branch of the construction was used.
    pub branch: Branch,
    /// Froude number at the downstream end.
    pub froude_downstream: f64,
    /// The ID model with the same split.
    pub id: IdModel,
    /// Where the pool lies outside the domain in which Litrico and Fromion (2004) derived
    /// and checked the approximation (see [`domain_warnings`]); empty inside it.
    pub warnings: Vec<String>,
}

/// The Froude number above which the IDZ gains are flagged: the approximation's gains
/// contain `1/(1 - F)` and `1/(1 - F^2)` factors that blow up as `F -> 1` (A_d was found
/// 2.8 times the exact linearised Saint-Venant value at F = 0.996).
pub const IDZ_FROUDE_WARNING: f64 = 0.9;

/// Warnings for a pool outside the validated domain of the IDZ approximation (Litrico and
/// Fromion 2004 derive it for a falling bed with a backwater (M1) curve at subcritical flow):
///
/// - a drawdown (M2) profile, `y_X < y_n` (p21 was found 42 % off on such a pool);
/// - a Froude number above [`IDZ_FROUDE_WARNING`] at the downstream end or at normal depth;
/// - a horizontal or adverse bed (`S_b <= 0`: no uniform part, no normal depth).
pub fn domain_warnings(
    bed_slope: f64,
    normal_depth_m: Option<f64>,
    downstream_depth_m: f64,
    froude_downstream: f64,
    froude_normal: Option<f64>,
) -> Vec<String> {
    let mut w = Vec::new();
    if let Some(yn) = normal_depth_m {
        if downstream_depth_m < yn {
            w.push(format!(
                "drawdown profile: the downstream depth {downstream_depth_m:.4} m is below the normal depth {yn:.4} m; the IDZ approximation is derived for backwater (M1) profiles and its gains can be tens of percent off here"
            ));
        }
    }
    if froude_downstream > IDZ_FROUDE_WARNING {
        w.push(format!(
            "Froude number {froude_downstream:.3} at the downstream end (above {IDZ_FROUDE_WARNING}): the IDZ gains grow as 1/(1 - F) and overstate the response near critical flow"
        ));
    }
    if let Some(f) = froude_normal.filter(|f| *f > IDZ_FROUDE_WARNING) {
        w.push(format!(
            "Froude number {f:.3} at normal depth (above {IDZ_FROUDE_WARNING}): the uniform part is near critical, the IDZ gains overstate the response"
        ));
    }
    if !(bed_slope > 0.0) {
        w.push(format!(
            "bed slope {bed_slope}: a horizontal or adverse bed lies outside the falling-bed pools the IDZ approximation was validated on"
        ));
    }
    w
}

/// ID and IDZ parameters of `reach` at flow `flow_m3s` with downstream depth
/// `downstream_depth_m`.
///
/// Errors: [`CanalError::InvalidParameter`]; [`CanalError::NotSubcritical`] when the flow is
/// not subcritical at normal or downstream depth (every formula breaks down as F -> 1).
///
/// ```
/// use canalid_canal::{idz::idz, Reach, Section};
/// // ASCE test canal 2 (Corning), pool 1 at 2.7 m3/s, target depth 2.1 m.
/// let pool = Reach::new(7000.0, Section::trapezoid(7.0, 1.5)?, 1e-4, 0.02)?;
/// let m = idz(&pool, 2.7, 2.1)?;
/// // Litrico and Fromion (2004), Table 4: tau_d = 1821.4 s, p21 = 0.0246, p22 = 0.0225.
/// assert!((m.delay_s - 1821.4).abs() < 0.5);
/// assert!((m.p21 - 0.0246).abs() < 1e-4 && (m.p22 - 0.0225).abs() < 1e-4);
/// # Ok::<(), canalid_canal::CanalError>(())
/// ```
pub fn idz(reach: &Reach, flow_m3s: f64, downstream_depth_m: f64) -> Result<IdzModel, CanalError> {
    reach.validate()?;
    let q = positive("flow_m3s", flow_m3s)?;
    let yx = positive("downstream_depth_m", downstream_depth_m)?;
    let l = reach.length_m;
    let s = &reach.section;
    let subcritical = |y: f64, what: &str| -> Result<(), CanalError> {
        let f = s.froude(q, y);
        if f < 1.0 {
            Ok(())
        } else {
            Err(CanalError::NotSubcritical {
                location: what.to_string(),
                depth_m: y,
                flow_m3s: q,
                froude: f,
            })
        }
    };
    subcritical(yx, "the downstream end")?;
    let yn = if reach.bed_slope > 0.0 {
        let y = reach.normal_depth_m(q)?;
        subcritical(y, "normal depth (the uniform part)")?;
        Some(y)
    } else {
        None
    };
    let fx = s.froude(q, yx);
    let sx = (reach.bed_slope - reach.friction_slope(q, yx)) / (1.0 - fx * fx);
    let x1 = match yn {
        None => 0.0,
        Some(yn) => {
            if (yx - yn).abs() <= 1e-12 * yn || sx == 0.0 {
                l
            } else {
                (l - (yx - yn) / sx).clamp(0.0, l)
            }
        }
    };
    let x2 = 0.5 * (l + x1);
    let y2 = match yn {
        Some(yn) if x1 > 0.0 => yn + (x2 - x1) * sx,
        _ => yx - (l - x2) * sx,
    };
    let zero_tol = 1e-9 * l;
    let (whole, branch) = if l - x1 <= zero_tol {
        (part(reach, q, yn.unwrap_or(yx), 0.0, l), Branch::Uniform)
    } else if x1 <= zero_tol {
        subcritical(y2, "the middle of the backwater part")?;
        (part(reach, q, y2, sx, l), Branch::Backwater)
    } else {
        subcritical(y2, "the middle of the backwater part")?;
        let pu = part(reach, q, yn.expect("x1 > 0 needs y_n"), 0.0, x1);
        let pb = part(reach, q, y2, sx, l - x1);
        let den = pb.p11 + pu.p22;
        (
            Part {
                tau_d: pu.tau_d + pb.tau_d,
                tau_u: pu.tau_u + pb.tau_u,
                a_d: pb.a_d * (1.0 + pu.a_d / pb.a_u),
                a_u: pu.a_u * (1.0 + pb.a_u / pu.a_d),
                p11: f64::NAN,
                p12: f64::NAN,
                p21: pu.p21 * pb.p21 / den,
                p22: pb.p22 + pb.p12 * pb.p21 / den,
            },
            Branch::UniformAndBackwater,
        )
    };
    let (id_delay, storage) = match yn {
        Some(yn) => (
            x1 / (s.celerity_ms(yn) + q / s.area_m2(yn)),
            s.top_width_m(yx) * (l - x1),
        ),
        None => (0.0, s.top_width_m(yx) * l),
    };
    Ok(IdzModel {
        delay_s: whole.tau_d,
        area_m2: whole.a_d,
        p21: whole.p21,
        p22: whole.p22,
        upstream_delay_s: whole.tau_u,
        upstream_area_m2: whole.a_u,
        zero_rad_s: -1.0 / (whole.a_d * whole.p21),
        normal_depth_m: yn,
        downstream_depth_m: yx,
        surface_slope: sx,
        uniform_length_m: x1,
        branch,
        froude_downstream: fx,
        id: IdModel {
            delay_s: id_delay,
            storage_area_m2: storage,
        },
        warnings: domain_warnings(reach.bed_slope, yn, yx, fx, yn.map(|y| s.froude(q, y))),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::asce;

    /// Litrico and Fromion (2004), Tables 4-7, "model" columns: (pool, Q, tau_d, A_d, p21,
    /// p22).
    const CORNING_LOW: [(usize, f64, f64, f64, f64, f64); 8] = [
        (1, 2.7, 1821.4, 83746.0, 0.0246, 0.0225),
        (2, 2.5, 754.4, 38247.0, 0.0260, 0.0204),
        (3, 2.2, 757.5, 38315.0, 0.0263, 0.0203),
        (4, 2.0, 1073.0, 43767.0, 0.0302, 0.0254),
        (5, 1.7, 1079.5, 43941.0, 0.0310, 0.0253),
        (6, 1.5, 848.7, 28560.0, 0.0370, 0.0308),
        (7, 1.2, 564.0, 19490.0, 0.0387, 0.0298),
        (8, 1.0, 566.8, 19523.0, 0.0392, 0.0297),
    ];
    const CORNING_HIGH: [(usize, f64, f64, f64, f64, f64); 8] = [
        (1, 11.0, 1582.8, 61245.0, 0.0061, 0.0240),
        (2, 10.0, 682.0, 34113.0, 0.0185, 0.0216),
        (3, 9.0, 690.9, 34891.0, 0.0195, 0.0214),
        (4, 8.0, 953.7, 35885.0, 0.0154, 0.0270),
        (5, 7.0, 971.9, 37598.0, 0.0177, 0.0268),
        (6, 6.0, 754.3, 23634.0, 0.0200, 0.0328),
        (7, 5.0, 513.8, 17809.0, 0.0291, 0.0314),
        (8, 4.0, 526.3, 18425.0, 0.0316, 0.0309),
    ];
    const WM_LOW: [(usize, f64, f64, f64, f64, f64); 8] = [
        (1, 0.8, 36.9, 339.2, 0.1913, 0.1391),
        (2, 0.7, 427.6, 824.9, 0.0070, 0.2368),
        (3, 0.6, 152.9, 671.2, 0.1440, 0.2719),
        (4, 0.5, 307.6, 790.8, 0.0274, 0.2561),
        (5, 0.4, 794.9, 817.8, 5.3e-5, 0.2565),
        (6, 0.3, 724.8, 678.3, 7.6e-5, 0.2951),
        (7, 0.2, 734.2, 632.7, 3.3e-5, 0.3289),
        (8, 0.1, 913.4, 667.1, 3.5e-7, 0.3394),
    ];
    const WM_HIGH: [(usize, f64, f64, f64, f64, f64); 8] = [
        (1, 2.0, 29.6, 331.2, 0.2454, 0.1974),
        (2, 1.8, 337.4, 575.9, 0.0208, 0.2854),
        (3, 1.6, 117.0, 436.3, 0.1477, 0.3451),
        (4, 1.4, 238.2, 575.8, 0.0490, 0.2916),
        (5, 1.2, 610.8, 620.8, 0.0013, 0.2791),
        (6, 1.0, 541.3, 496.2, 0.0022, 0.3260),
        (7, 0.8, 531.0, 467.6, 0.0020, 0.3492),
        (8, 0.6, 603.5, 518.8, 6.9e-4, 0.3337),
    ];

    /// Relative error, or `None` when within one unit of the last printed digit.
    fn rel(got: f64, want: f64) -> f64 {
        ((got - want) / want).abs()
    }

    /// Half a unit in the last printed digit of a value printed with 2 significant digits
    /// (5.3e-5) or 4 decimals (0.0246): the published rounding.
    fn last_digit(want: f64) -> f64 {
        if want < 1e-3 {
            // printed as d.de-k
            let e = want.log10().floor();
            0.1 * 10f64.powf(e)
        } else {
            1e-4
        }
    }

    fn check(canal: &str, rows: &[(usize, f64, f64, f64, f64, f64)], area_tol: f64) {
        for &(pool, q, tau, ad, p21, p22) in rows {
            let (reach, target) = asce::pool(canal, pool).unwrap();
            let m = idz(&reach, q, target).unwrap();
            let tag = format!("{canal} pool {pool} Q {q}");
            // Tolerances of the reference (sec. 8): tau_d 0.2 %, p22 0.5 %, p21 2 % or one unit
            // in the last printed digit, A_d 0.5 % (Corning) / 7 % (WM, whose steep backwater
            // the midpoint linearisation approximates poorly; the formulas themselves give
            // 0.3-5.7 % low there, sec. 5.2).
            assert!(
                rel(m.delay_s, tau) < 2e-3,
                "{tag}: tau {} vs {tau}",
                m.delay_s
            );
            assert!(rel(m.p22, p22) < 5e-3, "{tag}: p22 {} vs {p22}", m.p22);
            assert!(
                rel(m.p21, p21) < 0.02 || (m.p21 - p21).abs() <= last_digit(p21),
                "{tag}: p21 {} vs {p21}",
                m.p21
            );
            assert!(
                rel(m.area_m2, ad) < area_tol,
                "{tag}: A_d {} vs {ad}",
                m.area_m2
            );
        }
    }

    #[test]
    fn corning_tables_are_reproduced() {
        check("corning", &CORNING_LOW, 5e-3);
        check("corning", &CORNING_HIGH, 5e-3);
    }

    #[test]
    fn wm_tables_are_reproduced() {
        check("wm", &WM_LOW, 0.07);
        check("wm", &WM_HIGH, 0.07);
    }

    #[test]
    fn verification_values_and_branches() {
        // Reference sec. 5.2, "verification values": what the formulas give (x1, A_d).
        let (c1, t) = asce::pool("corning", 1).unwrap();
        let m = idz(&c1, 2.7, t).unwrap();
        assert_eq!(m.branch, Branch::Backwater);
        assert_eq!(m.uniform_length_m, 0.0);
        assert!((m.area_m2 - 83_733.0).abs() < 10.0, "{}", m.area_m2);
        let m = idz(&c1, 11.0, t).unwrap();
        assert_eq!(m.branch, Branch::UniformAndBackwater);
        assert!(
            (m.uniform_length_m - 410.0).abs() < 1.0,
            "{}",
            m.uniform_length_m
        );
        assert!((m.area_m2 - 61_212.0).abs() < 10.0, "{}", m.area_m2);
        let (wm2, t) = asce::pool("wm", 2).unwrap();
        let m = idz(&wm2, 1.8, t).unwrap();
        assert!((m.uniform_length_m - 1037.0).abs() < 1.0);
        assert!((m.area_m2 - 544.0).abs() < 1.0, "{}", m.area_m2);
        assert!(m.upstream_area_m2.is_finite());
        let (wm5, t) = asce::pool("wm", 5).unwrap();
        let m = idz(&wm5, 0.4, t).unwrap();
        assert!((m.uniform_length_m - 1697.0).abs() < 1.0);
        assert!((m.area_m2 - 805.0).abs() < 1.0, "{}", m.area_m2);
    }

    #[test]
    fn uniform_pool_limits() {
        // At normal depth the pool is all uniform: tau_d = L/(c+v) and, with gamma > 0,
        // A_d < T L < A_u; p22 tends to 1/(T (C0 - V0)) for a long pool (Clemmens 2015 Eq. 3).
        let (c1, _) = asce::pool("corning", 1).unwrap();
        let yn = c1.normal_depth_m(11.0).unwrap();
        let m = idz(&c1, 11.0, yn).unwrap();
        assert_eq!(m.branch, Branch::Uniform);
        let s = c1.section;
        let c = s.celerity_ms(yn);
        let v = 11.0 / s.area_m2(yn);
        assert!(rel(m.delay_s, 7000.0 / (c + v)) < 1e-12);
        assert!(m.area_m2 < s.top_width_m(yn) * 7000.0);
        assert!(m.upstream_area_m2 > s.top_width_m(yn) * 7000.0);
        let long = Reach {
            length_m: 2e6,
            ..c1
        };
        let m = idz(&long, 11.0, yn).unwrap();
        let t = s.top_width_m(yn);
        assert!(rel(m.p22, 1.0 / (t * (c - v))) < 1e-6, "{}", m.p22);
        // Zero length limit of p22 is 1/(T C0) up to O(F^2) (E = 1 in the formula).
        let short = Reach {
            length_m: 1e-6,
            ..c1
        };
        let m = idz(&short, 11.0, yn).unwrap();
        let f = v / c;
        assert!(rel(m.p22, 1.0 / (t * c)) < 2.0 * f * f);
        assert!(rel(m.area_m2, t * 1e-6) < 1e-6);
    }

    #[test]
    fn area_and_delay_are_continuous_across_x1_zero() {
        // Reference sec. 5.2 / oracle 7: tau_d and A_d are continuous as x1 -> 0+,
        // p21 and p22 are not. Find the downstream depth where x1 becomes 0.
        let (c1, _) = asce::pool("corning", 1).unwrap();
        let q = 2.7;
        let x1 = |y: f64| idz(&c1, q, y).unwrap().uniform_length_m;
        // dx1/dy is about -1/S_X ~ -1e4: x1 = 0.01 m, then 1e-5 m deeper is past zero.
        let y0 = crate::roots::brent(|y| x1(y) - 0.01, 1.0, 2.1, 1e-13).unwrap();
        let a = idz(&c1, q, y0).unwrap();
        let b = idz(&c1, q, y0 + 1e-5).unwrap();
        assert_eq!(a.branch, Branch::UniformAndBackwater);
        assert_eq!(b.branch, Branch::Backwater);
        assert!(rel(a.delay_s, b.delay_s) < 1e-3);
        assert!(rel(a.area_m2, b.area_m2) < 1e-3);
    }

    #[test]
    fn impossible_states_are_errors() {
        let (c1, _) = asce::pool("corning", 1).unwrap();
        let yc = c1.critical_depth_m(11.0).unwrap();
        assert!(matches!(
            idz(&c1, 11.0, 0.9 * yc),
            Err(CanalError::NotSubcritical { .. })
        ));
        assert!(idz(&c1, 0.0, 2.0).is_err());
        assert!(idz(&c1, 1.0, f64::NAN).is_err());
        // A flat pool has no normal depth: all backwater, no error.
        let flat = Reach {
            bed_slope: 0.0,
            ..c1
        };
        let m = idz(&flat, 2.7, 2.1).unwrap();
        assert_eq!(m.branch, Branch::Backwater);
        assert!(m.normal_depth_m.is_none());
    }

    #[test]
    fn the_domain_warnings_flag_drawdown_near_critical_and_flat_beds() {
        use crate::Section;
        // Corning pool 1 at 2.7 m3/s under backwater (Litrico and Fromion's own case): none.
        let pool = Reach::new(7000.0, Section::trapezoid(7.0, 1.5).unwrap(), 1e-4, 0.02).unwrap();
        assert!(idz(&pool, 2.7, 2.1).unwrap().warnings.is_empty());
        // The same pool drawn down below its normal depth: one warning, the drawdown.
        let yn = pool.normal_depth_m(2.7).unwrap();
        let m = idz(&pool, 2.7, 0.8 * yn).unwrap();
        assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
        assert!(m.warnings[0].contains("drawdown"), "{:?}", m.warnings);
        // A horizontal bed.
        let flat = Reach::new(2000.0, Section::trapezoid(5.0, 1.5).unwrap(), 0.0, 0.02).unwrap();
        let m = idz(&flat, 2.0, 1.5).unwrap();
        assert!(
            m.warnings.iter().any(|w| w.contains("bed slope")),
            "{:?}",
            m.warnings
        );
        // Near critical at the downstream end: a rectangle 1 m wide at 1 m3/s has
        // y_c = (q^2/g)^(1/3) = 0.4672 m; at 1.05 y_c, F = 1.05^-1.5 = 0.929 > 0.9.
        let rect = Reach::new(500.0, Section::trapezoid(1.0, 0.0).unwrap(), 0.0, 0.014).unwrap();
        let yc = (1.0f64 / crate::G).powf(1.0 / 3.0);
        let m = idz(&rect, 1.0, 1.05 * yc).unwrap();
        assert!((m.froude_downstream - 1.05f64.powf(-1.5)).abs() < 1e-9);
        assert!(
            m.warnings.iter().any(|w| w.contains("Froude")),
            "{:?}",
            m.warnings
        );
    }
}
