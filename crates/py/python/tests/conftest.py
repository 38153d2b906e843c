"""Shared fixtures: the `canalid` command line (to compare numbers with), the demo data.

The binary is $CANALID_BIN, else target/release/canalid or target/debug/canalid of the
workspace (scripts/test-all runs `cargo test --workspace` first, which builds the debug one).
"""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import canalid

ROOT = pathlib.Path(__file__).resolve().parents[4]


def _binary():
    env = os.environ.get("CANALID_BIN")
    if env:
        return pathlib.Path(env)
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "canalid"
        if p.is_file():
            return p
    return None


@pytest.fixture(scope="session")
def cli():
    """Runs the canalid binary with arguments, returns its JSON (`--json -`) parsed."""
    exe = _binary()
    if exe is None:
        pytest.fail("no canalid binary: run `cargo build -p canalid` or set CANALID_BIN")

    def run(*args, json_out=True, exit_codes=(0,)):
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if r.returncode not in exit_codes:
            raise AssertionError(f"canalid {' '.join(map(str, args))} failed: {r.stderr}")
        return json.loads(r.stdout) if json_out else r

    return run


@pytest.fixture(scope="session")
def demo_csv(tmp_path_factory, cli):
    """`canalid demo --no-study` in a temporary folder: the path of its bocal-prbs.csv."""
    out = tmp_path_factory.mktemp("demo")
    cli("demo", "--no-study", "--out", out / "d", json_out=False)
    return out / "d" / "bocal-prbs.csv"


@pytest.fixture(scope="session")
def demo():
    """(u, y) of the demo experiment (seed 1)."""
    u, y = canalid.demo_experiment(1)
    return np.asarray(u), np.asarray(y)
