"""The virtual canal (Saint-Venant, Preissmann scheme): experiments on built-in or TOML
scenarios, recorded in the format `canalid.identify` and `canalid identify` read.

    >>> import canalid
    >>> u = canalid.prbs(amplitude=0.10, base_interval=600, max_hold=3000, duration=7200, ts=60)
    >>> run = canalid.canal.simulate("bocal", u, ts=60)          # doctest: +SKIP
    >>> run["data"]["level_m"]                                    # doctest: +SKIP
"""

from ._canalid import CANAL_SCENARIOS as SCENARIOS
from ._canalid import canal_simulate as simulate

__all__ = ["SCENARIOS", "simulate"]
