//! The search grid from the orders a user gives: which orders each structure needs, and the
//! defaults shared by every front end (`identify`, a study file, the Python package).
//!
//! A structure uses some of `na`, `nb`, `nc`, `nd`, `nf`, `nk` ([`Structure::uses`]); `nb`
//! and `nk` are always needed. OE and BJ take `nf` from `na` when `nf` is not given, and BJ
//! takes `nd` from `nc`, so that one grid scans several structures as in paper 000. Orders no
//! structure of the list uses are `0..=0`.

use crate::model::Structure;
use crate::search::SearchSpace;
use std::ops::RangeInclusive;

/// The orders as given (each a single value `v..=v` or a range), `None` where not given.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GivenOrders {
    /// Order of A.
    pub na: Option<RangeInclusive<usize>>,
    /// Number of B coefficients.
    pub nb: Option<RangeInclusive<usize>>,
    /// Order of C.
    pub nc: Option<RangeInclusive<usize>>,
    /// Order of D (default: `nc`).
    pub nd: Option<RangeInclusive<usize>>,
    /// Order of F (default: `na`).
    pub nf: Option<RangeInclusive<usize>>,
    /// Input delay in samples.
    pub nk: Option<RangeInclusive<usize>>,
}

/// An order that the structures need and that was not given.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the order {order}{} is required for the structures {structures}", fallback.map(|f| format!(" (or {f})")).unwrap_or_default())]
pub struct MissingOrder {
    /// The order's name: `na`, `nb`, `nc`, `nd`, `nf` or `nk`.
    pub order: &'static str,
    /// The order it defaults to when it is not given (`nc` for `nd`, `na` for `nf`).
    pub fallback: Option<&'static str>,
    /// The structures, comma-separated (`arx,oe,armax`).
    pub structures: String,
}

/// The search space of `structures` over the `given` orders, with the defaults of the module
/// docs.
///
/// ```
/// use canalid_ident::grid::{search_space, GivenOrders};
/// use canalid_ident::Structure;
/// let g = GivenOrders { na: Some(1..=3), nb: Some(1..=3), nk: Some(3..=12), ..Default::default() };
/// let s = search_space(&[Structure::Arx, Structure::Oe], &g).unwrap();
/// assert_eq!(s.nf, 1..=3); // OE takes nf from na
/// assert_eq!(s.nc, 0..=0); // no structure uses C
/// let e = search_space(&[Structure::Armax], &g).unwrap_err();
/// assert_eq!(e.order, "nc");
/// ```
///
/// Errors: [`MissingOrder`] for the first needed order that was not given (in the order
/// `na`, `nb`, `nc`, `nd`, `nf`, `nk`).
pub fn search_space(
    structures: &[Structure],
    given: &GivenOrders,
) -> Result<SearchSpace, MissingOrder> {
    let list = structures
        .iter()
        .map(|s| s.name())
        .collect::<Vec<_>>()
        .join(",");
    let uses = |i: usize| structures.iter().any(|s| s.uses()[i]);
    let nf = given.nf.clone().or_else(|| given.na.clone());
    let nd = given.nd.clone().or_else(|| given.nc.clone());
    let pick = |order: &'static str,
                fallback: Option<&'static str>,
                r: &Option<RangeInclusive<usize>>,
                used: bool|
     -> Result<RangeInclusive<usize>, MissingOrder> {
        match (r, used) {
            (_, false) => Ok(0..=0),
            (Some(r), true) => Ok(r.clone()),
            (None, true) => Err(MissingOrder {
                order,
                fallback,
                structures: list.clone(),
            }),
        }
    };
    Ok(SearchSpace {
        structures: structures.to_vec(),
        na: pick("na", None, &given.na, uses(0))?,
        nb: pick("nb", None, &given.nb, true)?,
        nc: pick("nc", None, &given.nc, uses(2))?,
        nd: pick("nd", Some("nc"), &nd, uses(3))?,
        nf: pick("nf", Some("na"), &nf, uses(4))?,
        nk: pick("nk", None, &given.nk, true)?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bj_takes_nd_from_nc_and_nf_from_na() {
        let g = GivenOrders {
            na: Some(2..=2),
            nb: Some(1..=2),
            nc: Some(1..=1),
            nk: Some(6..=6),
            ..Default::default()
        };
        let s = search_space(&[Structure::Bj], &g).unwrap();
        assert_eq!((s.nd, s.nf, s.na), (1..=1, 2..=2, 0..=0));
    }

    #[test]
    fn the_first_missing_order_is_named_with_its_fallback() {
        let g = GivenOrders {
            nb: Some(2..=2),
            nk: Some(6..=6),
            ..Default::default()
        };
        let e = search_space(&[Structure::Oe], &g).unwrap_err();
        assert_eq!((e.order, e.fallback), ("nf", Some("na")));
        assert_eq!(
            e.to_string(),
            "the order nf (or na) is required for the structures oe"
        );
        let e = search_space(&[Structure::Arx], &GivenOrders::default()).unwrap_err();
        assert_eq!(e.order, "na");
    }
}
