#!/usr/bin/env python3
"""canalid.identify from Python against pysib in the same process, for BENCHMARKS.md.

ARMAX(2,2,2,6) on the 420-sample demo experiment (paper 000's eq. 17 under its PRBS, seed
1): `canalid.identify(u, y, 60, structure="armax", na=2, nb=2, nc=2, nk=6, split="all",
detrend="none")` (the estimate with its initial state, then the whole report), the same with
`estimation_ic="zero"` (pysib's cost), and `pysib.armax(u, y, 2, 2, 2, 6)`. The Rust call is
`cargo bench -p canalid-ident --bench ident identify_armax_2226_420_samples` (divan).

Usage (with the extension built, e.g. by scripts/test-all or `maturin develop --release`):
    target/py-venv/bin/python bench/peers/py_identify.py [--repeat 200] [--pysib-repeat 5]
Prints one JSON object of medians and minima in milliseconds.
"""

import argparse
import contextlib
import ctypes
import json
import os
import statistics
import sys
import tempfile
import time

import numpy as np

import canalid


@contextlib.contextmanager
def quiet_fd1():
    """pysib printf()s progress bars to fd 1: send them to a file while it runs."""
    libc = ctypes.CDLL(None)
    sys.stdout.flush()
    libc.fflush(None)
    saved = os.dup(1)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 1)
        try:
            yield
        finally:
            libc.fflush(None)
            os.dup2(saved, 1)
            os.close(saved)


def timed(f, repeat):
    f()  # warm-up
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t0) * 1e3)
    return {"median_ms": statistics.median(ts), "min_ms": min(ts), "n": repeat}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--pysib-repeat", type=int, default=5)
    a = ap.parse_args()
    u, y = canalid.demo_experiment(1)
    args = dict(structure="armax", na=2, nb=2, nc=2, nk=6, split="all", detrend="none")
    out = {
        "canalid_version": canalid.__version__,
        "case": "ARMAX(2,2,2,6), 420 samples, split all",
        "canalid_identify": timed(lambda: canalid.identify(u, y, 60.0, **args), a.repeat),
        "canalid_identify_zero_ic": timed(
            lambda: canalid.identify(u, y, 60.0, estimation_ic="zero", **args), a.repeat),
    }
    try:
        import pysib
    except ImportError:
        out["pysib"] = None
    else:
        uu, yy = np.asarray(u).copy(), np.asarray(y).copy()

        def peer():
            with quiet_fd1():
                pysib.armax(uu, yy, 2, 2, 2, 6)

        out["pysib"] = timed(peer, a.pysib_repeat)
        out["pysib_over_canalid_zero_ic"] = (out["pysib"]["median_ms"]
                                             / out["canalid_identify_zero_ic"]["median_ms"])
        out["pysib_over_canalid"] = (out["pysib"]["median_ms"]
                                     / out["canalid_identify"]["median_ms"])
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
