//! Quasi-rational transfer functions: ratios of sums of delayed fractional terms.
//!
//! A [`Tf`] is one `N(s)/D(s) e^{-tau s}`. Interconnecting blocks with different delays
//! leaves that form: the sum `G_1 + G_2` of two delayed blocks, or the closed loop
//! `G/(1 + G H)`, has a numerator or denominator that is a **quasi-polynomial**
//!
//! ```text
//! P(s) = sum_i c_i s^{q_i} e^{-tau_i s},      q_i real, tau_i >= 0,
//! ```
//!
//! and the set of ratios `N(s)/D(s)` of quasi-polynomials ([`QuasiTf`]) is closed under sums,
//! products, quotients and feedback. Every delay stays exact: nothing is approximated when a
//! [`QuasiTf`] is formed or evaluated. Simulation and stability of such models live in
//! `canalid-design` (`interconnect`), which uses this type for the algebra.
//!
//! The representation is normalised so that it can be compared and reduced: terms are kept
//! sorted by `(delay, power)` with like terms merged, the smallest delay of the denominator
//! is factored out of both parts, and a common power of `s` is cancelled. [`QuasiTf::to_tf`]
//! gives back an ordinary [`Tf`] when the result is one (a single delay in the numerator,
//! none left in the denominator).

use super::tf::{snap_power, FracPoly, Tf, POWER_TOLERANCE};
use super::ModelError;
use num_complex::Complex64;
use serde::Serialize;

/// Two delays closer than this (relative to `1 + tau`) are the same delay: delays come from
/// sums of a few printed values, so anything closer is rounding in those sums.
pub const DELAY_TOLERANCE: f64 = 1e-12;

/// One term `coef * s^power * e^{-delay s}`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct QTerm {
    /// The coefficient.
    pub coef: f64,
    /// The exponent of `s` (any real number).
    pub power: f64,
    /// The delay in seconds (`>= 0` in a causal model).
    pub delay: f64,
}

/// A quasi-polynomial `sum_i c_i s^{q_i} e^{-tau_i s}`, kept sorted by `(delay, power)`,
/// like terms merged, no zero coefficient (the zero quasi-polynomial is the empty sum).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
#[serde(transparent)]
pub struct QuasiPoly {
    terms: Vec<QTerm>,
}

fn same_delay(a: f64, b: f64) -> bool {
    (a - b).abs() <= DELAY_TOLERANCE * (1.0 + a.abs().max(b.abs()))
}

impl QuasiPoly {
    /// The sum of the given terms, merged and sorted.
    pub fn new(terms: Vec<QTerm>) -> QuasiPoly {
        let mut p = QuasiPoly { terms };
        p.normalize();
        p
    }

    /// `P(s) e^{-delay s}` for a fractional polynomial `P`.
    pub fn from_frac(p: &FracPoly, delay: f64) -> QuasiPoly {
        QuasiPoly::new(
            p.terms()
                .iter()
                .map(|t| QTerm {
                    coef: t.coef,
                    power: t.power,
                    delay,
                })
                .collect(),
        )
    }

    /// The constant `c`.
    pub fn constant(c: f64) -> QuasiPoly {
        QuasiPoly::from_frac(&FracPoly::constant(c), 0.0)
    }

    /// The terms, sorted by delay and then by power.
    pub fn terms(&self) -> &[QTerm] {
        &self.terms
    }

    /// True for the zero quasi-polynomial.
    pub fn is_zero(&self) -> bool {
        self.terms.is_empty()
    }

    fn normalize(&mut self) {
        self.terms.sort_by(|a, b| {
            a.delay
                .total_cmp(&b.delay)
                .then(a.power.total_cmp(&b.power))
        });
        let mut out: Vec<QTerm> = Vec::with_capacity(self.terms.len());
        for t in self.terms.drain(..) {
            match out.last_mut() {
                Some(last)
                    if same_delay(last.delay, t.delay)
                        && (last.power - t.power).abs() < POWER_TOLERANCE =>
                {
                    last.coef += t.coef;
                }
                _ => out.push(t),
            }
        }
        for t in &mut out {
            t.power = snap_power(t.power);
            // Delays are sums of printed values too (0.45 + 5.4 - 4.05).
            t.delay = (t.delay * 1e12).round() / 1e12;
        }
        out.retain(|t| t.coef != 0.0);
        self.terms = out;
    }

    /// The sum of two quasi-polynomials.
    pub fn add(&self, other: &QuasiPoly) -> QuasiPoly {
        let mut t = self.terms.clone();
        t.extend_from_slice(&other.terms);
        QuasiPoly::new(t)
    }

    /// `c * self`.
    pub fn scale(&self, c: f64) -> QuasiPoly {
        QuasiPoly::new(
            self.terms
                .iter()
                .map(|t| QTerm {
                    coef: t.coef * c,
                    ..*t
                })
                .collect(),
        )
    }

    /// The product (every pair of terms; powers and delays add).
    pub fn mul(&self, other: &QuasiPoly) -> QuasiPoly {
        let mut t = Vec::with_capacity(self.terms.len() * other.terms.len());
        for a in &self.terms {
            for b in &other.terms {
                t.push(QTerm {
                    coef: a.coef * b.coef,
                    power: a.power + b.power,
                    delay: a.delay + b.delay,
                });
            }
        }
        QuasiPoly::new(t)
    }

    /// `self * s^q * e^{-d s}` (a negative `d` advances).
    pub fn shift(&self, q: f64, d: f64) -> QuasiPoly {
        QuasiPoly::new(
            self.terms
                .iter()
                .map(|t| QTerm {
                    coef: t.coef,
                    power: t.power + q,
                    delay: t.delay + d,
                })
                .collect(),
        )
    }

    /// The value at a complex `s` (principal branch of `s^q`).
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
            .map(|t| {
                Complex64::from_polar(t.coef * (t.power * lr).exp(), t.power * th)
                    * (-s * t.delay).exp()
            })
            .sum()
    }

    /// The value at `s = j w`, `w > 0`: `(jw)^q e^{-j w tau}` exactly.
    pub fn eval_jw(&self, w: f64) -> Complex64 {
        let lw = w.ln();
        self.terms
            .iter()
            .map(|t| {
                Complex64::from_polar(
                    t.coef * (t.power * lw).exp(),
                    t.power * std::f64::consts::FRAC_PI_2 - w * t.delay,
                )
            })
            .sum()
    }

    /// The distinct delays, increasing.
    pub fn delays(&self) -> Vec<f64> {
        let mut d: Vec<f64> = Vec::new();
        for t in &self.terms {
            if d.last().is_none_or(|&x| !same_delay(x, t.delay)) {
                d.push(t.delay);
            }
        }
        d
    }

    /// The terms with delay `tau`, as a fractional polynomial (the factor of `e^{-tau s}`).
    pub fn at_delay(&self, tau: f64) -> FracPoly {
        let pairs: Vec<(f64, f64)> = self
            .terms
            .iter()
            .filter(|t| same_delay(t.delay, tau))
            .map(|t| (t.coef, t.power))
            .collect();
        FracPoly::new(&pairs)
    }

    /// The smallest delay (`None` for zero).
    pub fn min_delay(&self) -> Option<f64> {
        self.terms.first().map(|t| t.delay)
    }

    /// The smallest exponent of `s` (`None` for zero).
    pub fn min_power(&self) -> Option<f64> {
        self.terms.iter().map(|t| t.power).reduce(f64::min)
    }

    /// The sum of the coefficients of the lowest power of `s` over every delay, and that
    /// power: the behaviour `c s^q` of `P(s)` as `s -> 0` (`None` for zero).
    pub fn lowest_sum(&self) -> Option<(f64, f64)> {
        let q = self.min_power()?;
        let c = self
            .terms
            .iter()
            .filter(|t| (t.power - q).abs() < POWER_TOLERANCE)
            .map(|t| t.coef)
            .sum();
        Some((c, q))
    }

    /// The largest exponent of `s` (`None` for zero).
    pub fn max_power(&self) -> Option<f64> {
        self.terms.iter().map(|t| t.power).reduce(f64::max)
    }

    /// The principal term: the highest power of `s`, when exactly one delay carries it
    /// (`None` otherwise, or for zero). Its delay being the smallest one makes the
    /// quasi-polynomial *retarded* (see [`QuasiPoly::is_retarded`]).
    pub fn principal(&self) -> Option<QTerm> {
        let q = self.max_power()?;
        let top: Vec<&QTerm> = self
            .terms
            .iter()
            .filter(|t| (t.power - q).abs() < POWER_TOLERANCE)
            .collect();
        if top.len() == 1 {
            Some(*top[0])
        } else {
            None
        }
    }

    /// True when the highest power of `s` appears in one term only and that term has the
    /// smallest delay: then `P(s) e^{tau_min s} ~ c s^q` on the closed right half-plane as
    /// `|s| -> inf` (every other term is bounded by a lower power), which the argument
    /// principle and the simulation both need. A quasi-polynomial with the top power at a
    /// larger delay is *neutral* (or advanced) and has chains of roots that approach or
    /// cross the imaginary axis.
    pub fn is_retarded(&self) -> bool {
        match (self.principal(), self.min_delay()) {
            (Some(p), Some(d)) => same_delay(p.delay, d),
            _ => false,
        }
    }

    /// The text form, parseable by [`super::parse_quasi`].
    pub fn to_expression(&self) -> String {
        if self.terms.is_empty() {
            return "0".into();
        }
        let mut out = String::new();
        for (i, tau) in self.delays().into_iter().enumerate() {
            let p = self.at_delay(tau);
            if i > 0 {
                out.push_str(" + ");
            }
            if tau == 0.0 {
                out.push_str(&format!("({})", p.to_expression()));
            } else {
                out.push_str(&format!("({})*exp(-{tau}*s)", p.to_expression()));
            }
        }
        out
    }
}

/// A quasi-rational transfer function `N(s)/D(s)` with quasi-polynomials `N`, `D` (module
/// docs). Built from [`Tf`]s with [`QuasiTf::from_tf`] and the operations below, or parsed
/// with [`super::parse_quasi`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct QuasiTf {
    /// Numerator.
    pub num: QuasiPoly,
    /// Denominator (never zero).
    pub den: QuasiPoly,
}

impl QuasiTf {
    /// `num/den`, normalised (module docs); a zero denominator is an error.
    pub fn new(num: QuasiPoly, den: QuasiPoly) -> Result<QuasiTf, ModelError> {
        if den.is_zero() {
            return Err(ModelError::InvalidModel {
                reason: "the denominator is zero".into(),
            });
        }
        for t in num.terms.iter().chain(&den.terms) {
            if !(t.coef.is_finite() && t.power.is_finite() && t.delay.is_finite()) {
                return Err(ModelError::InvalidModel {
                    reason: format!(
                        "a term {} s^{} e^(-{} s) is not finite",
                        t.coef, t.power, t.delay
                    ),
                });
            }
        }
        let mut g = QuasiTf { num, den };
        g.normalize();
        Ok(g)
    }

    fn normalize(&mut self) {
        // Factor the smallest denominator delay out of both parts: the ratio is unchanged
        // and a delay-free denominator term remains whenever there is a principal one.
        if let Some(d) = self.den.min_delay() {
            if d != 0.0 {
                self.den = self.den.shift(0.0, -d);
                self.num = self.num.shift(0.0, -d);
            }
        }
        let low = match (self.num.min_power(), self.den.min_power()) {
            (Some(a), Some(b)) => a.min(b),
            (None, Some(b)) => b,
            _ => 0.0,
        };
        if low != 0.0 {
            self.den = self.den.shift(-low, 0.0);
            self.num = self.num.shift(-low, 0.0);
        }
        // Scale so that the denominator's first term is 1 unless that loses nothing, keeping
        // coefficients of the order of the model's: a product of many blocks otherwise
        // drifts in magnitude.
        if let Some(c) = self.den.terms.first().map(|t| t.coef) {
            if c != 1.0 && c.is_finite() && c != 0.0 {
                self.den = self.den.scale(1.0 / c);
                self.num = self.num.scale(1.0 / c);
            }
        }
    }

    /// `g` as a quasi-rational model.
    pub fn from_tf(g: &Tf) -> QuasiTf {
        let mut q = QuasiTf {
            num: QuasiPoly::from_frac(&g.num, g.delay),
            den: QuasiPoly::from_frac(&g.den, 0.0),
        };
        q.normalize();
        q
    }

    /// The constant `k`.
    pub fn gain(k: f64) -> QuasiTf {
        QuasiTf::from_tf(&Tf::gain(k))
    }

    /// The ordinary transfer function equal to `self`, when there is one: the numerator has
    /// a single delay and the denominator none (after normalisation).
    pub fn to_tf(&self) -> Option<Tf> {
        let dd = self.den.delays();
        if dd.len() != 1 || dd[0] != 0.0 {
            return None;
        }
        let nd = self.num.delays();
        match nd.len() {
            0 => Tf::new(FracPoly::default(), self.den.at_delay(0.0), 0.0).ok(),
            1 => Tf::new(self.num.at_delay(nd[0]), self.den.at_delay(0.0), nd[0]).ok(),
            _ => None,
        }
    }

    /// The product (series connection).
    pub fn mul(&self, other: &QuasiTf) -> QuasiTf {
        let mut g = QuasiTf {
            num: self.num.mul(&other.num),
            den: self.den.mul(&other.den),
        };
        g.normalize();
        g
    }

    /// The quotient; `other` must not be zero.
    pub fn div(&self, other: &QuasiTf) -> Result<QuasiTf, ModelError> {
        if other.num.is_zero() {
            return Err(ModelError::InvalidModel {
                reason: "division by a zero transfer function".into(),
            });
        }
        QuasiTf::new(self.num.mul(&other.den), self.den.mul(&other.num))
    }

    /// The sum (parallel connection); equal denominators are not multiplied.
    pub fn add(&self, other: &QuasiTf) -> QuasiTf {
        if self.num.is_zero() {
            return other.clone();
        }
        if other.num.is_zero() {
            return self.clone();
        }
        let mut g = if self.den == other.den {
            QuasiTf {
                num: self.num.add(&other.num),
                den: self.den.clone(),
            }
        } else {
            QuasiTf {
                num: self.num.mul(&other.den).add(&other.num.mul(&self.den)),
                den: self.den.mul(&other.den),
            }
        };
        g.normalize();
        g
    }

    /// `-self`.
    pub fn neg(&self) -> QuasiTf {
        QuasiTf {
            num: self.num.scale(-1.0),
            den: self.den.clone(),
        }
    }

    /// The closed loop `self/(1 + self * h)` (negative feedback through `h`; `positive`
    /// gives `self/(1 - self * h)`): `N_g D_h / (D_g D_h ± N_g N_h)`.
    pub fn feedback(&self, h: &QuasiTf, positive: bool) -> Result<QuasiTf, ModelError> {
        let sign = if positive { -1.0 } else { 1.0 };
        QuasiTf::new(
            self.num.mul(&h.den),
            self.den.mul(&h.den).add(&self.num.mul(&h.num).scale(sign)),
        )
    }

    /// `G(s)` at a complex `s` (principal branch), delays included.
    pub fn eval(&self, s: Complex64) -> Complex64 {
        self.num.eval(s) / self.den.eval(s)
    }

    /// `G(jw)` for `w > 0`, delays included.
    pub fn eval_jw(&self, w: f64) -> Complex64 {
        self.num.eval_jw(w) / self.den.eval_jw(w)
    }

    /// The highest exponent of the numerator minus that of the denominator (`None` for
    /// `G = 0`): negative for strictly proper models.
    pub fn high_frequency_excess(&self) -> Option<f64> {
        Some(self.num.max_power()? - self.den.max_power()?)
    }

    /// The largest delay of any term (s).
    pub fn max_delay(&self) -> f64 {
        self.num
            .terms
            .iter()
            .chain(&self.den.terms)
            .map(|t| t.delay.abs())
            .fold(0.0, f64::max)
    }

    /// The phase (radians) of `G(jw)` as `w -> 0`: that of the ratio of the lowest-power
    /// terms, `arg(c_n/c_d) + pi/2 (q_n - q_d)` (every `e^{-tau s}` is 1 at `s = 0`), with
    /// `-pi` for a negative ratio.
    pub fn low_frequency_phase(&self) -> f64 {
        match (self.num.lowest_sum(), self.den.lowest_sum()) {
            (Some((cn, qn)), Some((cd, qd))) => {
                (if cn / cd < 0.0 {
                    -std::f64::consts::PI
                } else {
                    0.0
                }) + std::f64::consts::FRAC_PI_2 * (qn - qd)
            }
            _ => 0.0,
        }
    }

    /// The static gain `G(0)`: the lowest-power terms of numerator and denominator (every
    /// `e^{-tau s}` is 1 at `s = 0`), `0` when the numerator starts higher, infinite (an
    /// integrator) when the denominator does. `NaN` when the lowest-power terms of a part
    /// cancel at `s = 0` (then the delays enter the limit and it is not computed here).
    pub fn static_gain(&self) -> f64 {
        let low = |p: &QuasiPoly| -> Option<(f64, f64)> {
            let (sum, q) = p.lowest_sum()?;
            let mag: f64 = p
                .terms
                .iter()
                .filter(|t| (t.power - q).abs() < POWER_TOLERANCE)
                .map(|t| t.coef.abs())
                .sum();
            Some((
                if sum.abs() <= 1e-12 * mag {
                    f64::NAN
                } else {
                    sum
                },
                q,
            ))
        };
        match (low(&self.num), low(&self.den)) {
            (None, _) => 0.0,
            (Some((n, qn)), Some((d, qd))) => {
                if n.is_nan() || d.is_nan() {
                    f64::NAN
                } else if (qn - qd).abs() < POWER_TOLERANCE {
                    n / d
                } else if qn > qd {
                    0.0
                } else {
                    f64::INFINITY * (n / d).signum()
                }
            }
            _ => f64::NAN,
        }
    }

    /// True when no term of the numerator has a negative delay (after the normalisation,
    /// which factors the smallest denominator delay out): a negative one would predict the
    /// input.
    pub fn is_causal(&self) -> bool {
        self.num.terms.iter().all(|t| t.delay >= -DELAY_TOLERANCE)
    }

    /// The text form, parseable by [`super::parse_quasi`].
    pub fn to_expression(&self) -> String {
        format!(
            "({})/({})",
            self.num.to_expression(),
            self.den.to_expression()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Complex64, b: Complex64, tol: f64) -> bool {
        (a - b).norm() <= tol * (1.0 + b.norm())
    }

    #[test]
    fn algebra_matches_pointwise_evaluation() {
        // Every operation must agree with the same operation on the values at s = jw and at
        // a point off the axis; 1e-13 relative is a few roundings of sums of ~10 terms.
        let g1 = Tf::fractional_fopdt(2.056, 4.0, 0.91, 1.05).unwrap();
        let g2 = Tf::fopdt(-0.3563, 2.572, 0.45).unwrap();
        let r = Tf::from_pairs(
            &[(0.08, 0.0), (0.2, 1.0), (0.02, 2.0)],
            &[(1.0, 1.0), (0.01, 2.0)],
            0.0,
        )
        .unwrap();
        let (q1, q2, qr) = (
            QuasiTf::from_tf(&g1),
            QuasiTf::from_tf(&g2),
            QuasiTf::from_tf(&r),
        );
        let sum = q1.add(&q2);
        let prod = q1.mul(&q2);
        let quot = q1.div(&q2).unwrap();
        let fb = q1.mul(&qr).feedback(&QuasiTf::gain(1.0), false).unwrap();
        let pfb = q2.feedback(&q1, true).unwrap();
        for s in [
            Complex64::new(0.0, 0.3),
            Complex64::new(0.0, 2.0),
            Complex64::new(0.4, -1.3),
        ] {
            let (a, b, c) = (g1.eval(s), g2.eval(s), r.eval(s));
            assert!(close(sum.eval(s), a + b, 1e-13));
            assert!(close(prod.eval(s), a * b, 1e-13));
            assert!(close(quot.eval(s), a / b, 1e-13));
            assert!(close(fb.eval(s), a * c / (1.0 + a * c), 1e-13));
            assert!(close(pfb.eval(s), b / (1.0 - b * a), 1e-13));
            if s.re == 0.0 {
                assert!(close(sum.eval_jw(s.im), a + b, 1e-13));
            }
        }
        // The sum of different delays is not a Tf; the product is, with the delays added.
        assert!(sum.to_tf().is_none());
        let p = prod.to_tf().unwrap();
        assert!((p.delay - 1.5).abs() < 1e-15);
        assert!(fb.den.is_retarded());
        assert!(fb.to_tf().is_none());
    }

    #[test]
    fn static_gains() {
        let g1 = QuasiTf::from_tf(&Tf::fopdt(2.0, 3.0, 1.0).unwrap());
        let g2 = QuasiTf::from_tf(&Tf::fopdt(-0.5, 1.0, 4.0).unwrap());
        assert!((g1.add(&g2).static_gain() - 1.5).abs() < 1e-15);
        // A PI loop: the closed loop has unit gain, the integrator's loop is infinite.
        let pi = QuasiTf::from_tf(
            &Tf::from_pairs(&[(0.3, 0.0), (1.2, 1.0)], &[(1.0, 1.0)], 0.0).unwrap(),
        );
        let l = pi.mul(&g1);
        assert!(l.static_gain().is_infinite());
        let t = l.feedback(&QuasiTf::gain(1.0), false).unwrap();
        assert!((t.static_gain() - 1.0).abs() < 1e-15);
        // e^{-s} - e^{-2 s} vanishes at 0: the limit needs the delays, reported as NaN.
        let d = QuasiTf::new(
            QuasiPoly::new(vec![
                QTerm {
                    coef: 1.0,
                    power: 0.0,
                    delay: 1.0,
                },
                QTerm {
                    coef: -1.0,
                    power: 0.0,
                    delay: 2.0,
                },
            ]),
            QuasiPoly::constant(1.0),
        )
        .unwrap();
        assert!(d.static_gain().is_nan());
    }

    #[test]
    fn normalisation_factors_delays_and_powers() {
        // (s e^{-3s})/(s^2 e^{-1 s} + s e^{-2s}) = e^{-2s}/(s + e^{-s}).
        let g = QuasiTf::new(
            QuasiPoly::new(vec![QTerm {
                coef: 1.0,
                power: 1.0,
                delay: 3.0,
            }]),
            QuasiPoly::new(vec![
                QTerm {
                    coef: 1.0,
                    power: 2.0,
                    delay: 1.0,
                },
                QTerm {
                    coef: 1.0,
                    power: 1.0,
                    delay: 2.0,
                },
            ]),
        )
        .unwrap();
        assert_eq!(
            g.num.terms(),
            &[QTerm {
                coef: 1.0,
                power: 0.0,
                delay: 2.0
            }]
        );
        assert_eq!(g.den.delays(), vec![0.0, 1.0]);
        assert!(g.den.is_retarded());
        assert!(g.is_causal());
        // A neutral denominator: the top power at two delays.
        let n = QuasiPoly::new(vec![
            QTerm {
                coef: 1.0,
                power: 1.0,
                delay: 0.0,
            },
            QTerm {
                coef: 0.5,
                power: 1.0,
                delay: 1.0,
            },
            QTerm {
                coef: 1.0,
                power: 0.0,
                delay: 0.0,
            },
        ]);
        assert!(!n.is_retarded());
    }
}
