"""identify(u, y, structure="ss"): N4SID from (N, m) inputs and (N, l) outputs, checked
against the transfer function of the system that made the data, computed here with numpy."""

import numpy as np
import pytest

import canalid


def truth():
    """Two coupled modes (poles 0.95 e^(+-0.15j), 0.85 e^(+-0.6j)), two inputs, two outputs."""
    def rot(r, th):
        return r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])

    a = np.zeros((4, 4))
    a[:2, :2] = rot(0.95, 0.15)
    a[2:, 2:] = rot(0.85, 0.6)
    b = np.array([[0.10, 0.05], [0.02, -0.04], [0.30, 0.20], [-0.10, 0.25]])
    c = np.array([[1.0, 0.3, 0.5, -0.2], [0.4, -0.6, 1.0, 0.3]])
    return a, b, c


def simulate(a, b, c, u):
    x = np.zeros(4)
    y = np.zeros((len(u), 2))
    for t in range(len(u)):
        y[t] = c @ x
        x = a @ x + b @ u[t]
    return y


def response(a, b, c, w, ts):
    z = np.exp(1j * w * ts)
    return c @ np.linalg.solve(z * np.eye(4) - a, b)


def test_noise_free_frequency_response_and_shapes():
    rng = np.random.default_rng(3)
    u = np.where(rng.random((1500, 2)) < 0.5, -1.0, 1.0)
    a, b, c = truth()
    y = simulate(a, b, c, u)
    m = canalid.identify(u, y, 60.0, structure="ss", nx=4, split=1000, detrend="none")
    assert m.nx == 4
    assert m.A.shape == (4, 4) and m.B.shape == (4, 2) and m.C.shape == (2, 4)
    assert m.D.shape == (2, 2) and m.K.shape == (4, 2) and m.x0.shape == (4,)
    w = np.logspace(-4, np.log10(np.pi / 60.0), 30)
    g = m.frequency_response(w)
    assert g.shape == (30, 2, 2)
    for k, wk in enumerate(w):
        gt = response(a, b, c, wk, 60.0)
        # Noise-free data: round-off only (see crates/ident/tests/subspace.rs).
        assert np.max(np.abs(g[k] - gt)) / np.max(np.abs(gt)) < 1e-8
    # The same through the estimated matrices (a state-basis-free comparison).
    gm = response(m.A, m.B, m.C, w[5], 60.0) + m.D
    assert np.max(np.abs(gm - g[5])) < 1e-12
    d = m.to_dict()
    assert d["structure"] == "ss" and d["outputs"] == ["y1", "y2"]


def test_order_choice_and_errors():
    rng = np.random.default_rng(5)
    u = np.where(rng.random((3000, 2)) < 0.5, -1.0, 1.0)
    a, b, c = truth()
    y = simulate(a, b, c, u) + 0.02 * rng.standard_normal((3000, 2))
    m = canalid.identify(u, y, 60.0, structure="ss", nx=(1, 8), split=2000)
    assert m.nx == 4, m.to_dict()["order_choice"]
    assert min(m.fit) > 90.0
    assert m.to_dict()["method"] == "n4sid"
    for w in ("moesp", "cva"):
        mw = canalid.identify(u, y, 60.0, structure="ss", nx=(1, 8), split=2000, weighting=w)
        assert mw.nx == 4 and mw.to_dict()["method"] == w
        assert min(mw.fit) > 90.0
    with pytest.raises(canalid.InputError, match="weighting"):
        canalid.identify(u, y, 60.0, structure="ss", nx=4, weighting="pca")
    with pytest.raises(canalid.InputError, match="weighting"):
        canalid.identify(u[:, 0], y[:, 0], 60.0, structure="arx", na=2, nb=2, nk=1, weighting="moesp")
    with pytest.raises(canalid.InputError, match="constant"):
        canalid.identify(np.c_[u[:, 0], np.ones(3000)], y, 60.0, structure="ss", nx=4)
    with pytest.raises(canalid.InputError, match="nx"):
        canalid.identify(u, y, 60.0, structure="ss")
    bad = u.copy()
    bad[10, 1] = np.nan
    with pytest.raises(canalid.InputError, match="finite"):
        canalid.identify(bad, y, 60.0, structure="ss", nx=4)
    # Two inputs make a MISO polynomial model (test_miso.py); two outputs need "ss".
    with pytest.raises(canalid.InputError, match="structure=\"ss\""):
        canalid.identify(u, y, 60.0, structure="arx", na=2, nb=2, nk=1)


def test_pem_refinement():
    rng = np.random.default_rng(8)
    u = np.where(rng.random((3000, 2)) < 0.5, -1.0, 1.0)
    a, b, c = truth()
    y = simulate(a, b, c, u) + 0.05 * rng.standard_normal((3000, 2))
    m0 = canalid.identify(u, y, 60.0, structure="ss", nx=4, split=2000)
    assert m0.to_dict()["refinement"] is None
    m = canalid.identify(u, y, 60.0, structure="ss", nx=4, split=2000, refine="pem")
    d = m.to_dict()
    rf = d["refinement"]
    assert rf["method"] == "pem" and d["method"] == "n4sid"
    assert rf["converged"] and rf["iterations"] >= 1
    assert rf["cost_final"] <= rf["cost_initial"]
    # The weight is the inverse of the subspace innovation covariance: V = 2 at the start.
    assert abs(rf["cost_initial"] - 2.0) < 1e-9
    # The report is the refined model's: its matrices give its frequency response.
    w = np.logspace(-3, np.log10(np.pi / 60.0), 10)
    g = m.frequency_response(w)
    gm = response(m.A, m.B, m.C, w[3], 60.0) + m.D
    assert np.max(np.abs(gm - g[3])) < 1e-12
    for k, wk in enumerate(w):
        gt = response(a, b, c, wk, 60.0)
        assert np.max(np.abs(g[k] - gt)) / np.max(np.abs(gt)) < 0.1
    # White noise of sd 0.05 on outputs of sd about 0.5: FIT about 90 %.
    assert min(m.fit) > 80.0
    with pytest.raises(canalid.InputError, match="refine"):
        canalid.identify(u, y, 60.0, structure="ss", nx=4, refine="lbfgs")
    with pytest.raises(canalid.InputError, match="refine"):
        canalid.identify(u[:, 0], y[:, 0], 60.0, structure="arx", na=2, nb=2, nk=1, refine="pem")
