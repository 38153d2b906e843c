"""Results that cross process boundaries: pickle, copy, from_dict."""

import copy
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import canalid

ARMAX = dict(structure="armax", na=2, nb=2, nc=2, nk=6, split=300, detrend="none")


def _fit_in_child(m):
    # Runs in another process: the model arrived by pickle.
    return m.fit, m.simulate(np.ones(50)).tolist()


def test_models_pickle_copy_and_come_back_from_dict(demo):
    m = canalid.identify(*demo, 60.0, **ARMAX)
    for back in (pickle.loads(pickle.dumps(m)), canalid.Model.from_dict(m.to_dict()),
                 canalid.Model.from_json(m.to_json())):
        assert back.to_dict() == m.to_dict()
        np.testing.assert_array_equal(back.theta, m.theta)
    assert copy.copy(m) is m and copy.deepcopy(m) is m
    # Through a process pool (what joblib and multiprocessing do).
    with ProcessPoolExecutor(max_workers=1) as pool:
        fit, sim = pool.submit(_fit_in_child, m).result(timeout=120)
    assert fit == m.fit and sim == m.simulate(np.ones(50)).tolist()


def test_searches_and_transfer_functions_pickle(demo):
    s = canalid.search(*demo, 60.0, structure="arx", na=(1, 2), nb=(1, 2), nk=(5, 6),
                       split=300, detrend="none")
    back = pickle.loads(pickle.dumps(s))
    assert back.to_dict() == s.to_dict() and back.best.to_dict() == s.best.to_dict()
    assert canalid.SearchResult.from_dict(s.to_dict()).to_dict() == s.to_dict()
    for expr in ["2.056/(1+4*s^0.91)*exp(-1.05*s)", "0.8/((3*s+1)*(0.5*s+1))*exp(-0.337*s)",
                 "2/(1+3*s)*exp(-1*s) - 0.5/(1+s)*exp(-4*s)"]:
        g = canalid.tf(expr)
        h = pickle.loads(pickle.dumps(g))
        for w in [1e-3, 0.1, 2.0]:
            assert h(1j * w) == g(1j * w)
        assert copy.deepcopy(g) is g
    with pytest.raises(canalid.InputError, match="search"):
        canalid.SearchResult.from_json("{}")


def test_rich_display_in_jupyter(demo):
    # Jupyter calls _repr_html_: a table whose cells hold the result's own numbers, valid
    # HTML (every tag closed), no script.
    from html.parser import HTMLParser

    class Check(HTMLParser):
        def __init__(self):
            super().__init__()
            self.stack, self.text = [], []

        def handle_starttag(self, tag, attrs):
            assert tag != "script"
            self.stack.append(tag)

        def handle_endtag(self, tag):
            assert self.stack.pop() == tag

        def handle_data(self, data):
            self.text.append(data)

    m = canalid.identify(*demo, 60.0, **ARMAX)
    s = canalid.search(*demo, 60.0, structure="arx", na=(1, 2), nb=(1, 2), nk=(5, 6),
                       split=300, detrend="none")
    pi = canalid.tune_pi(m, phase_margin=45, band=0.05, wc=(0.0001, 0.004), wc_step=0.0001)
    for obj, must in [
        (m, ["ARMAX", f"{m.to_dict()['parameters'][0]['value']:.6g}", "a1", "c2"]),
        (s, ["arx", f"{s.to_dict()['candidates'][0]['fit_validation']:.4g}"]),
        (pi, [f"{pi.kp:.6g}", f"{pi.ki:.6g}", "phase margin"]),
    ]:
        c = Check()
        c.feed(obj._repr_html_())
        assert c.stack == []
        text = " ".join(c.text)
        for piece in must:
            assert piece in text, (piece, text)


def test_miso_and_state_space_results_pickle(demo):
    u, y = demo
    rng = np.random.default_rng(3)
    u2 = np.repeat(rng.choice([-1.0, 1.0], size=70), 6)
    y2 = y + 0.01 * np.convolve(u2, [0, 0, 0.5, 0.3], mode="full")[: len(y)]
    uu = np.column_stack([u, u2])
    miso = canalid.identify(uu, y2, 60.0, structure="arx", na=2, nb=2, nk=[6, 2], split=300,
                            detrend="none")
    ms = canalid.search(uu, y2, 60.0, structure="arx", na=2, nb=2, nk=[(5, 6), (1, 2)],
                        split=300, detrend="none")
    ss = canalid.identify(u, y, 60.0, structure="ss", nx=2, split=300, detrend="none")
    for obj, cls in [(miso, canalid.MisoModel), (ms, canalid.MisoSearchResult),
                     (ss, canalid.StateSpaceModel)]:
        back = pickle.loads(pickle.dumps(obj))
        assert type(back) is cls and back.to_dict() == obj.to_dict()
        assert cls.from_dict(obj.to_dict()).to_dict() == obj.to_dict()
        assert copy.deepcopy(obj) is obj
    with pytest.raises(canalid.InputError, match="state-space"):
        canalid.StateSpaceModel.from_json("[]")
