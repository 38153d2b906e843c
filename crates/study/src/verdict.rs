//! The verdict of a study: which PI it recommends, and why, from the margins and settling
//! times of every PI on every identified model and every member of the model set.
//!
//! A PI *meets the specification* when, on every member of every set it was evaluated on
//! (the operating points' identified models and the model set), its loop is stable, its
//! phase margin is at least `phase_margin_deg` (to 1e-6°, the test of the robust tuning),
//! its gain margin at least `gain_margin` when one is asked (an absent crossover counts as
//! an infinite margin), and its unit step settles within the horizon. Of the PIs that meet
//! it, the one of least worst settling time is recommended; when none does, there is no
//! recommendation and the verdict says which margin fails where.

use crate::html::pi_text;
use crate::report::{Evaluation, Outcome, StudyReport};
use canalid_report::html::{Block, Cell, Section, Table, Tone};
use serde::Serialize;

/// The specification a PI is judged against.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Specification {
    /// Least phase margin on every member, degrees.
    pub phase_margin_deg: f64,
    /// Least gain margin on every member, when asked.
    pub gain_margin: Option<f64>,
}

/// One PI judged against the specification.
#[derive(Clone, Debug, Serialize)]
pub struct Judgement {
    /// Its key in `controller` (`nominal_pi`, `robust_pi`).
    pub key: String,
    /// Its name (`nominal PI`).
    pub name: String,
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain, 1/s.
    pub ki: f64,
    /// True when every member of every set meets the specification.
    pub meets_specification: bool,
    /// Members judged (over every set).
    pub n_members: usize,
    /// Least phase margin over the stable members, degrees, and the member.
    pub least_phase_margin_deg: Option<(f64, String)>,
    /// Least finite gain margin over the stable members, and the member.
    pub least_gain_margin: Option<(f64, String)>,
    /// Largest settling time, s, and the member; `None` when some member is unstable or
    /// has not settled.
    pub worst_settling_time_s: Option<(f64, String)>,
    /// What fails where, in words (`PM 37.6° < 45° on `slower` (operating points)`).
    pub failures: Vec<String>,
}

/// The verdict: `recommended` and the judgement of every PI.
#[derive(Clone, Debug, Serialize)]
pub struct Verdict {
    /// The specification.
    pub specification: Specification,
    /// The key of the recommended PI, `null` when none meets the specification.
    pub recommended: Option<String>,
    /// Every PI, in the order of `controller`.
    pub judgements: Vec<Judgement>,
    /// The verdict in one paragraph (what the report says at the top).
    pub summary: String,
}

/// The numbers in the words of the verdict: four significant digits.
fn short(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    if (1e-3..1e6).contains(&a) {
        let decimals = (3 - a.log10().floor() as i64).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

/// Judges the PIs `pis` (`(key, name, kp, ki)`) on their `evaluations` (matched by
/// [`Evaluation::controller_name`]) against `spec`, and recommends one.
pub fn judge(
    spec: Specification,
    pis: &[(String, String, f64, f64)],
    evaluations: &[Evaluation],
) -> Verdict {
    let mut judgements = Vec::new();
    for (key, name, kp, ki) in pis {
        let mut j = Judgement {
            key: key.clone(),
            name: name.clone(),
            kp: *kp,
            ki: *ki,
            meets_specification: true,
            n_members: 0,
            least_phase_margin_deg: None,
            least_gain_margin: None,
            worst_settling_time_s: None,
            failures: Vec::new(),
        };
        let mut all_settled = true;
        let mut evaluated = false;
        for ev in evaluations.iter().filter(|e| &e.controller_name == name) {
            let res = match &ev.result {
                Outcome::Ok(r) => r,
                o => {
                    j.failures.push(format!(
                        "not evaluated on the {}: {}",
                        ev.set,
                        o.reason().unwrap_or("")
                    ));
                    all_settled = false;
                    continue;
                }
            };
            evaluated = true;
            for m in &res.members {
                let m = &m.member;
                j.n_members += 1;
                let at = format!("`{}` ({})", m.name, ev.set);
                if m.rhp_poles != 0 {
                    j.failures.push(format!(
                        "unstable on {at} ({} closed-loop pole(s) in the right half-plane)",
                        m.rhp_poles
                    ));
                    all_settled = false;
                    continue;
                }
                if m.ms.is_none() {
                    j.failures
                        .push(format!("its margins cannot be computed on {at}"));
                }
                if let Some(pm) = m.phase_margin_deg {
                    if j.least_phase_margin_deg
                        .as_ref()
                        .is_none_or(|(v, _)| pm < *v)
                    {
                        j.least_phase_margin_deg = Some((pm, m.name.clone()));
                    }
                    if pm < spec.phase_margin_deg - 1e-6 {
                        j.failures.push(format!(
                            "PM {}° < {}° on {at}",
                            short(pm),
                            short(spec.phase_margin_deg)
                        ));
                    }
                }
                if let Some(gm) = m.gain_margin {
                    if j.least_gain_margin.as_ref().is_none_or(|(v, _)| gm < *v) {
                        j.least_gain_margin = Some((gm, m.name.clone()));
                    }
                    if let Some(req) = spec.gain_margin.filter(|r| gm < *r) {
                        j.failures
                            .push(format!("GM {} < {} on {at}", short(gm), short(req)));
                    }
                }
                match m.settling_time_s {
                    Some(ts) => {
                        if j.worst_settling_time_s
                            .as_ref()
                            .is_none_or(|(v, _)| ts > *v)
                        {
                            j.worst_settling_time_s = Some((ts, m.name.clone()));
                        }
                    }
                    None => {
                        all_settled = false;
                        j.failures.push(format!(
                            "not settled within {} s on {at}",
                            short(ev.t_end_s)
                        ));
                    }
                }
            }
        }
        if !evaluated {
            j.failures
                .push("not evaluated on any identified model".to_string());
        }
        if !all_settled {
            j.worst_settling_time_s = None;
        }
        j.meets_specification = j.failures.is_empty();
        judgements.push(j);
    }
    let recommended = judgements
        .iter()
        .filter(|j| j.meets_specification)
        .filter_map(|j| j.worst_settling_time_s.as_ref().map(|(t, _)| (*t, j)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, j)| j.key.clone());
    let spec_text = format!(
        "PM ≥ {}°{}, stable and settled on every identified model and every member of the model set",
        short(spec.phase_margin_deg),
        spec.gain_margin
            .map(|g| format!(", GM ≥ {}", short(g)))
            .unwrap_or_default()
    );
    let summary = match recommended
        .as_ref()
        .and_then(|k| judgements.iter().find(|j| &j.key == k))
    {
        Some(j) => format!(
            "Recommended: the {} {}. It meets the specification ({spec_text}) on all {} members: least PM {}, least GM {}, worst settling time {}.{}",
            j.name,
            pi_text(j.kp, j.ki),
            j.n_members,
            j.least_phase_margin_deg
                .as_ref()
                .map(|(v, m)| format!("{}° on `{m}`", short(*v)))
                .unwrap_or_else(|| "none (no gain crossover)".into()),
            j.least_gain_margin
                .as_ref()
                .map(|(v, m)| format!("{} on `{m}`", short(*v)))
                .unwrap_or_else(|| "infinite".into()),
            j.worst_settling_time_s
                .as_ref()
                .map(|(v, m)| format!("{} s on `{m}`", short(*v)))
                .unwrap_or_default(),
            others(&judgements, &j.key)
        ),
        None if judgements.is_empty() => format!(
            "No PI to judge: no controller could be tuned (see the controller section). Specification: {spec_text}."
        ),
        None => format!(
            "No PI is recommended: none meets the specification ({spec_text}). {}",
            judgements
                .iter()
                .map(|j| format!("The {}: {}.", j.name, failure_text(j)))
                .collect::<Vec<_>>()
                .join(" ")
        ),
    };
    Verdict {
        specification: spec,
        recommended,
        judgements,
        summary,
    }
}

/// The first three failures of `j` and how many more.
fn failure_text(j: &Judgement) -> String {
    if j.failures.is_empty() {
        return "meets the specification but did not settle on every member".into();
    }
    let mut t = j.failures[..j.failures.len().min(3)].join("; ");
    if j.failures.len() > 3 {
        t.push_str(&format!("; and {} more", j.failures.len() - 3));
    }
    t
}

/// What the PIs other than the recommended one miss.
fn others(judgements: &[Judgement], recommended: &str) -> String {
    judgements
        .iter()
        .filter(|j| j.key != recommended)
        .map(|j| {
            if j.meets_specification {
                format!(
                    " The {} also meets it, with a longer worst settling time.",
                    j.name
                )
            } else {
                format!(" The {} does not: {}.", j.name, failure_text(j))
            }
        })
        .collect()
}

/// The verdict at the top of the report page: the recommendation (or why there is none)
/// and a table of every PI against the specification; `None` without a controller step.
pub fn verdict_section(r: &StudyReport) -> Option<Section> {
    let c = r.controller.ok()?;
    let v = &c.verdict;
    let tone = if v.recommended.is_some() {
        Tone::Good
    } else {
        Tone::Bad
    };
    let mut blocks = vec![Block::Note(tone, v.summary.clone())];
    let pair = |x: &Option<(f64, String)>, unit: &str, none: &str| match x {
        Some((v, m)) => format!("{}{unit} (`{m}`)", short(*v)),
        None => none.to_string(),
    };
    if !v.judgements.is_empty() {
        blocks.push(Block::Table(Table {
            caption: Some(format!(
                "Each PI on every identified model and model-set member ({} set: {} members evaluated, {} excluded)",
                c.check_set.kind, c.check_set.n_evaluated, c.check_set.excluded.len()
            )),
            header: [
                "PI",
                "controller",
                "specification",
                "least PM",
                "least GM",
                "worst settling",
                "what fails",
            ]
            .map(String::from)
            .to_vec(),
            rows: v
                .judgements
                .iter()
                .map(|j| {
                    vec![
                        Cell::new(if v.recommended.as_deref() == Some(j.key.as_str()) {
                            format!("{} (recommended)", j.name)
                        } else {
                            j.name.clone()
                        }),
                        Cell::new(pi_text(j.kp, j.ki)),
                        if j.meets_specification {
                            Cell::toned("met", Tone::Good)
                        } else {
                            Cell::toned("MISSED", Tone::Bad)
                        },
                        Cell::new(pair(&j.least_phase_margin_deg, "°", "none")),
                        Cell::new(pair(&j.least_gain_margin, "", "infinite")),
                        Cell::new(pair(&j.worst_settling_time_s, " s", "none")),
                        Cell::new(if j.failures.is_empty() {
                            "-".to_string()
                        } else {
                            failure_text(j)
                        }),
                    ]
                })
                .collect(),
        }));
    }
    if !c.check_set.excluded.is_empty() {
        blocks.push(Block::Note(
            Tone::Warning,
            format!(
                "{} model(s) of the set are not evaluated (no continuous equivalent, or unstable): {}",
                c.check_set.excluded.len(),
                c.check_set.excluded.join("; ")
            ),
        ));
    }
    Some(Section {
        id: "verdict".into(),
        title: "Verdict".into(),
        blocks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{EvalResult, EvaluatedMember};
    use canalid_design::robust::{evaluate, sopdt};
    use canalid_design::Tf;

    /// Two first-order-plus-delay members, `K e^(-tau s)/(T s + 1)`.
    fn members() -> Vec<(String, Tf)> {
        vec![
            ("g1".into(), sopdt(1.0, 1.0, None, 1.0).unwrap()),
            ("g2".into(), sopdt(1.6, 1.2, None, 1.3).unwrap()),
        ]
    }

    /// Phase margin of `(kp + ki/s) K e^(-tau s)/(T s + 1)`, degrees, written out: the
    /// gain crossover by bisection of `log |L(jw)|` on `[1e-3, 1e2]` rad/s (one crossover
    /// for these loops, |L| decreasing), the phase `atan2(-ki/w, kp) - atan(w T) - w tau`.
    fn phase_margin(kp: f64, ki: f64, k: f64, t: f64, tau: f64) -> f64 {
        let mag = |w: f64| (kp * kp + (ki / w).powi(2)).sqrt() * k / (1.0 + (w * t).powi(2)).sqrt();
        let (mut lo, mut hi) = (1e-3f64, 1e2f64);
        for _ in 0..200 {
            let mid = (lo * hi).sqrt();
            if mag(mid) > 1.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let w = (lo * hi).sqrt();
        180.0 + ((-ki / w).atan2(kp) - (w * t).atan() - w * tau).to_degrees()
    }

    fn evaluation(name: &str, kp: f64, ki: f64) -> Evaluation {
        let set = members();
        let c = canalid_design::tune::Pi { kp, ki, wc: 1.0 }.tf();
        let r = evaluate(&c, &set, 200.0, 0.05).unwrap();
        Evaluation {
            controller_name: name.into(),
            controller: c.to_expression(),
            kp,
            ki,
            set: "operating points".into(),
            t_end_s: 200.0,
            band: 0.05,
            names: set.iter().map(|(n, _)| n.clone()).collect(),
            plants: set.iter().map(|(_, g)| g.to_expression()).collect(),
            result: Outcome::Ok(EvalResult {
                n_unstable: r.members.iter().filter(|m| m.rhp_poles != 0).count(),
                members: r
                    .members
                    .iter()
                    .map(|m| EvaluatedMember {
                        member: m.clone(),
                        stable: m.rhp_poles == 0,
                    })
                    .collect(),
                worst: r.worst,
            }),
        }
    }

    const GENTLE: (f64, f64) = (0.3, 0.2);
    const AGGRESSIVE: (f64, f64) = (0.9, 0.6);

    fn pis() -> Vec<(String, String, f64, f64)> {
        vec![
            (
                "nominal_pi".into(),
                "nominal PI".into(),
                AGGRESSIVE.0,
                AGGRESSIVE.1,
            ),
            ("robust_pi".into(), "robust PI".into(), GENTLE.0, GENTLE.1),
        ]
    }

    fn evaluations() -> Vec<Evaluation> {
        vec![
            evaluation("nominal PI", AGGRESSIVE.0, AGGRESSIVE.1),
            evaluation("robust PI", GENTLE.0, GENTLE.1),
        ]
    }

    /// The premise, computed here: the gentle PI keeps PM > 65° on both members, the
    /// aggressive one keeps 60° on `g1` and only 12° on `g2` (each at least 5° clear of the
    /// specifications below, so the 1e-6° tolerance of the verdict does not decide).
    #[test]
    fn the_premise_of_the_verdict_tests() {
        let (g, a) = (GENTLE, AGGRESSIVE);
        assert!(phase_margin(g.0, g.1, 1.0, 1.0, 1.0) > 80.0);
        assert!((phase_margin(g.0, g.1, 1.6, 1.2, 1.3) - 70.0).abs() < 0.5);
        assert!(phase_margin(a.0, a.1, 1.0, 1.0, 1.0) > 60.0);
        assert!(phase_margin(a.0, a.1, 1.6, 1.2, 1.3) < 13.0);
        // The margins the verdict reads are those of these loops (0.05° covers the
        // frequency grid of the margins routine).
        let ev = evaluations();
        let m = &ev[0].result.ok().unwrap().members[1].member;
        let pm = m.phase_margin_deg.unwrap();
        assert!(
            (pm - phase_margin(a.0, a.1, 1.6, 1.2, 1.3)).abs() < 0.05,
            "{pm}"
        );
    }

    #[test]
    fn the_pi_that_meets_the_specification_everywhere_is_recommended() {
        let spec = Specification {
            phase_margin_deg: 45.0,
            gain_margin: Some(2.0),
        };
        let v = judge(spec, &pis(), &evaluations());
        assert_eq!(v.recommended.as_deref(), Some("robust_pi"), "{}", v.summary);
        let (nominal, robust) = (&v.judgements[0], &v.judgements[1]);
        assert!(robust.meets_specification && robust.failures.is_empty());
        assert_eq!(robust.n_members, 2);
        // The aggressive PI misses PM and GM on `g2`, not on `g1`.
        assert!(!nominal.meets_specification);
        assert!(nominal
            .failures
            .iter()
            .any(|f| f.starts_with("PM ") && f.contains("`g2`")));
        assert!(nominal
            .failures
            .iter()
            .any(|f| f.starts_with("GM ") && f.contains("`g2`")));
        assert!(
            nominal.failures.iter().all(|f| !f.contains("`g1`")),
            "{:?}",
            nominal.failures
        );
        assert_eq!(nominal.least_phase_margin_deg.as_ref().unwrap().1, "g2");
        assert!(
            v.summary.starts_with("Recommended: the robust PI"),
            "{}",
            v.summary
        );
        assert!(
            v.summary.contains("The nominal PI does not: PM"),
            "{}",
            v.summary
        );
    }

    #[test]
    fn no_pi_meeting_the_specification_gives_no_recommendation_and_says_where() {
        // PM 75°: the gentle PI has 70° on `g2`; the aggressive one fails there too.
        let spec = Specification {
            phase_margin_deg: 75.0,
            gain_margin: None,
        };
        let v = judge(spec, &pis(), &evaluations());
        assert_eq!(v.recommended, None);
        assert!(v.judgements.iter().all(|j| !j.meets_specification));
        assert!(
            v.summary.starts_with("No PI is recommended"),
            "{}",
            v.summary
        );
        // The failing margin, its value and the member, for each PI.
        let gentle_pm = v.judgements[1].least_phase_margin_deg.clone().unwrap();
        assert_eq!(gentle_pm.1, "g2");
        assert!(
            v.summary.contains(&format!(
                "The robust PI: PM {}° < {}° on `g2` (operating points)",
                short(gentle_pm.0),
                short(75.0)
            )),
            "{}",
            v.summary
        );
        assert!(v.summary.contains("The nominal PI: PM"), "{}", v.summary);
        // A GM asked for alone: the aggressive PI's 1.13 on `g2` is named.
        let v = judge(
            Specification {
                phase_margin_deg: 10.0,
                gain_margin: Some(1.5),
            },
            &pis()[..1],
            &evaluations()[..1],
        );
        assert_eq!(v.recommended, None);
        assert!(
            v.summary.contains("GM 1.1") && v.summary.contains("< 1.500 on `g2`"),
            "{}",
            v.summary
        );
        // No evaluation at all is never a recommendation.
        let v = judge(spec, &pis(), &[]);
        assert_eq!(v.recommended, None);
        assert!(v.judgements[0].failures[0].contains("not evaluated"));
    }

    #[test]
    fn an_unstable_member_fails_the_specification() {
        // Kp = 3 on g2 (GM 1.13 at Kp = 0.9): the loop is unstable.
        let ev = vec![evaluation("nominal PI", 3.0, 0.6)];
        let pis = vec![("nominal_pi".into(), "nominal PI".into(), 3.0, 0.6)];
        let v = judge(
            Specification {
                phase_margin_deg: 30.0,
                gain_margin: None,
            },
            &pis,
            &ev,
        );
        assert_eq!(v.recommended, None);
        assert!(
            v.judgements[0]
                .failures
                .iter()
                .any(|f| f.starts_with("unstable on `g2`")),
            "{:?}",
            v.judgements[0].failures
        );
        assert_eq!(v.judgements[0].worst_settling_time_s, None);
    }
}
