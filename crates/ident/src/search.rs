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
    let results: Vec<((Structure, Orders), Result<ModelReport, IdentError>)> = cands
        .par_iter()
        .map(|&(s, o)| ((s, o), identify(rec, s, o, opts)))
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
    let order = sort(&rankable, &score);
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
    let mut best_i = first;
    if rank_by != RankBy::FitValidation && !get(first).residual_tests.pass {
        let label = |i: usize| {
            let r = get(i);
            format!("{} {}", r.structure, r.orders.label(r.structure))
        };
        match order.iter().position(|&i| get(i).residual_tests.pass) {
            Some(p) => {
                best_i = order[p];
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
    Ok(SearchReport {
        schema_version: SCHEMA_VERSION,
        ranked_by: ranked_by.into(),
        allow_unstable: opts.allow_unstable,
        candidates: rows,
        best_rank,
        warnings,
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
