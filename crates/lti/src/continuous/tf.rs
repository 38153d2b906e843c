//! The transfer-function type: `N(s)/D(s) e^{-tau s}`, numerator and denominator sums of
//! `c s^q` with real `q`.

use super::ModelError;
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

/// Two exponents closer than this are the same power of `s`. Exponents come from text with at
/// most a few decimals or from sums of such, so anything closer is rounding in the sums.
pub const POWER_TOLERANCE: f64 = 1e-12;

/// An exponent as meant: whole exponents snapped so that integer-order models are recognised
/// exactly, and any other to the nearest multiple of `1e-12`, because sums of printed
/// exponents (0.91 + 1) carry binary rounding (the snapped value prints as written).
pub(crate) fn snap_power(p: f64) -> f64 {
    if (p - p.round()).abs() < POWER_TOLERANCE {
        p.round()
    } else {
        (p * 1e12).round() / 1e12
    }
}

/// One term `coef * s^power`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Term {
    /// The coefficient `c`.
    pub coef: f64,
    /// The exponent `q` (any real number).
    pub power: f64,
}

/// A sum of terms `sum_i c_i s^{q_i}`, kept with increasing, distinct exponents and no zero
/// coefficient (the zero polynomial is the empty sum).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FracPoly {
    terms: Vec<Term>,
}

impl FracPoly {
    /// The sum of the given `(coef, power)` pairs, merged and sorted.
    pub fn new(pairs: &[(f64, f64)]) -> Self {
        let mut p = FracPoly {
            terms: pairs
                .iter()
                .map(|&(coef, power)| Term { coef, power })
                .collect(),
        };
        p.normalize();
        p
    }

    /// The constant `c`.
    pub fn constant(c: f64) -> Self {
        Self::new(&[(c, 0.0)])
    }

    /// The monomial `c s^q`.
    pub fn monomial(c: f64, q: f64) -> Self {
        Self::new(&[(c, q)])
    }

    /// The terms in increasing powers.
    pub fn terms(&self) -> &[Term] {
        &self.terms
    }

    /// True for the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    /// True when every exponent is a whole number.
    pub fn is_integer(&self) -> bool {
        self.terms
            .iter()
            .all(|t| (t.power - t.power.round()).abs() < POWER_TOLERANCE)
    }

    /// The highest term (`None` for zero).
    pub fn leading(&self) -> Option<Term> {
        self.terms.last().copied()
    }

    /// The lowest term (`None` for zero).
    pub fn lowest(&self) -> Option<Term> {
        self.terms.first().copied()
    }

    fn normalize(&mut self) {
        self.terms.sort_by(|a, b| a.power.total_cmp(&b.power));
        let mut out: Vec<Term> = Vec::with_capacity(self.terms.len());
        for t in self.terms.drain(..) {
            match out.last_mut() {
                Some(last) if (last.power - t.power).abs() < POWER_TOLERANCE => {
                    last.coef += t.coef;
                }
                _ => out.push(t),
            }
        }
        for t in &mut out {
            t.power = snap_power(t.power);
        }
        out.retain(|t| t.coef != 0.0);
        self.terms = out;
    }

    /// The sum of two polynomials.
    pub fn add(&self, other: &FracPoly) -> FracPoly {
        let mut t = self.terms.clone();
        t.extend_from_slice(&other.terms);
        let mut p = FracPoly { terms: t };
        p.normalize();
        p
    }

    /// `c * self`.
    pub fn scale(&self, c: f64) -> FracPoly {
        let mut p = FracPoly {
            terms: self
                .terms
                .iter()
                .map(|t| Term {
                    coef: t.coef * c,
                    power: t.power,
                })
                .collect(),
        };
        p.normalize();
        p
    }

    /// `self * s^q`.
    pub fn shift(&self, q: f64) -> FracPoly {
        let mut p = FracPoly {
            terms: self
                .terms
                .iter()
                .map(|t| Term {
                    coef: t.coef,
                    power: t.power + q,
                })
                .collect(),
        };
        p.normalize();
        p
    }

    /// The product of two polynomials (every pair of terms).
    pub fn mul(&self, other: &FracPoly) -> FracPoly {
        let mut t = Vec::with_capacity(self.terms.len() * other.terms.len());
        for a in &self.terms {
            for b in &other.terms {
                t.push(Term {
                    coef: a.coef * b.coef,
                    power: a.power + b.power,
                });
            }
        }
        let mut p = FracPoly { terms: t };
        p.normalize();
        p
    }

    /// The value at a complex `s`, with the principal branch `s^q = |s|^q e^{i q arg s}`,
    /// `arg s` in `(-pi, pi]` (the branch on which the Laplace transforms of the models live).
    pub fn eval(&self, s: Complex64) -> Complex64 {
        let (r, th) = (s.norm(), s.arg());
        if r == 0.0 {
            return self
                .terms
                .iter()
                .filter(|t| t.power == 0.0)
                .map(|t| Complex64::new(t.coef, 0.0))
                .sum();
        }
        let lr = r.ln();
        self.terms
            .iter()
            .map(|t| Complex64::from_polar(t.coef * (t.power * lr).exp(), t.power * th))
            .sum()
    }

    /// The value at `s = j w` (`w > 0`): `(jw)^q = w^q e^{i pi q / 2}` exactly. An integer
    /// power `k` (|k| <= 64) is `w^k j^k` with `j^k` one of `1, j, -1, -j` (no sine, cosine
    /// or logarithm: the loop tools evaluate rational loops at millions of frequencies).
    pub fn eval_jw(&self, w: f64) -> Complex64 {
        let mut sum = Complex64::new(0.0, 0.0);
        let mut fractional = false;
        for t in &self.terms {
            let q = t.power;
            // `as` saturates and truncates (one instruction, where `round` is a libm call on
            // the baseline x86-64 target): `k as f64 == q` exactly for whole powers.
            let k = q as i32;
            if k as f64 == q && k.abs() <= 64 {
                let m = t.coef * w.powi(k);
                sum += match k.rem_euclid(4) {
                    0 => Complex64::new(m, 0.0),
                    1 => Complex64::new(0.0, m),
                    2 => Complex64::new(-m, 0.0),
                    _ => Complex64::new(0.0, -m),
                };
            } else {
                fractional = true;
            }
        }
        // The fractional powers in a second pass, so that `ln w` is computed only for them
        // (inside the loop the compiler hoisted the call out of the branch, and evaluated it
        // for every rational loop too).
        if fractional {
            let lw = w.ln();
            for t in &self.terms {
                let q = t.power;
                let k = q as i32;
                if !(k as f64 == q && k.abs() <= 64) {
                    sum += Complex64::from_polar(
                        t.coef * (q * lw).exp(),
                        q * std::f64::consts::FRAC_PI_2,
                    );
                }
            }
        }
        sum
    }

    /// The derivative `sum_i c_i q_i s^{q_i - 1}`.
    pub fn derivative(&self) -> FracPoly {
        let pairs: Vec<(f64, f64)> = self
            .terms
            .iter()
            .map(|t| (t.coef * t.power, t.power - 1.0))
            .collect();
        FracPoly::new(&pairs)
    }

    /// The text form, parseable by [`super::parse`] (`1 + 4*s^0.91`).
    pub fn to_expression(&self) -> String {
        if self.terms.is_empty() {
            return "0".into();
        }
        let mut s = String::new();
        for (i, t) in self.terms.iter().enumerate() {
            let (sign, c) = if t.coef < 0.0 {
                ("-", -t.coef)
            } else {
                ("+", t.coef)
            };
            if i == 0 {
                if sign == "-" {
                    s.push('-');
                }
            } else {
                s.push_str(&format!(" {sign} "));
            }
            let pow = if t.power == 1.0 {
                "s".to_string()
            } else if t.power < 0.0 {
                format!("s^({})", t.power)
            } else {
                format!("s^{}", t.power)
            };
            if t.power == 0.0 {
                s.push_str(&format!("{c}"));
            } else if c == 1.0 {
                s.push_str(&pow);
            } else {
                s.push_str(&format!("{c}*{pow}"));
            }
        }
        s
    }
}

/// The largest `|q|` of a power `s^q` in a model ([`Tf::new`] refuses more): the roots,
/// realisations and contour poles downstream work on polynomials of the exponent's degree
/// (and the exact simulation stops at degree 400 anyway).
pub const MAX_EXPONENT: f64 = 1000.0;

/// A continuous transfer function `G(s) = N(s)/D(s) e^{-tau s}` with fractional powers and
/// an exact delay `tau >= 0` (seconds).
///
/// The constructors keep `N` and `D` as given, apart from cancelling a common power of `s`
/// (`s/(s(s+1))` becomes `1/(s+1)`), so the printed model reads like the text it came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tf {
    /// Numerator `N(s)`.
    pub num: FracPoly,
    /// Denominator `D(s)` (never zero).
    pub den: FracPoly,
    /// Input delay `tau` in seconds.
    pub delay: f64,
}

impl Tf {
    /// `N(s)/D(s) e^{-tau s}`, checked: `D` not zero, coefficients, exponents and the delay
    /// finite, exponents at most [`MAX_EXPONENT`] in size, `tau >= 0`.
    pub fn new(num: FracPoly, den: FracPoly, delay: f64) -> Result<Tf, ModelError> {
        if den.is_zero() {
            return Err(ModelError::InvalidModel {
                reason: "the denominator is zero".into(),
            });
        }
        for t in num.terms().iter().chain(den.terms()) {
            if !(t.coef.is_finite() && t.power.is_finite()) {
                return Err(ModelError::InvalidModel {
                    reason: format!("a term {} s^{} is not finite", t.coef, t.power),
                });
            }
            // Every tool downstream (roots, realisations, the contour's poles) works on a
            // polynomial of the exponent's degree: an exponent of 9.2e18 would allocate
            // that many coefficients. No model of a canal or a laboratory plant comes near.
            if t.power.abs() > MAX_EXPONENT {
                return Err(ModelError::InvalidModel {
                    reason: format!(
                        "the exponent of s^{} is beyond {MAX_EXPONENT}: give a model of a reasonable order",
                        t.power
                    ),
                });
            }
        }
        if !(delay.is_finite() && delay >= 0.0) {
            return Err(ModelError::InvalidModel {
                reason: format!("the delay {delay} s must be a finite number >= 0 (a prediction e^(+s tau) is not causal)"),
            });
        }
        let mut g = Tf { num, den, delay };
        g.cancel_common_power();
        Ok(g)
    }

    /// The constant gain `k`.
    pub fn gain(k: f64) -> Tf {
        Tf {
            num: FracPoly::constant(k),
            den: FracPoly::constant(1.0),
            delay: 0.0,
        }
    }

    /// From coefficient/exponent pairs: `Tf::from_pairs(&[(2.056, 0.0)], &[(1.0, 0.0), (4.0,
    /// 0.91)], 1.05)` is `2.056/(1 + 4 s^0.91) e^{-1.05 s}`.
    pub fn from_pairs(
        num: &[(f64, f64)],
        den: &[(f64, f64)],
        delay: f64,
    ) -> Result<Tf, ModelError> {
        Tf::new(FracPoly::new(num), FracPoly::new(den), delay)
    }

    /// FOPDT `K e^{-tau s}/(1 + T s)`.
    pub fn fopdt(k: f64, t: f64, tau: f64) -> Result<Tf, ModelError> {
        Tf::from_pairs(&[(k, 0.0)], &[(1.0, 0.0), (t, 1.0)], tau)
    }

    /// Fractional FOPDT `K e^{-tau s}/(1 + T s^alpha)`.
    pub fn fractional_fopdt(k: f64, t: f64, alpha: f64, tau: f64) -> Result<Tf, ModelError> {
        Tf::from_pairs(&[(k, 0.0)], &[(1.0, 0.0), (t, alpha)], tau)
    }

    /// `K s^beta e^{-tau s}/(1 + T s^alpha)` (paper 001, `G22` of eq. 2).
    pub fn fractional_zero(
        k: f64,
        t: f64,
        alpha: f64,
        beta: f64,
        tau: f64,
    ) -> Result<Tf, ModelError> {
        Tf::from_pairs(&[(k, beta)], &[(1.0, 0.0), (t, alpha)], tau)
    }

    /// SOPDT `K e^{-tau s}/((1 + T_A s)(1 + T_B s))`.
    pub fn sopdt(k: f64, ta: f64, tb: f64, tau: f64) -> Result<Tf, ModelError> {
        Tf::from_pairs(
            &[(k, 0.0)],
            &[(1.0, 0.0), (ta + tb, 1.0), (ta * tb, 2.0)],
            tau,
        )
    }

    /// Lead-lag `K (1 + T_z s) e^{-tau s}/(1 + T_p s)`.
    pub fn lead_lag(k: f64, tz: f64, tp: f64, tau: f64) -> Result<Tf, ModelError> {
        Tf::from_pairs(&[(k, 0.0), (k * tz, 1.0)], &[(1.0, 0.0), (tp, 1.0)], tau)
    }

    /// Second order with resonance behind a lag:
    /// `K e^{-tau s}/((1 + T s)(1 + 2 zeta s/w_n + s^2/w_n^2))` (the form of `G_{11,5}` in
    /// paper 001, eq. 6, where `zeta = 0`).
    pub fn resonant(k: f64, t: f64, wn: f64, zeta: f64, tau: f64) -> Result<Tf, ModelError> {
        let second = FracPoly::new(&[(1.0, 0.0), (2.0 * zeta / wn, 1.0), (1.0 / (wn * wn), 2.0)]);
        let first = FracPoly::new(&[(1.0, 0.0), (t, 1.0)]);
        Tf::new(FracPoly::constant(k), first.mul(&second), tau)
    }

    fn cancel_common_power(&mut self) {
        if let (Some(a), Some(b)) = (self.num.lowest(), self.den.lowest()) {
            let q = a.power.min(b.power);
            // Only whole common powers are cancelled; both sides keep their shape otherwise.
            if q != 0.0 {
                self.num = self.num.shift(-q);
                self.den = self.den.shift(-q);
            }
        }
    }

    /// True when every exponent is a whole number (the delay may be anything).
    pub fn is_integer_order(&self) -> bool {
        self.num.is_integer() && self.den.is_integer()
    }

    /// The product `self * other` (delays add).
    pub fn mul(&self, other: &Tf) -> Tf {
        let mut g = Tf {
            num: self.num.mul(&other.num),
            den: self.den.mul(&other.den),
            delay: self.delay + other.delay,
        };
        g.cancel_common_power();
        g
    }

    /// The quotient `self / other`; `other` must not be zero and its delay must not exceed
    /// the delay of `self` (the result would predict the input).
    pub fn div(&self, other: &Tf) -> Result<Tf, ModelError> {
        if other.num.is_zero() {
            return Err(ModelError::InvalidModel {
                reason: "division by a zero transfer function".into(),
            });
        }
        Tf::new(
            self.num.mul(&other.den),
            self.den.mul(&other.num),
            self.delay - other.delay,
        )
    }

    /// The sum `self + other`; both must have the same delay (a sum of differently delayed
    /// terms is not of the form `N/D e^{-tau s}`), unless one of them is zero.
    pub fn add(&self, other: &Tf) -> Result<Tf, ModelError> {
        if self.num.is_zero() {
            return Ok(other.clone());
        }
        if other.num.is_zero() {
            return Ok(self.clone());
        }
        if (self.delay - other.delay).abs() > 1e-12 * (1.0 + self.delay.abs()) {
            return Err(ModelError::InvalidModel {
                reason: format!(
                    "a sum of terms with different delays ({} s and {} s) is not one transfer function N(s)/D(s) e^(-tau s)",
                    self.delay, other.delay
                ),
            });
        }
        // Terms over the same denominator add over it: N1/D + N2/D = (N1 + N2)/D. Multiplying
        // the denominators instead would turn a sum of 100 equal lags into (s+1)^100, whose
        // coefficients (up to 1e29) no simulation can use.
        if self.den == other.den {
            let mut g = Tf {
                num: self.num.add(&other.num),
                den: self.den.clone(),
                delay: self.delay,
            };
            g.cancel_common_power();
            return Ok(g);
        }
        let mut g = Tf {
            num: self.num.mul(&other.den).add(&other.num.mul(&self.den)),
            den: self.den.mul(&other.den),
            delay: self.delay,
        };
        g.cancel_common_power();
        Ok(g)
    }

    /// `-self`.
    pub fn neg(&self) -> Tf {
        Tf {
            num: self.num.scale(-1.0),
            den: self.den.clone(),
            delay: self.delay,
        }
    }

    /// The same model without its delay.
    pub fn without_delay(&self) -> Tf {
        Tf {
            delay: 0.0,
            ..self.clone()
        }
    }

    /// `G(s)` at a complex `s` (principal branch), delay included.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        self.num.eval(s) / self.den.eval(s) * (-s * self.delay).exp()
    }

    /// `G(jw)` for `w > 0`, delay included.
    pub fn eval_jw(&self, w: f64) -> Complex64 {
        let g = self.num.eval_jw(w) / self.den.eval_jw(w);
        if self.delay == 0.0 {
            // No sine and cosine of 0 for the rational parts the loop tools evaluate.
            g
        } else {
            g * Complex64::from_polar(1.0, -w * self.delay)
        }
    }

    /// The highest exponent of the numerator minus that of the denominator: `G(s)` behaves
    /// like `c s^{excess}` for large `s`. Negative for strictly proper models, zero for
    /// biproper ones, positive for improper ones (`None` for `G = 0`).
    pub fn high_frequency_excess(&self) -> Option<f64> {
        Some(self.num.leading()?.power - self.den.leading()?.power)
    }

    /// The static gain `G(0)`: finite when the lowest powers of `N` and `D` match (after the
    /// cancellation of common powers that means a constant denominator term), `0` when the
    /// numerator starts higher, infinite (an integrator) when the denominator does.
    pub fn static_gain(&self) -> f64 {
        match (self.num.lowest(), self.den.lowest()) {
            (None, _) => 0.0,
            (Some(n), Some(d)) => {
                if (n.power - d.power).abs() < POWER_TOLERANCE {
                    n.coef / d.coef
                } else if n.power > d.power {
                    0.0
                } else {
                    f64::INFINITY * (n.coef / d.coef).signum()
                }
            }
            _ => f64::NAN,
        }
    }

    /// The text form, parseable by [`super::parse`]:
    /// `(2.056)/(1 + 4*s^0.91)*exp(-1.05*s)`.
    pub fn to_expression(&self) -> String {
        let mut s = format!(
            "({})/({})",
            self.num.to_expression(),
            self.den.to_expression()
        );
        if self.delay > 0.0 {
            s.push_str(&format!("*exp(-{}*s)", self.delay));
        }
        s
    }
}

impl std::fmt::Display for Tf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.to_expression())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polynomial_arithmetic_merges_and_sorts() {
        let a = FracPoly::new(&[(4.0, 0.91), (1.0, 0.0)]);
        let b = FracPoly::new(&[(1.0, 0.0), (-4.0, 0.91)]);
        // (1 + 4 s^0.91)(1 - 4 s^0.91) = 1 - 16 s^1.82
        let p = a.mul(&b);
        assert_eq!(p.terms().len(), 2);
        assert_eq!(
            p.terms()[0],
            Term {
                coef: 1.0,
                power: 0.0
            }
        );
        assert!((p.terms()[1].coef + 16.0).abs() < 1e-15);
        assert!((p.terms()[1].power - 1.82).abs() < 1e-15);
        assert!(a.add(&a.scale(-1.0)).is_zero());
    }

    #[test]
    fn evaluation_on_the_imaginary_axis_matches_the_principal_branch() {
        let p = FracPoly::new(&[(1.0, 0.0), (4.0, 0.91), (0.5, 2.0)]);
        for w in [1e-3, 0.3, 1.0, 7.0, 1e3] {
            let a = p.eval_jw(w);
            let b = p.eval(Complex64::new(0.0, w));
            assert!(
                (a - b).norm() < 1e-12 * (1.0 + a.norm()),
                "w={w}: {a} vs {b}"
            );
        }
        // (j)^2 = -1 exactly for whole powers.
        let q = FracPoly::monomial(1.0, 2.0);
        assert!((q.eval_jw(1.0) - Complex64::new(-1.0, 0.0)).norm() < 1e-15);
        // Whole powers (the fast path, negative ones included) against Horner's scheme in
        // complex arithmetic on s = jw, written out here.
        let coefs = [1.5e-5, 0.0136, 1.0, -2.0, 0.25]; // c_k of s^k, k = 0..4
        let pairs: Vec<(f64, f64)> = coefs
            .iter()
            .enumerate()
            .map(|(k, c)| (*c, k as f64))
            .collect();
        let p = FracPoly::new(&pairs);
        let inv = FracPoly::monomial(3.0, -1.0);
        for w in [1e-4, 3e-3, 0.7, 1.0, 42.0] {
            let s = Complex64::new(0.0, w);
            let h = coefs
                .iter()
                .rev()
                .fold(Complex64::new(0.0, 0.0), |acc, c| acc * s + c);
            let a = p.eval_jw(w);
            assert!(
                (a - h).norm() <= 4.0 * f64::EPSILON * (1.0 + h.norm()),
                "w={w}: {a} vs {h}"
            );
            let b = inv.eval_jw(w);
            assert!(
                (b - 3.0 / s).norm() <= 2.0 * f64::EPSILON * b.norm(),
                "w={w}"
            );
        }
    }

    #[test]
    fn constructors_static_gain_and_excess() {
        let g = Tf::fractional_fopdt(2.056, 4.0, 0.91, 1.05).unwrap();
        assert_eq!(g.static_gain(), 2.056);
        assert!((g.high_frequency_excess().unwrap() + 0.91).abs() < 1e-15);
        assert!(!g.is_integer_order());
        let s = Tf::sopdt(0.8, 3.0, 0.5, 0.337).unwrap();
        assert!(s.is_integer_order());
        assert_eq!(s.den.terms()[2].coef, 1.5);
        let z = Tf::fractional_zero(0.291, 1.5, 1.1, 0.88, 4.05).unwrap();
        assert_eq!(z.static_gain(), 0.0);
        // A common power of s cancels.
        let c = Tf::from_pairs(&[(1.0, 1.0)], &[(1.0, 1.0), (1.0, 2.0)], 0.0).unwrap();
        assert_eq!(
            c.den.terms()[0],
            Term {
                coef: 1.0,
                power: 0.0
            }
        );
        assert!(Tf::from_pairs(&[(1.0, 0.0)], &[], 0.0).is_err());
        assert!(Tf::fopdt(1.0, 1.0, -1.0).is_err());
    }

    #[test]
    fn sums_need_equal_delays() {
        let a = Tf::fopdt(1.0, 1.0, 2.0).unwrap();
        let b = Tf::fopdt(1.0, 3.0, 2.0).unwrap();
        let c = a.add(&b).unwrap();
        // 1/(1+s) + 1/(1+3s) = (2 + 4 s)/(1 + 4 s + 3 s^2)
        assert_eq!(c.num, FracPoly::new(&[(2.0, 0.0), (4.0, 1.0)]));
        assert_eq!(c.delay, 2.0);
        assert!(a.add(&Tf::fopdt(1.0, 1.0, 1.0).unwrap()).is_err());
    }
}
