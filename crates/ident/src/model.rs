//! Polynomial models in Ljung's convention and their simulation and prediction.
//!
//! ```text
//! A(q) y(t) = B(q)/F(q) u(t - nk) + C(q)/D(q) e(t)
//! A = 1 + a1 q^-1 + ... + a_na q^-na        C = 1 + c1 q^-1 + ... + c_nc q^-nc
//! B = b1 + b2 q^-1 + ... + b_nb q^-(nb-1)   D = 1 + d1 q^-1 + ... + d_nd q^-nd
//!                                            F = 1 + f1 q^-1 + ... + f_nf q^-nf
//! ```
//!
//! ARX uses A and B, ARMAX A, B and C, OE B and F, Box–Jenkins B, C, D and F. `nk` is the
//! number of whole samples between an input change and the first output sample that sees it.

use crate::error::IdentError;
use canalid_lti::{filter, poly};
use serde::{Deserialize, Serialize};

/// A model structure of the polynomial family.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum Structure {
    /// `A y = B u(t-nk) + e`, estimated by least squares.
    Arx,
    /// `y = B/F u(t-nk) + e`, output error.
    Oe,
    /// `A y = B u(t-nk) + C e`.
    Armax,
    /// Box–Jenkins: `y = B/F u(t-nk) + C/D e`.
    Bj,
}

impl Structure {
    /// All structures, in the order they are listed in tables.
    pub const ALL: [Structure; 4] = [
        Structure::Arx,
        Structure::Oe,
        Structure::Armax,
        Structure::Bj,
    ];

    /// The lowercase name used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Structure::Arx => "arx",
            Structure::Oe => "oe",
            Structure::Armax => "armax",
            Structure::Bj => "bj",
        }
    }

    /// Which of (na, nb, nc, nd, nf) the structure estimates.
    pub fn uses(self) -> [bool; 5] {
        match self {
            Structure::Arx => [true, true, false, false, false],
            Structure::Oe => [false, true, false, false, true],
            Structure::Armax => [true, true, true, false, false],
            Structure::Bj => [false, true, true, true, true],
        }
    }
}

impl std::fmt::Display for Structure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Structure {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "arx" => Ok(Structure::Arx),
            "oe" => Ok(Structure::Oe),
            "armax" => Ok(Structure::Armax),
            "bj" | "box-jenkins" => Ok(Structure::Bj),
            other => Err(format!(
                "unknown structure '{other}': choose arx, oe, armax or bj"
            )),
        }
    }
}

/// Orders of the polynomials and the input delay in samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Orders {
    /// Order of A.
    pub na: usize,
    /// Number of B coefficients.
    pub nb: usize,
    /// Order of C.
    pub nc: usize,
    /// Order of D.
    pub nd: usize,
    /// Order of F.
    pub nf: usize,
    /// Input delay in samples.
    pub nk: usize,
}

/// Upper bound on any single order: far above anything a canal pool needs, and low enough
/// that a typo (`--na 200`) is caught before a long computation.
pub const MAX_ORDER: usize = 50;

impl Orders {
    /// The orders that `structure` uses, with the others set to zero.
    pub fn for_structure(structure: Structure, all: Orders) -> Orders {
        let u = structure.uses();
        Orders {
            na: if u[0] { all.na } else { 0 },
            nb: all.nb,
            nc: if u[2] { all.nc } else { 0 },
            nd: if u[3] { all.nd } else { 0 },
            nf: if u[4] { all.nf } else { 0 },
            nk: all.nk,
        }
    }

    /// Number of free parameters.
    pub fn n_params(&self) -> usize {
        self.na + self.nb + self.nc + self.nd + self.nf
    }

    /// Checks that the orders make a model of `structure`.
    pub fn validate(&self, structure: Structure) -> Result<(), IdentError> {
        let bad = |message: String| IdentError::InvalidOrders {
            structure: structure.name().into(),
            message,
        };
        if self.nb == 0 {
            return Err(bad(
                "nb must be at least 1 (the model needs an input term)".into()
            ));
        }
        for (name, v) in [
            ("na", self.na),
            ("nb", self.nb),
            ("nc", self.nc),
            ("nd", self.nd),
            ("nf", self.nf),
            ("nk", self.nk),
        ] {
            if v > MAX_ORDER {
                return Err(bad(format!(
                    "{name} = {v} is above the supported maximum {MAX_ORDER}"
                )));
            }
        }
        if structure == Structure::Armax && self.nc == 0 {
            return Err(bad("ARMAX needs nc >= 1 (with nc = 0 it is ARX)".into()));
        }
        if structure == Structure::Oe && self.nf == 0 {
            return Err(bad(
                "OE needs nf >= 1 (with nf = 0 it is a FIR model)".into()
            ));
        }
        if structure == Structure::Bj && (self.nf == 0 || (self.nc == 0 && self.nd == 0)) {
            return Err(bad("BJ needs nf >= 1 and nc + nd >= 1".into()));
        }
        Ok(())
    }

    /// The orders as printed in tables, e.g. `na=2 nb=2 nc=2 nk=6`.
    pub fn label(&self, structure: Structure) -> String {
        let u = structure.uses();
        let mut s = String::new();
        for (i, (name, v)) in [
            ("na", self.na),
            ("nb", self.nb),
            ("nc", self.nc),
            ("nd", self.nd),
            ("nf", self.nf),
        ]
        .iter()
        .enumerate()
        {
            if u[i] {
                s.push_str(&format!("{name}={v} "));
            }
        }
        s.push_str(&format!("nk={}", self.nk));
        s
    }
}

/// A discrete polynomial model with known coefficients.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolyModel {
    /// The structure the model was estimated in.
    pub structure: Structure,
    /// Orders and delay.
    pub orders: Orders,
    /// Sample time in seconds.
    pub sample_time_s: f64,
    /// `[1, a1, ..., a_na]`.
    pub a: Vec<f64>,
    /// `[b1, ..., b_nb]`, without the `nk` leading zeros.
    pub b: Vec<f64>,
    /// `[1, c1, ..., c_nc]`.
    pub c: Vec<f64>,
    /// `[1, d1, ..., d_nd]`.
    pub d: Vec<f64>,
    /// `[1, f1, ..., f_nf]`.
    pub f: Vec<f64>,
}

impl PolyModel {
    /// Builds the model from a parameter vector ordered `[a.., b.., c.., d.., f..]`.
    ///
    /// # Panics
    /// If `theta.len() != orders.n_params()` (a programming error).
    pub fn from_theta(
        structure: Structure,
        orders: Orders,
        sample_time_s: f64,
        theta: &[f64],
    ) -> Self {
        assert_eq!(theta.len(), orders.n_params(), "parameter vector length");
        let mut k = 0;
        let mut monic = |n: usize| {
            let mut p = Vec::with_capacity(n + 1);
            p.push(1.0);
            p.extend_from_slice(&theta[k..k + n]);
            k += n;
            p
        };
        let a = monic(orders.na);
        let b = theta[k..k + orders.nb].to_vec();
        k += orders.nb;
        let mut monic = |n: usize| {
            let mut p = Vec::with_capacity(n + 1);
            p.push(1.0);
            p.extend_from_slice(&theta[k..k + n]);
            k += n;
            p
        };
        let c = monic(orders.nc);
        let d = monic(orders.nd);
        let f = monic(orders.nf);
        PolyModel {
            structure,
            orders,
            sample_time_s,
            a,
            b,
            c,
            d,
            f,
        }
    }

    /// The parameter vector `[a1.., b1.., c1.., d1.., f1..]`.
    pub fn theta(&self) -> Vec<f64> {
        let mut t = Vec::with_capacity(self.orders.n_params());
        t.extend_from_slice(&self.a[1..]);
        t.extend_from_slice(&self.b);
        t.extend_from_slice(&self.c[1..]);
        t.extend_from_slice(&self.d[1..]);
        t.extend_from_slice(&self.f[1..]);
        t
    }

    /// Names of the parameters in [`PolyModel::theta`] order: `a1, .., b1, .., c1, ..`.
    pub fn parameter_names(&self) -> Vec<String> {
        parameter_names(&self.orders)
    }

    /// `B(q) q^-nk` with the leading zeros, as a filter numerator.
    pub fn b_delayed(&self) -> Vec<f64> {
        let mut bd = vec![0.0; self.orders.nk];
        bd.extend_from_slice(&self.b);
        bd
    }

    /// The denominator of the input-to-output transfer function, `A(q) F(q)`.
    pub fn g_denominator(&self) -> Vec<f64> {
        poly::mul(&self.a, &self.f)
    }

    /// Static gain of the input-to-output transfer function, `B(1) / (A(1) F(1))`.
    pub fn static_gain(&self) -> f64 {
        poly::at_one(&self.b) / (poly::at_one(&self.a) * poly::at_one(&self.f))
    }

    /// True when the input-to-output part is stable (roots of A F inside the unit circle).
    pub fn is_stable(&self) -> bool {
        poly::is_stable(&self.g_denominator())
    }

    /// A step horizon from the model's own time scale, s: 1.5 times the time after which
    /// its unit step stays within 2 % of its final value, at least 20 samples; for a model
    /// that does not settle within [`MAX_STEP_SAMPLES`] samples (integrating, unstable or
    /// very slow), that many samples. A lab canal settling in a minute gets a minute-scale
    /// axis, a pool settling in two hours a three-hour one.
    pub fn step_horizon_s(&self) -> f64 {
        let ts = self.sample_time_s;
        let y = self.simulate(&vec![1.0; MAX_STEP_SAMPLES]);
        let last = y.last().copied().unwrap_or(0.0);
        // Settled: the last tenth of the long step moves by less than the 2 % band.
        let tail_moves = y[MAX_STEP_SAMPLES * 9 / 10..]
            .iter()
            .fold(0.0_f64, |d, v| d.max((v - last).abs()));
        if !last.is_finite() || tail_moves.is_nan() || tail_moves > 0.02 * last.abs() {
            return MAX_STEP_SAMPLES as f64 * ts;
        }
        let band = 0.02 * last.abs();
        let settled = y
            .iter()
            .rposition(|v| (v - last).abs() > band)
            .map_or(0, |k| k + 1);
        (1.5 * settled as f64).max(20.0) * ts
    }

    /// Simulated output `B/(A F) u(t - nk)` from rest (zero initial conditions; the input
    /// before the first sample is taken as zero, as for data in deviation variables).
    pub fn simulate(&self, u: &[f64]) -> Vec<f64> {
        canalid_lti::filtered(&self.b_delayed(), &self.g_denominator(), u)
    }

    /// One-step-ahead prediction errors `e(t) = D/C (A y - B/F u(t-nk))` from zero initial
    /// conditions.
    pub fn residuals(&self, y: &[f64], u: &[f64]) -> Vec<f64> {
        let w = canalid_lti::filtered(&self.b_delayed(), &self.f, u);
        let mut v = canalid_lti::filtered(&self.a, &[1.0], y);
        for (vi, wi) in v.iter_mut().zip(&w) {
            *vi -= wi;
        }
        canalid_lti::filtered(&self.d, &self.c, &v)
    }

    /// The k-step-ahead prediction `yhat(t | t-k)` (Ljung 1999, eq. 3.31):
    /// `yhat = W_k G u + (1 - W_k) y`, `W_k = Hbar_k H^-1`, where `Hbar_k` is the first `k`
    /// terms of the impulse response of `H = C/(A D)` and `G = B q^-nk/(A F)`. `k = 0` is
    /// not a prediction and is treated as `k = 1`; a very large `k` gives the simulation.
    /// Zero initial conditions.
    ///
    /// The two terms are filtered as the predictor is written once `A` cancels,
    ///
    /// ```text
    /// yhat = Hbar_k D B q^-nk / (C F) u  +  (C - Hbar_k A D) / C y,
    /// ```
    ///
    /// so that only `C` and `F` divide: the predictor is right for an unstable `A` (an
    /// unstable ARX or ARMAX), where going through a simulation of `G` would diverge. For
    /// ARX (`C = D = F = 1`) it is the textbook recursion on measured outputs,
    /// `yhat = Hbar_k B u(t-nk) + (1 - Hbar_k A) y`. `(C - Hbar_k A D)` has no term below
    /// lag `k` (`Hbar_k` is `C/(A D)` to order `k - 1`); those terms are set to zero exactly.
    /// The model's `F` must be stable (the prediction-error search keeps it so).
    pub fn predict(&self, y: &[f64], u: &[f64], k: usize) -> Vec<f64> {
        let k = k.max(1);
        let ad = poly::mul(&self.a, &self.d);
        // Beyond the record length the extra terms of Hbar_k never reach a sample.
        let hbar = canalid_lti::impulse_response(&self.c, &ad, k.min(y.len().max(1)));
        let num_u = poly::mul(&poly::mul(&hbar, &self.d), &self.b_delayed());
        let den_u = poly::mul(&self.c, &self.f);
        let had = poly::mul(&hbar, &ad);
        let len = had.len().max(self.c.len());
        let mut num_y: Vec<f64> = (0..len)
            .map(|i| self.c.get(i).copied().unwrap_or(0.0) - had.get(i).copied().unwrap_or(0.0))
            .collect();
        for v in num_y.iter_mut().take(k) {
            *v = 0.0;
        }
        let pu = canalid_lti::filtered(&num_u, &den_u, u);
        let mut py = vec![0.0; y.len()];
        filter(&num_y, &self.c, y, &mut py);
        pu.iter().zip(&py).map(|(a, b)| a + b).collect()
    }

    /// Whether the model is one a user can be handed: `None` when it is, else why not.
    ///
    /// Not admissible: a root of `A F` at `|z| >= 1 - `[`PLANT_ROOT_MARGIN`] (the
    /// simulation diverges or integrates), or a root of the noise model `C` or `D` at
    /// `|z| >= 1 - `[`NOISE_ROOT_MARGIN`] (a `C` root there makes the predictor not
    /// invertible, a `D` root integrates the noise; either lets the estimated free
    /// response absorb an offset or a drift and makes the loss meaningless).
    pub fn inadmissible_reason(&self) -> Option<String> {
        // Every root inside |z| < r is the Schur-Cohn stability of the polynomial with roots
        // z/r (coefficients p_i / r^i of p_0 + p_1 q^-1 + ..): no root finding for the admissible models a search mostly has; the
        // roots are computed for the message only.
        let inside = |p: &[f64], r: f64| {
            let mut scale = 1.0;
            let q: Vec<f64> = p
                .iter()
                .map(|c| {
                    let v = c * scale;
                    scale /= r;
                    v
                })
                .collect();
            p.len() <= 1 || poly::is_stable(&q)
        };
        let g = self.g_denominator();
        if !inside(&g, 1.0 - PLANT_ROOT_MARGIN) {
            return Some(format!(
                "A F has a root at |z| = {:.5}: the input-output model is unstable or integrating",
                poly::max_root_modulus(&g)
            ));
        }
        for (name, p) in [("C", &self.c), ("D", &self.d)] {
            if !inside(p, 1.0 - NOISE_ROOT_MARGIN) {
                return Some(format!(
                    "{name} has a root at |z| = {:.5}: the noise model has a root on the unit circle",
                    poly::max_root_modulus(p)
                ));
            }
        }
        None
    }
}

/// A root of `A F` this close to the unit circle makes the deterministic part not
/// admissible: `1e-6` is far above the error of computed roots (a double root at 1 is
/// found to about `sqrt(eps) = 1.5e-8`) and far below any pole of a stable pool (a pole at
/// `1 - 1e-6` is a time constant of 10^6 samples).
pub const PLANT_ROOT_MARGIN: f64 = 1e-6;

/// A root of `C` or `D` this close to the unit circle makes the noise model not admissible.
/// `1e-3` is a time constant of 1000 samples, longer than the records this is for (a few
/// hundred samples): over such a record the root is not told apart from one on the circle,
/// and the prediction-error search holds `C` roots at `1 - 1e-6` when it reaches the circle.
pub const NOISE_ROOT_MARGIN: f64 = 1e-3;

/// Parameter names for the given orders: `a1, .., b1, .., c1, .., d1, .., f1, ..`.
pub fn parameter_names(o: &Orders) -> Vec<String> {
    let mut names = Vec::with_capacity(o.n_params());
    for (p, n) in [
        ("a", o.na),
        ("b", o.nb),
        ("c", o.nc),
        ("d", o.nd),
        ("f", o.nf),
    ] {
        for i in 1..=n {
            names.push(format!("{p}{i}"));
        }
    }
    names
}

/// The longest step [`PolyModel::step_horizon_s`] simulates, samples.
pub const MAX_STEP_SAMPLES: usize = 20_000;

#[cfg(test)]
mod tests {
    use super::*;

    fn first_order(a: f64, nk: usize) -> PolyModel {
        PolyModel::from_theta(
            Structure::Arx,
            Orders {
                na: 1,
                nb: 1,
                nk,
                ..Default::default()
            },
            60.0,
            &[-a, 1.0 - a],
        )
    }

    #[test]
    fn step_horizon_follows_the_model_time_scale() {
        // y(k) = a y(k-1) + (1-a) u(k-1-...): the unit step is 1 - a^(k-nk+1) from k = nk;
        // it stays within 2 % once a^m <= 0.02, m = ceil(ln 0.02 / ln a).
        for (a, nk) in [(0.9, 1), (0.99, 3), (0.5, 1)] {
            let m = (0.02f64.ln() / f64::ln(a)).ceil();
            let settled = m + nk as f64 - 1.0;
            let expect = (1.5 * settled).max(20.0) * 60.0;
            let h = first_order(a, nk).step_horizon_s();
            assert!(
                (h - expect).abs() <= 1.5 * 60.0 + 1e-9,
                "a {a}: {h} vs {expect}"
            );
        }
        // An integrator never settles: the cap.
        let int = PolyModel::from_theta(
            Structure::Arx,
            Orders {
                na: 1,
                nb: 1,
                nk: 1,
                ..Default::default()
            },
            60.0,
            &[-1.0, 0.5],
        );
        assert_eq!(int.step_horizon_s(), MAX_STEP_SAMPLES as f64 * 60.0);
    }

    fn eq17() -> PolyModel {
        crate::synthetic::paper000_eq17()
    }

    #[test]
    fn theta_round_trip_and_names() {
        let m = eq17();
        assert_eq!(
            m.theta(),
            vec![-1.412, 0.4464, 0.01232, -0.01094, -0.9772, 0.1741]
        );
        assert_eq!(m.parameter_names(), ["a1", "a2", "b1", "b2", "c1", "c2"]);
        assert_eq!(m.b_delayed().len(), 8);
        // Static gain B(1)/A(1) = 0.00138/0.0344.
        assert!((m.static_gain() - 0.00138 / 0.0344).abs() < 1e-12);
    }

    #[test]
    fn simulation_is_the_difference_equation() {
        let m = eq17();
        let u: Vec<f64> = (0..60)
            .map(|t| if (t / 10) % 2 == 0 { 100.0 } else { -100.0 })
            .collect();
        let y = m.simulate(&u);
        for t in 0..60 {
            let yp = |k: usize| if t >= k { y[t - k] } else { 0.0 };
            let up = |k: usize| if t >= k { u[t - k] } else { 0.0 };
            let rhs = 1.412 * yp(1) - 0.4464 * yp(2) + 0.01232 * up(6) - 0.01094 * up(7);
            assert!((y[t] - rhs).abs() < 1e-12);
        }
        assert!(y[..6].iter().all(|v| *v == 0.0));
    }

    #[test]
    fn residuals_recover_the_noise_and_prediction_limits() {
        // Data generated by the model itself from zero initial conditions: the residuals are
        // the noise exactly, and infinite-horizon prediction is simulation.
        let m = eq17();
        let n = 200;
        let u: Vec<f64> = (0..n)
            .map(|t| if (t / 13) % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let e: Vec<f64> = (0..n)
            .map(|t| ((t * 7919) % 101) as f64 / 101.0 - 0.5)
            .collect();
        let ys = m.simulate(&u);
        let noise = canalid_lti::filtered(&m.c, &m.a, &e);
        let y: Vec<f64> = ys.iter().zip(&noise).map(|(a, b)| a + b).collect();
        let r = m.residuals(&y, &u);
        for t in 0..n {
            assert!((r[t] - e[t]).abs() < 1e-10);
        }
        let p1 = m.predict(&y, &u, 1);
        for t in 0..n {
            assert!((y[t] - p1[t] - e[t]).abs() < 1e-10, "one-step error is e");
        }
        let pinf = m.predict(&y, &u, 10_000);
        for t in 0..n {
            assert!((pinf[t] - ys[t]).abs() < 1e-8);
        }
        // k-step error is the MA(k-1) part of the noise: sum_{i<k} h_i e(t-i).
        let k = 3;
        let h = canalid_lti::impulse_response(&m.c, &m.a, k);
        let pk = m.predict(&y, &u, k);
        for t in 5..n {
            let err: f64 = (0..k).map(|i| h[i] * e[t - i]).sum();
            assert!((y[t] - pk[t] - err).abs() < 1e-9);
        }
    }

    /// The ARX k-step predictor written out as the textbook recursion: predict
    /// `y(t-k+1), .., y(t)` one after the other from the data up to `t - k`, each step using
    /// measured outputs where they are known and the predictions where they are not.
    fn arx_k_step_by_recursion(m: &PolyModel, y: &[f64], u: &[f64], k: usize) -> Vec<f64> {
        let n = y.len();
        let at = |x: &[f64], t: isize| if t >= 0 { x[t as usize] } else { 0.0 };
        let mut out = vec![0.0; n];
        for t in 0..n as isize {
            let origin = t - k as isize; // last measured output used
            let mut z: Vec<f64> = y.to_vec();
            for s in (origin + 1).max(0)..=t {
                let mut v = 0.0;
                for (i, ai) in m.a.iter().enumerate().skip(1) {
                    v -= ai * at(&z, s - i as isize);
                }
                for (j, bj) in m.b.iter().enumerate() {
                    v += bj * at(u, s - (m.orders.nk + j) as isize);
                }
                z[s as usize] = v;
            }
            out[t as usize] = z[t as usize];
        }
        out
    }

    #[test]
    fn arx_k_step_is_the_recursion_on_measured_outputs_even_when_unstable() {
        // An unstable ARX (pole at 1.39, the one of issue 10's real record) and a stable one.
        for a1 in [-1.39, -0.8] {
            let m = PolyModel::from_theta(
                Structure::Arx,
                Orders {
                    na: 1,
                    nb: 2,
                    nk: 3,
                    ..Default::default()
                },
                60.0,
                &[a1, 0.5, 0.2],
            );
            let n = 300;
            let u: Vec<f64> = (0..n)
                .map(|t| if (t / 11) % 2 == 0 { 1.0 } else { -1.0 })
                .collect();
            // Measured outputs of some bounded system: the predictor only reads them.
            let y: Vec<f64> = (0..n)
                .map(|t| (t as f64 * 0.13).sin() + ((t * 7919) % 101) as f64 / 500.0)
                .collect();
            for k in [1, 2, 3, 5] {
                let want = arx_k_step_by_recursion(&m, &y, &u, k);
                let got = m.predict(&y, &u, k);
                for t in 0..n {
                    // Relative 1e-9: the two are the same sums in another order; values
                    // are O(1) for k = 1 and grow as 1.39^k.
                    assert!(
                        (got[t] - want[t]).abs() < 1e-9 * (1.0 + want[t].abs()),
                        "a1 {a1} k {k} t {t}: {} vs {}",
                        got[t],
                        want[t]
                    );
                }
            }
        }
    }

    #[test]
    fn k_step_of_a_stable_bj_is_the_simulation_form_and_noise_free_is_exact() {
        // For a stable model yhat = y - W_k (y - G u) (the form through the simulation of
        // G) gives the same predictor: an independent way to compute it.
        let m = PolyModel::from_theta(
            Structure::Bj,
            Orders {
                nb: 2,
                nc: 1,
                nd: 2,
                nf: 2,
                nk: 2,
                ..Default::default()
            },
            1.0,
            &[0.8, 0.3, 0.4, -0.5, 0.2, -1.2, 0.5],
        );
        let n = 250;
        let u: Vec<f64> = (0..n)
            .map(|t| if (t / 9) % 3 == 0 { 1.0 } else { -1.0 })
            .collect();
        let e: Vec<f64> = (0..n)
            .map(|t| ((t * 7919) % 101) as f64 / 101.0 - 0.5)
            .collect();
        let ys = m.simulate(&u);
        let v = canalid_lti::filtered(&m.c, &m.d, &e);
        let y: Vec<f64> = ys.iter().zip(&v).map(|(a, b)| a + b).collect();
        let ad = poly::mul(&m.a, &m.d);
        for k in [1, 3, 7] {
            let hbar = canalid_lti::impulse_response(&m.c, &ad, k);
            let num = poly::mul(&hbar, &ad);
            let diff: Vec<f64> = y.iter().zip(&ys).map(|(a, b)| a - b).collect();
            let wdiff = canalid_lti::filtered(&num, &m.c, &diff);
            let p = m.predict(&y, &u, k);
            for t in 0..n {
                assert!((p[t] - (y[t] - wdiff[t])).abs() < 1e-10, "k {k} t {t}");
            }
        }
        // Noise-free data from rest: every horizon predicts the output exactly, and so
        // equals the simulation.
        for k in [1, 4, 10_000] {
            let p = m.predict(&ys, &u, k);
            for t in 0..n {
                assert!((p[t] - ys[t]).abs() < 1e-9, "k {k} t {t}");
            }
        }
    }

    #[test]
    fn admissibility_of_plant_and_noise_roots() {
        let mut m = eq17();
        assert_eq!(m.inadmissible_reason(), None);
        // An integrator: pole at exactly 1.
        m.a = poly::mul(&[1.0, -1.0], &[1.0, -0.5]);
        let r = m.inadmissible_reason().expect("an integrator");
        assert!(r.contains("A F") && r.contains("1.00000"), "{r}");
        let mut m = eq17();
        m.a = vec![1.0, -1.39];
        assert!(m.inadmissible_reason().unwrap().contains("1.39000"));
        // Issue 10's BJ noise model C = (1 - q^-1)(1 + 0.6 q^-1).
        let mut m = eq17();
        m.c = poly::mul(&[1.0, -1.0], &[1.0, 0.6]);
        let r = m.inadmissible_reason().unwrap();
        assert!(r.starts_with("C has a root at |z| = 1.00000"), "{r}");
        // A noise pole at 0.95 is a good noise model; at 0.9995 it is an integrator.
        let mut m = eq17();
        m.d = vec![1.0, -0.95];
        assert_eq!(m.inadmissible_reason(), None);
        m.d = vec![1.0, -0.9995];
        assert!(m.inadmissible_reason().unwrap().starts_with("D has"));
        // The margins are where they say: a complex pair of C at 0.9985 passes, at 0.9995 not.
        for (r, ok) in [(0.9985, true), (0.9995, false)] {
            let mut m = eq17();
            m.c = vec![1.0, -2.0 * r * 0.3f64.cos(), r * r];
            assert_eq!(m.inadmissible_reason().is_none(), ok, "{r}");
        }
        let mut m = eq17();
        m.a = poly::mul(&[1.0, -(1.0 - 2e-6)], &[1.0, -0.5]);
        assert_eq!(m.inadmissible_reason(), None);
        m.a = poly::mul(&[1.0, -(1.0 - 5e-7)], &[1.0, -0.5]);
        assert!(m.inadmissible_reason().is_some());
    }

    #[test]
    fn orders_validation() {
        let o = Orders {
            na: 2,
            nb: 0,
            ..Default::default()
        };
        assert!(o.validate(Structure::Arx).is_err());
        let o = Orders {
            na: 2,
            nb: 2,
            nc: 0,
            ..Default::default()
        };
        assert!(o.validate(Structure::Armax).is_err());
        let o = Orders {
            nb: 2,
            nf: 2,
            nk: 60,
            ..Default::default()
        };
        assert!(o.validate(Structure::Oe).is_err());
        assert!("ARMAX".parse::<Structure>().is_ok());
        assert!("armx".parse::<Structure>().is_err());
    }
}
