"""Continuous and fractional models: the command line's numbers, python-control, and the
Mittag-Leffler closed form of a fractional step."""

import math

import numpy as np
import pytest

import canalid

control = pytest.importorskip("control")

FRACTIONAL = "2.056/(1+4*s^0.91)*exp(-1.05*s)"


def test_fractional_step_equals_cli(cli):
    t, y = canalid.tf(FRACTIONAL).step(40.0)
    ref = cli("simulate", "--model", FRACTIONAL, "--step", "--t-end", 40, "--json", "-")
    np.testing.assert_array_equal(t, ref["t"])
    np.testing.assert_array_equal(y, ref["y"])


def mittag_leffler(alpha, z, terms=400):
    """E_alpha(z) = sum_k z^k / Gamma(alpha k + 1), the series summed in floating point
    (|z| <= 8 here: the largest term is about e^9, so the cancellation error is ~1e-12)."""
    s = 0.0
    for k in range(terms):
        term = math.exp(k * math.log(abs(z)) - math.lgamma(alpha * k + 1)) if z != 0 else (1.0 if k == 0 else 0.0)
        s += term * (1 if (z >= 0 or k % 2 == 0) else -1)
    return s


def test_fractional_step_is_the_mittag_leffler_function():
    # Step of K e^{-tau s}/(1 + T s^a): K (1 - E_a(-(t - tau)^a / T)) for t > tau (Podlubny,
    # Fractional Differential Equations, 1999, eq. 1.80 with the Laplace pair of eq. 1.80's
    # two-parameter function at beta = 1), 0 before the delay.
    K, T, a, tau = 2.056, 4.0, 0.91, 1.05
    t, y = canalid.tf(FRACTIONAL).step(40.0, dt=0.05)
    ref = np.array([0.0 if tk <= tau else K * (1 - mittag_leffler(a, -((tk - tau) ** a) / T))
                    for tk in t])
    # The contour inversion is accurate to about 1e-9 of the gain here; 1e-7 leaves margin.
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-7)


def test_rational_step_agrees_with_python_control():
    # Delay 0.32 s = 8 steps of 0.04 s: the exact delayed step is python-control's
    # undelayed step shifted by 8 samples (python-control has no exact delay).
    g = canalid.tf("0.8/((3*s+1)*(0.5*s+1))*exp(-0.32*s)")
    t, y = g.step(40.0, dt=0.04)
    sys = control.tf([0.8], np.polymul([3, 1], [0.5, 1]))
    r = control.step_response(sys, T=t)
    shifted = np.concatenate([np.zeros(8), np.asarray(r.outputs)[:-8]])
    np.testing.assert_allclose(y, shifted, rtol=0, atol=1e-9)


def test_frequency_response_equals_cli_and_python_control(cli):
    expr = "0.8/((3*s+1)*(0.5*s+1))*exp(-0.337*s)"
    ref = cli("freq", "--model", expr, "--w-min", 1e-3, "--w-max", 1e2, "--json", "-")
    f = canalid.tf(expr).freq(ref["w"])
    for k in ("w", "magnitude", "magnitude_db", "phase_deg"):
        np.testing.assert_array_equal(f[k], ref[k])
    # python-control on the rational part; the delay adds -w tau exactly.
    w = np.asarray(ref["w"])
    mag, phase, _ = control.frequency_response(
        control.tf([0.8], np.polymul([3, 1], [0.5, 1])), w)
    np.testing.assert_allclose(f["magnitude"], mag, rtol=1e-12)
    np.testing.assert_allclose(f["phase_deg"], np.degrees(np.unwrap(phase) - 0.337 * w),
                               rtol=0, atol=1e-9)


def test_call_evaluates_the_transfer_function():
    g = canalid.tf(FRACTIONAL)
    s = 0.3 + 0.7j
    expected = 2.056 / (1 + 4 * s ** 0.91) * np.exp(-1.05 * s)
    assert abs(g(s) - expected) < 1e-12
    assert g.static_gain == pytest.approx(2.056)
    assert g.delay_s == pytest.approx(1.05)
    assert canalid.tf(g.expression).step(10.0)[1][-1] == g.step(10.0)[1][-1]


def test_interconnection_step():
    # Two delayed parallel paths: 2/(1+3s) e^{-s} - 0.5/(1+s) e^{-4s}, closed form.
    g = canalid.tf("2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)")
    t, y = g.step(20.0)
    ref = np.where(t > 1, 2 * (1 - np.exp(-(t - 1) / 3)), 0) \
        - np.where(t > 4, 0.5 * (1 - np.exp(-(t - 4))), 0)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-6)


def test_bad_models_and_arrays():
    with pytest.raises(canalid.InputError, match="tf"):
        canalid.tf("2/(1+4*s")
    g = canalid.tf("1/(1+s)")
    with pytest.raises(canalid.InputError, match=r"u\[2\]"):
        g.response([0.0, 1.0, np.nan], 0.1)
    with pytest.raises(canalid.InputError, match="t_end"):
        g.step(-1.0)
    with pytest.raises(canalid.InputError, match=r"w\[0\]"):
        g.freq([np.nan, 1.0])
