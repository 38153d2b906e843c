//! Property: the model-expression parser and what follows it (frequency response, exact
//! simulation) return a value or a typed error for any text, never panic, and finish within a
//! time bound. The texts are built from the parser's own tokens (numbers of every magnitude,
//! `s`, operators, brackets, `exp`, `feedback`) so that most of them get deep into the parser
//! and many parse, rather than failing at the first character.

use canalid_lti::continuous::{
    freq_response, parse, parse_quasi, simulate, Excitation, Method, SimOptions,
};
use proptest::prelude::*;
use std::time::{Duration, Instant};

/// Each case must end well within this (a case takes milliseconds; the bound catches a
/// regression to unbounded work, not a slow machine).
const BOUND: Duration = Duration::from_secs(5);

fn token() -> impl Strategy<Value = &'static str> {
    prop::sample::select(vec![
        "s",
        "s",
        "s",
        "(",
        ")",
        "(",
        ")",
        "+",
        "-",
        "*",
        "/",
        "^",
        "1",
        "2",
        "0.91",
        "4.0",
        "1e308",
        "5e-324",
        "0",
        "-1",
        "1e5",
        "3000",
        "64",
        "0.5",
        "exp(-",
        "exp(-1.05*s)",
        "e^-",
        "feedback(",
        ",",
        ",1)",
        "{",
        "}",
        " ",
        "1/(1+s)",
        "s^0.5",
        "s^-2",
        ".",
        "e",
        "1e-200",
        "nan",
        "inf",
        "x",
        "!",
        "\u{e9}",
        "^^",
        "**",
    ])
}

fn model_text() -> impl Strategy<Value = String> {
    prop::collection::vec(token(), 0..40).prop_map(|t| t.concat())
}

/// Grammatical models (sums, products, quotients, powers, delays, loops) with numbers of
/// every magnitude: most of them parse, so the checks after the parser are exercised.
fn grammatical() -> impl Strategy<Value = String> {
    let number = prop::sample::select(vec![
        "1", "2", "0.5", "4.0", "0.91", "1e308", "1e-200", "5e-324", "0", "1e5", "3", "64", "1000",
        "0.001",
    ]);
    let leaf = prop_oneof![
        number.clone().prop_map(str::to_string),
        Just("s".to_string()),
        number.clone().prop_map(|n| format!("exp(-{n}*s)")),
    ];
    leaf.prop_recursive(5, 40, 3, move |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a}+{b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("{a}*{b}")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("{a}/({b})")),
            (inner.clone(), number.clone()).prop_map(|(a, n)| format!("({a})^{n}")),
            (inner.clone(), number.clone()).prop_map(|(a, n)| format!("({a})^-{n}")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("feedback({a},{b})")),
            inner.prop_map(|a| format!("-{a}")),
        ]
    })
}

fn exercise(text: &str) {
    let start = Instant::now();
    if let Ok(g) = parse(text) {
        let _ = freq_response(&g, &[1e-3, 0.1, 1.0, 10.0]);
        let opts = SimOptions {
            dt: 0.05,
            method: Method::Exact,
        };
        let _ = simulate(&g, Excitation::Step, 2.0, &opts);
    }
    if let Ok(q) = parse_quasi(text) {
        let _ = q.eval_jw(1.0);
    }
    assert!(
        start.elapsed() < BOUND,
        "{text:?} took {:?}",
        start.elapsed()
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, failure_persistence: None, rng_seed: proptest::test_runner::RngSeed::Fixed(20261218), ..ProptestConfig::default() })]

    #[test]
    fn any_token_sequence_is_a_model_or_an_error(text in model_text()) {
        exercise(&text);
    }

    #[test]
    fn grammatical_models_are_models_or_errors(text in grammatical()) {
        exercise(&text);
    }

    #[test]
    fn any_unicode_text_is_a_model_or_an_error(text in "\\PC{0,60}") {
        exercise(&text);
    }

    #[test]
    fn errors_point_inside_the_text(text in model_text()) {
        if let Err(e) = parse(&text) {
            let msg = e.to_string();
            // A parse error draws the text and a caret under a character of it (or just
            // past its end): the caret line is never longer than the text line plus one.
            if let Some(caret) = msg.lines().last().filter(|l| l.trim_end().ends_with('^')) {
                prop_assert!(caret.trim_end().chars().count() <= text.chars().count() + 3, "{msg}");
            }
        }
    }
}
