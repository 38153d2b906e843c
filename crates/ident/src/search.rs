//! Search over structures, orders and delays, in parallel, ranked by validation FIT or by
//! AIC, AICc or MDL.
//!
//! Every candidate is estimated on the estimation part and simulated on the validation part
//! (by default carried on from the start of the record, see [`crate::validate`]). The table
//! ranks candidates by validation simulation FIT (best first; ties go to fewer parameters)
//! unless another [`RankBy`] is asked for, and gives each candidate's rank by AIC, AICc and
//! MDL beside it. Without validation data the ranking is by AIC. A short validation part
//! (paper 000's is 120 samples with two switches) separates close candidates poorly; the
//! information criteria, computed on the estimation part, penalise spare parameters.
//!
//! **Admissibility.** A candidate whose `A F` is unstable or integrating, or whose noise
//! model has a root at the unit circle ([`crate::PolyModel::inadmissible_reason`]), is
//! listed after every admissible one with `admissible: false` and the reason, has no rank by
//! the criteria, and is never `best` unless [`IdentifyOptions::allow_unstable`] is set.
//!
//! **What the input explains.** The ranking and the choice follow these rules, in order
//! (the report's `selection` says which passed over which candidate):
//!
//! 1. a candidate whose estimate did not converge ranks after every converged one;
//! 2. an over-parameterised candidate (a pole and a zero coinciding within 2 sd,
//!    [`crate::parsimony`]) ranks just below the candidate of the same structure and
//!    delay with fewer parameters whose FIT (or criterion) is within one point of it
//!    (1 % FIT; 0.01 of a normalised criterion, about one point);
//! 3. `best` is never a candidate whose free response dominates its validation FIT
//!    ([`ModelReport::free_response_dominates`]) unless
//!    [`IdentifyOptions::allow_free_response`];
//! 4. a mode that does not decay within the record makes a trend model, not admissible
//!    (see above).
//!
//! **Residual tests.** Chosen by AIC, AICc or MDL, `best` is the best-ranked admissible
//! candidate that passes the residual tests; when a better-ranked one fails them, the
//! report's `warnings` say which and why. (Chosen by FIT, the validation simulation already
//! judges the model on data it has not seen.) Candidates that could not be estimated stay in
//! the table with their error, so a scan never hides a failure.

use crate::error::IdentError;
use crate::identify::{
    check_validation_length, identify, IdentifyOptions, ModelReport, Record, SCHEMA_VERSION,
};
use crate::model::{Orders, Structure};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::RangeInclusive;

/// Most candidates one search takes (a typo like `--nk 0..50` on five orders would
/// otherwise run for hours).
pub const MAX_CANDIDATES: usize = 20_000;

/// The grid to scan.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchSpace {
    /// Structures to try.
    pub structures: Vec<Structure>,
    /// Range of na (ARX, ARMAX).
    pub na: RangeInclusive<usize>,
    /// Range of nb.
    pub nb: RangeInclusive<usize>,
    /// Range of nc (ARMAX, BJ).
    pub nc: RangeInclusive<usize>,
    /// Range of nd (BJ).
    pub nd: RangeInclusive<usize>,
    /// Range of nf (OE, BJ).
    pub nf: RangeInclusive<usize>,
    /// Range of nk.
    pub nk: RangeInclusive<usize>,
}

impl SearchSpace {
    /// An upper bound on the number of candidates, computed without listing them.
    pub fn size_bound(&self) -> u128 {
        let len = |x: &RangeInclusive<usize>, used: bool| -> u128 {
            if used {
                (x.end().saturating_sub(*x.start()) as u128 + 1) * u128::from(x.start() <= x.end())
            } else {
                1
            }
        };
        self.structures
            .iter()
            .map(|s| {
                let u = s.uses();
                len(&self.na, u[0])
                    * len(&self.nb, u[1])
                    * len(&self.nc, u[2])
                    * len(&self.nd, u[3])
                    * len(&self.nf, u[4])
                    * len(&self.nk, true)
            })
            .sum()
    }

    /// Every (structure, orders) of the grid, without duplicates.
    pub fn candidates(&self) -> Vec<(Structure, Orders)> {
        let mut out = Vec::new();
        let mut seen = std::collections::HashSet::new();
        let r = |x: &RangeInclusive<usize>, used: bool| -> Vec<usize> {
            if used {
                x.clone().collect()
            } else {
                vec![0]
            }
        };
        for &s in &self.structures {
            let u = s.uses();
            for na in r(&self.na, u[0]) {
                for nb in r(&self.nb, u[1]) {
                    for nc in r(&self.nc, u[2]) {
                        for nd in r(&self.nd, u[3]) {
                            for nf in r(&self.nf, u[4]) {
                                for nk in self.nk.clone() {
                                    let o = Orders {
                                        na,
                                        nb,
                                        nc,
                                        nd,
                                        nf,
                                        nk,
                                    };
                                    if o.validate(s).is_ok() && seen.insert((s, o)) {
                                        out.push((s, o));
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// One row of the ranked table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Rank by the table's criterion (1 = best); candidates that are not admissible come
    /// after the admissible ones (unless allowed), failed ones last.
    pub rank: usize,
    /// Structure.
    pub structure: Structure,
    /// Orders.
    pub orders: Orders,
    /// Free parameters.
    pub n_params: usize,
    /// Simulation FIT % on the validation part.
    pub fit_validation: Option<f64>,
    /// Simulation FIT % on the estimation part.
    pub fit_estimation: Option<f64>,
    /// Loss on the estimation part.
    pub loss: Option<f64>,
    /// Normalised AIC.
    pub aic: Option<f64>,
    /// AICc.
    pub aicc: Option<f64>,
    /// MDL.
    pub mdl: Option<f64>,
    /// Rank by AIC among the ranked candidates (1 = lowest).
    pub rank_aic: Option<usize>,
    /// Rank by AICc.
    pub rank_aicc: Option<usize>,
    /// Rank by MDL.
    pub rank_mdl: Option<usize>,
    /// Whether the estimate converged.
    pub converged: bool,
    /// Whether the model is admissible (`null` for a failed candidate).
    pub admissible: Option<bool>,
    /// Why it is not admissible.
    pub inadmissible_reason: Option<String>,
    /// Whether the residual tests passed.
    pub residual_tests_pass: Option<bool>,
    /// Why the candidate failed, if it did.
    pub error: Option<String>,
    /// Simulation FIT % on the validation part from rest ([`crate::identify::FitPercent::validation_from_rest`]).
    #[serde(default)]
    pub fit_validation_from_rest: Option<f64>,
    /// The fitted initial state, not the input, explains the validation FIT.
    #[serde(default)]
    pub free_response_dominates: Option<bool>,
    /// A pole and a zero coincide within 2 sd.
    #[serde(default)]
    pub overparameterised: Option<bool>,
    /// The output offset estimated with the model (the fit's part; `null` when none).
    #[serde(default)]
    pub output_offset: Option<f64>,
}

/// A candidate a selection rule passed over.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PassedOver {
    /// `"not_converged"`, `"overparameterised"`, `"free_response_dominates"` or
    /// `"residual_tests"`.
    pub rule: String,
    /// The candidate passed over (`"oe 3/3/6"`).
    pub candidate: String,
    /// The candidate preferred to it.
    pub preferred: Option<String>,
}

/// How `best` was chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// The criterion of the ranking (as [`SearchReport::ranked_by`]).
    pub ranked_by: String,
    /// The rules applied, in order, in words.
    pub rules: Vec<String>,
    /// The candidates the rules moved down or did not choose.
    pub passed_over: Vec<PassedOver>,
}

/// The result of a search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchReport {
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// `"fit_validation"`, `"aic"`, `"aicc"` or `"mdl"` (`"aic"` when FIT was asked for
    /// without a validation part).
    pub ranked_by: String,
    /// Whether candidates that are not admissible were ranked too.
    pub allow_unstable: bool,
    /// Every candidate, ranked.
    pub candidates: Vec<Candidate>,
    /// The rank of `best` in `candidates` (1 unless a better-ranked candidate failed the
    /// residual tests under AIC, AICc or MDL).
    pub best_rank: usize,
    /// Things to know about the choice (a better-ranked candidate that failed the residual
    /// tests; no candidate passing them).
    pub warnings: Vec<String>,
    /// How `best` was chosen: the rules and the candidates they passed over.
    #[serde(default)]
    pub selection: Option<Selection>,
    /// The chosen model.
    pub best: ModelReport,
}

/// The criterion that ranks the table and picks `best`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum RankBy {
    /// Simulation FIT on the validation part (AIC when there is none).
    #[default]
    FitValidation,
    /// Normalised AIC on the estimation part.
    Aic,
    /// AICc on the estimation part.
    Aicc,
    /// MDL on the estimation part.
    Mdl,
}

impl RankBy {
    /// The name used in JSON.
    pub fn name(self) -> &'static str {
        match self {
            RankBy::FitValidation => "fit_validation",
            RankBy::Aic => "aic",
            RankBy::Aicc => "aicc",
            RankBy::Mdl => "mdl",
        }
    }
}

/// Runs the search on all cores, ranked by validation FIT.
pub fn search(
    rec: &Record<'_>,
    space: &SearchSpace,
    opts: &IdentifyOptions,
) -> Result<SearchReport, IdentError> {
    search_ranked(rec, space, opts, RankBy::FitValidation)
}

/// Runs the search on all cores, ranked by `rank_by`.
pub fn search_ranked(
    rec: &Record<'_>,
    space: &SearchSpace,
    opts: &IdentifyOptions,
    rank_by: RankBy,
) -> Result<SearchReport, IdentError> {
    search_observed(rec, space, opts, rank_by, &|_, _| {})
}

/// [`search_ranked`], calling `progress(done, total)` after each candidate is estimated
/// (from the worker threads, in completion order; `done` counts up to `total`).
pub fn search_observed(
    rec: &Record<'_>,
    space: &SearchSpace,
    opts: &IdentifyOptions,
    rank_by: RankBy,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<SearchReport, IdentError> {
    let bound = space.size_bound();
    if bound > MAX_CANDIDATES as u128 {
        return Err(IdentError::InvalidOrders {
            structure: "search".into(),
            message: format!(
                "the grid has up to {bound} candidates, more than the {MAX_CANDIDATES} a search takes; narrow the order ranges"
            ),
        });
    }
    let cands = space.candidates();
    if cands.is_empty() {
        return Err(IdentError::NoCandidate {
            reason: "the ranges give no valid model (check nb >= 1 and, for ARMAX, nc >= 1)".into(),
        });
    }
    // Checked once for the grid, before the work; candidates too large for the estimation
    // part fail on their own (with the reason) and do not count.
    let ne = rec.n_estimation.min(rec.y.len());
    if let Some(max_params) = cands
        .iter()
        .filter(|(_, o)| crate::estimate::min_samples(*o) <= ne)
        .map(|(_, o)| o.n_params())
        .max()
    {
        check_validation_length(rec, max_params)?;
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    let total = cands.len();
    let results: Vec<((Structure, Orders), Result<ModelReport, IdentError>)> = cands
        .par_iter()
        .map(|&(s, o)| {
            let r = identify(rec, s, o, opts);
            progress(
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                total,
            );
            ((s, o), r)
        })
        .collect();
    let has_val = rec.n_estimation < rec.y.len();
    let rank_by = if rank_by == RankBy::FitValidation && !has_val {
        RankBy::Aic
    } else {
        rank_by
    };
    let ranked_by = rank_by.name();
    let score = |r: &ModelReport| -> f64 {
        match rank_by {
            RankBy::FitValidation => -r.fit_percent.validation.unwrap_or(f64::NEG_INFINITY),
            RankBy::Aic => r.information_criteria.aic,
            RankBy::Aicc => r.information_criteria.aicc,
            RankBy::Mdl => r.information_criteria.mdl,
        }
    };
    let get = |i: usize| results[i].1.as_ref().expect("filtered to Ok");
    let ranked = |i: usize| opts.allow_unstable || get(i).admissible;
    let ok: Vec<usize> = (0..results.len())
        .filter(|&i| results[i].1.is_ok())
        .collect();
    let (rankable, listed): (Vec<usize>, Vec<usize>) = ok.iter().partition(|&&i| ranked(i));
    let sort = |set: &[usize], key: &dyn Fn(&ModelReport) -> f64| -> Vec<usize> {
        let mut idx = set.to_vec();
        idx.sort_by(|&a, &b| {
            let (ra, rb) = (get(a), get(b));
            let (ka, kb) = (key(ra), key(rb));
            let ka = if ka.is_nan() { f64::INFINITY } else { ka };
            let kb = if kb.is_nan() { f64::INFINITY } else { kb };
            ka.total_cmp(&kb)
                .then(ra.parameters.len().cmp(&rb.parameters.len()))
        });
        idx
    };
    let label = |i: usize| {
        let r = get(i);
        format!("{} {}", r.structure, r.orders.label(r.structure))
    };
    let mut passed_over: Vec<PassedOver> = Vec::new();
    // Rule 1: converged candidates first.
    let mut order = sort(&rankable, &score);
    let (conv, nonconv): (Vec<usize>, Vec<usize>) =
        order.iter().partition(|&&i| get(i).estimation.converged);
    if let Some(&top) = conv.first() {
        for &i in &nonconv {
            if order.iter().position(|&j| j == i) < order.iter().position(|&j| j == top) {
                passed_over.push(PassedOver {
                    rule: "not_converged".into(),
                    candidate: label(i),
                    preferred: Some(label(top)),
                });
            }
        }
    }
    order = conv.into_iter().chain(nonconv).collect();
    // Rule 2: an over-parameterised candidate goes just below the first simpler candidate
    // of its structure and delay that scores within one point. Each candidate moves at most
    // once, so the pass ends.
    let tolerance = match rank_by {
        RankBy::FitValidation => 1.0,
        _ => 0.01,
    };
    let mut moved = vec![false; results.len()];
    let mut k = 0;
    while k < order.len() {
        let i = order[k];
        let ri = get(i);
        if ri.overparameterised && !moved[i] {
            let simpler = order[k + 1..].iter().position(|&j| {
                let rj = get(j);
                rj.structure == ri.structure
                    && rj.orders.nk == ri.orders.nk
                    && rj.parameters.len() < ri.parameters.len()
                    && rj.estimation.converged >= ri.estimation.converged
                    && (score(rj) - score(ri)).abs() <= tolerance
            });
            if let Some(p) = simpler {
                let j = order[k + 1 + p];
                passed_over.push(PassedOver {
                    rule: "overparameterised".into(),
                    candidate: label(i),
                    preferred: Some(label(j)),
                });
                moved[i] = true;
                order.remove(k);
                order.insert(k + p + 1, i);
                continue;
            }
        }
        k += 1;
    }
    let by_aic = sort(&rankable, &|r| r.information_criteria.aic);
    let by_aicc = sort(&rankable, &|r| r.information_criteria.aicc);
    let by_mdl = sort(&rankable, &|r| r.information_criteria.mdl);
    let pos = |v: &[usize], i: usize| v.iter().position(|&j| j == i).map(|p| p + 1);
    let mut rows = Vec::with_capacity(results.len());
    let table: Vec<usize> = order
        .iter()
        .chain(&sort(&listed, &score))
        .copied()
        .collect();
    for &i in &table {
        let ((s, o), r) = &results[i];
        let r = r.as_ref().expect("ok");
        rows.push(Candidate {
            rank: rows.len() + 1,
            structure: *s,
            orders: *o,
            n_params: o.n_params(),
            fit_validation: r.fit_percent.validation,
            fit_estimation: Some(r.fit_percent.estimation),
            loss: Some(r.loss),
            aic: Some(r.information_criteria.aic),
            aicc: Some(r.information_criteria.aicc),
            mdl: Some(r.information_criteria.mdl),
            rank_aic: pos(&by_aic, i),
            rank_aicc: pos(&by_aicc, i),
            rank_mdl: pos(&by_mdl, i),
            converged: r.estimation.converged,
            admissible: Some(r.admissible),
            inadmissible_reason: r.inadmissible_reason.clone(),
            residual_tests_pass: Some(r.residual_tests.pass),
            error: None,
            fit_validation_from_rest: r.fit_percent.validation_from_rest,
            free_response_dominates: Some(r.free_response_dominates),
            overparameterised: Some(r.overparameterised),
            output_offset: r
                .preprocessing
                .as_ref()
                .and_then(|p| p.output_offset_fitted),
        });
    }
    for ((s, o), r) in &results {
        if let Err(e) = r {
            rows.push(Candidate {
                rank: rows.len() + 1,
                structure: *s,
                orders: *o,
                n_params: o.n_params(),
                fit_validation: None,
                fit_estimation: None,
                loss: None,
                aic: None,
                aicc: None,
                mdl: None,
                rank_aic: None,
                rank_aicc: None,
                rank_mdl: None,
                converged: false,
                admissible: None,
                inadmissible_reason: None,
                residual_tests_pass: None,
                error: Some(e.to_string()),
                fit_validation_from_rest: None,
                free_response_dominates: None,
                overparameterised: None,
                output_offset: None,
            });
        }
    }
    let Some(&first) = order.first() else {
        if let Some(&i) = table.first() {
            let r = get(i);
            return Err(IdentError::NoAdmissibleCandidate {
                count: ok.len(),
                first: format!("{} {}", r.structure, r.orders.label(r.structure)),
                reason: r.inadmissible_reason.clone().unwrap_or_default(),
            });
        }
        // Every candidate failed: the first failure is the answer (it says whether the data
        // or the orders are at fault).
        return Err(results.into_iter().find_map(|(_, r)| r.err()).unwrap_or(
            IdentError::NoCandidate {
                reason: "no candidate".into(),
            },
        ));
    };
    let mut warnings = Vec::new();
    // Rule 3: the free response must not explain the validation part.
    let eligible: Vec<usize> = if opts.allow_free_response {
        order.clone()
    } else {
        order
            .iter()
            .copied()
            .filter(|&i| !get(i).free_response_dominates)
            .collect()
    };
    let Some(&first) = eligible.first() else {
        let r = get(first);
        return Err(IdentError::NoCandidate {
            reason: format!(
                "every ranked candidate's validation FIT is carried by its fitted initial state rather than by the input (the best, {} {}, scores {:.1} % carried and {:.1} % from rest): the record's operating point or a trend is not removed; detrend by `offset` or `linear`, or allow the free response",
                r.structure,
                r.orders.label(r.structure),
                r.fit_percent.validation.unwrap_or(f64::NAN),
                r.fit_percent.validation_from_rest.unwrap_or(f64::NAN)
            ),
        });
    };
    for &i in order.iter().take_while(|&&i| i != first) {
        passed_over.push(PassedOver {
            rule: "free_response_dominates".into(),
            candidate: label(i),
            preferred: Some(label(first)),
        });
    }
    let mut best_i = first;
    if rank_by != RankBy::FitValidation && !get(first).residual_tests.pass {
        match eligible.iter().position(|&i| get(i).residual_tests.pass) {
            Some(p) => {
                best_i = eligible[p];
                passed_over.push(PassedOver {
                    rule: "residual_tests".into(),
                    candidate: label(first),
                    preferred: Some(label(best_i)),
                });
                warnings.push(format!(
                    "the {ranked_by}-best candidate {} fails the residual tests ({}); chosen: {}, rank {}, the best-ranked that passes them",
                    label(first),
                    failed_tests(get(first)),
                    label(best_i),
                    p + 1
                ));
            }
            None => warnings.push(format!(
                "no ranked candidate passes the residual tests; the {ranked_by}-best {} is reported ({})",
                label(first),
                failed_tests(get(first))
            )),
        }
    }
    let best_rank = pos(&order, best_i).unwrap_or(1);
    let best = results[best_i].1.clone().expect("ok");
    let mut rules = vec![
        "admissible candidates first (stable A F, noise roots off the unit circle, every mode decaying within the record)".to_string(),
        "converged estimates before non-converged ones".to_string(),
        format!("an over-parameterised candidate below a simpler one of its structure and delay within {tolerance} of its score"),
        format!("ranked by {ranked_by}"),
    ];
    if !opts.allow_free_response {
        rules.push(format!(
            "not chosen: a candidate whose carried validation FIT exceeds its FIT from rest by more than {} points",
            crate::identify::FREE_RESPONSE_MARGIN
        ));
    }
    if rank_by != RankBy::FitValidation {
        rules
            .push("not chosen: a candidate that fails the residual tests, while one passes".into());
    }
    let selection = Selection {
        ranked_by: ranked_by.into(),
        rules,
        passed_over,
    };
    Ok(SearchReport {
        schema_version: SCHEMA_VERSION,
        ranked_by: ranked_by.into(),
        allow_unstable: opts.allow_unstable,
        candidates: rows,
        best_rank,
        warnings,
        selection: Some(selection),
        best,
    })
}

/// Which residual tests a model fails, in words.
fn failed_tests(r: &ModelReport) -> String {
    let t = &r.residual_tests;
    let mut out = Vec::new();
    if !t.whiteness.pass {
        out.push(format!(
            "whiteness: Ljung-Box p = {:.3}, max |r_ee| {:.3} vs {:.3}",
            t.ljung_box.p_value, t.whiteness.max_abs, t.whiteness.family_bound
        ));
    }
    if !t.independence.pass {
        out.push(format!(
            "independence: {} lags outside, max |r_eu| {:.3} vs {:.3}",
            t.independence.lags_outside.len(),
            t.independence.max_abs,
            t.independence.family_bound
        ));
    }
    out.join("; ")
}
