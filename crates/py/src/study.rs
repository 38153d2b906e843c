//! Studies: `Study.from_toml(path).run()`.

use crate::conv::to_py;
use crate::{AnalysisError, InputError};
use canalid_study::{Event, RunOptions, Study, StudyError, StudyReport};
use pyo3::prelude::*;
use std::path::PathBuf;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyStudy>()?;
    m.add_class::<PyStudyReport>()?;
    m.add_function(wrap_pyfunction!(demo_study, m)?)?;
    Ok(())
}

/// Writes the embedded study of `canalid demo` into `folder` (created if needed): paper
/// 000's eq. (17) under its PRBS (`bocal-prbs.csv`, columns `time_s`, `gate_cm`,
/// `level`), two synthetic operating points (`bocal-slower.csv`, `bocal-faster.csv`) and
/// `study.toml`; returns the study file's path, for `Study.from_toml`. Files of those names
/// are replaced.
#[pyfunction]
#[pyo3(signature = (folder, *, seed=1))]
fn demo_study(folder: PathBuf, seed: u64) -> PyResult<String> {
    canalid_study::demo::write_demo_study(&folder, seed)
        .map(|p| p.display().to_string())
        .map_err(study_err)
}

/// Study errors: the file and its data are the user's ([`InputError`]); writing the report
/// can fail on a sound study ([`AnalysisError`]).
fn study_err(e: StudyError) -> PyErr {
    match e {
        StudyError::Write { .. } | StudyError::Serialize { .. } => {
            AnalysisError::new_err(e.to_string())
        }
        other => InputError::new_err(other.to_string()),
    }
}

/// A study: one canal pool from its experiments to a checked controller, read from a TOML
/// file (the format of `canalid run`, see `canalid init`).
#[pyclass(module = "canalid", name = "Study", frozen)]
pub struct PyStudy {
    study: Study,
    file: PathBuf,
}

#[pymethods]
impl PyStudy {
    /// Reads and checks a study file: every key and type, errors naming the file, line and
    /// key (`InputError`).
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<PyStudy> {
        let study = Study::from_toml(&path).map_err(study_err)?;
        Ok(PyStudy { study, file: path })
    }

    /// Runs the study in memory (nothing is written): every experiment identified, the
    /// model set, the PI tuned and checked on every member, as `canalid run`. `out_dir` is
    /// the folder the report will be written to (it is named in the report; default
    /// `STEM-report` as `canalid run`); `progress`, if given, is called with a one-line
    /// description of each step. The GIL is released while the study runs (the progress
    /// callback takes it back for each call). Returns a `StudyReport`; a failed step is
    /// recorded in its `failures`, not raised.
    #[pyo3(signature = (*, out_dir=None, progress=None))]
    fn run(
        &self,
        py: Python<'_>,
        out_dir: Option<PathBuf>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<PyStudyReport> {
        let out_dir = out_dir.unwrap_or_else(|| {
            let stem = self
                .file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "study".into());
            PathBuf::from(format!("{stem}-report"))
        });
        let options = RunOptions {
            out_dir: out_dir.clone(),
        };
        let mut callback_error: Option<PyErr> = None;
        let result = py.detach(|| {
            let mut observer = |e: &Event| {
                if let (Some(cb), None) = (&progress, &callback_error) {
                    let line = e.to_string();
                    if let Err(err) = Python::attach(|py| cb.call1(py, (line,)).map(|_| ())) {
                        callback_error = Some(err);
                    }
                }
            };
            self.study.run(&options, &mut observer)
        });
        if let Some(e) = callback_error {
            return Err(e);
        }
        let report = result.map_err(study_err)?;
        Ok(PyStudyReport { report, out_dir })
    }

    /// The study's name.
    #[getter]
    fn name(&self) -> String {
        self.study.name.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Study({:?}, {} experiment(s), from {})",
            self.study.name,
            self.study.experiments.len(),
            self.file.display()
        )
    }
}

/// The result of a study run: every number (its `to_dict()` is `report.json`), the figures
/// and model files in memory.
#[pyclass(module = "canalid", name = "StudyReport", frozen)]
pub struct PyStudyReport {
    report: StudyReport,
    out_dir: PathBuf,
}

#[pymethods]
impl PyStudyReport {
    /// The steps that failed, each with its reason (empty when everything ran).
    #[getter]
    fn failures(&self) -> Vec<String> {
        self.report.failures.clone()
    }
    /// Warnings of the run.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.report.warnings.clone()
    }
    /// `report.json` as Python objects.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.report)
    }
    /// `report.json` as text.
    fn to_json(&self) -> PyResult<String> {
        self.report.to_json().map_err(study_err)
    }
    /// The self-contained `report.html` as text.
    fn to_html(&self) -> String {
        self.report.to_html()
    }
    /// The figure `path` (e.g. `"figures/compare-nominal.svg"`) as SVG text, `None` if the
    /// report has no such figure.
    fn figure_svg(&self, path: &str) -> Option<String> {
        self.report.figure_svg(path).map(str::to_string)
    }
    /// Writes `report.json`, `report.html`, `figures/` and `models/` into `dir` (default
    /// the `out_dir` of the run), each file atomically.
    #[pyo3(signature = (dir=None))]
    fn write(&self, dir: Option<PathBuf>) -> PyResult<()> {
        self.report
            .write(dir.unwrap_or_else(|| self.out_dir.clone()))
            .map_err(study_err)
    }
    fn __repr__(&self) -> String {
        format!(
            "StudyReport({} experiment(s), {} failure(s))",
            self.report.experiments.len(),
            self.report.failures.len()
        )
    }
}
