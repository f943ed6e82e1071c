"""thrower.search: the estimators, the ask/tell optimizers and the runner."""

import numpy as np
import pytest

from robokit.errors import InputError
from thrower.search import (
    CEM,
    CMAES,
    OPTIMIZERS,
    PGPE,
    PIBB,
    REPS,
    SNES,
    NaturalGradient,
    PolicyGradient,
    PoWER,
    SearchConfig,
    grad_log_normal,
    log_normal,
    make_optimizer,
    merge_trials,
    pg_gradient,
    reps_weights,
    run_many,
    run_trials,
)


def quadratic(th):
    """A smooth stand-in for the throw: R = -|theta - c|^2 (no MuJoCo, fast)."""
    return -np.sum((th - np.linspace(-20, 20, th.shape[1])) ** 2, axis=1)


SMALL = dict(trials=2, iterations=6, episodes=7)


def test_log_normal_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    mu, sig, th = rng.normal(size=4), rng.uniform(0.5, 2, 4), rng.normal(size=4)
    gmu, gsig = grad_log_normal(th, mu, sig)
    h = 1e-6
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        fd_mu = (log_normal(th, mu + e, sig) - log_normal(th, mu - e, sig)) / (2 * h)
        fd_sig = (log_normal(th, mu, sig + e) - log_normal(th, mu, sig - e)) / (2 * h)
        assert gmu[i] == pytest.approx(fd_mu, rel=1e-6)
        assert gsig[i] == pytest.approx(fd_sig, rel=1e-6)


@pytest.mark.parametrize("baseline", ["none", "mean", "optimal"])
def test_gradient_estimator_unbiased_on_quadratic(baseline):
    # J(mu) = E[-|theta - c|^2] = -|mu - c|^2 - D sigma^2: dJ/dmu = -2 (mu - c)
    rng = np.random.default_rng(4)
    d, sigma, n = 3, 0.5, 400000
    mu, c = np.array([0.3, -0.2, 1.0]), np.array([1.0, 0.5, -0.5])
    th = mu + sigma * rng.standard_normal((1, n, d))
    R = -np.sum((th - c) ** 2, axis=-1)
    gmu, gsig = pg_gradient(th, mu[None], np.full((1, d), sigma), R, baseline)
    np.testing.assert_allclose(gmu[0], -2 * (mu - c), atol=0.05 if baseline == "none" else 0.02)
    np.testing.assert_allclose(gsig[0], -2 * sigma, atol=0.1 if baseline == "none" else 0.03)


def test_reps_weights_meet_the_kl_bound():
    rng = np.random.default_rng(0)
    for eps in (0.1, 0.5, 1.0):
        R = rng.normal(0, 100, 25)
        w = reps_weights(R, eps)
        assert w.shape == (25,) and np.all(w > 0) and w.sum() == pytest.approx(1.0, abs=1e-12)
        kl = float(np.sum(w * np.log(w * len(w))))  # KL(weighted || sampled)
        assert kl == pytest.approx(eps, rel=1e-3)  # the bound is active for spread-out returns
        assert np.all(np.diff(w[np.argsort(R)]) >= 0)  # better returns, more weight


def test_each_method_has_its_own_optimizer_class():
    assert OPTIMIZERS == {"pg": PolicyGradient, "natural": NaturalGradient, "reps": REPS,
                          "cmaes": CMAES, "power": PoWER, "pibb": PIBB, "cem": CEM, "snes": SNES,
                          "pgpe": PGPE}
    for method, cls in OPTIMIZERS.items():
        cfg = SearchConfig(method=method, **{**SMALL, "episodes": 8 if method == "pgpe" else 7})
        opt = make_optimizer(cfg, 10)
        assert type(opt) is cls and opt.mu.shape == (2, 10) and opt.sigma.shape == (2, 10)
        live = np.array([True, False])
        th = opt.ask(live)
        n = cfg.episodes
        assert th.shape == (2, n, 10) and np.all(th[1] == 0) and np.any(th[0] != 0)
        opt.tell(th, quadratic(th.reshape(-1, 10)).reshape(2, n), live)
        assert np.all(opt.mu[1] == 0) and np.all(np.isfinite(opt.mu[0]))


def test_natural_gradient_is_the_vanilla_one_scaled_by_sigma_squared():
    # fixed sigma = 10: natural alpha 0.004 is vanilla alpha 0.4 (5.3f), up to rounding
    kw = dict(sigma0=10.0, **SMALL)
    a, b = run_many([SearchConfig(alpha=0.4, **kw),
                     SearchConfig(method="natural", alpha=0.004, **kw)], quadratic, 10)
    np.testing.assert_allclose(a.mu, b.mu, rtol=1e-9, atol=1e-9)


# run_many outputs recorded with the implementation before the ask/tell split (one class, a
# string switch), on the quadratic above: the split changed no number of pg, natural or REPS.
RECORDED = [
    (dict(alpha=0.1, baseline="none", trials=3, seed=5),
     [-53114.56308284874, -12452.817454006543, -1750.2368538147086],
     [73.62344868104387, -252.2534322615656, 499.46669891371357], -715.7122218741366),
    (dict(alpha=0.4, baseline="optimal", learn_sigma=True, alpha_sigma=0.01, trials=2),
     [-9067.95127555185, -3224.294009048355],
     [-42.42647954596857, -37.96538432947889, -22.409279614679548], -941.2794915419192),
    (dict(method="natural", alpha=0.004, trials=2, seed=3),
     [-2327.809269103791, -3093.245462054618],
     [-16.00419214672825, -7.668084249822977, 2.3225511413655013], -750.474431603877),
    (dict(method="reps", epsilon=1.0, trials=2),
     [-802.5316591115734, -2496.7633153442757],
     [-4.3404792101997245, -7.62605495101325, -7.089114708984271], -438.1099467823677),
]


@pytest.mark.parametrize("kw,final,mu0,best", RECORDED)
def test_results_unchanged_from_the_recorded_implementation(kw, final, mu0, best):
    (r,) = run_many([SearchConfig(iterations=6, episodes=7, **kw)], quadratic, 10)
    np.testing.assert_allclose(r.mean_return[:, -1], final, rtol=1e-12)
    np.testing.assert_allclose(r.mu[0, -1, :3], mu0, rtol=1e-12)
    assert r.best_return == pytest.approx(best, rel=1e-12)


CONFIGS = [SearchConfig(alpha=0.1, baseline="none", trials=3, seed=5, iterations=6, episodes=7),
           SearchConfig(alpha=0.4, learn_sigma=True, sigma_min=1.0, **SMALL),
           SearchConfig(method="natural", alpha=0.004, seed=3, **SMALL),
           SearchConfig(method="reps", epsilon=1.0, **SMALL),
           SearchConfig(method="cmaes", seed=1, **SMALL),
           SearchConfig(alpha=1.0, baseline="none", learn_sigma=True, **SMALL)]  # diverges

KEYS = ("returns", "mean_return", "mu", "sigma", "diverged_at", "best_return", "best_theta")


def test_a_trial_alone_gives_what_it_gives_in_the_sweep():
    np.random.seed(1)  # the user's global numpy state must not matter (cma's default uses it)
    full = run_many(CONFIGS, quadratic, 10)
    np.random.seed(2)
    state = np.random.get_state()[1].copy()
    for cfg, f in zip(CONFIGS, full, strict=True):
        parts = [run_trials([(cfg, [t])], quadratic, 10)[0] for t in reversed(range(cfg.trials))]
        m = merge_trials(cfg, parts)
        for k in KEYS:
            assert np.array_equal(np.asarray(getattr(m, k)), np.asarray(getattr(f, k)),
                                  equal_nan=True), (cfg, k)
    assert np.array_equal(state, np.random.get_state()[1])  # and is left alone
    assert np.all(full[-1].diverged_at >= 0)


def test_merge_needs_every_trial_once():
    cfg = CONFIGS[1]
    (p,) = run_trials([(cfg, [0])], quadratic, 10)
    with pytest.raises(InputError, match="each of 0..1 once"):
        merge_trials(cfg, [p])
    with pytest.raises(InputError, match="each of 0..1 once"):
        merge_trials(cfg, [p, p])
    with pytest.raises(InputError, match="outside"):
        run_trials([(cfg, [2])], quadratic, 10)


def test_best_episode_is_the_first_maximum():
    # a flat reward: every episode ties, so the best is trial 0's first episode at iteration 0
    cfg = SearchConfig(**SMALL)
    (r,) = run_many([cfg], lambda th: np.zeros(len(th)), 10)
    first = make_optimizer(cfg, 10).ask(np.ones(2, bool))[0, 0]
    assert r.best_return == 0.0 and np.array_equal(r.best_theta, first)


@pytest.fixture(scope="module")
def task():
    from thrower.task import ThrowTask

    return ThrowTask()


def test_policy_gradient_with_baseline_improves(task):
    cfg = SearchConfig(alpha=0.4, baseline="mean", trials=2, iterations=15, episodes=25)
    (res,) = run_many([cfg], task.rewards, 10)
    m = res.mean_return
    assert np.all(m[:, -3:].mean(axis=1) > 5 * m[:, 0])  # returns are negative: much better
    assert np.all(res.diverged_at == -1)


def test_reps_and_slow_sigma_improve(task):
    cfgs = [SearchConfig(method="reps", epsilon=1.0, trials=1, iterations=12, episodes=25),
            SearchConfig(alpha=0.4, learn_sigma=True, alpha_sigma=0.01, sigma_min=1.0, trials=1,
                         iterations=12, episodes=25)]
    for r in run_many(cfgs, task.rewards, 10):
        assert r.mean_return[0, -1] > 2 * r.mean_return[0, 0]  # returns < 0: better
        assert np.all(r.diverged_at == -1)


def test_divergence_is_detected_and_others_continue():
    def evaluate(th):  # a reward that overflows for large steps
        with np.errstate(over="ignore"):
            return -np.sum(th.astype(float) ** 2, axis=1) * 1e300
    cfgs = [SearchConfig(alpha=1.0, baseline="none", trials=2, iterations=5, episodes=5),
            SearchConfig(method="cmaes", trials=1, iterations=5, episodes=5)]
    res = run_many(cfgs, lambda th: np.where(np.arange(len(th)) < 10, evaluate(th),
                                             -np.sum(th**2, axis=1)), 10)
    assert np.all(res[0].diverged_at >= 0)
    assert np.all(np.isnan(res[0].mean_return[:, -1]))
    assert np.all(res[1].diverged_at == -1) and np.all(np.isfinite(res[1].mean_return))


def test_cmaes_and_reps_improve_on_the_quadratic():
    cfgs = [SearchConfig(method="cmaes", trials=1, iterations=12, episodes=10),
            SearchConfig(method="reps", epsilon=1.0, trials=1, iterations=12, episodes=10)]
    for r in run_many(cfgs, quadratic, 10):
        assert np.all(np.isfinite(r.mean_return))
        assert r.mean_return[0, -1] > 0.5 * r.mean_return[0, 0]


@pytest.mark.parametrize("kw,word", [
    (dict(method="sgd"), "unknown method"), (dict(baseline="x"), "unknown baseline"),
    (dict(alpha=0.0), "alpha"), (dict(alpha_sigma=0.0), "alpha-sigma"),
    (dict(sigma0=-1.0), "sigma0"), (dict(sigma_min=0.0), "sigma-min"),
    (dict(episodes=0), "episodes"), (dict(epsilon=float("nan")), "epsilon"),
    (dict(method="cmaes", episodes=1), "cmaes"), (dict(method="pgpe", episodes=5), "even"),
    (dict(shaping="x"), "unknown shaping"), (dict(elite_fraction=1.5), "elite-fraction"),
    (dict(smoothing=0.0), "smoothing"), (dict(temperature=0.0), "temperature"),
    (dict(power_best=0), "power-best"), (dict(pgpe_baseline_decay=1.0), "pgpe-baseline-decay"),
    (dict(alpha=2e6), "alpha"), (dict(trials=1.5), "trials"), (dict(seed=-1), "seed"),
])
def test_bad_configs_are_refused(kw, word):
    with pytest.raises(InputError, match=word):
        SearchConfig(**kw)
