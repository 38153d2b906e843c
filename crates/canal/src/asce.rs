//! The ASCE test canals (Clemmens, Kacerek, Grawitz and Schuurmans 1998, "Test cases for
//! canal control algorithms", *J. Irrig. Drain. Eng.* 124(1):23-30).
//!
//! - Canal 1, the WM lateral (Maricopa-Stanfield, Arizona): steep, `S_b = 0.002`,
//!   `m = 1.5`, `n = 0.014`. Lengths, widths, depths and gates from Clemmens et al. (2015),
//!   Table 1; target depths from Litrico and Fromion (2004), Table 1.
//! - Canal 2, the Corning canal (California): flat, `S_b = 1e-4`, `m = 1.5`, `n = 0.02`.
//!   Geometry and flows from Bonet et al. (2025), *Water* 17(9):1368, Tables 5-6; targets
//!   from Litrico and Fromion (2004), Table 2.

use crate::section::{Reach, Section};

/// One pool of an ASCE test canal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AscePool {
    /// Length, metres.
    pub length_m: f64,
    /// Bottom width, metres.
    pub bottom_width_m: f64,
    /// Canal (bank) depth, metres.
    pub canal_depth_m: f64,
    /// Target depth at the downstream end, metres.
    pub target_depth_m: f64,
    /// Width and height of the check gate closing the pool, metres (`None` for the last).
    pub gate_m: Option<(f64, f64)>,
}

/// A whole test canal: common slope, side slope and roughness, the pools, initial flows.
#[derive(Debug, Clone, PartialEq)]
pub struct AsceCanal {
    /// Name.
    pub name: &'static str,
    /// Bed slope.
    pub bed_slope: f64,
    /// Side slope, H:V.
    pub side_slope: f64,
    /// Manning n.
    pub manning_n: f64,
    /// The eight pools, upstream first.
    pub pools: [AscePool; 8],
    /// Initial flow at the head, m3/s.
    pub head_flow_m3s: f64,
    /// Initial offtake flow at the downstream end of each pool, m3/s.
    pub offtake_m3s: [f64; 8],
    /// Initial flow leaving the end of the canal, m3/s.
    pub end_flow_m3s: f64,
}

const fn p(l: f64, b: f64, d: f64, t: f64, gate: Option<(f64, f64)>) -> AscePool {
    AscePool {
        length_m: l,
        bottom_width_m: b,
        canal_depth_m: d,
        target_depth_m: t,
        gate_m: gate,
    }
}

/// Test canal 1 (WM lateral), test 1-1 initial flows (head 0.8 m3/s, 0.1 m3/s per offtake).
pub const WM: AsceCanal = AsceCanal {
    name: "wm",
    bed_slope: 0.002,
    side_slope: 1.5,
    manning_n: 0.014,
    pools: [
        p(100.0, 1.0, 1.1, 0.9, Some((1.5, 1.0))),
        p(1200.0, 1.0, 1.1, 0.9, Some((1.5, 1.0))),
        p(400.0, 1.0, 1.0, 0.8, Some((1.5, 0.9))),
        p(800.0, 0.8, 1.1, 0.9, Some((1.2, 1.0))),
        p(2000.0, 0.8, 1.1, 0.9, Some((1.2, 1.0))),
        p(1700.0, 0.8, 1.0, 0.8, Some((1.2, 0.9))),
        p(1600.0, 0.6, 1.0, 0.8, Some((1.0, 0.9))),
        p(1700.0, 0.6, 1.0, 0.8, None),
    ],
    head_flow_m3s: 0.8,
    offtake_m3s: [0.1; 8],
    end_flow_m3s: 0.0,
};

/// Test canal 2 (Corning), initial flows of Bonet et al. (2025) (head 13.7 m3/s).
pub const CORNING: AsceCanal = AsceCanal {
    name: "corning",
    bed_slope: 1e-4,
    side_slope: 1.5,
    manning_n: 0.02,
    pools: [
        p(7000.0, 7.0, 2.5, 2.1, Some((7.0, 2.3))),
        p(3000.0, 7.0, 2.5, 2.1, Some((7.0, 2.3))),
        p(3000.0, 7.0, 2.5, 2.1, Some((7.0, 2.3))),
        p(4000.0, 6.0, 2.3, 1.9, Some((6.0, 2.1))),
        p(4000.0, 6.0, 2.3, 1.9, Some((6.0, 2.1))),
        p(3000.0, 5.0, 2.3, 1.7, Some((5.0, 1.8))),
        p(2000.0, 5.0, 1.9, 1.7, Some((5.0, 1.8))),
        p(2000.0, 5.0, 1.9, 1.7, None),
    ],
    head_flow_m3s: 13.7,
    offtake_m3s: [1.7, 1.8, 2.7, 0.3, 0.2, 0.8, 1.2, 2.3],
    end_flow_m3s: 2.7,
};

impl AsceCanal {
    /// Pool `k` (1-based) as a [`Reach`] with its target depth.
    pub fn reach(&self, k: usize) -> Option<(Reach, f64)> {
        let pool = self.pools.get(k.checked_sub(1)?)?;
        let reach = Reach {
            length_m: pool.length_m,
            section: Section {
                bottom_width_m: pool.bottom_width_m,
                side_slope: self.side_slope,
            },
            bed_slope: self.bed_slope,
            manning_n: self.manning_n,
        };
        Some((reach, pool.target_depth_m))
    }
}

/// Pool `k` (1-based) of `canal` (`"wm"` or `"corning"`), with its target depth.
pub fn pool(canal: &str, k: usize) -> Option<(Reach, f64)> {
    match canal {
        "wm" => WM.reach(k),
        "corning" => CORNING.reach(k),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn flows_balance() {
        // Head flow = offtakes + end flow; the check flows of the reference follow.
        for c in [super::CORNING, super::WM] {
            let s: f64 = c.offtake_m3s.iter().sum();
            assert!((s + c.end_flow_m3s - c.head_flow_m3s).abs() < 1e-9);
        }
        let checks = [12.0, 10.2, 7.5, 7.2, 7.0, 6.2, 5.0, 2.7];
        let mut q = super::CORNING.head_flow_m3s;
        for (k, off) in super::CORNING.offtake_m3s.iter().enumerate() {
            q -= off;
            assert!((q - checks[k]).abs() < 1e-9);
        }
    }
}
