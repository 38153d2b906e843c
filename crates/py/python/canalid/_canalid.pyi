"""Type stubs of the extension module canalid._canalid (the Rust side of the package)."""

from os import PathLike
from typing import Any, Callable, Literal, Mapping, Sequence, Union, final, overload

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]
Path = Union[str, PathLike[str]]
Order = Union[int, tuple[int, int], str]
Split = Union[float, int, str]
# A python-control TransferFunction is accepted too (typed as Any: python-control ships
# no stubs).
Plant = Union["Tf", "Model", str, Any]
CANAL_SCENARIOS: list[str]

class InputError(ValueError):
    """Bad input: NaN in an array, arrays of different lengths, an unknown keyword value, a
    file that cannot be read. The message names the argument and the fix."""

class AnalysisError(RuntimeError):
    """An analysis that failed on valid input (a diverged estimate, an unstable loop)."""

@final
class Dataset:
    """An experiment record read from CSV: named channels at a uniform sample time."""
    @property
    def names(self) -> list[str]: ...
    @property
    def sample_time_s(self) -> float: ...
    @property
    def start_time_s(self) -> float: ...
    @property
    def time_s(self) -> FloatArray: ...
    def __getitem__(self, name: str, /) -> FloatArray: ...
    def __len__(self) -> int: ...
    def __contains__(self, name: str, /) -> bool: ...
    def to_dict(self) -> dict[str, FloatArray]: ...

def read_csv(
    path: Path,
    *,
    time: str | None = None,
    ts: float | None = None,
    time_format: str | None = None,
    resample: bool = False,
    require: Sequence[str] | None = None,
) -> Dataset:
    """Reads an experiment CSV with the checks of `canalid identify --data`."""

@final
class Model:
    """An identified model A y = B/F u(t - nk) + C/D e (Ljung's convention)."""
    @staticmethod
    def from_json(text: str) -> Model:
        """The model of a to_json() text (exactly the same model back)."""
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> Model:
        """The model of a to_dict()."""
    def __copy__(self) -> Model: ...
    def __deepcopy__(self, memo: Any, /) -> Model: ...
    @property
    def A(self) -> FloatArray: ...
    @property
    def B(self) -> FloatArray: ...
    @property
    def C(self) -> FloatArray: ...
    @property
    def D(self) -> FloatArray: ...
    @property
    def F(self) -> FloatArray: ...
    @property
    def structure(self) -> Literal["arx", "oe", "armax", "bj"]: ...
    @property
    def sample_time_s(self) -> float: ...
    @property
    def orders(self) -> dict[str, int]: ...
    @property
    def parameter_names(self) -> list[str]: ...
    @property
    def theta(self) -> FloatArray: ...
    @property
    def std(self) -> FloatArray: ...
    @property
    def parameters(self) -> list[dict[str, Any]]: ...
    @property
    def covariance(self) -> FloatArray | None: ...
    @property
    def fit(self) -> float | None:
        """Validation FIT % by simulation."""
    @property
    def fit_percent(self) -> dict[str, Any]: ...
    @property
    def residual_tests(self) -> dict[str, Any]: ...
    @property
    def information_criteria(self) -> dict[str, Any]: ...
    @property
    def noise_variance(self) -> float: ...
    @property
    def loss(self) -> float: ...
    @property
    def static_gain(self) -> float: ...
    @property
    def admissible(self) -> bool: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def feedback(self) -> dict[str, Any] | None:
        """The feedback test on the estimation part (`feedback` of the JSON): statistic,
        lags, confidence, threshold, p_value, ar_order, n, max_abs_correlation, max_lag,
        feedback_detected; None when the part is too short to test."""
    def continuous(self) -> dict[str, Any]:
        """The continuous-time reading (identify --continuous's `continuous` object)."""
    def tf(self) -> Tf:
        """The exact zero-order-hold continuous equivalent, zeros and delay kept."""
    def to_control(self) -> Any:
        """The plant q^-nk B/(A F) as a discrete control.TransferFunction, dt = Ts."""
    def simulate(self, u: ArrayLike) -> FloatArray: ...
    def predict(self, y: ArrayLike, u: ArrayLike, k: int = 1) -> FloatArray: ...
    def to_dict(self) -> dict[str, Any]:
        """The JSON of `canalid identify --json`."""
    def to_json(self) -> str: ...

@final
class MisoModel:
    """A model with several inputs, A y = sum_i B_i/F_i u_i(t - nk_i) + C/D e (Ljung's MISO
    form): `identify(u, y, ...)` with u of shape (N, m), m >= 2."""
    @staticmethod
    def from_json(text: str) -> MisoModel: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> MisoModel: ...
    def __copy__(self) -> MisoModel: ...
    def __deepcopy__(self, memo: Any, /) -> MisoModel: ...
    @property
    def structure(self) -> Literal["arx", "oe", "armax", "bj"]: ...
    @property
    def inputs(self) -> list[str]:
        """Input names, in the order of u's columns."""
    @property
    def sample_time_s(self) -> float: ...
    @property
    def orders(self) -> dict[str, Any]:
        """na, nc, nd ints; nb, nf, nk lists, one per input."""
    @property
    def A(self) -> FloatArray: ...
    @property
    def B(self) -> list[FloatArray]:
        """B_i of each input, without the delay's leading zeros."""
    @property
    def C(self) -> FloatArray: ...
    @property
    def D(self) -> FloatArray: ...
    @property
    def F(self) -> list[FloatArray]: ...
    @property
    def parameter_names(self) -> list[str]:
        """a1, .., b1_u1, b2_u1, .., b1_u2, .., c1, .. (inputs numbered by column)."""
    @property
    def theta(self) -> FloatArray: ...
    @property
    def std(self) -> FloatArray: ...
    @property
    def parameters(self) -> list[dict[str, Any]]: ...
    @property
    def covariance(self) -> FloatArray: ...
    @property
    def fit(self) -> float | None:
        """Validation FIT % by simulation."""
    @property
    def fit_percent(self) -> dict[str, Any]: ...
    @property
    def residual_tests(self) -> dict[str, Any]:
        """Whiteness, and independence from each input (a list)."""
    @property
    def information_criteria(self) -> dict[str, Any]: ...
    @property
    def noise_variance(self) -> float: ...
    @property
    def loss(self) -> float: ...
    @property
    def static_gain(self) -> list[float]: ...
    @property
    def admissible(self) -> bool: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def continuous(self) -> list[dict[str, Any] | None] | None:
        """Each channel's continuous reading (with continuous=True), else None."""
    def simulate(self, u: ArrayLike) -> FloatArray:
        """The noise-free output for u of shape (N, m), from rest."""
    def to_dict(self) -> dict[str, Any]:
        """The JSON of `canalid identify --input a,b --json`."""
    def to_json(self) -> str: ...

@final
class SearchResult:
    """The ranked candidates of a search and the chosen model."""
    @staticmethod
    def from_json(text: str) -> SearchResult: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> SearchResult: ...
    def __copy__(self) -> SearchResult: ...
    def __deepcopy__(self, memo: Any, /) -> SearchResult: ...
    @property
    def best(self) -> Model: ...
    @property
    def best_rank(self) -> int: ...
    @property
    def ranked_by(self) -> str: ...
    @property
    def candidates(self) -> list[dict[str, Any]]: ...
    @property
    def warnings(self) -> list[str]: ...
    def __len__(self) -> int: ...
    def to_dict(self) -> dict[str, Any]:
        """The JSON of `canalid identify --search --json`."""

@final
class MisoSearchResult:
    """The ranked candidates of a search with several inputs and the chosen model."""
    @staticmethod
    def from_json(text: str) -> MisoSearchResult: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> MisoSearchResult: ...
    def __copy__(self) -> MisoSearchResult: ...
    def __deepcopy__(self, memo: Any, /) -> MisoSearchResult: ...
    @property
    def best(self) -> MisoModel: ...
    @property
    def ranked_by(self) -> str: ...
    @property
    def candidates(self) -> list[dict[str, Any]]: ...
    def __len__(self) -> int: ...
    def to_dict(self) -> dict[str, Any]:
        """The JSON of `canalid identify --input a,b --search --json`."""

@final
class StateSpaceModel:
    """x+ = A x + B u + K e, y = C x + D u + e by N4SID (`identify(..., structure="ss")`)."""
    @staticmethod
    def from_json(text: str) -> StateSpaceModel: ...
    @staticmethod
    def from_dict(d: Mapping[str, Any]) -> StateSpaceModel: ...
    def __copy__(self) -> StateSpaceModel: ...
    def __deepcopy__(self, memo: Any, /) -> StateSpaceModel: ...
    @property
    def A(self) -> FloatArray: ...
    @property
    def B(self) -> FloatArray: ...
    @property
    def C(self) -> FloatArray: ...
    @property
    def D(self) -> FloatArray: ...
    @property
    def K(self) -> FloatArray: ...
    @property
    def x0(self) -> FloatArray: ...
    @property
    def nx(self) -> int: ...
    @property
    def fit(self) -> list[float]: ...
    def frequency_response(self, w: ArrayLike) -> npt.NDArray[np.complex128]:
        """G at each w (rad/s), shape (len(w), outputs, inputs)."""
    def to_dict(self) -> dict[str, Any]:
        """The JSON of `canalid identify --structure ss --json`."""

@overload
def identify(
    u: ArrayLike,
    y: ArrayLike,
    ts: float,
    *,
    structure: Literal["ss"],
    nx: Order | None = None,
    nk: int | Sequence[int] | None = None,
    split: Split | None = None,
    detrend: Literal["offset", "mean", "none"] = "offset",
    block_rows: int | None = None,
    weighting: Literal["n4sid", "moesp", "cva"] | None = None,
    refine: Literal["pem", "none"] | None = None,
) -> StateSpaceModel:
    """A state-space model from u (N,) or (N, m) and y (N,) or (N, l) by subspace
    identification: N4SID (default), PO-MOESP or CVA weighting; refine="pem" refines it by
    the prediction-error method (the "refinement" key of to_dict())."""

@overload
def identify(
    u: ArrayLike,
    y: ArrayLike,
    ts: float,
    *,
    structure: Literal["arx", "oe", "armax", "bj"] = "armax",
    na: int | None = None,
    nb: int | None = None,
    nc: int | None = None,
    nd: int | None = None,
    nf: int | None = None,
    nk: int | None = None,
    split: Split | None = None,
    detrend: Literal["offset", "initial", "mean", "linear", "none"] = "offset",
    initial_samples: int | None = None,
    u0: float | None = None,
    y0: float | None = None,
    ic: Literal["carry", "estimate", "zero"] = "carry",
    estimation_ic: Literal["estimate", "zero"] = "estimate",
    horizon: int = 1,
    allow_unstable: bool = False,
    max_iterations: int = 100,
    continuous: bool = False,
    validation: tuple[ArrayLike, ArrayLike] | None = None,
    reference: ArrayLike | None = None,
    reference_taps: int | None = None,
) -> Model:
    """Identifies one model (`canalid identify`); keywords are its flags. With u of shape
    (N, m), m >= 2, a MisoModel (see the overload with per-input lists)."""

@overload
def identify(
    u: ArrayLike,
    y: ArrayLike,
    ts: float,
    *,
    structure: Literal["arx", "oe", "armax", "bj"] = "armax",
    na: int | None = None,
    nb: int | Sequence[int] | None = None,
    nc: int | None = None,
    nd: int | None = None,
    nf: int | Sequence[int] | None = None,
    nk: Sequence[int],
    split: Split | None = None,
    detrend: Literal["offset", "mean", "none"] = "offset",
    y0: float | None = None,
    max_iterations: int = 100,
    continuous: bool = False,
    inputs: Sequence[str] | None = None,
    reference: ArrayLike | None = None,
    reference_taps: int | None = None,
    reference_inputs: Sequence[str] | None = None,
) -> MisoModel:
    """Several inputs (`canalid identify --input a,b`): u of shape (N, m), nb, nf, nk an
    int for all inputs or a list of one per input. reference= runs the two-stage method on
    the inputs named in reference_inputs (default the first), projected on the reference
    and the other inputs (`--reference COL --reference-inputs a`)."""

def search(
    u: ArrayLike,
    y: ArrayLike,
    ts: float,
    *,
    structure: str | Sequence[str] | None = None,
    na: Order | None = None,
    nb: Order | None = None,
    nc: Order | None = None,
    nd: Order | None = None,
    nf: Order | None = None,
    nk: Order | None = None,
    split: Split | None = None,
    detrend: Literal["offset", "initial", "mean", "linear", "none"] = "offset",
    initial_samples: int | None = None,
    u0: float | None = None,
    y0: float | None = None,
    ic: Literal["carry", "estimate", "zero"] = "carry",
    estimation_ic: Literal["estimate", "zero"] = "estimate",
    horizon: int = 1,
    allow_unstable: bool = False,
    max_iterations: int = 100,
    continuous: bool = False,
    rank_by: Literal["fit", "aic", "aicc", "mdl"] = "fit",
    validation: tuple[ArrayLike, ArrayLike] | None = None,
    inputs: Sequence[str] | None = None,
    reference: ArrayLike | None = None,
    reference_taps: int | None = None,
    reference_inputs: Sequence[str] | None = None,
    allow_free_response: bool = False,
    progress: Callable[[int, int], object] | None = None,
) -> SearchResult | MisoSearchResult:
    """Searches structures, orders and delays (`canalid identify --search`). With u of
    shape (N, m), m >= 2, a MisoSearchResult: nb, nf, nk one order or range for all
    inputs or a list of one per input (`nk=[(3, 8), (1, 4)]`), na, nc, nd shared."""

def read_model(path: Path) -> Model:
    """A model from the JSON of `canalid identify --json`."""

def prbs(
    *,
    amplitude: float,
    base_interval: float,
    max_hold: float,
    duration: float,
    ts: float,
    seed: int = 1,
) -> FloatArray:
    """Paper 000's PRBS (`canalid design prbs`)."""

def demo_study(folder: Path, *, seed: int = 1) -> str:
    """Writes the data and study.toml of `canalid demo` into folder; returns the study file."""

def demo_experiment(seed: int = 1) -> tuple[FloatArray, FloatArray]:
    """(u, y) of `canalid demo`: eq. (17) of paper 000 under its PRBS, 420 samples at 60 s."""

@final
class Tf:
    """A continuous model N(s)/D(s) e^{-tau s} (fractional powers allowed), or an
    interconnection of such blocks with exact delays."""
    def __copy__(self) -> Tf: ...
    def __deepcopy__(self, memo: Any, /) -> Tf: ...
    def step(self, t_end: float, dt: float | None = None) -> tuple[FloatArray, FloatArray]: ...
    def impulse(self, t_end: float, dt: float | None = None) -> tuple[FloatArray, FloatArray]: ...
    def response(self, u: ArrayLike, dt: float) -> tuple[FloatArray, FloatArray]: ...
    def freq(self, w: ArrayLike) -> dict[str, FloatArray]:
        """{"w", "magnitude", "magnitude_db", "phase_deg"}."""
    def __call__(self, s: complex) -> complex: ...
    def __mul__(self, other: Tf | float | Any, /) -> Tf: ...
    def __rmul__(self, other: Tf | float | Any, /) -> Tf: ...
    @property
    def static_gain(self) -> float: ...
    @property
    def delay_s(self) -> float: ...
    @property
    def expression(self) -> str: ...
    def to_control(self, pade: int | None = None) -> Any:
        """A continuous control.TransferFunction (python-control); a delay needs pade=N."""
    def to_dict(self) -> dict[str, Any]: ...

def tf(expr: str) -> Tf:
    """A model from text, e.g. "2.056/(1+4*s^0.91)*exp(-1.05*s)"."""

@final
class PiTuning:
    """The PI of `tune_pi`."""
    @property
    def kp(self) -> float: ...
    @property
    def ki(self) -> float: ...
    @property
    def wc(self) -> float: ...
    @property
    def settling_time_s(self) -> float | None: ...
    @property
    def peak(self) -> float: ...
    @property
    def overshoot_percent(self) -> float: ...
    @property
    def error_estimate(self) -> float: ...
    @property
    def phase_margin_deg(self) -> float: ...
    @property
    def band(self) -> float: ...
    @property
    def controller(self) -> Tf: ...
    @property
    def margins(self) -> dict[str, Any] | None: ...
    @property
    def metrics(self) -> dict[str, Any]: ...
    @property
    def sweep(self) -> list[dict[str, Any]]: ...
    @property
    def refinement(self) -> dict[str, Any] | None: ...
    def to_dict(self) -> dict[str, Any]: ...

def tune_pi(
    plant: Plant,
    *,
    phase_margin: float = 60.0,
    band: float = 0.05,
    wc: tuple[float, float] | str | None = None,
    wc_step: float | None = None,
    refine: bool = False,
    refine_tol: float | None = None,
) -> PiTuning:
    """PI by phase margin at the crossover, swept for the least settling time (`canalid tune pi`)."""

@final
class PidTuning:
    """The PID of `tune_pid`: Kp + Ki/s + Kd s/(Tf s + 1)."""
    @property
    def kp(self) -> float: ...
    @property
    def ki(self) -> float: ...
    @property
    def kd(self) -> float: ...
    @property
    def tf_s(self) -> float: ...
    @property
    def wc(self) -> float: ...
    @property
    def settling_time_s(self) -> float | None: ...
    @property
    def controller(self) -> Tf: ...
    @property
    def margins(self) -> dict[str, Any] | None: ...
    @property
    def sweep(self) -> list[dict[str, Any]]: ...
    def to_dict(self) -> dict[str, Any]: ...

def tune_pid(
    plant: Plant,
    *,
    phase_margin: float = 60.0,
    band: float = 0.05,
    wc: tuple[float, float] | str | None = None,
    wc_step: float | None = None,
    ti_td: float = 4.0,
    filter_n: float = 10.0,
) -> PidTuning:
    """PID with a filtered derivative by phase margin at the crossover (`canalid tune pid`)."""

def robust(
    controller: Tf | str,
    plants: Sequence[Plant] | Mapping[str, Plant],
    *,
    t_end: float,
    band: float = 0.05,
) -> dict[str, Any]:
    """A controller on every member of a set: {"members": [...], "worst": {...}} (`canalid robust`)."""

def margins(plant: Plant, controller: Tf | str) -> dict[str, Any]:
    """Margins of the loop controller * plant."""

def loop_step(
    plant: Plant,
    controller: Tf | str,
    *,
    t_end: float,
    band: float = 0.05,
    dt: float | None = None,
) -> dict[str, Any]:
    """The closed-loop unit step with exact delays and its metrics (`canalid step`)."""

@final
class StudyReport:
    """A study's result; `to_dict()` is report.json."""
    @property
    def failures(self) -> list[str]: ...
    @property
    def warnings(self) -> list[str]: ...
    def to_dict(self) -> dict[str, Any]: ...
    def to_json(self) -> str: ...
    def to_html(self) -> str: ...
    def figure_svg(self, path: str) -> str | None: ...
    def write(self, dir: Path | None = None) -> None: ...

@final
class Study:
    """A study file (`canalid run`)."""
    @staticmethod
    def from_toml(path: Path) -> Study: ...
    def run(
        self,
        *,
        out_dir: Path | None = None,
        progress: Callable[[str], object] | None = None,
    ) -> StudyReport: ...
    @property
    def name(self) -> str: ...

def canal_simulate(
    scenario: str,
    input: ArrayLike,
    *,
    ts: float = 60.0,
    flow: float | None = None,
    offtake_change: Sequence[tuple[float, int, float]] | None = None,
    noise_std: float = 0.0,
    quantisation: float = 0.0,
    substeps: int = 1,
    sensor_position: float | None = None,
    seed: int = 1,
) -> dict[str, Any]:
    """An experiment on the virtual canal (`canalid canal simulate`)."""
