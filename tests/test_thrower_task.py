"""thrower.task: the physics of a throw (hold, release, flight, kinematics), its convergence,
the model as the single source of truth, determinism, and bad input."""

import math

import mujoco
import numpy as np
import pytest

from robokit.errors import InputError
from robokit.paths import model_path
from thrower import ThrowTask
from thrower.bench import MEAN_POLICIES
from thrower.task import FAST_SUBSTEPS, ThrowConfig, ThrowResult

# the CMA-ES best throw of `thrower homework` on the fast physics (issue 9)
BEST = np.array([16, -16, -654, -765, -1248, -31, -401, -1267, -1677, -937], float)


@pytest.fixture(scope="module")
def task():
    return ThrowTask()


def test_ball_attached_before_release_and_parabola_after(task):
    theta = np.random.default_rng(1).normal(0, 60, (4, 10))
    r = task.rollout(theta)
    l1 = l2 = 1.0
    q = r.q
    hand = np.stack([l1 * np.sin(q[..., 0]) + l2 * np.sin(q[..., 0] + q[..., 1]),
                     l1 * np.cos(q[..., 0]) + l2 * np.cos(q[..., 0] + q[..., 1])], axis=-1)
    rel = task.config.release_step
    err = np.linalg.norm(r.ball_pos[:, :rel + 1] - hand[:, :rel + 1], axis=-1)
    assert err.max() < 0.02  # held by the weld (a soft constraint: ~1 cm lag in fast swings)
    # after release: free flight, the closed-form parabola from the release state, within the
    # integrator's error: semi-implicit Euler with step h lags it by exactly g h t / 2
    g, h, dt = 9.81, task.model.opt.timestep, task.dmp.dt
    for b in range(theta.shape[0]):
        p0, v0 = r.ball_pos[b, rel + 1], r.ball_vel[b, rel + 1]
        t = np.arange(0, 100 - rel - 1) * dt
        x = p0[0] + v0[0] * t
        z = p0[1] + v0[1] * t - 0.5 * g * t**2
        zs = r.ball_pos[b, rel + 1:, 1]
        above = z > -7.9  # before any floor contact
        np.testing.assert_allclose(r.ball_pos[b, rel + 1:, 0][above], x[above], atol=1e-6)
        assert np.all(np.abs(zs - z)[above] <= 0.5 * g * h * t[above] + 1e-6)
        np.testing.assert_allclose(zs[above], (z - 0.5 * g * h * t)[above], atol=1e-6)
        np.testing.assert_allclose(r.ball_vel[b, rel + 1:, 1][above],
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
    assert isinstance(r, ThrowResult)
    d = np.linalg.norm(r.ball_final[0] - [2, 1])
    assert a[0] == pytest.approx(-1e4 * d**2 - 1e-4 * r.effort[0])
    for k in ("time", "q", "qd", "u", "q_des", "qd_des", "ball_pos", "ball_vel"):
        assert getattr(r, k).shape[:2] == (1, 100)
    # the fast physics: one simulation, so the reward is exactly that of its trajectory
    fast = ThrowTask(physics="fast").rollout(np.zeros((1, 10)))
    np.testing.assert_array_equal(fast.ball_final, fast.ball_pos[:, -1])
    d = np.linalg.norm(fast.ball_pos[0, -1] - [2, 1])
    assert fast.reward[0] == pytest.approx(-1e4 * d**2 - 1e-4 * np.sum(fast.u ** 2))


def test_thread_count_and_batch_split_determinism():
    th = np.random.default_rng(2).normal(0, 30, (12, 10))
    one = ThrowTask(threads=1).rewards(th)
    two = ThrowTask(threads=2).rewards(th)
    split = np.concatenate([ThrowTask(threads=2).rewards(th[:5]),
                            ThrowTask(threads=2).rewards(th[5:])])
    assert np.array_equal(one, two) and np.array_equal(one, split)


@pytest.mark.parametrize("physics", ["accurate", "fast"])
def test_rewards_split_over_threads_are_the_same_bits(physics, monkeypatch):
    """100 throws: one part (threads=1), two and three parts, and rollout()'s returns (the
    fast physics is not split by default: here it is, to check it could be)."""
    th = np.random.default_rng(5).normal(0, 30, (100, 10))
    if physics == "fast":
        monkeypatch.setattr(ThrowTask, "_parts", _split_anyway)
    one = ThrowTask(physics=physics, threads=1)
    assert len(one._parts(100)) == 1
    ref = one.rewards(th)
    for threads in (2, 3):
        task = ThrowTask(physics=physics, threads=threads)
        assert len(task._parts(100)) == threads
        assert np.array_equal(task.rewards(th), ref)
        assert np.array_equal(task.rewards(th), ref)  # again, on the kept backends
    assert np.array_equal(ThrowTask(physics=physics, threads=2).rollout(th).returns, ref)
    assert len(ThrowTask(threads=8)._parts(100)) == 3  # at least PART_ROWS throws a part


def _split_anyway(self, b):
    k = max(1, min(self.config.threads or 2, b // 32))
    bounds = np.linspace(0, b, k + 1).round().astype(int)
    return [slice(int(lo), int(hi)) for lo, hi in zip(bounds[:-1], bounds[1:], strict=True)]


def test_a_failing_part_stops_the_others_and_raises(monkeypatch):
    from thrower import physics as ph

    real = ph.CpuBackend.run
    seen = []

    def run(self, run, key, control, qpos0, qvel0, spec):
        seen.append(control.shape[0])
        if len(seen) == 1:
            raise RuntimeError("part failed")
        return real(self, run, key, control, qpos0, qvel0, spec)

    monkeypatch.setattr(ph.CpuBackend, "run", run)
    task = ThrowTask(threads=2)
    with pytest.raises(RuntimeError, match="part failed"):
        task.rewards(np.zeros((100, 10)))
    assert all(b.stop is None for b in task._part_backends)  # ready for the next call
    monkeypatch.setattr(ph.CpuBackend, "run", real)
    assert np.isfinite(task.rewards(np.zeros((100, 10)))).all()


def test_a_stopped_backend_gives_up_at_its_next_chunk():
    import threading

    from thrower import physics as ph

    task = ThrowTask(physics="fast", threads=1)
    backend = ph.CpuBackend(threads=1)
    backend.stop = threading.Event()
    backend.stop.set()
    q, qd = task.dmp.rollout(np.zeros((2, 10)))
    with pytest.raises(ph.Stopped):
        task._scored(q, qd, backend)


def test_unstable_weights_are_flagged_not_crashing(task):
    r = task.rewards(np.full((2, 10), 1e9))
    assert np.all(np.isneginf(r) | (r < -1e10))


def test_rollout_desired_matches_rollout(task):
    th = np.random.default_rng(5).normal(0, 20, (3, 10))
    q, qd = task.dmp.rollout(th)
    a, b = task.rollout(th), task.rollout_desired(q, qd)
    np.testing.assert_array_equal(a.reward, b.reward)


# ---------------------------------------------------------------- convergence (issues 9, 17)
def _throws():
    rng = np.random.default_rng(7)
    mus = np.array([MEAN_POLICIES[k] for k in ("cmaes", "reps_eps1", "d_alpha0.4_baseline")])
    return np.concatenate([BEST[None], mus, mus[:1] + rng.normal(0, 10, (3, 10)),
                           rng.normal(0, 100, (4, 10))])


@pytest.fixture(scope="module")
def reference():
    return ThrowTask(physics="reference", threads=2).rollout(_throws())


def test_reference_is_converged(reference):
    """RK4 at 32 substeps agrees with RK4 at 64: the reference is converged (two runs of a
    fourth-order integrator a factor 2 apart, so the error of the 32-substep run is about
    1/15 of their difference)."""
    fine = ThrowTask(physics="reference", substeps=64, threads=2).rollout(_throws())
    assert np.linalg.norm(reference.ball_final - fine.ball_final, axis=1).max() < 1e-6  # [m]
    np.testing.assert_allclose(reference.reward, fine.reward, rtol=1e-5)
    np.testing.assert_allclose(reference.effort, fine.effort, rtol=1e-5)
    assert reference.physics == "reference" and not reference.unstable.any()
    np.testing.assert_array_equal(reference.ball_final, reference.ball_pos[:, -1])


def test_default_physics_meets_the_accuracy(reference):
    """Issue 17: at the default physics the landing point is within 2 mm of the converged
    reference and the reward within 1 %; the fast physics is centimetres off."""
    r = ThrowTask(threads=2).rollout(_throws())
    err = np.linalg.norm(r.ball_final - reference.ball_final, axis=1)
    assert err.max() < 2e-3, err
    rel = np.abs(r.reward / reference.reward - 1)
    assert rel.max() < 1e-2, rel
    assert np.abs(r.effort / reference.effort - 1).max() < 1e-2
    fast = ThrowTask(physics="fast", threads=2).rollout(_throws())
    assert np.linalg.norm(fast.ball_final - reference.ball_final, axis=1).min() > 1e-2
    # the effort of one first-order run is 10-30 % low for good throws (issue 17): extrapolating the
    # effort itself does not remove that, extrapolating the states does
    assert np.abs(fast.effort[:2] / reference.effort[:2] - 1).min() > 0.1


def _by_hand(task, model, sub, q_des, qd_des, start, stop, qpos0=None, qvel0=None):
    """A plain mj_step loop: from the keyframe (or the state given) over control steps
    start..stop at ``sub`` substeps, the PD's control held per step; samples (stop-start+1)."""
    d = mujoco.MjData(model)
    p, eq, rel = task.params, task._eq, task.config.release_step
    qp, qv = [], []
    mujoco.mj_resetDataKeyframe(model, d, task._key)
    if qpos0 is not None:
        d.qpos[:], d.qvel[:] = qpos0, qvel0
    qp.append(d.qpos.copy())
    qv.append(d.qvel.copy())
    for k in range(start, stop):
        d.ctrl[task._act] = p.kp * q_des[k] + p.kd * qd_des[k]
        d.eq_active[eq] = k < rel
        for _ in range(sub):
            mujoco.mj_step(model, d)
        qp.append(d.qpos.copy())
        qv.append(d.qvel.copy())
    return np.array(qp), np.array(qv)


def test_accurate_scheme_by_hand():
    """The default's trajectories are one plain MuJoCo run at 4 substeps. Its effort and landing
    point come from: the states of that run and one at 2 substeps Richardson-extrapolated up to
    4 control steps before the release; RK4 over those 4 steps from the extrapolated state; the
    closed-form flight from RK4's release state; and after the release, the states of runs at 2
    and 1 substeps from that release state, extrapolated. Rebuilt here with mj_step loops."""
    th = _throws()[:3]
    acc = ThrowTask(threads=1)
    assert [(g.run.substeps, g.start, g.stop) for g in acc.legs] == [
        (4, 0, 46), (2, 0, 46), (5, 46, 50), (2, 50, 99), (1, 50, 99)]
    assert acc.legs[2].run.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    fine = ThrowTask(physics="fast", substeps=4, threads=1).rollout(th)
    r = acc.rollout(th)
    for k in ("q", "qd", "u", "ball_pos", "ball_vel", "state_qpos", "state_qvel"):
        np.testing.assert_array_equal(getattr(r, k), getattr(fine, k))
    np.testing.assert_array_equal(acc.rewards(th), r.returns)  # without the trajectory run
    q_des, qd_des = acc.dmp.rollout(th)
    m, dt, p = acc.model, acc.dmp.dt, acc.params

    def copy(sub, rk4=False):
        c = ThrowTask(physics="fast", substeps=sub).model
        if rk4:
            c.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        return c

    quat = slice(acc._ball_q + 3, acc._ball_q + 7)
    ball, effort = [], []
    for i in range(len(th)):
        a = _by_hand(acc, m, 4, q_des[i], qd_des[i], 0, 46)
        b = _by_hand(acc, copy(2), 2, q_des[i], qd_des[i], 0, 46)
        qp, qv = 2 * a[0] - b[0], 2 * a[1] - b[1]
        qp[:, quat] /= np.linalg.norm(qp[:, quat], axis=-1, keepdims=True)
        wp, wv = _by_hand(acc, copy(5, rk4=True), 5, q_des[i], qd_des[i], 46, 50, qp[-1], qv[-1])
        c = _by_hand(acc, copy(2), 2, q_des[i], qd_des[i], 50, 99, wp[-1], wv[-1])
        e = _by_hand(acc, copy(1), 1, q_des[i], qd_des[i], 50, 99, wp[-1], wv[-1])
        qpos = np.concatenate([qp, wp[1:], (2 * c[0] - e[0])[1:]])
        qvel = np.concatenate([qv, wv[1:], (2 * c[1] - e[1])[1:]])
        u = (p.kp * (q_des[i] - qpos[:, acc._arm_q]) + p.kd * (qd_des[i] - qvel[:, acc._arm_v]))
        effort.append(np.sum(u**2))
        # the landing point: a parabola in the release state (x linear in time, z with -g/2)
        t = (acc.dmp.steps - 1 - 50) * dt
        p0 = wp[-1, [acc._ball_q, acc._ball_q + 2]]
        v0 = wv[-1, [acc._ball_v, acc._ball_v + 2]]
        ball.append(p0 + v0 * t + 0.5 * np.array([0, -9.81]) * t**2)
    np.testing.assert_allclose(r.effort, effort, rtol=1e-9)
    np.testing.assert_allclose(r.ball_final, ball, rtol=0, atol=1e-9)
    assert r.physics == "accurate" and fine.physics == "fast"


def test_accurate_with_a_release_inside_the_window_or_at_the_end():
    """Empty legs (the release before WINDOW steps, or at the last step) still score."""
    th = _throws()[:2]
    for rel in (2, 99):
        r = ThrowTask(release_step=rel).rollout(th)
        assert np.all(np.isfinite(r.reward)) and not r.unstable.any()
        want = ThrowTask(physics="reference", release_step=rel).rollout(th)
        assert np.linalg.norm(r.ball_final - want.ball_final, axis=1).max() < 5e-3


# ---------------------------------------------------------------- the model is the truth
def test_parameters_come_from_the_model():
    m = mujoco.MjModel.from_xml_path(str(model_path("thrower", "scene.xml")))
    p = ThrowTask().params
    a = m.actuator("shoulder")
    assert p.kp == -a.biasprm[1] == 1400.0 and p.kd == -a.biasprm[2] == pytest.approx(
        2 * math.sqrt(1400))
    assert p.timestep == m.opt.timestep and p.substeps == round(0.01 / m.opt.timestep) == 4
    assert ThrowTask(physics="reference").params.substeps == 32
    site = m.site("target").pos
    assert p.target == (site[0], site[2]) == (2.0, 1.0)
    assert p.gravity_compensation and p.torque_limit is None
    assert ThrowTask(physics="fast").params.substeps == FAST_SUBSTEPS


def test_overrides_are_applied_through_the_spec():
    t = ThrowTask(kp=2000.0, gravity_compensation=False, torque_limit=300.0, substeps=6,
                  target=(1.5, 0.5))
    m, p = t.model, t.params
    for j in ("shoulder", "elbow"):
        a = m.actuator(j)
        np.testing.assert_allclose(a.biasprm[:3], [0, -2000.0, -2 * math.sqrt(2000.0)])
        assert m.actuator_forcelimited[a.id] and tuple(m.actuator_forcerange[a.id]) == (-300, 300)
    assert np.all(m.body_gravcomp[[m.body("upper_arm").id, m.body("forearm").id]] == 0)
    assert p.kp == 2000.0 and p.torque_limit == 300.0 and not p.gravity_compensation
    assert m.opt.timestep == pytest.approx(0.01 / 6) and p.substeps == 6
    np.testing.assert_array_equal(t.target, [1.5, 0.5])
    assert ThrowTask(kd=10.0).params.kd == 10.0 and ThrowTask(kd=10.0).params.kp == 1400.0
    r = t.rollout(np.random.default_rng(0).normal(0, 300, 10))
    assert np.abs(r.u).max() <= 300.0


@pytest.mark.parametrize("kw", [{}, {"kp": 3000.0}])
def test_home_keyframe_holds_its_pose(kw):
    m = ThrowTask(**kw).model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.keyframe("home").id)
    mujoco.mj_forward(m, d)
    assert np.abs(d.actuator_force).max() < 1e-9
    q0 = d.qpos.copy()
    for _ in range(200):
        mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos, q0, rtol=0, atol=1e-9)


# ---------------------------------------------------------------- bad input (issue 11)
@pytest.mark.parametrize("kw,words", [
    ({"target": (1.0,)}, ["target", "two finite numbers", "(1.0,)"]),
    ({"target": (1.0, np.nan)}, ["target"]),
    ({"substeps": 2.5}, ["--substeps", "integer", "2.5"]),
    ({"substeps": True}, ["--substeps", "integer"]),
    ({"substeps": 0}, ["--substeps", ">= 1"]),
    ({"substeps": 2}, ["accurate", ">= 3", "fast"]),
    ({"substeps_": 4}, ["unknown ThrowTask setting", "'substeps_'", "valid:", "substeps"]),
    ({"kp": float("nan")}, ["kp", "> 0"]),
    ({"kd": -1.0}, ["kd", ">= 0"]),
    ({"torque_limit": 0.0}, ["--torque-limit", "> 0"]),
    ({"release_step": 100}, ["release_step", "1..99"]),
    ({"release_step": 50.5}, ["release-step", "integer"]),
    ({"release_step": 0}, ["release-step", ">= 1"]),
    ({"backend": "gpu"}, ["backend", "cpu", "warp"]),
    ({"measure": "farthest"}, ["unknown measure", "final"]),
    ({"physics": "exact"}, ["unknown physics", "accurate", "fast", "reference"]),
    ({"threads": -1}, ["threads", ">= 0"]),
    ({"gravity_compensation": "yes"}, ["gravity_compensation"]),
])
def test_bad_settings_raise_input_error(kw, words):
    with pytest.raises(InputError) as exc:
        ThrowTask(**kw)
    assert all(w in str(exc.value) for w in words), str(exc.value)


def test_config_and_keywords_are_exclusive():
    with pytest.raises(InputError, match="not both"):
        ThrowTask(ThrowConfig(), kp=1.0)
    with pytest.raises(InputError, match="ThrowConfig"):
        ThrowTask({"kp": 1.0})


@pytest.mark.parametrize("theta,words", [
    (np.zeros((2, 5)), ["(2, 5)", "(10,)", "(B, 10)"]),
    (np.zeros(9), ["(9,)"]),
    (np.zeros((0, 10)), ["(0, 10)", "B >= 1"]),
    (np.zeros((1, 1, 10)), ["(1, 1, 10)"]),
    (np.r_[np.zeros(9), np.nan], ["non-finite"]),
    ("ten", ["numbers"]),
])
def test_bad_theta_messages_say_the_shape(task, theta, words):
    with pytest.raises(InputError) as exc:
        task.rewards(theta)
    assert all(w in str(exc.value) for w in words), str(exc.value)


def test_bad_desired_trajectories(task):
    with pytest.raises(InputError, match=r"\(B, 100, 2\)"):
        task.rollout_desired(np.zeros((1, 99, 2)), np.zeros((1, 99, 2)))
    q = np.zeros((1, 100, 2))
    q[0, 3, 1] = np.nan
    with pytest.raises(InputError, match="non-finite"):
        task.rollout_desired(q, np.zeros_like(q))


def test_target_measures_by_hand():
    # a low target (x, z) = (2, -2): most random throws come down through its height
    th = np.random.default_rng(4).normal(0, 300, (40, 10))
    tgt = np.array([2.0, -2.0])
    final, closest, height = (ThrowTask(physics="fast", measure=m, target=tuple(tgt), threads=1
                                        ).rollout(th) for m in ("final", "closest", "height"))
    rel, crossings = 50, 0
    for i in range(len(th)):
        d = final.ball_pos[i] - tgt
        assert final.distance[i] == pytest.approx(np.linalg.norm(d[-1]))
        assert closest.distance[i] == pytest.approx(np.linalg.norm(d[rel:], axis=1).min())
        z = d[rel:, 1]
        cross = np.flatnonzero((z[:-1] > 0) & (z[1:] <= 0))
        if cross.size:  # linear interpolation of x where the ball comes down through z = -2
            k = cross[-1]
            s = z[k] / (z[k] - z[k + 1])
            x = d[rel + k, 0] + s * (d[rel + k + 1, 0] - d[rel + k, 0])
            assert height.distance[i] == pytest.approx(abs(x))
            crossings += 1
        else:
            assert height.distance[i] == pytest.approx(np.linalg.norm(d[-1]))
    assert np.all(closest.distance <= final.distance)
    assert 5 <= crossings < len(th)  # both branches are exercised


def test_chunked_rollouts_are_bit_identical(monkeypatch):
    from thrower import physics

    th = np.random.default_rng(3).normal(0, 30, (11, 10))
    whole = ThrowTask(threads=2).rollout(th)
    monkeypatch.setattr(physics, "CHUNK", 4)
    parts = ThrowTask(threads=2).rollout(th)
    for k in ("reward", "ball_final", "effort", "state_qpos", "unstable"):
        np.testing.assert_array_equal(getattr(whole, k), getattr(parts, k))


_CHILD = """
import signal, sys
import numpy as np
signal.signal(signal.SIGINT, signal.default_int_handler)
from robokit.mujoco_warnings import quiet_mujoco
from thrower import ThrowTask
quiet_mujoco()  # the CLI's Python warning handler
task = ThrowTask(physics="fast", threads=2)
th = np.random.default_rng(0).normal(0, 3e4, (300, 10))  # unstable: MuJoCo warns
task.rewards(th[:2])
print("ready", flush=True)
try:
    while True:
        task.rewards(th)
except KeyboardInterrupt:
    sys.exit(130)
"""


def test_sigint_during_unstable_rollouts_is_a_clean_interrupt():
    """Issue 19: a SIGINT while MuJoCo warns inside Batch.rollout raised KeyboardInterrupt in
    the Python warning callback, which cannot cross MuJoCo's C code: `libc++abi: terminating`,
    status 134. The rollouts use a native no-op handler; the signal lands between chunks."""
    import signal
    import subprocess
    import sys
    import time

    for delay in (0.3, 1.1):
        p = subprocess.Popen([sys.executable, "-c", _CHILD], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        assert p.stdout.readline().strip() == "ready"
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        assert p.returncode == 130 and "terminating" not in err, (p.returncode, err)


def test_a_state_that_ran_away_is_flagged_unstable():
    """physics.sampled: MuJoCo's warnings, a NaN or inf anywhere, a speed over 1e6, each alone."""
    from thrower.physics import sampled

    qpos, qvel = np.zeros((6, 5, 9)), np.zeros((6, 5, 8))
    qpos[1, 2, 4] = np.nan
    qpos[2, 4, 0] = -np.inf
    qvel[3, 1, 7] = -2e6
    qvel[4, 3, 2] = np.nan
    qpos[5, 3, :2] = (np.inf, -np.inf)  # a sum of +inf and -inf is NaN: still flagged
    flags = sampled(qpos, qvel, np.zeros(6)).unstable
    np.testing.assert_array_equal(flags, [False, True, True, True, True, True])
    assert sampled(qpos[:1], qvel[:1], np.ones(1)).unstable.all()  # MuJoCo's warning
    qvel[0, 0, 0] = 1e6  # the bound itself holds
    assert not sampled(qpos[:1], qvel[:1], np.zeros(1)).unstable.any()


def test_threads_leave_the_users_warning_handler_in_place():
    """rewards()'s parts turn MuJoCo's warnings off in overlapping blocks, one per thread; the
    user's Python handler is back afterwards, whatever order the threads left in."""
    import threading

    import mujoco

    from robokit.mujoco_warnings import native_warnings_off

    def mine(msg):
        pass

    mujoco.set_mju_user_warning(mine)
    try:
        ThrowTask(physics="fast", threads=2).rewards(np.zeros((100, 10)))
        assert mujoco.get_mju_user_warning() is mine
        inside, go = threading.Barrier(3), threading.Event()

        def hold():
            with native_warnings_off():
                inside.wait()
                go.wait()

        workers = [threading.Thread(target=hold) for _ in range(2)]
        for w in workers:
            w.start()
        inside.wait()
        assert mujoco.get_mju_user_warning() is not mine  # off while any block is open
        go.set()
        for w in workers:
            w.join()
        assert mujoco.get_mju_user_warning() is mine
    finally:
        mujoco.set_mju_user_warning(None)
