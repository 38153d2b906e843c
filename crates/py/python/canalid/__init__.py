"""canalid: identification for control of irrigation canals, from Python.

The Rust library behind the ``canalid`` command line, with numpy arrays in and out. Keyword
names are the command line's flags with underscores (``--estimation-ic`` is
``estimation_ic``), with the same defaults, and ``to_dict()`` of a result is the JSON the
command line prints with ``--json``.

    >>> import canalid
    >>> u, y = canalid.demo_experiment(seed=1)        # paper 000's eq. (17) and PRBS, 420 samples
    >>> m = canalid.identify(u, y, 60.0, structure="armax", na=2, nb=2, nc=2, nk=6,
    ...                      split=300, detrend="none")
    >>> round(m.fit, 1) > 95
    True
    >>> g = canalid.tf("2.056/(1+4*s^0.91)*exp(-1.05*s)")
    >>> t, yg = g.step(40.0)
    >>> pi = canalid.tune_pi(canalid.tf("2.056/(1+5.041*s)*exp(-1.05*s)"),
    ...                      phase_margin=60, band=0.05, wc=(0.2, 1.2), wc_step=0.01)
    >>> round(pi.wc, 2)
    0.56

Errors: bad input raises :class:`InputError` (a ``ValueError``), a failed analysis
:class:`AnalysisError` (a ``RuntimeError``). Searches, PI sweeps, studies and canal runs
release the GIL, so they run in parallel from threads.
"""

from . import canal
from ._canalid import (
    AnalysisError,
    Dataset,
    InputError,
    MisoModel,
    MisoSearchResult,
    Model,
    PidTuning,
    PiTuning,
    SearchResult,
    StateSpaceModel,
    Study,
    StudyReport,
    Tf,
    __version__,
    demo_experiment,
    demo_study,
    identify,
    loop_step,
    margins,
    prbs,
    read_csv,
    read_model,
    robust,
    search,
    tf,
    tune_pi,
    tune_pid,
)

__all__ = [
    "AnalysisError",
    "Dataset",
    "InputError",
    "MisoModel",
    "MisoSearchResult",
    "Model",
    "PidTuning",
    "PiTuning",
    "SearchResult",
    "StateSpaceModel",
    "Study",
    "StudyReport",
    "Tf",
    "__version__",
    "canal",
    "demo_experiment",
    "demo_study",
    "identify",
    "loop_step",
    "margins",
    "prbs",
    "read_csv",
    "read_model",
    "robust",
    "search",
    "tf",
    "tune_pi",
    "tune_pid",
]
