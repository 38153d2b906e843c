"""python-control interop: control.TransferFunction in, to_control() out."""

import numpy as np
import pytest

import canalid

control = pytest.importorskip("control")

W = [1e-3, 0.05, 0.3, 1.0, 7.0]


def _fr(sys, w):
    """python-control's frequency response at w (rad/s, or per sample time when discrete)."""
    return complex(control.evalfr(sys, 1j * w if sys.dt in (0, None) else np.exp(1j * w * sys.dt)))


def test_to_control_has_canalids_frequency_response():
    g = canalid.tf("0.8/((3*s+1)*(0.5*s+1))")
    c = g.to_control()
    assert isinstance(c, control.TransferFunction) and c.dt == 0
    for w in W:
        assert _fr(c, w) == pytest.approx(g(1j * w), rel=1e-12)
    # A delay is refused without pade=, and kept in magnitude by a Pade approximant (an
    # all-pass factor): |G(jw)| is the same, the phase matches at low frequency.
    d = canalid.tf("2.056/(1+5.041*s)*exp(-1.05*s)")
    with pytest.raises(canalid.InputError, match="pade"):
        d.to_control()
    c = d.to_control(pade=5)
    for w in W:
        assert abs(_fr(c, w)) == pytest.approx(abs(d(1j * w)), rel=1e-9)
    assert _fr(c, 0.05) == pytest.approx(d(0.05j), rel=1e-9)
    # Fractional powers and interconnections have no control.TransferFunction.
    with pytest.raises(canalid.InputError, match="fractional"):
        canalid.tf("2.056/(1+4*s^0.91)").to_control()
    with pytest.raises(canalid.InputError, match="interconnection"):
        canalid.tf("2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)").to_control()


def test_loop_tools_take_python_control_models():
    # The same plant and controller as canalid.Tf and as control.TransferFunction: the
    # same numbers (the conversion is the coefficients themselves).
    g_c = control.tf([0.8], [1.5, 3.5, 1.0])
    g = canalid.tf("0.8/(1.5*s^2+3.5*s+1)")
    pi_c = control.tf([1.2, 0.3], [1, 0])
    pi = canalid.tf("(1.2*s+0.3)/s")
    assert canalid.margins(g_c, pi_c) == canalid.margins(g, pi)
    a = canalid.loop_step(g_c, pi_c, t_end=40.0)
    b = canalid.loop_step(g, pi, t_end=40.0)
    np.testing.assert_array_equal(a["y"], b["y"])
    r1 = canalid.tune_pi(g_c, phase_margin=60, band=0.05, wc=(0.1, 1.0), wc_step=0.01)
    r2 = canalid.tune_pi(g, phase_margin=60, band=0.05, wc=(0.1, 1.0), wc_step=0.01)
    assert (r1.kp, r1.ki, r1.wc) == (r2.kp, r2.ki, r2.wc)
    # python-control's own margins of the same loop.
    gm, pm, _, wpc = control.margin(g_c * pi_c)
    assert canalid.margins(g_c, pi_c)["phase_margin_deg"] == pytest.approx(pm, rel=1e-6)
    # A product with a canalid.Tf.
    assert (g * pi_c)(0.3j) == pytest.approx(g(0.3j) * pi(0.3j), rel=1e-12)


def test_identified_model_to_control_and_back(demo):
    m = canalid.identify(*demo, 60.0, structure="armax", na=2, nb=2, nc=2, nk=6,
                         split=300, detrend="none")
    d = m.to_control()
    assert d.dt == 60.0
    # The discrete plant q^-nk B/A (B without its nk = 6 leading zeros), evaluated on the
    # unit circle: exactly the model's own frequency response.
    b, a = np.asarray(m.B), np.asarray(m.A)
    for w in [1e-4, 1e-3, 0.01, 0.04]:
        z = np.exp(1j * w * 60.0)
        zi = 1 / z
        num = zi ** 6 * sum(bk * zi ** k for k, bk in enumerate(b))
        den = sum(ak * zi ** k for k, ak in enumerate(a))
        assert _fr(d, w) == pytest.approx(num / den, rel=1e-10)
    # Given back to the loop tools, the discrete model enters by the same continuous
    # equivalent as the model itself.
    r1 = canalid.tune_pi(d, phase_margin=45, band=0.05, wc=(0.0001, 0.004), wc_step=0.0001)
    r2 = canalid.tune_pi(m, phase_margin=45, band=0.05, wc=(0.0001, 0.004), wc_step=0.0001)
    assert r1.kp == pytest.approx(r2.kp, rel=1e-9)
    assert r1.ki == pytest.approx(r2.ki, rel=1e-9)


def test_python_control_objects_that_do_not_fit_are_named():
    with pytest.raises(canalid.InputError, match="ss2tf"):
        canalid.margins(control.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]), "1")
    mimo = control.tf([[[1.0], [2.0]]], [[[1.0, 1.0], [1.0, 2.0]]])
    with pytest.raises(canalid.InputError, match="one input and one output"):
        canalid.margins(mimo, "1")
    with pytest.raises(canalid.InputError, match="feedthrough"):
        canalid.tune_pi(control.tf([1.0, 0.5], [1.0, -0.9], 60.0), wc=(0.001, 0.01))
    with pytest.raises(canalid.InputError, match="dt=True"):
        canalid.margins(control.tf([1.0], [1.0, -0.9], True), "1")
