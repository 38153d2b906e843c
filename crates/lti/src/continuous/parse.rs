//! Transfer functions from text, as copied from papers.
//!
//! Grammar (usual precedence: `^` binds tighter than unary minus, which binds tighter than
//! `*` and `/`, then `+` and `-`; `^` is right-associative):
//!
//! ```text
//! expr   := term (("+" | "-") term)*
//! term   := unary (("*" | "/" | juxtaposition) unary)*
//! unary  := ("-" | "+") unary | power
//! power  := atom ("^" unary)?
//! atom   := number | "s" | "exp" "(" expr ")" | "e" "^" atom | "(" expr ")" | "{" expr "}"
//!         | "feedback" "(" expr "," expr ("," expr)? ")"
//! ```
//!
//! * Juxtaposition multiplies, so `4 s^0.91`, `2(s+1)` and `e^{-1.05 s}` read as in a paper.
//! * An exponent must be a constant. `c s^q` raised to any real power stays a monomial; a sum
//!   can only be raised to a whole power (`(1+s)^2`).
//! * `exp(arg)` and `e^arg` take `-tau*s` (a delay of `tau` seconds) or a constant.
//! * A sum of terms with different delays is rejected by [`parse`]: it is not one
//!   `N/D e^{-tau s}`. [`parse_quasi`] accepts it, and the loop `feedback(G, H)`, as a
//!   quasi-rational [`QuasiTf`].
//!
//! Every error names the character where it was found ([`ModelError::Parse`] shows the text
//! with a caret under it).

use super::quasi::QuasiTf;
use super::tf::{FracPoly, Tf};
use super::ModelError;

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Num(f64),
    Ident(String),
    Op(char),
    End,
}

struct Lexed {
    toks: Vec<(Tok, usize)>,
}

fn err(expr: &str, position: usize, message: impl Into<String>) -> ModelError {
    ModelError::Parse {
        expression: expr.to_string(),
        position,
        message: message.into(),
    }
}

fn lex(expr: &str) -> Result<Lexed, ModelError> {
    let chars: Vec<char> = expr.chars().collect();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            // An exponent part only when digits follow, so `2e^{-s}` is 2 times e^{-s}.
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    while j < chars.len() && chars[j].is_ascii_digit() {
                        j += 1;
                    }
                    i = j;
                }
            }
            let text: String = chars[start..i].iter().collect();
            let v: f64 = text
                .parse()
                .map_err(|_| err(expr, start, format!("`{text}` is not a number")))?;
            toks.push((Tok::Num(v), start));
        } else if c.is_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            toks.push((Tok::Ident(text), start));
        } else if "+-*/^(){},".contains(c) {
            toks.push((Tok::Op(c), i));
            i += 1;
        } else if c == '·' || c == '×' {
            toks.push((Tok::Op('*'), i));
            i += 1;
        } else if c == '−' {
            // The minus sign of typeset papers.
            toks.push((Tok::Op('-'), i));
            i += 1;
        } else {
            return Err(err(
                expr,
                i,
                format!("unexpected character `{c}`: use numbers, s, + - * / ^, parentheses and exp(-tau*s)"),
            ));
        }
    }
    toks.push((Tok::End, chars.len()));
    Ok(Lexed { toks })
}

/// The deepest nesting of brackets, signs and powers the parser follows. Each level is a few
/// stack frames of the recursive descent; 200 levels is far beyond any model written by hand
/// and keeps the stack of the smallest thread well within bounds.
pub const MAX_NESTING: usize = 200;

/// The largest exponent of `s` (in magnitude) a model may hold. The exact simulation stops at
/// order [`super::sim::MAX_COMMENSURATE_DEGREE`] anyway; beyond this bound the coefficient
/// vectors and matrices built from the exponent would not fit in memory (`s^1e308`).
pub const MAX_POWER: f64 = 1000.0;

/// The most terms a model's numerator and denominator may hold together: products of sums
/// grow multiplicatively, and a few thousand terms is already far beyond a canal model.
pub const MAX_TERMS: usize = 4096;

/// What the parser computes with: [`Tf`] for [`parse`], [`QuasiTf`] for [`parse_quasi`].
trait Value: Sized + Clone {
    /// The largest |exponent of s| and the number of terms (numerator and denominator).
    fn size(&self) -> (f64, usize);
    fn from_tf(g: Tf) -> Self;
    /// The value as one `N/D e^{-tau s}`, when it is one.
    fn as_tf(&self) -> Option<Tf>;
    fn mul(&self, other: &Self) -> Self;
    fn div(&self, other: &Self) -> Result<Self, ModelError>;
    fn add(&self, other: &Self) -> Result<Self, ModelError>;
    fn neg(&self) -> Self;
    fn feedback(&self, h: &Self, positive: bool) -> Result<Self, ModelError>;
}

impl Value for Tf {
    fn size(&self) -> (f64, usize) {
        let terms = self.num.terms().iter().chain(self.den.terms());
        let power = terms.clone().map(|t| t.power.abs()).fold(0.0, f64::max);
        (power, terms.count())
    }
    fn from_tf(g: Tf) -> Self {
        g
    }
    fn as_tf(&self) -> Option<Tf> {
        Some(self.clone())
    }
    fn mul(&self, other: &Self) -> Self {
        Tf::mul(self, other)
    }
    fn div(&self, other: &Self) -> Result<Self, ModelError> {
        Tf::div(self, other)
    }
    fn add(&self, other: &Self) -> Result<Self, ModelError> {
        Tf::add(self, other)
    }
    fn neg(&self) -> Self {
        Tf::neg(self)
    }
    fn feedback(&self, h: &Self, positive: bool) -> Result<Self, ModelError> {
        QuasiTf::from_tf(self)
            .feedback(&QuasiTf::from_tf(h), positive)?
            .to_tf()
            .ok_or_else(|| ModelError::InvalidModel {
                reason: "this closed loop has delays inside it: it is not one N(s)/D(s) e^(-tau s); \
                    give it where an interconnection is accepted (canalid simulate, freq, step --plant)"
                    .into(),
            })
    }
}

impl Value for QuasiTf {
    fn size(&self) -> (f64, usize) {
        let terms = self.num.terms().iter().chain(self.den.terms());
        let power = terms.clone().map(|t| t.power.abs()).fold(0.0, f64::max);
        (power, terms.count())
    }
    fn from_tf(g: Tf) -> Self {
        QuasiTf::from_tf(&g)
    }
    fn as_tf(&self) -> Option<Tf> {
        self.to_tf()
    }
    fn mul(&self, other: &Self) -> Self {
        QuasiTf::mul(self, other)
    }
    fn div(&self, other: &Self) -> Result<Self, ModelError> {
        let q = QuasiTf::div(self, other)?;
        if !q.is_causal() {
            return Err(ModelError::InvalidModel {
                reason: "the quotient predicts its input (a negative delay remains)".into(),
            });
        }
        Ok(q)
    }
    fn add(&self, other: &Self) -> Result<Self, ModelError> {
        Ok(QuasiTf::add(self, other))
    }
    fn neg(&self) -> Self {
        QuasiTf::neg(self)
    }
    fn feedback(&self, h: &Self, positive: bool) -> Result<Self, ModelError> {
        QuasiTf::feedback(self, h, positive)
    }
}

struct Parser<'a, V> {
    expr: &'a str,
    toks: Vec<(Tok, usize)>,
    pos: usize,
    /// Current nesting (see [`MAX_NESTING`]).
    depth: usize,
    _value: std::marker::PhantomData<V>,
}

/// Refuses a value beyond [`MAX_POWER`] or [`MAX_TERMS`], pointing at `at`.
fn bounded<V: Value>(expr: &str, at: usize, v: V) -> Result<V, ModelError> {
    let (power, terms) = v.size();
    if power > MAX_POWER {
        return Err(err(
            expr,
            at,
            format!(
                "this makes a power of s of {power:e}; powers up to s^{MAX_POWER} are supported"
            ),
        ));
    }
    if terms > MAX_TERMS {
        return Err(err(
            expr,
            at,
            format!("this makes a model of {terms} terms; at most {MAX_TERMS} are supported"),
        ));
    }
    Ok(v)
}

impl<V: Value> Parser<'_, V> {
    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }

    fn at(&self) -> usize {
        self.toks[self.pos].1
    }

    fn bump(&mut self) -> (Tok, usize) {
        let t = self.toks[self.pos].clone();
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        t
    }

    fn expect(&mut self, c: char) -> Result<(), ModelError> {
        match self.peek() {
            Tok::Op(x) if *x == c => {
                self.bump();
                Ok(())
            }
            Tok::End => Err(err(
                self.expr,
                self.at(),
                format!("missing `{c}` at the end"),
            )),
            _ => Err(err(self.expr, self.at(), format!("expected `{c}` here"))),
        }
    }

    fn expr(&mut self) -> Result<V, ModelError> {
        let mut v = self.term()?;
        loop {
            match self.peek() {
                Tok::Op('+') | Tok::Op('-') => {
                    let (op, at) = self.bump();
                    let rhs = self.term()?;
                    let rhs = if op == Tok::Op('-') { rhs.neg() } else { rhs };
                    v = v.add(&rhs).map_err(|e| err(self.expr, at, e.reason()))?;
                    v = bounded(self.expr, at, v)?;
                }
                _ => return Ok(v),
            }
        }
    }

    fn starts_atom(&self) -> bool {
        matches!(
            self.peek(),
            Tok::Num(_) | Tok::Ident(_) | Tok::Op('(') | Tok::Op('{')
        )
    }

    fn term(&mut self) -> Result<V, ModelError> {
        let mut v = self.unary()?;
        loop {
            match self.peek() {
                Tok::Op('*') => {
                    let (_, at) = self.bump();
                    let rhs = self.unary()?;
                    v = bounded(self.expr, at, v.mul(&rhs))?;
                }
                Tok::Op('/') => {
                    let (_, at) = self.bump();
                    let rhs = self.unary()?;
                    v = v.div(&rhs).map_err(|e| err(self.expr, at, e.reason()))?;
                    v = bounded(self.expr, at, v)?;
                }
                _ if self.starts_atom() => {
                    let at = self.at();
                    let rhs = self.unary()?;
                    v = bounded(self.expr, at, v.mul(&rhs))?;
                }
                _ => return Ok(v),
            }
        }
    }

    fn unary(&mut self) -> Result<V, ModelError> {
        // Every level of brackets, signs and exponents passes here: the one place to bound
        // the recursion.
        if self.depth >= MAX_NESTING {
            return Err(err(
                self.expr,
                self.at(),
                format!("the model is nested more than {MAX_NESTING} levels deep here"),
            ));
        }
        self.depth += 1;
        let v = self.unary_inner();
        self.depth -= 1;
        v
    }

    fn unary_inner(&mut self) -> Result<V, ModelError> {
        match self.peek() {
            Tok::Op('-') => {
                self.bump();
                Ok(self.unary()?.neg())
            }
            Tok::Op('+') => {
                self.bump();
                self.unary()
            }
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<V, ModelError> {
        let base_at = self.at();
        let base = self.atom()?;
        if let Tok::Op('^') = self.peek() {
            let (_, at) = self.bump();
            let exp_at = self.at();
            let e = self.unary()?;
            let q =
                e.as_tf().as_ref().and_then(constant_of).ok_or_else(|| {
                    err(self.expr, exp_at, "the exponent must be a constant number")
                })?;
            let base = base.as_tf().ok_or_else(|| {
                err(
                    self.expr,
                    base_at,
                    "a sum of differently delayed terms cannot be raised to a power",
                )
            })?;
            return raise(&base, q)
                .map(V::from_tf)
                .map_err(|m| err(self.expr, if m.1 { base_at } else { at }, m.0))
                .and_then(|v| bounded(self.expr, at, v));
        }
        Ok(base)
    }

    fn atom(&mut self) -> Result<V, ModelError> {
        let (tok, at) = self.bump();
        match tok {
            Tok::Num(v) => Ok(V::from_tf(Tf::gain(v))),
            Tok::Op('(') => {
                let v = self.expr()?;
                self.expect(')')?;
                Ok(v)
            }
            Tok::Op('{') => {
                let v = self.expr()?;
                self.expect('}')?;
                Ok(v)
            }
            Tok::Ident(name) => match name.as_str() {
                "s" => Ok(V::from_tf(Tf {
                    num: FracPoly::monomial(1.0, 1.0),
                    den: FracPoly::constant(1.0),
                    delay: 0.0,
                })),
                "exp" => {
                    self.expect('(')?;
                    let arg_at = self.at();
                    let arg = self.expr()?;
                    self.expect(')')?;
                    self.exponential(&arg, arg_at)
                }
                "feedback" => {
                    // feedback(G, H) = G/(1 + G H); feedback(G, H, +1) = G/(1 - G H).
                    self.expect('(')?;
                    let g = self.expr()?;
                    self.expect(',')?;
                    let h = self.expr()?;
                    let mut positive = false;
                    if self.peek() == &Tok::Op(',') {
                        self.bump();
                        let sign_at = self.at();
                        let sg = self.expr()?;
                        match sg.as_tf().as_ref().and_then(constant_of) {
                            Some(1.0) => positive = true,
                            Some(-1.0) => positive = false,
                            _ => {
                                return Err(err(
                                    self.expr,
                                    sign_at,
                                    "the sign of feedback(G, H, sign) is +1 (positive) or -1 (negative, the default)",
                                ))
                            }
                        }
                    }
                    self.expect(')')?;
                    g.feedback(&h, positive)
                        .map_err(|e| err(self.expr, at, e.reason()))
                        .and_then(|v| bounded(self.expr, at, v))
                }
                "e" => {
                    if self.peek() != &Tok::Op('^') {
                        return Err(err(
                            self.expr,
                            at,
                            "`e` alone is not a model; write e^(-tau*s) or exp(-tau*s) for a delay",
                        ));
                    }
                    self.bump();
                    let arg_at = self.at();
                    // e^-1.05s is read as e^(-1.05 s): the whole signed product is the exponent.
                    let arg = self.exponent_product()?;
                    self.exponential(&arg, arg_at)
                }
                other => Err(err(
                    self.expr,
                    at,
                    format!("unknown name `{other}`: the variable is `s`, a delay is written exp(-tau*s), a loop feedback(G, H)"),
                )),
            },
            Tok::End => Err(err(self.expr, at, "the expression ends too early")),
            Tok::Op(c) => Err(err(self.expr, at, format!("unexpected `{c}`"))),
        }
    }

    /// The exponent of `e^...`: a parenthesised expression, or a signed product such as
    /// `-1.05s` or `-1.05*s`.
    fn exponent_product(&mut self) -> Result<V, ModelError> {
        let neg = match self.peek() {
            Tok::Op('-') => {
                self.bump();
                true
            }
            Tok::Op('+') => {
                self.bump();
                false
            }
            _ => false,
        };
        let mut v = self.atom()?;
        loop {
            match self.peek() {
                Tok::Op('*') => {
                    let (_, at) = self.bump();
                    let rhs = self.atom()?;
                    v = bounded(self.expr, at, v.mul(&rhs))?;
                }
                Tok::Ident(n) if n == "s" => {
                    let at = self.at();
                    let rhs = self.atom()?;
                    v = bounded(self.expr, at, v.mul(&rhs))?;
                }
                _ => break,
            }
        }
        Ok(if neg { v.neg() } else { v })
    }

    fn exponential(&self, arg: &V, arg_at: usize) -> Result<V, ModelError> {
        let arg = arg.as_tf().ok_or_else(|| {
            err(
                self.expr,
                arg_at,
                "the argument of exp must be -tau*s (a delay of tau seconds) or a constant",
            )
        })?;
        exponential(&arg)
            .map(V::from_tf)
            .map_err(|m| err(self.expr, arg_at, m))
    }
}

/// The value of a constant model (`None` when it depends on `s` or has a delay).
fn constant_of(g: &Tf) -> Option<f64> {
    if g.delay != 0.0 {
        return None;
    }
    match (g.num.terms(), g.den.terms()) {
        ([], [_]) => Some(0.0),
        ([n], [d]) if n.power == 0.0 && d.power == 0.0 => Some(n.coef / d.coef),
        _ => None,
    }
}

/// `base^q`; the error flag says whether the base (true) or the `^` (false) is at fault.
fn raise(base: &Tf, q: f64) -> Result<Tf, (String, bool)> {
    if base.delay != 0.0 {
        return Err((
            "a delay cannot be raised to a power; multiply the delays out".into(),
            true,
        ));
    }
    if let ([n], [d]) = (base.num.terms(), base.den.terms()) {
        let c = n.coef / d.coef;
        let whole = q == q.round();
        if c < 0.0 && !whole {
            return Err((format!("a negative number raised to {q} is not real"), true));
        }
        let power = (n.power - d.power) * q;
        if power.abs() > MAX_POWER {
            return Err((
                format!("this makes a power of s of {power:e}; powers up to s^{MAX_POWER} are supported"),
                false,
            ));
        }
        let coef = if whole { c.powi(q as i32) } else { c.powf(q) };
        return Tf::new(
            FracPoly::monomial(coef, (n.power - d.power) * q),
            FracPoly::constant(1.0),
            0.0,
        )
        .map_err(|e| (e.reason(), false));
    }
    if q != q.round() || q.abs() > 64.0 {
        return Err((
            format!("a sum raised to {q} is not a sum of powers of s; only whole powers up to 64 are expanded"),
            false,
        ));
    }
    let mut acc = Tf::gain(1.0);
    for _ in 0..(q.abs() as usize) {
        acc = acc.mul(base);
        let (power, terms) = acc.size();
        if power > MAX_POWER || terms > MAX_TERMS {
            return Err((
                format!("this power makes a model beyond s^{MAX_POWER} or {MAX_TERMS} terms"),
                false,
            ));
        }
    }
    if q < 0.0 {
        acc = Tf::gain(1.0).div(&acc).map_err(|e| (e.reason(), true))?;
    }
    Ok(acc)
}

/// `exp(arg)`: a delay for `arg = -tau s`, a number for a constant `arg`.
fn exponential(arg: &Tf) -> Result<Tf, String> {
    if let Some(c) = constant_of(arg) {
        return Ok(Tf::gain(c.exp()));
    }
    if arg.delay == 0.0 {
        if let ([n], [d]) = (arg.num.terms(), arg.den.terms()) {
            if d.power == 0.0 && n.power == 1.0 {
                let c = n.coef / d.coef;
                if c <= 0.0 {
                    return Ok(Tf {
                        num: FracPoly::constant(1.0),
                        den: FracPoly::constant(1.0),
                        delay: -c,
                    });
                }
                return Err(format!(
                    "exp({c}*s) is a prediction (negative delay); a delay of tau seconds is exp(-tau*s)"
                ));
            }
        }
    }
    Err("the argument of exp must be -tau*s (a delay of tau seconds) or a constant".into())
}

/// Parses a transfer function: `2.056/(1+4.0*s^0.91)*exp(-1.05*s)`,
/// `0.8/((3*s+1)*(0.5*s+1))*exp(-0.337*s)`, `(1.051*s+0.3175)/s`.
///
/// ```
/// use canalid_lti::continuous::parse;
/// let g = parse("2.056/(1+4 s^0.91) e^{-1.05 s}").unwrap();
/// assert_eq!(g.delay, 1.05);
/// assert_eq!(g.static_gain(), 2.056);
/// let e = parse("2/(1+s))").unwrap_err();
/// assert!(e.to_string().contains("       ^")); // the caret under the extra `)`
/// ```
pub fn parse(expr: &str) -> Result<Tf, ModelError> {
    parse_as::<Tf>(expr)
}

/// Parses an interconnection of delayed blocks into a quasi-rational model: everything
/// [`parse`] reads, plus sums of terms with different delays and the loop
/// `feedback(G, H)` = `G/(1 + G H)` (`feedback(G, H, +1)` for positive feedback), e.g.
/// `2/(1+3*s)*exp(-1*s) + 0.5/(1+s)*exp(-4*s)` or
/// `feedback((1.051*s+0.3175)/s * 2.056/(1+4*s^0.91)*exp(-1.05*s), 1)`.
///
/// ```
/// use canalid_lti::continuous::parse_quasi;
/// let t = parse_quasi("feedback(0.5/s*exp(-1*s), 1)").unwrap();
/// assert!(t.to_tf().is_none()); // the loop's delay is inside the denominator
/// assert_eq!(t.static_gain(), 1.0);
/// ```
pub fn parse_quasi(expr: &str) -> Result<QuasiTf, ModelError> {
    parse_as::<QuasiTf>(expr)
}

fn parse_as<V: Value>(expr: &str) -> Result<V, ModelError> {
    let Lexed { toks } = lex(expr)?;
    if toks.len() == 1 {
        return Err(err(
            expr,
            0,
            "the model is empty; write e.g. 2/(1+4*s^0.9)*exp(-1*s)",
        ));
    }
    let mut p = Parser::<V> {
        expr,
        toks,
        pos: 0,
        depth: 0,
        _value: std::marker::PhantomData,
    };
    let g = p.expr()?;
    match p.peek() {
        Tok::End => Ok(g),
        Tok::Op(')') | Tok::Op('}') => {
            Err(err(expr, p.at(), "this closing bracket has no opening one"))
        }
        _ => Err(err(
            expr,
            p.at(),
            "unexpected text after the end of the model",
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::continuous::tf::Term;

    fn pos(e: &str) -> usize {
        match parse(e).unwrap_err() {
            ModelError::Parse { position, .. } => position,
            other => panic!("{other}"),
        }
    }

    #[test]
    fn the_three_forms_of_the_issue() {
        let g = parse("2.056/(1+4.0*s^0.91)*exp(-1.05*s)").unwrap();
        assert_eq!(
            g.num.terms(),
            &[Term {
                coef: 2.056,
                power: 0.0
            }]
        );
        assert_eq!(
            g.den.terms(),
            &[
                Term {
                    coef: 1.0,
                    power: 0.0
                },
                Term {
                    coef: 4.0,
                    power: 0.91
                }
            ]
        );
        assert_eq!(g.delay, 1.05);

        let g = parse("0.8/((3*s+1)*(0.5*s+1))*exp(-0.337*s)").unwrap();
        assert_eq!(g.den, FracPoly::new(&[(1.0, 0.0), (3.5, 1.0), (1.5, 2.0)]));
        assert_eq!(g.delay, 0.337);

        let g = parse("(1.051*s+0.3175)/s").unwrap();
        assert_eq!(g.num, FracPoly::new(&[(0.3175, 0.0), (1.051, 1.0)]));
        assert_eq!(g.den, FracPoly::monomial(1.0, 1.0));
    }

    #[test]
    fn paper_notation_and_round_trip() {
        let a = parse("2.056/(1+4 s^0.91) e^{-1.05 s}").unwrap();
        let b = parse("2.056/(1+4*s^0.91)*e^(-1.05*s)").unwrap();
        let c = parse("2.056 e^-1.05s / (1 + 4s^0.91)").unwrap();
        assert_eq!(a, b);
        assert_eq!(a, c);
        let d = parse(&a.to_expression()).unwrap();
        assert_eq!(a, d);
        // eq. (5): 0.0534/(s^0.85 + 0.59) e^{-5s}
        let g = parse("0.0534/(s^0.85+0.59)e^{-5s}").unwrap();
        assert!((g.static_gain() - 0.0534 / 0.59).abs() < 1e-15);
        // Powers: right-associative, binding tighter than unary minus.
        let g = parse("-s^2").unwrap();
        assert_eq!(g.num, FracPoly::monomial(-1.0, 2.0));
        let g = parse("(2 s^0.5)^2 / (1+s)^2").unwrap();
        assert_eq!(g.num, FracPoly::monomial(4.0, 1.0));
        assert_eq!(g.den, FracPoly::new(&[(1.0, 0.0), (2.0, 1.0), (1.0, 2.0)]));
        let g = parse("1e-3/(1+2.5E2 s)").unwrap();
        assert_eq!(g.den.terms()[1].coef, 250.0);
        // Delays multiply out: e^{-a s} e^{-b s} = e^{-(a+b) s}; equal delays add.
        let g = parse("exp(-1*s)*exp(-0.5*s)").unwrap();
        assert_eq!(g.delay, 1.5);
        let g = parse("exp(-2s)/(1+s) + exp(-2s)/(1+3s)").unwrap();
        assert_eq!(g.delay, 2.0);
        // s divided out of numerator and denominator: s/(s^2+s) = 1/(s+1).
        let g = parse("s/(s^2+s)").unwrap();
        assert_eq!(g.den, FracPoly::new(&[(1.0, 0.0), (1.0, 1.0)]));
    }

    #[test]
    fn hostile_models_are_refused_with_a_caret() {
        // Nesting beyond MAX_NESTING (4400 brackets overflowed the stack before).
        let deep = format!("{}1{}", "(".repeat(4400), ")".repeat(4400));
        let e = parse(&deep).unwrap_err().to_string();
        assert!(e.contains("nested more than 200"), "{e}");
        let fb = format!("{}1{}", "feedback(".repeat(3000), ",1)".repeat(3000));
        let e = parse_quasi(&fb).unwrap_err().to_string();
        assert!(e.contains("nested more than 200"), "{e}");
        let signs = format!("{}1", "-".repeat(100_000));
        assert!(parse(&signs).is_err());
        // 199 levels still parse: the bound is not lower than it says.
        let ok = format!("{}2{}", "(".repeat(190), ")".repeat(190));
        assert_eq!(parse(&ok).unwrap().static_gain(), 2.0);
        // Huge powers: refused at the `^`, not a 2^64 index or an 80 GB allocation.
        for m in ["1/s^1e308", "1/(1+s^1e5)", "s^1001", "((1+s)^64)^64"] {
            let e = parse(m).unwrap_err();
            assert!(e.to_string().contains("power"), "{m}: {e}");
        }
        assert!(parse("1/(1+s^1000)").is_ok());
        // Products of sums grow multiplicatively; bounded in terms as well.
        // (1 + four incommensurate powers)^64 has C(68, 4) = 814 385 distinct terms.
        match parse("(1+s^0.1+s^0.1414+s^0.1732+s^0.2236)^64") {
            Ok(g) => panic!("accepted with {} terms", g.num.terms().len()),
            Err(e) => assert!(e.to_string().contains("terms"), "{e}"),
        }
    }

    #[test]
    fn errors_point_at_the_character() {
        assert_eq!(pos("2/(1+s))"), 7);
        assert_eq!(pos("2/(1+x)"), 5);
        assert_eq!(pos("2/(1+s"), 6);
        assert_eq!(pos("2/(1+s)^s"), 8);
        assert_eq!(pos("(1+s)^0.5"), 5);
        assert_eq!(pos("exp(2*s)"), 4);
        assert_eq!(pos("1/(1+s) + exp(-s)"), 8);
        assert_eq!(pos("2 # 3"), 2);
        assert_eq!(pos(""), 0);
        assert_eq!(pos("2/(1+s)*"), 8);
        assert_eq!(pos("1/0"), 1);
        let e = parse("2.056/(1+4*s^0.91)*exp(-1.05*q)")
            .unwrap_err()
            .to_string();
        let lines: Vec<&str> = e.lines().collect();
        assert_eq!(lines.len(), 3, "{e}");
        let caret = lines[2].find('^').unwrap();
        let text = lines[1];
        assert_eq!(&text[caret..caret + 1], "q", "{e}");
    }

    #[test]
    fn interconnections_read_as_quasi_rational_models() {
        use num_complex::Complex64;
        let a = parse("2/(1+3*s)*exp(-1*s)").unwrap();
        let b = parse("0.5/(1+s)*exp(-4*s)").unwrap();
        // A sum of different delays: refused by parse (pointing at the `+`), read by
        // parse_quasi and equal to the sum of the values.
        assert_eq!(pos("2/(1+3*s)*exp(-1*s) + 0.5/(1+s)*exp(-4*s)"), 20);
        let q = parse_quasi("2/(1+3*s)*exp(-1*s) + 0.5/(1+s)*exp(-4*s)").unwrap();
        for w in [0.1, 1.0, 7.0] {
            let want = a.eval_jw(w) + b.eval_jw(w);
            assert!((q.eval_jw(w) - want).norm() < 1e-14 * want.norm().max(1.0));
        }
        // feedback(G, H) = G/(1 + G H) at a point off the axis; positive feedback too.
        let s0 = Complex64::new(0.2, 0.7);
        let f = parse_quasi("feedback(2/(1+3*s)*exp(-1*s), 0.5/(1+s)*exp(-4*s))").unwrap();
        let (ga, gb) = (a.eval(s0), b.eval(s0));
        assert!((f.eval(s0) - ga / (1.0 + ga * gb)).norm() < 1e-13);
        let f = parse_quasi("feedback(2/(1+3*s)*exp(-1*s), 0.5/(1+s)*exp(-4*s), +1)").unwrap();
        assert!((f.eval(s0) - ga / (1.0 - ga * gb)).norm() < 1e-13);
        // A loop without delays inside it is an ordinary Tf for parse too.
        let t = parse("feedback(1/s, 2)").unwrap();
        let want = parse("1/(s+2)").unwrap();
        assert!((t.eval(s0) - want.eval(s0)).norm() < 1e-15 && t.delay == 0.0);
        assert!(parse("feedback(1/s*exp(-s), 1)").is_err());
        // Errors still point at the character.
        let e = parse_quasi("feedback(1/s, 1, 2)").unwrap_err();
        assert!(matches!(e, ModelError::Parse { position: 17, .. }), "{e}");
        let e = parse_quasi("(exp(-s)+exp(-2*s))^2").unwrap_err();
        assert!(matches!(e, ModelError::Parse { position: 0, .. }), "{e}");
        let e = parse_quasi("1/(exp(-2*s)/(1+s))").unwrap_err();
        assert!(e.to_string().contains("predicts"), "{e}");
        // A quasi-rational model's text form reads back to the same values.
        let back = parse_quasi(&q.to_expression()).unwrap();
        assert!((back.eval(s0) - q.eval(s0)).norm() < 1e-13);
    }
}
