//! Progress of a run: [`Study::run`](crate::Study::run) tells an [`Observe`]r what it does,
//! so that a front end can show it (a line per step on a terminal, a progress bar in a
//! notebook) while the run itself stays free of output.

use std::path::PathBuf;

/// What the run is doing. Its `Display` is a one-line description, e.g.
/// `[1/3] nominal: identification search on data/nominal.csv`.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum Event {
    /// The study and every data file were read and checked; the long work starts.
    Checked {
        /// The study file.
        study: PathBuf,
        /// Its experiments.
        experiments: usize,
    },
    /// The identification of an experiment starts.
    ExperimentStarted {
        /// 1-based position in the study.
        index: usize,
        /// Number of experiments.
        total: usize,
        /// Its name.
        name: String,
        /// Its data file.
        data: PathBuf,
    },
    /// An experiment is done (search, chosen model, uncertainty, figures).
    ExperimentFinished {
        /// 1-based position in the study.
        index: usize,
        /// Number of experiments.
        total: usize,
        /// Its name.
        name: String,
        /// The chosen model (`ARMAX na=2 nb=2 nc=2 nk=6`), `None` when the search failed.
        model: Option<String>,
    },
    /// A step across the experiments starts (the model set, a controller step).
    Step {
        /// What it does.
        name: String,
    },
}

impl std::fmt::Display for Event {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Event::Checked { study, experiments } => write!(
                f,
                "study {}: {experiments} experiment(s) read and checked",
                study.display()
            ),
            Event::ExperimentStarted {
                index,
                total,
                name,
                data,
            } => write!(
                f,
                "[{index}/{total}] {name}: identification search on {}",
                data.display()
            ),
            Event::ExperimentFinished {
                index,
                total,
                name,
                model,
            } => match model {
                Some(m) => write!(f, "[{index}/{total}] {name}: chose {m}"),
                None => write!(f, "[{index}/{total}] {name}: no model"),
            },
            Event::Step { name } => f.write_str(name),
        }
    }
}

/// Receives the [`Event`]s of a run.
pub trait Observe {
    /// Called at each event, on the thread of the run.
    fn event(&mut self, e: &Event);
}

/// An observer that ignores every event.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Observe for Quiet {
    fn event(&mut self, _: &Event) {}
}

/// Every closure `FnMut(&Event)` is an observer.
impl<F: FnMut(&Event)> Observe for F {
    fn event(&mut self, e: &Event) {
        self(e)
    }
}
