//! Cross sections and pool geometry.
//!
//! A trapezoid of bottom width `b` and side slope `m` (horizontal : vertical) at depth `h`:
//!
//! - area `A = (b + m h) h`, top width `T = b + 2 m h = dA/dh`,
//! - wetted perimeter `P = b + 2 h sqrt(1 + m^2)`, `dP/dh = 2 sqrt(1 + m^2)`,
//! - hydraulic radius `R = A / P`, hydraulic depth `D = A / T`,
//! - celerity `c = sqrt(g A / T)` (it depends on `D`, not on `h`), Froude number `F = V / c`,
//! - Manning friction slope (SI) `S_f = n^2 Q |Q| / (A^2 R^(4/3))`,
//! - friction shape exponent `kappa = 7/3 - 4 A / (3 T P) dP/dh`.
//!
//! A rectangle is the trapezoid with `m = 0`.

use crate::error::{flow_in_range, in_range, non_negative, positive, CanalError};

/// Gravity, m/s^2 (the value of the reference tables).
pub const G: f64 = 9.81;

/// A trapezoidal (or, with `side_slope = 0`, rectangular) cross section.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Section {
    /// Bottom width b, metres (> 0).
    pub bottom_width_m: f64,
    /// Side slope m, horizontal per vertical (>= 0; 0 is a rectangle).
    pub side_slope: f64,
}

impl Section {
    /// A checked trapezoid.
    ///
    /// Errors: [`CanalError::InvalidParameter`] unless `bottom_width_m > 0` and
    /// `side_slope >= 0`, both finite.
    pub fn trapezoid(bottom_width_m: f64, side_slope: f64) -> Result<Self, CanalError> {
        positive("bottom_width_m", bottom_width_m)?;
        non_negative("side_slope", side_slope)?;
        Ok(Section {
            bottom_width_m: in_range(
                "bottom_width_m",
                bottom_width_m,
                1e-3,
                1e4,
                "from a 1 mm laboratory channel to a 10 km wide section",
            )?,
            side_slope: in_range(
                "side_slope",
                side_slope,
                0.0,
                100.0,
                "horizontal per vertical; 0 is a rectangle",
            )?,
        })
    }

    /// A checked rectangle.
    pub fn rectangle(width_m: f64) -> Result<Self, CanalError> {
        Self::trapezoid(width_m, 0.0)
    }

    /// Checks the fields (for sections built by hand or deserialised).
    pub fn validate(&self) -> Result<(), CanalError> {
        Self::trapezoid(self.bottom_width_m, self.side_slope).map(|_| ())
    }

    /// Wetted area A, m^2.
    #[inline]
    pub fn area_m2(&self, depth_m: f64) -> f64 {
        (self.bottom_width_m + self.side_slope * depth_m) * depth_m
    }

    /// Top width T = dA/dh, m.
    #[inline]
    pub fn top_width_m(&self, depth_m: f64) -> f64 {
        self.bottom_width_m + 2.0 * self.side_slope * depth_m
    }

    /// dP/dh = 2 sqrt(1 + m^2).
    #[inline]
    pub fn perimeter_slope(&self) -> f64 {
        2.0 * (1.0 + self.side_slope * self.side_slope).sqrt()
    }

    /// Wetted perimeter P, m.
    #[inline]
    pub fn wetted_perimeter_m(&self, depth_m: f64) -> f64 {
        self.bottom_width_m + self.perimeter_slope() * depth_m
    }

    /// Hydraulic radius R = A/P, m.
    #[inline]
    pub fn hydraulic_radius_m(&self, depth_m: f64) -> f64 {
        self.area_m2(depth_m) / self.wetted_perimeter_m(depth_m)
    }

    /// Wave celerity c = sqrt(g A/T), m/s.
    #[inline]
    pub fn celerity_ms(&self, depth_m: f64) -> f64 {
        (G * self.area_m2(depth_m) / self.top_width_m(depth_m)).sqrt()
    }

    /// Froude number F = (Q/A)/c.
    #[inline]
    pub fn froude(&self, flow_m3s: f64, depth_m: f64) -> f64 {
        (flow_m3s / self.area_m2(depth_m)).abs() / self.celerity_ms(depth_m)
    }

    /// Friction shape exponent kappa = 7/3 - 4A/(3 T P) dP/dh.
    pub fn kappa(&self, depth_m: f64) -> f64 {
        let a = self.area_m2(depth_m);
        let t = self.top_width_m(depth_m);
        let p = self.wetted_perimeter_m(depth_m);
        7.0 / 3.0 - 4.0 * a / (3.0 * t * p) * self.perimeter_slope()
    }
}

/// One prismatic pool reach: length, section, bed slope, roughness.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reach {
    /// Length, metres (> 0).
    pub length_m: f64,
    /// The cross section.
    pub section: Section,
    /// Bed slope S_b (bed drop per metre downstream; may be 0 or negative).
    pub bed_slope: f64,
    /// Manning roughness n, s/m^(1/3) (> 0).
    pub manning_n: f64,
}

impl Reach {
    /// A checked reach.
    ///
    /// Errors: [`CanalError::InvalidParameter`] for a length or roughness that is not > 0,
    /// a bad section, or a bed slope that is not finite or steeper than 0.1 (not a canal).
    pub fn new(
        length_m: f64,
        section: Section,
        bed_slope: f64,
        manning_n: f64,
    ) -> Result<Self, CanalError> {
        let r = Reach {
            length_m,
            section,
            bed_slope,
            manning_n,
        };
        r.validate()?;
        Ok(r)
    }

    /// Checks the fields.
    pub fn validate(&self) -> Result<(), CanalError> {
        positive("length_m", self.length_m)?;
        in_range(
            "length_m",
            self.length_m,
            1e-9,
            1e7,
            "from the limit of a vanishing pool to 10 000 km",
        )?;
        self.section.validate()?;
        positive("manning_n", self.manning_n)?;
        // Chow (1959), Table 5-6: from about 0.009 (glass, lucite) to 0.15 (flood plains with
        // dense brush); the range here leaves a wide margin on both sides.
        in_range(
            "manning_n",
            self.manning_n,
            1e-3,
            1.0,
            "s/m^(1/3); Manning's n of real channels lies between 0.009 and 0.15",
        )?;
        if !(self.bed_slope.is_finite() && self.bed_slope.abs() <= 0.1) {
            return Err(CanalError::InvalidParameter {
                name: "bed_slope".into(),
                value: self.bed_slope,
                reason: "must be finite and between -0.1 and 0.1 (m per m)".into(),
            });
        }
        Ok(())
    }

    /// Friction slope S_f = n^2 Q|Q| / (A^2 R^(4/3)).
    #[inline]
    pub fn friction_slope(&self, flow_m3s: f64, depth_m: f64) -> f64 {
        let a = self.section.area_m2(depth_m);
        let r = self.section.hydraulic_radius_m(depth_m);
        self.manning_n * self.manning_n * flow_m3s * flow_m3s.abs() / (a * a * r.powf(4.0 / 3.0))
    }

    /// Manning discharge at uniform depth h: `A R^(2/3) sqrt(S_b) / n` (0 when S_b <= 0).
    pub fn uniform_flow_m3s(&self, depth_m: f64) -> f64 {
        if self.bed_slope <= 0.0 {
            return 0.0;
        }
        let a = self.section.area_m2(depth_m);
        let r = self.section.hydraulic_radius_m(depth_m);
        a * r.powf(2.0 / 3.0) * self.bed_slope.sqrt() / self.manning_n
    }

    /// Normal depth y_n: the root of `A R^(2/3) sqrt(S_b)/n = Q`, unique because Q rises
    /// monotonically with depth in a trapezoid.
    ///
    /// Errors: [`CanalError::NoNormalDepth`] when `S_b <= 0`; [`CanalError::InvalidParameter`]
    /// for a flow that is not > 0.
    pub fn normal_depth_m(&self, flow_m3s: f64) -> Result<f64, CanalError> {
        positive("flow_m3s", flow_m3s)?;
        flow_in_range("flow_m3s", flow_m3s)?;
        if self.bed_slope <= 0.0 {
            return Err(CanalError::NoNormalDepth {
                bed_slope: self.bed_slope,
            });
        }
        let f = |h: f64| self.uniform_flow_m3s(h) - flow_m3s;
        let mut hi = 1.0;
        while f(hi) < 0.0 {
            hi *= 2.0;
            if hi > 1e4 {
                return Err(CanalError::InvalidParameter {
                    name: "flow_m3s".into(),
                    value: flow_m3s,
                    reason: "no normal depth below 10 km: the flow is absurd for this section"
                        .into(),
                });
            }
        }
        crate::roots::brent(f, 0.0, hi, 1e-13).ok_or_else(|| no_depth("normal", flow_m3s))
    }

    /// Critical depth y_c: the root of `Q^2 T / (g A^3) = 1`.
    pub fn critical_depth_m(&self, flow_m3s: f64) -> Result<f64, CanalError> {
        positive("flow_m3s", flow_m3s.abs())?;
        flow_in_range("flow_m3s", flow_m3s)?;
        let s = &self.section;
        let f = |h: f64| s.froude(flow_m3s, h) - 1.0;
        let mut hi = 1.0;
        while f(hi) > 0.0 {
            hi *= 2.0;
            if hi > 1e4 {
                return Err(no_depth("critical", flow_m3s));
            }
        }
        crate::roots::brent(f, 1e-9, hi, 1e-13).ok_or_else(|| no_depth("critical", flow_m3s))
    }
}

/// The error of a depth that the root finder could not bracket or reach (the flow is out of
/// proportion to the section).
fn no_depth(which: &str, flow_m3s: f64) -> CanalError {
    CanalError::InvalidParameter {
        name: "flow_m3s".into(),
        value: flow_m3s,
        reason: format!(
            "no {which} depth between 0 and 10 km could be found for this flow in this section: \
             the flow is out of proportion to the section"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corning1() -> Reach {
        Reach::new(7000.0, Section::trapezoid(7.0, 1.5).unwrap(), 1e-4, 0.02).unwrap()
    }

    #[test]
    fn normal_depth_matches_the_corning_oracle() {
        // Reference sec. 2: Corning pool 1 (b = 7, m = 1.5, n = 0.02, S_b = 1e-4):
        // y_n = 0.838 m at 2.7 m3/s and 1.860 m at 11 m3/s (3 printed decimals).
        let r = corning1();
        assert!((r.normal_depth_m(2.7).unwrap() - 0.838).abs() < 5e-4);
        assert!((r.normal_depth_m(11.0).unwrap() - 1.860).abs() < 5e-4);
    }

    #[test]
    fn geometry_of_a_trapezoid_by_hand() {
        // b = 2, m = 1, h = 1: A = 3, T = 4, P = 2 + 2 sqrt 2.
        let s = Section::trapezoid(2.0, 1.0).unwrap();
        assert_eq!(s.area_m2(1.0), 3.0);
        assert_eq!(s.top_width_m(1.0), 4.0);
        assert!((s.wetted_perimeter_m(1.0) - (2.0 + 2.0 * 2f64.sqrt())).abs() < 1e-15);
        // Rectangle b = 4, h = 2: A = 8, T = 4, P = 8, dP/dh = 2, kappa = 7/3 - 4*8*2/(3*4*8).
        let r = Section::rectangle(4.0).unwrap();
        let k = 7.0 / 3.0 - 4.0 * 8.0 * 2.0 / (3.0 * 4.0 * 8.0);
        assert!((r.kappa(2.0) - k).abs() < 1e-15);
    }

    #[test]
    fn critical_depth_of_a_rectangle_is_cube_root() {
        // Rectangle: y_c = (q^2/g)^(1/3), q = Q/b.
        let r = Reach::new(100.0, Section::rectangle(3.0).unwrap(), 1e-3, 0.015).unwrap();
        let q: f64 = 6.0 / 3.0;
        let yc = (q * q / G).cbrt();
        assert!((r.critical_depth_m(6.0).unwrap() - yc).abs() < 1e-10);
    }

    #[test]
    fn bad_geometry_is_an_error() {
        assert!(Section::trapezoid(0.0, 1.0).is_err());
        assert!(Section::trapezoid(1.0, -1.0).is_err());
        assert!(Section::trapezoid(f64::NAN, 1.0).is_err());
        let s = Section::rectangle(1.0).unwrap();
        assert!(Reach::new(-1.0, s, 1e-3, 0.02).is_err());
        assert!(Reach::new(1.0, s, 1e-3, 0.0).is_err());
        assert!(matches!(
            Reach::new(1.0, s, 0.0, 0.02).unwrap().normal_depth_m(1.0),
            Err(CanalError::NoNormalDepth { .. })
        ));
    }
}
