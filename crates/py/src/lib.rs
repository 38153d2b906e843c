//! # canalid-py — canalid for Python
//!
//! The extension module `canalid._canalid` behind the Python package `canalid`
//! (`python/canalid`): numpy arrays in and out, keyword names that are the command line's
//! flags with underscores, the library's own report types serialised for `to_dict()` (the
//! same serde code that writes the command line's `--json`). Built with maturin
//! (`pyproject.toml`, feature `extension-module`); `cargo build` and `cargo clippy` of the
//! workspace check it as an ordinary library.
//!
//! Errors: bad input raises `canalid.InputError` (a `ValueError`), a failed analysis
//! `canalid.AnalysisError` (a `RuntimeError`); the message is the library's, with the
//! keyword at fault in front. The long computations (searches, PI sweeps, studies, canal
//! runs) release the GIL.
//!
//! Layout: one module per library crate it binds ([`ident`] for data and identification,
//! [`lti`] for continuous models, [`design`] for loops and PI tuning, [`study`], [`canal`]);
//! [`conv`] holds the conversions shared by all of them.
#![deny(missing_docs)]

use pyo3::prelude::*;

pub mod canal;
pub mod control;
pub mod conv;
pub mod design;
pub mod ident;
pub mod lti;
pub mod miso;
pub mod study;

pyo3::create_exception!(
    canalid,
    InputError,
    pyo3::exceptions::PyValueError,
    "Bad input: an array with NaN or of the wrong length, an unknown keyword value, a file \
     that cannot be read. The message names the argument and the fix."
);
pyo3::create_exception!(
    canalid,
    AnalysisError,
    pyo3::exceptions::PyRuntimeError,
    "An analysis that failed on valid input: an estimate that diverged, an unstable loop, a \
     simulation that could not be computed."
);

/// The extension module `canalid._canalid`.
#[pymodule]
fn _canalid(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("AnalysisError", py.get_type::<AnalysisError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    ident::register(m)?;
    lti::register(m)?;
    miso::register(m)?;
    design::register(m)?;
    study::register(m)?;
    canal::register(m)?;
    Ok(())
}
