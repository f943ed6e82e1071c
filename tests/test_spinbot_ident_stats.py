"""Standard errors validated by coverage: 95 % intervals cover the simulated parameters in
93-97 % of synthetic datasets whose torque noise differs by two orders of magnitude per joint."""

import dataclasses

import numpy as np
import pytest

from spinbot import identify
from spinbot.generation import GenerateConfig, generate_dataset
from spinbot.identification import validation


def _band(cov, lo=0.93, hi=0.97):
    cov = np.asarray(cov)
    return bool(np.all((cov >= lo) & (cov <= hi)))


def test_least_squares_coverage_per_joint_noise():
    r = validation.coverage(300, methods=("ols", "joint"), samples=150)
    for m in ("ols", "joint"):
        assert r["datasets"][m] == 300
        assert _band(r["coverage"][m]), (m, r["coverage"][m])


def test_iv_coverage_quick():
    r = validation.coverage(60, methods=("iv",), samples=150)
    assert _band(r["coverage"]["iv"], 0.88, 1.0), r["coverage"]["iv"]


@pytest.mark.slow
def test_coverage_many_datasets():
    """The table of docs/spinbot.md: 1000 datasets for least squares, 500 for IV."""
    r = validation.coverage(1000, methods=("ols", "joint", "iv"), samples=150, iv_datasets=500)
    for m in ("ols", "joint", "iv"):
        assert _band(r["coverage"][m]), (m, r["coverage"][m])


def test_one_pooled_variance_fails_the_same_coverage():
    """The test can fail: one residual variance for all three joints (the classical OLS
    formula) gives intervals of m1 and (m1+m2)g far too wide with this noise."""
    base = generate_dataset(GenerateConfig(samples=400, trajectories=2, seed=0))
    p = base.meta["params"]
    truth = np.array([p["m1"], p["m2"], (p["m1"] + p["m2"]) * p["g"]])
    rng = np.random.default_rng(0)
    hits = []
    for _ in range(100):
        ds = dataclasses.replace(base, u=base.u + rng.normal(size=base.u.shape)
                                 * validation.JOINT_NOISE)
        Phi, y = identify.design_matrix(ds)
        theta = np.linalg.lstsq(Phi, y, rcond=None)[0]
        r = y - Phi @ theta
        se = np.sqrt(np.diag(r @ r / (len(y) - 3) * np.linalg.inv(Phi.T @ Phi)))
        hits.append(np.abs(theta - truth) < 1.96 * se)
    cov = np.mean(hits, axis=0)
    assert cov[0] == 1.0 and cov[2] == 1.0  # every interval covers: they are far too wide


def test_gls_weights_by_joint_and_is_tighter_than_ols():
    base = generate_dataset(GenerateConfig(samples=400, trajectories=2, seed=1))
    rng = np.random.default_rng(1)
    ds = dataclasses.replace(base, u=base.u + rng.normal(size=base.u.shape)
                             * validation.JOINT_NOISE)
    ols, gls = identify.fit(ds), identify.fit(ds, weights="joint")
    np.testing.assert_allclose(ols.noise_std, validation.JOINT_NOISE, rtol=0.1)
    np.testing.assert_allclose(gls.noise_std, validation.JOINT_NOISE, rtol=0.1)
    assert gls.stderr[1] < 0.5 * ols.stderr[1]  # m2: joint 3's precise rows count for more
    # the weighted estimate is the weighted least squares with the estimated variances
    Phi, y = identify.design_matrix(ds)
    w = np.tile(1.0 / gls.noise_std**2, len(ds))
    direct = np.linalg.lstsq(Phi * np.sqrt(w)[:, None], y * np.sqrt(w), rcond=None)[0]
    np.testing.assert_allclose(gls.theta, direct, rtol=1e-6)


def test_hac_widens_intervals_for_autocorrelated_noise():
    """AR(1) torque noise (rho 0.9): the independent-samples intervals undercover, Newey-West's
    come close to 95 %."""
    base = generate_dataset(GenerateConfig(samples=1000, trajectories=2, seed=2))
    p = base.meta["params"]
    truth = np.array([p["m1"], p["m2"], (p["m1"] + p["m2"]) * p["g"]])
    rng = np.random.default_rng(2)
    hits = {"iid": [], "hac": []}
    for _ in range(100):
        e = rng.normal(size=base.u.shape) * validation.JOINT_NOISE
        for k in range(1, len(e)):
            if base.traj[k] == base.traj[k - 1]:
                e[k] = 0.9 * e[k - 1] + np.sqrt(1 - 0.81) * e[k]
        ds = dataclasses.replace(base, u=base.u + e)
        for se in hits:
            f = identify.fit(ds, se=se, hac_lags=30 if se == "hac" else None)
            hits[se].append(np.abs(f.theta - truth) < 1.96 * f.stderr)
    iid, hac = (np.mean(hits[k], axis=0) for k in ("iid", "hac"))
    assert np.all(iid < 0.85), iid
    assert np.all(hac > 0.85), hac


def test_course_standard_errors_per_joint(course_data):
    from spinbot import dataset

    ds = dataset.read(course_data)
    ols = identify.fit(ds)
    hac = identify.fit(ds, se="hac")
    gls = identify.fit(ds, weights="joint")
    assert ols.g_stderr == pytest.approx(0.104, abs=1e-3)
    assert hac.hac_lags == 4 and hac.g_stderr == pytest.approx(0.111, abs=1e-3)
    assert gls.g == pytest.approx(ols.g, rel=1e-9)  # g rests on joint 1 alone
    assert gls.m1 > 0  # weighted by joint, m2 comes from joint 3's small residual


def test_hac_meat_equals_its_definition():
    from spinbot.identification import covariance

    rng = np.random.default_rng(5)
    X, r = rng.normal(size=(12, 3, 2)), rng.normal(size=(12, 3))
    w, traj, lags = np.array([1.0, 2.0, 0.5]), np.repeat([0, 1], 6), 3
    s = np.einsum("njp,nj->np", X, r * w)
    want = np.zeros((2, 2))
    for a in range(12):
        for b in range(12):
            lag = abs(a - b)
            if traj[a] == traj[b] and lag <= lags:
                want += (1 - lag / (lags + 1)) * np.outer(s[a], s[b])
    np.testing.assert_allclose(covariance.hac_meat(X, r, w, traj, lags), want, rtol=1e-12)
    assert covariance.bartlett_lags(100) == 4 and covariance.bartlett_lags(1000) == 6
