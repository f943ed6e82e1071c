import json

import mujoco
import numpy as np
import pytest

from robokit.errors import InputError
from tests.conftest import run_cli
from thrower import DMP, ThrowTask, desired_trajectory
from thrower.search import SearchConfig, grad_log_normal, log_normal, pg_gradient, run_many


@pytest.fixture(scope="module")
def task():
    return ThrowTask()


def test_zero_weights_stay_at_goal():
    q, qd = desired_trajectory(np.zeros(10))
    assert q.shape == (100, 2) and qd.shape == (100, 2)
    np.testing.assert_allclose(q, np.broadcast_to([-np.pi, 0.0], (100, 2)))
    np.testing.assert_allclose(qd, 0.0)
    qb, _ = desired_trajectory(np.zeros((3, 10)))
    assert qb.shape == (3, 100, 2)


def test_dmp_follows_the_recursion_by_hand():
    dmp = DMP()
    w = np.arange(10.0) * 7 - 20
    q, qd = desired_trajectory(w)
    n = 5
    c = np.exp(-8 / 3 * np.arange(n) / (n - 1))
    h = np.empty(n)
    h[:-1] = 0.5 / (0.65 * np.diff(c) ** 2)
    h[-1] = h[-2]
    g = np.array([-np.pi, 0.0])
    x, qq, vv = 1.0, g.copy(), np.zeros(2)
    for k in range(3):
        psi = np.exp(-h * (x - c) ** 2)
        f = np.array([x * psi @ w[j * 5:(j + 1) * 5] / psi.sum() for j in range(2)])
        acc = 25 * (25 / 4 * (g - qq) - vv) + f
        vv = vv + acc * 0.01
        qq = qq + vv * 0.01
        x = x - 8 / 3 * x * 0.01
        np.testing.assert_allclose(q[k + 1], qq, rtol=1e-12)
        np.testing.assert_allclose(qd[k + 1], vv, rtol=1e-12)
    assert dmp.n_weights == 10


def test_dmp_imitation_recovers_weights():
    dmp = DMP()
    w = np.random.default_rng(0).normal(0, 50, 10)
    q, _ = desired_trajectory(w)
    np.testing.assert_allclose(dmp.imitate(q), w, rtol=1e-5, atol=1e-4)


def test_bad_weights():
    with pytest.raises(InputError):
        desired_trajectory(np.zeros(9))


def test_ball_attached_before_release_and_parabola_after(task):
    theta = np.random.default_rng(1).normal(0, 60, (4, 10))
    r = task.rollout(theta)
    l1 = l2 = 1.0
    q = r["q"]
    hand = np.stack([l1 * np.sin(q[..., 0]) + l2 * np.sin(q[..., 0] + q[..., 1]),
                     l1 * np.cos(q[..., 0]) + l2 * np.cos(q[..., 0] + q[..., 1])], axis=-1)
    rel = task.config.release_step
    err = np.linalg.norm(r["ball_pos"][:, :rel + 1] - hand[:, :rel + 1], axis=-1)
    assert err.max() < 0.02  # held by the weld (a soft constraint: ~1 cm lag in fast swings)
    # after release: free flight, the closed-form parabola from the release state, within the
    # integrator's error: semi-implicit Euler with step h lags it by exactly g h t / 2
    g, h = 9.81, task.model.opt.timestep
    for b in range(theta.shape[0]):
        p0, v0 = r["ball_pos"][b, rel + 1], r["ball_vel"][b, rel + 1]
        t = np.arange(0, 100 - rel - 1) * 0.01
        x = p0[0] + v0[0] * t
        z = p0[1] + v0[1] * t - 0.5 * g * t**2
        zs = r["ball_pos"][b, rel + 1:, 1]
        above = z > -7.9  # before any floor contact
        np.testing.assert_allclose(r["ball_pos"][b, rel + 1:, 0][above], x[above], atol=1e-6)
        assert np.all(np.abs(zs - z)[above] <= 0.5 * g * h * t[above] + 1e-6)
        np.testing.assert_allclose(zs[above], (z - 0.5 * g * h * t)[above], atol=1e-6)
        np.testing.assert_allclose(r["ball_vel"][b, rel + 1:, 1][above],
                                   (v0[1] - g * t)[above], atol=1e-6)


def test_forward_kinematics_convention():
    m = ThrowTask().model
    d = mujoco.MjData(m)
    d.qpos[:2] = (0.3, 0.5)
    mujoco.mj_kinematics(m, d)
    hand = d.site("hand").xpos
    np.testing.assert_allclose(hand[[0, 2]], [np.sin(0.3) + np.sin(0.8), np.cos(0.3) + np.cos(0.8)],
                               atol=1e-12)


def test_zero_theta_reward_reproducible(task):
    a = task.rewards(np.zeros((1, 10)))
    b = ThrowTask().rewards(np.zeros((1, 10)))
    assert np.isfinite(a[0]) and a[0] == b[0]
    r = task.rollout(np.zeros((1, 10)))
    d = np.linalg.norm(r["ball_pos"][0, -1] - [2, 1])
    assert a[0] == pytest.approx(-1e4 * d**2 - 1e-4 * np.sum(r["u"] ** 2))
    for k in ("time", "q", "qd", "u", "q_des", "qd_des", "ball_pos", "ball_vel"):
        assert r[k].shape[:2] == (1, 100)


def test_thread_count_and_batch_split_determinism():
    th = np.random.default_rng(2).normal(0, 30, (12, 10))
    one = ThrowTask(threads=1).rewards(th)
    two = ThrowTask(threads=2).rewards(th)
    split = np.concatenate([ThrowTask(threads=2).rewards(th[:5]),
                            ThrowTask(threads=2).rewards(th[5:])])
    assert np.array_equal(one, two) and np.array_equal(one, split)


def test_unstable_weights_are_flagged_not_crashing(task):
    r = task.rewards(np.full((2, 10), 1e9))
    assert np.all(np.isneginf(r) | (r < -1e10))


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


def test_policy_gradient_with_baseline_improves(task):
    cfg = SearchConfig(alpha=0.4, baseline="mean", trials=2, iterations=15, episodes=25)
    (res,) = run_many([cfg], task.rewards, 10)
    m = res["mean_return"]
    assert np.all(m[:, -3:].mean(axis=1) > 5 * m[:, 0])  # returns are negative: much better
    assert np.all(res["diverged_at"] == -1)


def test_divergence_is_detected_and_others_continue():
    def evaluate(th):  # a reward that overflows for large steps
        with np.errstate(over="ignore"):
            return -np.sum(th.astype(float) ** 2, axis=1) * 1e300
    cfgs = [SearchConfig(alpha=1.0, baseline="none", trials=2, iterations=5, episodes=5),
            SearchConfig(method="cmaes", trials=1, iterations=5, episodes=5)]
    res = run_many(cfgs, lambda th: np.where(np.arange(len(th)) < 10, evaluate(th),
                                             -np.sum(th**2, axis=1)), 10)
    assert np.all(res[0]["diverged_at"] >= 0)
    assert np.all(res[1]["diverged_at"] == -1) and np.all(np.isfinite(res[1]["mean_return"]))


def test_cmaes_and_reps_run(task):
    cfgs = [SearchConfig(method="cmaes", trials=1, iterations=4, episodes=10),
            SearchConfig(method="reps", trials=1, iterations=4, episodes=10)]
    for r in run_many(cfgs, task.rewards, 10):
        assert np.all(np.isfinite(r["mean_return"]))


def test_cli_rollout_and_bad_input(tmp_path):
    r = run_cli("thrower", "rollout", "--json", check=True)
    out = json.loads(r.stdout)
    assert out["reward"] < 0 and len(out["ball_final"]) == 2
    for args, word in ((["rollout", "--theta", "1,2,3"], "10 values"),
                       (["rollout", "--theta", "1,2,3,4,5,6,7,8,9,nan"], "non-finite"),
                       (["train", "--out", str(tmp_path), "--method", "sgd"], "unknown method"),
                       (["train", "--out", str(tmp_path), "--alpha", "0"], "alpha"),
                       (["train", "--out", str(tmp_path), "--learn-sigma", "--sigma-min", "0"],
                        "sigma_min")):
        res = run_cli("thrower", *args)
        assert res.returncode == 2 and word in res.stderr and "Traceback" not in res.stderr


def test_cli_homework_small(tmp_path):
    out = tmp_path / "hw"
    run_cli("thrower", "homework", "--out", str(out), "--trials", "2", "--iterations", "3",
            "--episodes", "5", check=True)
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["configurations"]) >= 5
    for name in ("b_no_baseline.png", "c_baseline.png", "d_learning_rates.png",
                 "e_learned_sigma.png", "compare_methods.png", "curves.npz", "best_theta.json"):
        assert (out / name).stat().st_size > 0
    r = run_cli("thrower", "rollout", "--from", str(out), "--json", check=True)
    assert json.loads(r.stdout)["reward"] == pytest.approx(summary["best"]["return"], rel=1e-9)


def test_exploration_comparison_runs(task):
    from thrower.exploration import compare, matched_noise

    s = matched_noise(task, 10.0, np.random.default_rng(0))
    assert 0 < s < 1
    r = compare(task, iterations=3, episodes=8, trials=1)
    for c in r["curves"].values():
        assert c.shape == (1, 3) and np.all(np.isfinite(c))


def test_rollout_desired_matches_rollout(task):
    th = np.random.default_rng(5).normal(0, 20, (3, 10))
    q, qd = task.dmp.rollout(th)
    a, b = task.rollout(th), task.rollout_desired(q, qd)
    np.testing.assert_array_equal(a["reward"], b["reward"])


def test_reps_and_slow_sigma_improve(task):
    cfgs = [SearchConfig(method="reps", epsilon=1.0, trials=1, iterations=12, episodes=25),
            SearchConfig(alpha=0.4, learn_sigma=True, alpha_sigma=0.01, sigma_min=1.0, trials=1,
                         iterations=12, episodes=25)]
    for r in run_many(cfgs, task.rewards, 10):
        assert r["mean_return"][0, -1] > 2 * r["mean_return"][0, 0]  # returns < 0: better
        assert np.all(r["diverged_at"] == -1)
    with pytest.raises(InputError):
        SearchConfig(alpha_sigma=0.0)
