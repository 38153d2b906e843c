"""ARMAX by the prediction-error method: canalid against pysib (PEM, in this process) and
against the cost written out with numpy.

pysib 0.2.5 (`pysib.armax(u, y, na, nb, nc, nz)`, PyPI) minimises the mean squared
prediction error from zero initial conditions over all N samples (bench/peers/README.md),
which is canalid's loss with `estimation_ic="zero"` on the whole record (`split="all"`).
"""

import contextlib
import ctypes
import os
import sys
import tempfile

import numpy as np
import pytest

import canalid

pysib = pytest.importorskip("pysib")


@contextlib.contextmanager
def quiet_fd1():
    """pysib's C core printf()s progress bars to file descriptor 1: send them to a file
    (and flush the C buffer before restoring fd 1, or its tail lands after the test)."""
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


def zero_ic_cost(theta, u, y, nk=6):
    """V = mean(eps^2), eps = (A y - B q^-nk u)/C from rest, the filters written out."""
    a1, a2, b1, b2, c1, c2 = theta
    n = len(y)
    eps = np.zeros(n)
    for t in range(n):
        v = y[t]
        v += a1 * y[t - 1] if t >= 1 else 0.0
        v += a2 * y[t - 2] if t >= 2 else 0.0
        v -= b1 * u[t - nk] if t >= nk else 0.0
        v -= b2 * u[t - nk - 1] if t >= nk + 1 else 0.0
        v -= c1 * eps[t - 1] if t >= 1 else 0.0
        v -= c2 * eps[t - 2] if t >= 2 else 0.0
        eps[t] = v
    return float(np.mean(eps ** 2))


def test_armax_agrees_with_pysib_and_numpy(demo):
    u, y = demo
    m = canalid.identify(u, y, 60.0, structure="armax", na=2, nb=2, nc=2, nk=6, split="all",
                         detrend="none", estimation_ic="zero")
    with quiet_fd1():
        theta_peer, _ = pysib.armax(u.copy(), y.copy(), 2, 2, 2, 6)
    theta_peer = np.asarray(theta_peer, dtype=float).ravel()
    v_ours = zero_ic_cost(m.theta, u, y)
    v_peer = zero_ic_cost(theta_peer, u, y)
    # canalid's reported loss is this cost (written out independently above).
    assert m.loss == pytest.approx(v_ours, rel=1e-10)
    # The same minimum: pysib stops after a fixed 1000 damped Gauss-Newton steps, so it
    # may sit a hair above canalid's converged one, never clearly below.
    assert (v_ours - v_peer) / v_peer < 1e-9
    assert abs(v_ours - v_peer) / v_peer < 1e-4
    # The parameters agree to 1 % of their standard deviation.
    assert np.all(np.abs(m.theta - theta_peer) < 0.01 * m.std), (m.theta, theta_peer, m.std)
