"""The episodic policy-search family: each update against its formula written out by hand on a
quadratic in three dimensions, fitness shaping, and learning on the quadratic."""

import math

import numpy as np
import pytest

from thrower.search import (
    SearchConfig,
    make_optimizer,
    merge_trials,
    rank_utilities,
    ranks,
    run_many,
    run_trials,
    shape_returns,
    snes_eta_sigma,
)

C = np.array([1.0, -2.0, 0.5])


def quadratic(th):
    """R = -|theta - c|^2 in three dimensions: the optimum is c."""
    return -np.sum((th - C) ** 2, axis=-1)


def one_step(method, episodes=4, **kw):
    """One ask/tell of trial 0: (samples (N, 3), returns (N,), mu and sigma before and after)."""
    cfg = SearchConfig(method=method, trials=1, episodes=episodes, iterations=1, sigma0=1.0,
                       seed=7, **kw)
    opt = make_optimizer(cfg, 3)
    live = np.ones(1, bool)
    mu0, sig0 = opt.mu[0].copy(), opt.sigma[0].copy()
    th = opt.ask(live)
    R = quadratic(th)
    opt.tell(th, R, live)
    return cfg, opt, th[0], R[0], mu0, sig0


def test_rank_utilities_by_hand():
    # n = 4: log(3) - log(k) for k = 1..4, negatives cut to 0, normalized, minus 1/4
    raw = [math.log(3), math.log(3) - math.log(2), 0.0, 0.0]
    want = [r / sum(raw) - 0.25 for r in raw]
    np.testing.assert_allclose(rank_utilities(4), want, rtol=1e-15)
    assert rank_utilities(25).sum() == pytest.approx(0.0, abs=1e-15)
    R = np.array([[3.0, -1.0, 7.0, 3.0]])
    assert ranks(R).tolist() == [[1, 3, 0, 2]]  # ties: the earlier sample ranks first
    np.testing.assert_allclose(shape_returns(R, "ranks")[0], np.array(want)[[1, 3, 0, 2]])
    z = shape_returns(R, "zscore")[0]
    np.testing.assert_allclose(z, (R[0] - R[0].mean()) / R[0].std())
    assert np.array_equal(shape_returns(R, "raw"), R)


@pytest.mark.parametrize("shaping", ["raw", "zscore", "ranks"])
def test_policy_gradient_step_by_hand(shaping):
    cfg, opt, th, R, mu0, sig0 = one_step("pg", alpha=0.3, shaping=shaping, learn_sigma=True,
                                          alpha_sigma=0.05)
    A = shape_returns(R[None], shaping)[0]
    b = A.mean()
    g_mu = sum((t - mu0) / sig0**2 * (a - b) for t, a in zip(th, A, strict=True)) / len(th)
    g_sig = sum(((t - mu0) ** 2 - sig0**2) / sig0**3 * (a - b)
                for t, a in zip(th, A, strict=True)) / len(th)
    np.testing.assert_allclose(opt.mu[0], mu0 + 0.3 * g_mu, rtol=1e-12)
    np.testing.assert_allclose(opt.sigma[0], np.maximum(sig0 + 0.05 * g_sig, cfg.sigma_min),
                               rtol=1e-12)


def test_natural_gradient_with_learned_sigma_differs_from_vanilla():
    """F^-1 = (sigma^2, sigma^2 / 2): the first step is vanilla's with alpha sigma0^2; from the
    second on sigma has moved, so the paths part (5.3f)."""
    _, nat, th, R, mu0, sig0 = one_step("natural", alpha=0.3, learn_sigma=True, alpha_sigma=0.05)
    _, van, _, _, _, _ = one_step("pg", alpha=0.3, learn_sigma=True, alpha_sigma=0.05)
    np.testing.assert_allclose(nat.mu[0] - mu0, (van.mu[0] - mu0) * sig0**2, rtol=1e-12)
    np.testing.assert_allclose(nat.sigma[0] - sig0, (van.sigma[0] - sig0) * sig0**2 / 2,
                               rtol=1e-12)
    kw = dict(trials=1, iterations=3, episodes=6, sigma0=2.0, learn_sigma=True, sigma_min=0.1)
    a, b = run_many([SearchConfig(method="natural", alpha=0.01, alpha_sigma=0.002, **kw),
                     SearchConfig(method="pg", alpha=0.04, alpha_sigma=0.004, **kw)],
                    quadratic, 3)
    np.testing.assert_allclose(a.mu[:, 1], b.mu[:, 1], rtol=1e-12)  # equal first step
    assert not np.allclose(a.mu[:, 2:], b.mu[:, 2:], rtol=1e-6)  # then apart


@pytest.mark.parametrize("adapt", [True, False])
def test_pibb_step_by_hand(adapt):
    cfg, opt, th, R, mu0, sig0 = one_step("pibb", episodes=6, temperature=10.0,
                                          adapt_sigma=adapt)
    p = np.array([math.exp(-10.0 * (R.max() - r) / (R.max() - R.min())) for r in R])
    p /= p.sum()
    np.testing.assert_allclose(opt.mu[0], sum(pi * t for pi, t in zip(p, th, strict=True)),
                               rtol=1e-12)
    var = sum(pi * (t - mu0) ** 2 for pi, t in zip(p, th, strict=True))
    want = np.maximum(np.sqrt(var), cfg.sigma_min) if adapt else sig0
    np.testing.assert_allclose(opt.sigma[0], want, rtol=1e-12)


def test_power_reuses_the_best_rollouts_of_earlier_iterations():
    cfg = SearchConfig(method="power", trials=1, episodes=4, iterations=2, sigma0=1.0, seed=2,
                       power_best=3, temperature=5.0)
    opt = make_optimizer(cfg, 3)
    live = np.ones(1, bool)
    th1 = opt.ask(live)
    opt.tell(th1, quadratic(th1), live)
    mu1 = opt.mu[0].copy()
    th2 = opt.ask(live)
    opt.tell(th2, quadratic(th2), live)
    every = np.concatenate([th1[0], th2[0]])
    R = quadratic(every)
    best = np.argsort(-R)[:3]  # the importance sampler: the 3 best of both iterations
    u = np.exp(-5.0 * (R[best].max() - R[best]) / (R[best].max() - R[best].min()))
    step = sum(ui * (every[i] - mu1) for ui, i in zip(u, best, strict=True)) / u.sum()
    np.testing.assert_allclose(opt.mu[0], mu1 + step, rtol=1e-12)
    var = sum(ui * (every[i] - mu1) ** 2 for ui, i in zip(u, best, strict=True)) / u.sum()
    np.testing.assert_allclose(opt.sigma[0], np.maximum(np.sqrt(var), cfg.sigma_min), rtol=1e-12)


def test_cem_step_by_hand():
    cfg, opt, th, R, mu0, sig0 = one_step("cem", episodes=10, elite_fraction=0.3, smoothing=0.6)
    elite = th[np.argsort(-R)[:3]]  # ceil(0.3 x 10) = 3 elites
    np.testing.assert_allclose(opt.mu[0], 0.4 * mu0 + 0.6 * elite.mean(axis=0), rtol=1e-12)
    sd = np.sqrt(((elite - elite.mean(axis=0)) ** 2).mean(axis=0))
    np.testing.assert_allclose(opt.sigma[0], np.maximum(0.4 * sig0 + 0.6 * sd, cfg.sigma_min),
                               rtol=1e-12)
    _, noisy, _, _, _, _ = one_step("cem", episodes=10, elite_fraction=0.3, smoothing=0.6,
                                    cem_noise=2.0)
    np.testing.assert_allclose(noisy.sigma[0], np.sqrt(opt.sigma[0] ** 2 + 4.0), rtol=1e-12)


def test_snes_step_by_hand():
    cfg, opt, th, R, mu0, sig0 = one_step("snes", episodes=6, eta_mu=0.8)
    s = (th - mu0) / sig0
    u = rank_utilities(6)[ranks(R[None])[0]]
    eta_s = (3 + math.log(3)) / (5 * math.sqrt(3))
    assert snes_eta_sigma(3) == pytest.approx(eta_s)
    np.testing.assert_allclose(opt.mu[0], mu0 + 0.8 * sig0 * (u @ s), rtol=1e-12)
    np.testing.assert_allclose(opt.sigma[0], sig0 * np.exp(eta_s / 2 * (u @ (s**2 - 1))),
                               rtol=1e-12)


def test_pgpe_samples_symmetric_pairs_and_steps_by_hand():
    cfg = SearchConfig(method="pgpe", trials=1, episodes=4, iterations=2, sigma0=1.0, seed=3,
                       pgpe_alpha=0.2, pgpe_alpha_sigma=0.1, pgpe_baseline_decay=0.9)
    opt = make_optimizer(cfg, 3)
    live = np.ones(1, bool)
    m, b = -np.inf, None
    for _ in range(2):
        mu, sig = opt.mu[0].copy(), opt.sigma[0].copy()
        th = opt.ask(live)
        eps = th[0, 0::2] - mu
        np.testing.assert_allclose(th[0, 1::2], mu - eps, rtol=1e-15)  # mu +- eps
        R = quadratic(th)
        opt.tell(th, R, live)
        rp, rm = R[0, 0::2], R[0, 1::2]
        m = max(m, R.max())
        rs = (rp + rm) / 2
        b = rs.mean() if b is None else b
        d_mu = sum(e * (p - q) / (2 * m - p - q) for e, p, q in zip(eps, rp, rm, strict=True))
        d_sig = sum((e**2 - sig**2) / sig * (r - b) / (m - b) for e, r in zip(eps, rs, strict=True))
        np.testing.assert_allclose(opt.mu[0], mu + 0.2 * d_mu, rtol=1e-12)
        np.testing.assert_allclose(opt.sigma[0], np.maximum(sig + 0.1 * d_sig, cfg.sigma_min),
                                   rtol=1e-12)
        b = 0.9 * b + 0.1 * rs.mean()


#: every method at its paper's settings (pg/natural with a step that suits |R| ~ 10 here)
FAMILY = [dict(method="pg", alpha=0.05), dict(method="natural", alpha=0.05),
          dict(method="pg", alpha=0.5, shaping="ranks"), dict(method="reps"),
          dict(method="cmaes"), dict(method="power"), dict(method="pibb"),
          dict(method="cem", cem_noise=0.05), dict(method="snes"), dict(method="pgpe")]


@pytest.mark.parametrize("kw", FAMILY, ids=lambda kw: "-".join(map(str, kw.values())))
def test_every_method_finds_the_optimum_of_the_quadratic(kw):
    cfg = SearchConfig(trials=3, iterations=60, episodes=10, sigma0=1.0, sigma_min=0.01, **kw)
    (r,) = run_many([cfg], quadratic, 3)
    err0 = np.linalg.norm(C)  # mu starts at 0
    err = np.linalg.norm(r.final_mu - C, axis=1)
    assert np.all(r.diverged_at == -1)
    assert np.all(err < 0.25 * err0), (kw, err)


@pytest.mark.parametrize("kw", FAMILY, ids=lambda kw: "-".join(map(str, kw.values())))
def test_a_trial_alone_gives_what_it_gives_beside_the_others(kw):
    cfg = SearchConfig(trials=3, iterations=4, episodes=6, sigma0=1.0, seed=11, **kw)
    (full,) = run_many([cfg], quadratic, 3)
    again = merge_trials(cfg, [run_trials([(cfg, [t])], quadratic, 3)[0] for t in (2, 0, 1)])
    for k in ("returns", "mean_return", "mu", "sigma", "diverged_at", "best_theta"):
        assert np.array_equal(getattr(full, k), getattr(again, k), equal_nan=True), k
    assert full.best_return == again.best_return
