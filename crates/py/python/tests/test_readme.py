"""The README's Python lines run as written, and give the numbers they claim."""

import os
import re
from pathlib import Path

import numpy as np

import canalid

README = Path(__file__).resolve().parents[4] / "README.md"


def _first_python_block():
    text = README.read_text()
    m = re.search(r"```python\n(.*?)```", text, re.S)
    assert m, "README has a python block"
    return m.group(1)


def test_readme_python_block_runs(tmp_path, capsys):
    code = _first_python_block()
    assert "canalid.demo_study(" in code and "Study.from_toml(study_file)" in code
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        scope = {}
        exec(compile(code, str(README), "exec"), scope)
    finally:
        os.chdir(cwd)
    # The data read back from the demo's CSV are the demo experiment itself.
    u0, y0 = canalid.demo_experiment(seed=1)
    np.testing.assert_array_equal(scope["u"], u0)
    np.testing.assert_array_equal(scope["y"], y0)
    # The numbers the comments claim.
    assert round(scope["m"].fit, 2) == 98.17
    pi = scope["pi"]
    assert (round(pi.kp, 2), round(pi.ki, 4), round(pi.settling_time_s)) == (22.14, 0.1011, 1182)
    assert not scope["report"].failures
    assert (tmp_path / "bocal-report" / "report.json").is_file()
