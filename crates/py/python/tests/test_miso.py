"""Several inputs (u of shape (N, m)) and the two-stage method (reference=) from Python,
against the command line's `identify --input a,b` / `--reference COL` on the same CSV."""

import numpy as np
import pytest

import canalid

N = 600
TS = 60.0
# A two-input pool: upstream gate (delay 6) and downstream offtake (delay 2),
# ARMAX(2, [2, 2], 1, [6, 2]) with innovations N(0, 0.02^2).
A_TRUE = [1.0, -1.5, 0.6]
B_TRUE = [[0.05, 0.03], [-0.08, -0.02]]
C_TRUE = [1.0, 0.5]
NK_TRUE = [6, 2]


def _two_input_record(seed=3):
    rng = np.random.default_rng(seed)
    # Held random levels (a PRBS-like excitation, holds of 1 to 8 samples).
    def prbs():
        out, level = [], 1.0
        while len(out) < N:
            out += [level] * int(rng.integers(1, 9))
            level = -level
        return np.array(out[:N])

    u = np.column_stack([prbs(), 0.5 * prbs()])
    e = 0.02 * rng.standard_normal(N)
    y = np.zeros(N)
    for t in range(N):
        acc = 0.0
        for i in (1, 2):
            if t - i >= 0:
                acc -= A_TRUE[i] * y[t - i]
        for j, (b, nk) in enumerate(zip(B_TRUE, NK_TRUE)):
            for k, bk in enumerate(b):
                if t - nk - k >= 0:
                    acc += bk * u[t - nk - k, j]
        acc += e[t] + (C_TRUE[1] * e[t - 1] if t >= 1 else 0.0)
        y[t] = acc
    return u, y


@pytest.fixture(scope="module")
def miso_data(tmp_path_factory):
    """(u, y, path of the CSV with columns u1, u2, y)."""
    u, y = _two_input_record()
    p = tmp_path_factory.mktemp("miso") / "pool.csv"
    # %.17g round-trips every double: the CLI reads the very samples Python passes.
    np.savetxt(p, np.column_stack([u, y]), delimiter=",", header="u1,u2,y", comments="",
               fmt="%.17g")
    return u, y, p


CASES = {
    "arx": (dict(na=2, nb=[2, 2], nk=[6, 2]),
            ["--na", 2, "--nb", "2,2", "--nk", "6,2"]),
    "oe": (dict(nb=[2, 2], nf=[2, 2], nk=[6, 2]),
           ["--nb", "2,2", "--nf", "2,2", "--nk", "6,2"]),
    "armax": (dict(na=2, nb=2, nc=1, nk=[6, 2]),
              ["--na", 2, "--nb", 2, "--nc", 1, "--nk", "6,2"]),
    "bj": (dict(nb=[2, 2], nc=1, nd=2, nf=2, nk=[6, 2]),
           ["--nb", "2,2", "--nc", 1, "--nd", 2, "--nf", 2, "--nk", "6,2"]),
}


@pytest.mark.parametrize("structure", list(CASES))
def test_miso_equals_cli_json(cli, miso_data, structure):
    u, y, path = miso_data
    kw, flags = CASES[structure]
    m = canalid.identify(u, y, TS, structure=structure, split=400, **kw)
    ref = cli("identify", "--data", path, "--input", "u1,u2", "--output", "y", "--ts", TS,
              "--structure", structure, *flags, "--split", 400, "--json", "-")
    # Same library call on the same doubles, same serialisation: equal as parsed JSON,
    # every float included.
    assert m.to_dict() == ref
    assert isinstance(m, canalid.MisoModel)
    assert m.inputs == ["u1", "u2"] == ref["inputs"]
    assert m.orders["nk"] == [6, 2]
    assert len(m.B) == 2 and len(m.F) == 2
    for i in range(2):
        np.testing.assert_array_equal(m.B[i], ref["B"][i])
        np.testing.assert_array_equal(m.F[i], ref["F"][i])
    np.testing.assert_array_equal(m.covariance, np.array(ref["covariance"]))
    assert m.fit == ref["fit_percent"]["validation"]
    assert list(m.std) == [p["std"] for p in ref["parameters"]]


def test_miso_continuous_equals_cli(cli, miso_data):
    u, y, path = miso_data
    kw, flags = CASES["armax"]
    m = canalid.identify(u, y, TS, structure="armax", split=400, continuous=True, **kw)
    ref = cli("identify", "--data", path, "--input", "u1,u2", "--output", "y", "--ts", TS,
              "--structure", "armax", *flags, "--split", 400, "--continuous", "--json", "-")
    assert m.to_dict() == ref
    assert len(m.continuous) == 2


def test_miso_armax_recovers_the_truth(miso_data):
    u, y, _ = miso_data
    m = canalid.identify(u, y, TS, structure="armax", na=2, nb=[2, 2], nc=1, nk=[6, 2],
                         split=400, detrend="none")
    truth = [A_TRUE[1], A_TRUE[2], *B_TRUE[0], *B_TRUE[1], C_TRUE[1]]
    assert m.parameter_names == ["a1", "a2", "b1_u1", "b2_u1", "b1_u2", "b2_u2", "c1"]
    # A consistent estimate: each parameter within 3 of its reported standard deviations
    # (a 0.3 % two-sided chance per parameter for a correct sd).
    assert np.all(np.abs(m.theta - truth) < 3 * m.std), (m.theta, m.std)
    # The noise C/A e (A's poles at 0.75 +/- 0.19i) keeps the simulation FIT near 79 %.
    assert m.fit > 70


def test_miso_arx_is_the_least_squares_written_out(miso_data):
    u, y, _ = miso_data
    m = canalid.identify(u, y, TS, structure="arx", na=2, nb=[2, 3], nk=[6, 2],
                         split="all", detrend="none")
    # y(t) = -a1 y(t-1) - a2 y(t-2) + sum_i sum_k b_ik u_i(t - nk_i - k), rows from
    # t0 = max(na, nk_i + nb_i - 1).
    t0 = max(2, 6 + 2 - 1, 2 + 3 - 1)
    rows = []
    for t in range(t0, N):
        rows.append([-y[t - 1], -y[t - 2]]
                    + [u[t - 6 - k, 0] for k in range(2)]
                    + [u[t - 2 - k, 1] for k in range(3)])
    theta, *_ = np.linalg.lstsq(np.array(rows), y[t0:], rcond=None)
    # QR (canalid) and SVD (numpy) solve the same well-conditioned problem; they differ
    # only by rounding, far below 1e-10 of the parameters' size.
    np.testing.assert_allclose(m.theta, theta, rtol=0, atol=1e-10)


def test_int_orders_apply_to_every_input(miso_data):
    u, y, _ = miso_data
    a = canalid.identify(u, y, TS, structure="oe", nb=2, nf=2, nk=[6, 2], split=400)
    b = canalid.identify(u, y, TS, structure="oe", nb=[2, 2], nf=[2, 2], nk=[6, 2], split=400)
    assert a.to_dict() == b.to_dict()


def test_input_names(miso_data):
    u, y, _ = miso_data
    m = canalid.identify(u, y, TS, structure="arx", na=2, nb=2, nk=[6, 2],
                         inputs=["gate_up", "offtake"])
    assert m.inputs == ["gate_up", "offtake"] == m.to_dict()["inputs"]


def test_one_column_is_the_single_input_model(demo):
    u, y = demo
    kw = dict(structure="armax", na=2, nc=2, split=300, detrend="none")
    a = canalid.identify(u, y, 60.0, nb=2, nk=6, **kw)
    b = canalid.identify(u[:, None], y, 60.0, nb=[2], nk=[6], **kw)
    assert type(a) is type(b) is canalid.Model
    assert a.to_dict() == b.to_dict()


def test_simulate_is_the_sum_of_the_channels(miso_data):
    u, y, _ = miso_data
    m = canalid.identify(u, y, TS, structure="oe", nb=[2, 2], nf=[2, 2], nk=[6, 2],
                         split=400)
    ys = np.zeros(N)
    for i, nk in enumerate([6, 2]):
        b, f = m.B[i], m.F[i]
        w = np.zeros(N)
        for t in range(N):
            acc = sum(b[k] * u[t - nk - k, i] for k in range(len(b)) if t - nk - k >= 0)
            acc -= sum(f[k] * w[t - k] for k in range(1, len(f)) if t - k >= 0)
            w[t] = acc
        ys += w
    # The same difference equation; only the order of the floating-point sums differs.
    np.testing.assert_allclose(m.simulate(u), ys, rtol=0, atol=1e-12)


# --- data recorded under control: the two-stage method -------------------------------


def _closed_loop(seed=5, offtake=False):
    """A pool y = 0.2 q^-2/(1 - 0.9 q^-1) u + coloured noise under a PI on the level,
    set-point steps recorded as `reference`: (u, y, r). With `offtake`, a measured offtake d
    (random holds) leaves the pool, -0.1 q^-1/(1 - 0.9 q^-1) d, and u is (N, 2): gate, d."""
    rng = np.random.default_rng(seed)
    n = 800
    r = np.repeat(rng.choice([-1.0, 1.0], size=n // 40), 40)
    d = np.repeat(rng.choice([-1.0, 1.0], size=n // 25), 25) if offtake else np.zeros(n)
    e = 0.05 * rng.standard_normal(n)
    v = np.zeros(n)
    x = np.zeros(n)
    y = np.zeros(n)
    u = np.zeros(n)
    integ = 0.0
    for t in range(n):
        v[t] = e[t] + (0.9 * v[t - 1] if t else 0.0)
        x[t] = ((0.9 * x[t - 1] if t else 0.0) + (0.2 * u[t - 2] if t >= 2 else 0.0)
                - (0.1 * d[t - 1] if t else 0.0))
        y[t] = x[t] + v[t]
        err = r[t] - y[t]
        integ += err
        u[t] = 0.8 * err + 0.1 * integ
    return (np.column_stack([u, d]) if offtake else u), y, r


@pytest.fixture(scope="module")
def loop_data(tmp_path_factory):
    u, y, r = _closed_loop()
    p = tmp_path_factory.mktemp("loop") / "loop.csv"
    np.savetxt(p, np.column_stack([u, y, r]), delimiter=",", header="gate,level,reference",
               comments="", fmt="%.17g")
    return u, y, r, p


LOOP = dict(structure="oe", nb=1, nf=1, nk=2, split=600)
LOOP_FLAGS = ["--structure", "oe", "--nb", 1, "--nf", 1, "--nk", 2, "--split", 600]


def test_reference_equals_cli_two_stage(cli, loop_data):
    u, y, r, path = loop_data
    m = canalid.identify(u, y, TS, reference=r, **LOOP)
    ref = cli("identify", "--data", path, "--input", "gate", "--output", "level", "--ts", TS,
              *LOOP_FLAGS, "--reference", "reference", "--json", "-")
    assert m.to_dict() == ref
    assert m.warnings[0].startswith("two-stage method")
    assert m.feedback == ref["feedback"]
    assert set(m.feedback) >= {"statistic", "p_value", "feedback_detected"}
    # reference_taps is --reference-taps.
    m20 = canalid.identify(u, y, TS, reference=r, reference_taps=20, **LOOP)
    ref20 = cli("identify", "--data", path, "--input", "gate", "--output", "level", "--ts", TS,
                *LOOP_FLAGS, "--reference", "reference", "--reference-taps", 20, "--json", "-")
    assert m20.to_dict() == ref20


def test_search_with_reference_equals_cli(cli, loop_data, tmp_path):
    # One input: `identify --search --reference`.
    u, y, r, path = loop_data
    res = canalid.search(u, y, TS, structure="oe", nb=1, nf=1, nk=(1, 3), split=600,
                         reference=r, reference_taps=40)
    ref = cli("identify", "--data", path, "--input", "gate", "--output", "level", "--ts", TS,
              "--structure", "oe", "--nb", 1, "--nf", 1, "--nk", "1..3", "--split", 600,
              "--search", "--reference", "reference", "--reference-taps", 40, "--json", "-")
    assert res.to_dict() == ref
    assert res.to_dict()["warnings"][0].startswith("two-stage method")
    # Several inputs: `identify --input a,b --search --reference`.
    u2, y2, r2 = _closed_loop(8, offtake=True)
    p2 = tmp_path / "loop2.csv"
    np.savetxt(p2, np.column_stack([u2, y2, r2]), delimiter=",",
               header="gate,offtake,level,reference", comments="", fmt="%.17g")
    res2 = canalid.search(u2, y2, TS, structure="oe", nb=1, nf=1, nk=[(1, 3), (1, 2)],
                          split=600, inputs=["gate", "offtake"], reference=r2,
                          reference_taps=30)
    ref2 = cli("identify", "--data", p2, "--input", "gate,offtake", "--output", "level",
               "--ts", TS, "--structure", "oe", "--nb", 1, "--nf", 1, "--nk", "1..3,1..2",
               "--split", 600, "--search", "--reference", "reference", "--reference-taps", 30,
               "--json", "-")
    assert res2.to_dict() == ref2
    assert res2.best.warnings[0].startswith("two-stage method")
    with pytest.raises(canalid.InputError, match="reference_inputs"):
        canalid.search(u, y, TS, structure="oe", nb=1, nf=1, nk=2, reference=r,
                       reference_inputs=["gate"])


def test_feedback_key_without_reference_equals_cli(cli, loop_data):
    u, y, r, path = loop_data
    direct = canalid.identify(u, y, TS, **LOOP)
    ref = cli("identify", "--data", path, "--input", "gate", "--output", "level", "--ts", TS,
              *LOOP_FLAGS, "--json", "-")
    assert direct.to_dict() == ref
    assert direct.feedback == ref["feedback"] == direct.to_dict()["feedback"]
    # The test's numbers hang together: S against the 99 % chi-square quantile of lags
    # 0..25 (nk >= 1: lag 0 is tested too), 26 degrees of freedom.
    fb = direct.feedback
    assert (fb["first_lag"], fb["lags"], fb["confidence"]) == (0, 25, 0.99)
    from scipy.stats import chi2
    assert fb["threshold"] == pytest.approx(chi2.ppf(0.99, 26), abs=1e-9)  # 45.642
    assert fb["feedback_detected"] == (fb["statistic"] > fb["threshold"])
    # The two-stage estimate is a different one (the input projected on r).
    two = canalid.identify(u, y, TS, reference=r, **LOOP)
    assert not np.array_equal(two.theta, direct.theta)
    assert not any(w.startswith("two-stage") for w in direct.warnings)


def test_miso_reference_equals_cli_two_stage(cli, tmp_path):
    u, y, r = _closed_loop(8, offtake=True)
    path = tmp_path / "loop.csv"
    np.savetxt(path, np.column_stack([u, y, r]), delimiter=",",
               header="gate,offtake,level,reference", comments="", fmt="%.17g")
    kw = dict(structure="oe", nb=1, nf=1, nk=[2, 1], split=600, inputs=["gate", "offtake"])
    flags = ["--structure", "oe", "--nb", 1, "--nf", 1, "--nk", "2,1", "--split", 600]
    m = canalid.identify(u, y, TS, reference=r, reference_taps=30, **kw)
    ref = cli("identify", "--data", path, "--input", "gate,offtake", "--output", "level",
              "--ts", TS, *flags, "--reference", "reference", "--reference-taps", 30,
              "--json", "-")
    # The same projection and estimate on the same doubles: equal as parsed JSON.
    assert m.to_dict() == ref
    w = m.warnings[0]
    assert w.startswith("two-stage method") and "`offtake`" in w and "`gate`" in w
    # Naming the input under control is the default here; the direct estimate differs.
    same = canalid.identify(u, y, TS, reference=r, reference_taps=30,
                            reference_inputs=["gate"], **kw)
    assert same.to_dict() == m.to_dict()
    direct = canalid.identify(u, y, TS, **kw)
    assert not np.array_equal(direct.theta, m.theta)


def test_feedback_attribute_is_the_json_key(demo):
    m = canalid.identify(*demo, 60.0, structure="arx", na=2, nb=2, nk=6)
    assert m.feedback is not None and m.feedback == m.to_dict()["feedback"]


# --- bad arrays and keywords -------------------------------------------------------


@pytest.mark.parametrize("kwargs,match", [
    (dict(nb=[2, 2, 2]), r"nb=\[2, 2, 2\]: 3 values for 2 inputs"),
    (dict(nk=[6]), r"nk=\[6\]: 1 values for 2 inputs"),
    (dict(nf=[1, 2, 3], structure="oe"), "nf"),
    (dict(na=[2, 2]), "na=.*one order for all inputs"),
    (dict(nk="6,2"), "nk"),
    (dict(nk=None), "nk is required"),
    (dict(u0=1.0), "u0"),
    (dict(detrend="linear"), "detrend"),
    (dict(inputs=["a"]), "inputs"),
    (dict(ic="zero"), "ic"),
])
def test_bad_miso_keywords_are_input_errors(miso_data, kwargs, match):
    u, y, _ = miso_data
    args = {**dict(structure="arx", na=2, nb=2, nk=[6, 2]), **kwargs}
    args = {k: v for k, v in args.items() if v is not None}
    with pytest.raises(canalid.InputError, match=match):
        canalid.identify(u, y, TS, **args)


def test_bad_miso_arrays_are_input_errors(miso_data):
    u, y, _ = miso_data
    kw = dict(structure="arx", na=2, nb=2, nk=[6, 2])
    bad = u.copy()
    bad[5, 1] = np.nan
    with pytest.raises(canalid.InputError, match=r"u\[5, 1\] is NaN"):
        canalid.identify(bad, y, TS, **kw)
    with pytest.raises(canalid.InputError, match=r"u has 600 samples.*y has 599"):
        canalid.identify(u, y[:-1], TS, **kw)
    yb = y.copy()
    yb[9] = np.inf
    with pytest.raises(canalid.InputError, match=r"y\[9\]"):
        canalid.identify(u, yb, TS, **kw)
    with pytest.raises(canalid.InputError, match="reference"):
        canalid.identify(u, y, TS, reference=np.ones(N), **kw)
    with pytest.raises(canalid.InputError, match=r"reference_inputs: `valve` is not one"):
        canalid.identify(u, y, TS, reference=u[:, 0] + 0.1, reference_inputs=["valve"], **kw)
    with pytest.raises(canalid.InputError, match=r"reference_inputs=\[\]"):
        canalid.identify(u, y, TS, reference=u[:, 0] + 0.1, reference_inputs=[], **kw)
    with pytest.raises(canalid.InputError, match="reference_inputs.*give reference= too"):
        canalid.identify(u, y, TS, reference_inputs=["u1"], **kw)
    with pytest.raises(canalid.InputError, match=r"u has 600 samples.*reference has 599"):
        canalid.identify(u, y, TS, reference=u[:-1, 0], **kw)
    const = u.copy()
    const[:, 1] = 1.0
    with pytest.raises(canalid.InputError, match=r"u\[:, 1\]"):
        canalid.identify(const, y, TS, **kw)


def test_bad_reference_is_input_error(loop_data):
    u, y, r, _ = loop_data
    with pytest.raises(canalid.InputError, match=r"u has 800 samples but reference has 799"):
        canalid.identify(u, y, TS, reference=r[:-1], **LOOP)
    rb = r.copy()
    rb[3] = np.nan
    with pytest.raises(canalid.InputError, match=r"reference\[3\]"):
        canalid.identify(u, y, TS, reference=rb, **LOOP)
    with pytest.raises(canalid.InputError, match="reference"):
        canalid.identify(u, y, TS, reference=np.ones_like(r), **LOOP)
    with pytest.raises(canalid.InputError, match="reference_taps"):
        canalid.identify(u, y, TS, reference=r, reference_taps=0, **LOOP)
    with pytest.raises(canalid.InputError, match="reference_taps"):
        canalid.identify(u, y, TS, reference_taps=20, **LOOP)
    with pytest.raises(canalid.InputError, match="reference"):
        canalid.identify(u, y, TS, reference=r, validation=(u, y), structure="oe", nb=1,
                         nf=1, nk=2)


def test_miso_search_equals_cli_and_finds_the_delays(cli, miso_data):
    u, y, path = miso_data
    r = canalid.search(u, y, TS, structure="armax", na=2, nb=2, nc=1, nk=[(4, 8), "1..4"],
                       split=400)
    ref = cli("identify", "--data", path, "--input", "u1,u2", "--output", "y", "--ts", TS,
              "--structure", "armax", "--na", 2, "--nb", 2, "--nc", 1, "--nk", "4..8,1..4",
              "--search", "--split", 400, "--json", "-")
    # The same search on the same doubles: equal as parsed JSON, every float included.
    assert r.to_dict() == ref
    assert isinstance(r, canalid.MisoSearchResult)
    assert isinstance(r.best, canalid.MisoModel)
    # 5 x 4 delay pairs; the truth's delays (6 on the gate, 2 on the offtake) are chosen.
    assert len(r) == 20 == len(r.candidates)
    assert r.best.orders["nk"] == NK_TRUE
    assert r.ranked_by == ref["ranked_by"]
    # One range for every input, and a structure list.
    r2 = canalid.search(u, y, TS, structure=["arx", "armax"], na=2, nb=2, nc=1, nk=(2, 6),
                        split=400, inputs=["gate", "offtake"])
    assert r2.best.inputs == ["gate", "offtake"]
    assert r2.best.orders["nk"] == NK_TRUE
    assert len(r2) == 2 * 5 * 5
    with pytest.raises(canalid.InputError, match="nk"):
        canalid.search(u, y, TS, structure="armax", na=2, nb=2, nc=1, nk=[(4, 8)], split=400)
    with pytest.raises(canalid.InputError, match="na"):
        canalid.search(u, y, TS, structure="armax", na=[2, 2], nb=2, nc=1, nk=[6, 2], split=400)
    with pytest.raises(canalid.InputError, match="rank_by"):
        canalid.search(u, y, TS, structure="armax", na=2, nb=2, nc=1, nk=[6, 2], split=400,
                       rank_by="aic")
