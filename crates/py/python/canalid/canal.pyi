from ._canalid import CANAL_SCENARIOS as SCENARIOS
from ._canalid import canal_simulate as simulate

__all__ = ["SCENARIOS", "simulate"]
