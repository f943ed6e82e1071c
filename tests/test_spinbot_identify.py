import numpy as np
import pytest

from robokit.errors import InputError
from spinbot import dataset, identify
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.model import build_model, read_params


def test_course_dataset_theta(course_data):
    ds = dataset.read(course_data)
    assert len(ds) == 100
    f = identify.fit(ds, "rigid")
    np.testing.assert_allclose(f.theta, [-0.07297389, 1.6496578, 15.09510441], rtol=0, atol=1e-6)
    assert f.g == pytest.approx(9.5739573, abs=1e-6)
    np.testing.assert_allclose(f.rmse, [0.23, 12.4, 5.9], rtol=0.05)
    assert any("negative" in v for v in f.verdicts)
    # g depends on joint 1 alone, u1 = (m1 + m2)(qdd1 + g): from that joint's own residual
    # (0.23 N, not the 12.4 N m of joint 2) s.e.(g) = 0.104, and 9.574 is 2.3 of them below 9.81
    np.testing.assert_allclose(f.noise_std, [0.2304, 12.38, 5.902], rtol=1e-3)
    assert f.g_stderr == pytest.approx(0.104, abs=5e-4)
    assert any("2.3 standard errors below 9.81" in v and "inconsistent" in v for v in f.verdicts)
    assert not any("poorly determined" in v or "far from" in v for v in f.verdicts)


def test_course_dataset_rotor_term_supported(course_data):
    ds = dataset.read(course_data)
    train, test = identify.split_holdout(ds)
    support = {r["term"]: r for r in identify.term_support(train, test)}
    assert support["rotor"]["supported"]
    f = identify.fit(ds, "rotor")
    assert f.rmse[1] < 1.0  # from 12.4 N m without it


def test_design_matrix_layout():
    rng = np.random.default_rng(0)
    q, qd, qdd = rng.normal(size=(3, 4, 3))
    phi = identify.features(q, qd, qdd)
    assert phi.shape == (4, 3, 3)
    n = 1
    np.testing.assert_allclose(phi[n, 0], [qdd[n, 0], qdd[n, 0], 1])
    np.testing.assert_allclose(
        phi[n, 1], [0, 2 * qd[n, 2] * qd[n, 1] * q[n, 2] + q[n, 2] ** 2 * qdd[n, 1], 0])
    np.testing.assert_allclose(phi[n, 2], [0, qdd[n, 2] - q[n, 2] * qd[n, 1] ** 2, 0])


@pytest.mark.parametrize("m1,m2,g", [(1.0, 1.5, 9.81), (0.4, 2.3, 3.71)])
def test_recovers_rigid_parameters_noise_free(m1, m2, g):
    ds = generate_dataset(GenerateConfig(samples=500, trajectories=2,
                                         overrides=dict(m1=m1, m2=m2, g=g)))
    f = identify.fit(ds, "rigid")
    np.testing.assert_allclose([f.m1, f.m2, f.g], [m1, m2, g], rtol=1e-6)
    if g == 9.81:
        assert f.verdicts[0].startswith("plausible")
    else:  # an honest verdict: this is not Earth's gravity
        assert any("far from 9.81" in v for v in f.verdicts)


def test_recovers_grey_box_parameters_noise_free():
    ov = dict(damping=(0.5, 0.2, 0.3), rotor_inertia=0.05, friction=(1.0, 0.4, 2.0))
    ds = generate_dataset(GenerateConfig(samples=4000, trajectories=3, overrides=ov, seed=1))
    f = identify.fit(ds, "viscous,coulomb,rotor", coulomb_deadband=0.3)
    p = read_params(build_model(**ov))
    truth = dict(m1=p.m1, m2=p.m2, b1=0.5, b2=0.2, b3=0.3, F1=1.0, F2=0.4, F3=2.0, I2=0.05)
    got = dict(zip(f.names, f.theta, strict=True))
    for k, v in truth.items():
        assert got[k] == pytest.approx(v, rel=1e-6), k
    assert f.g == pytest.approx(9.81, rel=1e-6)


def test_with_output_noise_within_three_stderr():
    sigma = 0.2
    hits = []
    for seed in range(4):
        ds = generate_dataset(GenerateConfig(samples=2000, seed=seed, noise={"u": sigma}))
        f = identify.fit(ds, "rigid")
        err = np.abs(np.array([f.m1, f.m2, f.g]) - [1.0, 1.5, 9.81])
        se = np.array([f.stderr[0], f.stderr[1], f.g_stderr])
        assert np.all(se > 0)
        hits.append(err < 3 * se)
    assert np.mean(hits) > 0.9


def test_unexcited_mass_is_flagged():
    ds = generate_dataset(GenerateConfig(samples=400, seed=0))
    ds.qdd[:, 0] = 0.0  # as if q1 never accelerated
    ds.u[:, 0] = 2.5 * 9.81
    f = identify.fit(ds, "rigid")
    assert any("not identifiable" in v for v in f.verdicts)
    assert not np.isfinite(f.stderr[0])


def test_holdout_is_a_whole_trajectory():
    ds = generate_dataset(GenerateConfig(samples=100, trajectories=3))
    train, test = identify.split_holdout(ds)
    assert set(test.traj) == {2} and set(train.traj) == {0, 1}
    one = generate_dataset(GenerateConfig(samples=100))
    tr, te = identify.split_holdout(one)
    assert tr.t.max() < te.t.min()


def test_each_term_columns_match_its_equation():
    rng = np.random.default_rng(1)
    q, qd, qdd = rng.normal(size=(3, 5, 3))
    phi = identify.features(q, qd, qdd, identify.MODELS["full"])
    names = identify.param_names(identify.MODELS["full"])
    assert phi.shape == (5, 3, len(names))
    col = {n: phi[:, :, k] for k, n in enumerate(names)}
    for j in range(3):
        np.testing.assert_array_equal(col[f"b{j + 1}"][:, j], qd[:, j])
        np.testing.assert_array_equal(col[f"F{j + 1}"][:, j], np.sign(qd[:, j]))
        others = [k for k in range(3) if k != j]
        assert not np.any(col[f"b{j + 1}"][:, others]) and not np.any(col[f"F{j + 1}"][:, others])
    np.testing.assert_array_equal(col["I2"], np.column_stack([0 * q[:, 0], qdd[:, 1], 0 * q[:, 0]]))
    np.testing.assert_array_equal(col["c2"], np.tile([0.0, 1.0, 0.0], (5, 1)))
    np.testing.assert_array_equal(col["c3"], np.tile([0.0, 0.0, 1.0], (5, 1)))
    for term in identify.TERMS:  # the table gives every term its names, units and columns
        t = identify.TERM_TABLE[term]
        assert len(t.params) == len(t.units) == t.columns(q, qd, qdd).shape[-1]


def test_fit_is_frozen():
    import dataclasses

    f = identify.fit(generate_dataset(GenerateConfig(samples=200)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.theta = np.zeros(3)


def _noisy(seed=0, samples=600, trajectories=2):
    ds = generate_dataset(GenerateConfig(samples=samples, trajectories=trajectories, seed=seed,
                                         overrides=dict(damping=(0.5, 0.2, 0.3))))
    rng = np.random.default_rng(seed)
    ds.u[:] += rng.normal(0, 0.3, ds.u.shape)
    return ds


def test_least_squares_equals_lstsq_on_stacked_data():
    ds = _noisy()
    terms = identify.MODELS["full"]
    Phi, y = identify.design_matrix(ds, terms)
    theta = np.linalg.lstsq(Phi, y, rcond=None)[0]
    f = identify.fit(ds, "full")
    np.testing.assert_allclose(f.theta, theta, rtol=1e-10, atol=1e-12)
    resid = y - Phi @ theta
    np.testing.assert_allclose(f.rmse, np.sqrt(np.mean(resid.reshape(-1, 3) ** 2, axis=0)),
                               rtol=1e-10)
    # the sandwich with one noise variance per joint, written out on the stacked rows
    r = resid.reshape(-1, 3)
    inv = np.linalg.inv(Phi.T @ Phi)
    X = Phi.reshape(-1, 3, len(theta))
    lev = [np.trace(inv @ X[:, j].T @ X[:, j]) for j in range(3)]
    sigma2 = np.sum(r**2, axis=0) / (len(r) - np.array(lev))
    meat = sum(sigma2[j] * X[:, j].T @ X[:, j] for j in range(3))
    np.testing.assert_allclose(f.stderr, np.sqrt(np.diag(inv @ meat @ inv)), rtol=1e-8)
    np.testing.assert_allclose(f.noise_std, np.sqrt(sigma2), rtol=1e-8)


def test_streamed_chunks_equal_in_memory_fit():
    ds = _noisy(samples=1000, trajectories=3)
    whole = identify.fit(ds, "viscous,coulomb", coulomb_deadband=0.05)
    chunks = [ds.select(slice(a, a + 377)) for a in range(0, len(ds), 377)]
    streamed = identify.fit(iter(chunks), "viscous,coulomb", coulomb_deadband=0.05)
    for k in ("theta", "stderr", "rmse"):
        np.testing.assert_allclose(getattr(streamed, k), getattr(whole, k), rtol=1e-10)
    assert streamed.n_samples == whole.n_samples == len(ds)
    a, b = (identify.Accumulator(("viscous",)).add(c) for c in (chunks[0], chunks[1]))
    merged = a.merge(b).fit()
    direct = identify.fit(ds.select(slice(0, 754)), "viscous")
    np.testing.assert_allclose(merged.theta, direct.theta, rtol=1e-10)


def _replace(ds, **kw):
    import dataclasses

    return dataclasses.replace(ds, **kw)


def test_degenerate_data_gets_a_verdict_not_plausible():
    import json

    ds = generate_dataset(GenerateConfig(samples=200))
    zero = _replace(ds, q=0 * ds.q, qd=0 * ds.qd, qdd=0 * ds.qdd, u=0 * ds.u)
    no_torque = _replace(ds, u=0 * ds.u)
    for bad in (zero, no_torque):
        f = identify.fit(bad)
        assert not any(v.startswith("plausible") for v in f.verdicts), f.verdicts
        assert any("g is undefined" in v for v in f.verdicts)
        d = f.to_dict()
        text = json.dumps(d, allow_nan=False)  # strict JSON: null and a reason
        assert d["g"] is None and "m1 + m2 = 0" in d["undefined"]["g"]
        assert "NaN" not in text and "Infinity" not in text
    d = identify.fit(zero).to_dict()
    assert d["stderr"][0] is None and "not identifiable" in d["undefined"]["stderr.m1"]


@pytest.mark.parametrize("factor", [1e300, 1e120])
def test_absurdly_scaled_data_is_refused_in_one_line(factor):
    ds = generate_dataset(GenerateConfig(samples=200))
    big = _replace(ds, q=ds.q * factor, qd=ds.qd * factor, qdd=ds.qdd * factor, u=ds.u * factor)
    with pytest.raises(identify.InputError, match="rescale"):
        identify.fit(big)


def test_config_validation():
    with pytest.raises(identify.InputError, match="unknown model"):
        identify.IdentifyConfig(model="rigid,spring")
    with pytest.raises(identify.InputError, match="savgol window"):
        identify.IdentifyConfig(savgol_window=20)
    with pytest.raises(identify.InputError, match="deadband"):
        identify.IdentifyConfig(deadband=float("nan"))


def _positions_only(noise, seed=0, samples=3000, trajectories=2, strip_meta=False):
    import dataclasses

    ds = generate_dataset(GenerateConfig(samples=samples, trajectories=trajectories, seed=seed,
                                         noise={"q": noise}, differentiate="savgol"))
    if strip_meta:  # a log of unknown origin: only the numbers can tell
        meta = {k: v for k, v in ds.meta.items() if k != "config"}
        ds = dataclasses.replace(ds, meta=meta)
    return ds


def test_noise_free_positions_recover_the_parameters_within_one_percent():
    ds = generate_dataset(GenerateConfig(samples=5000, trajectories=4, seed=2))
    f = identify.fit(identify.differentiate(ds, 21, 3))
    np.testing.assert_allclose([f.m1, f.m2, f.g], [1.0, 1.5, 9.81], rtol=0.01)
    assert not any("noisy positions" in v for v in f.verdicts)


def test_least_squares_warns_when_regressors_come_from_noisy_positions():
    for strip in (False, True):
        f = identify.fit(_positions_only(1e-3, strip_meta=strip))
        assert any("noisy positions" in v and "--method iv" in v for v in f.verdicts), strip
    # noisy q but independently measured qd, qdd: no errors-in-variables warning
    ds = generate_dataset(GenerateConfig(samples=3000, trajectories=2, noise={"q": 1e-3,
                                                                              "qdd": 0.05}))
    assert not any("noisy positions" in v for v in identify.fit(ds).verdicts)
    np.testing.assert_allclose(identify.position_noise(ds), 1e-3, rtol=0.1)


def test_iv_is_consistent_where_least_squares_is_biased():
    cfg = identify.CompareConfig(noise=(1e-3,), seeds=2, samples=2000, trajectories=2)
    r = identify.compare_methods(cfg)
    s = r["summary"][0]
    assert max(s["iv"]["max_abs_z"]) < 3  # IV's errors are within its standard errors
    assert min(s["ls"]["mean_abs_z"]) > 10  # least squares is far outside its own
    assert max(s["iv"]["mean_abs_rel_error"]) < 0.05
    run = r["runs"][0]["iv"]
    assert run["iterations"] >= 1


def test_iv_needs_the_reference():
    import dataclasses

    ds = generate_dataset(GenerateConfig(samples=300))
    with pytest.raises(identify.InputError, match="q_des"):
        identify.fit_iv(dataclasses.replace(ds, q_des=None, qd_des=None))
    with pytest.raises(identify.InputError, match="iterations"):
        identify.fit_iv(ds, iterations=0)


def test_a_term_named_twice_is_refused():
    with pytest.raises(InputError, match="viscous twice"):
        identify.parse_terms("viscous,viscous")
