"""The type stubs against the extension itself: every name, signature and default."""

import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1]


def test_stubs_match_the_runtime():
    # mypy's stubtest imports canalid and compares each function's parameters, their
    # defaults and kinds, each class and method with the .pyi files; the allowlist names
    # the stubs' own type aliases. mypy is one of the pinned test tools (scripts/test-all).
    r = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "canalid", "--concise",
         "--allowlist", str(PKG / "stubtest-allowlist.txt")],
        cwd=PKG, capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr


def test_an_annotated_script_type_checks(tmp_path):
    # A user's script as mypy --strict sees it: the stubs must be valid types.
    script = tmp_path / "use.py"
    script.write_text(
        "import numpy as np\n"
        "import canalid\n"
        "u, y = canalid.demo_experiment(seed=1)\n"
        "m: canalid.Model = canalid.identify(u, y, 60.0, structure='armax', na=2, nb=2,\n"
        "                                    nc=2, nk=6, split=300, detrend='none')\n"
        "fit: float | None = m.fit\n"
        "g: canalid.Tf = m.tf()\n"
        "t, s = g.step(3600.0)\n"
        "peak: float = float(np.max(s))\n"
        "r = canalid.tune_pi(g, phase_margin=45, wc=(0.0001, 0.004))\n"
        "kp: float = r.kp\n"
    )
    r = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-incremental", str(script)],
        cwd=PKG, capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
