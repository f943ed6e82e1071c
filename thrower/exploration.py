"""5.4a: exploration in parameter space against exploration in action space.

Both explorers use the same update: REPS weights (KL bound epsilon) on the episode returns.

* parameter space: theta_i ~ N(mu, sigma^2 I) once per episode; mu <- sum_i w_i theta_i.
* action space: white Gaussian noise added to the commanded position at every control step
  (the PD turns it into torque noise Kp * eps), around the DMP trajectory of mu; the
  reward-weighted average of the perturbed trajectories is projected back onto the DMP by
  least squares (DMP.imitate), giving the new mu.

The per-step noise is scaled so both perturb the commanded trajectory by the same RMS at the
start, so the comparison is of where the exploration goes, not how much of it there is.

Beside the learning curves, :func:`measure` records at mu = 0 what explains them: the spread
of the landing point and of the returns under either noise, and the fraction of the
action-noise energy that lies in the span of the DMP weights (the DMP's desired trajectory is
linear in its weights, so that span is the column space of one matrix): only that part can be
credited to anything the policy can learn; the projection back onto the DMP discards the rest.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from robokit.config import check_fields, option
from thrower.search import SearchConfig, reps_weights
from thrower.task import ThrowConfig, ThrowTask


@dataclass(frozen=True)
class ExploreConfig:
    """The 5.4a experiment: both explorers, the same REPS update, matched noise."""

    trials: int = option(5, help="independent trials")
    iterations: int = option(60, help="iterations per trial")
    episodes: int = option(25, help="episodes (rollouts) per iteration and explorer")
    sigma: float = option(10.0, unit="weight units", low=0, low_open=True, high=1e4,
                          help="parameter-space noise std per weight (at most 1e4: weights "
                               "drawn with a larger std make the throws unstable); the "
                               "action-space noise per step is matched to it")
    epsilon: float = option(1.0, unit="nats", help="KL bound of the REPS update of both explorers")
    seed: int = option(0, help="master seed (>= 0): the noise match draws from "
                               "SeedSequence(seed).spawn(trials + 2)[0], trial i from [i + 1], the "
                               "measurements at mu = 0 from [trials + 1]")
    probe: int = option(200, integer=True, low=2, high=100_000,
                        help="episodes per explorer for the measurements at mu = 0 (landing "
                             "spread, return spread, noise energy in the DMP's span)")

    def __post_init__(self):
        check_fields(self)
        SearchConfig(trials=self.trials, iterations=self.iterations, episodes=self.episodes,
                     seed=self.seed, epsilon=self.epsilon)  # the same checks and messages

    def seeds(self) -> tuple[np.random.SeedSequence, list[np.random.SeedSequence]]:
        """(the noise match's seed, one seed per trial)."""
        noise, *trials = np.random.SeedSequence(self.seed).spawn(self.trials + 1)
        return noise, trials

    def measure_seed(self) -> np.random.SeedSequence:
        """The measurements' seed (a further child: the others do not change)."""
        return np.random.SeedSequence(self.seed).spawn(self.trials + 2)[-1]


def matched_noise(task: ThrowTask, sigma: float, rng: np.random.Generator, n: int = 200) -> float:
    """Per-step std [rad] whose RMS perturbation of q_des equals that of N(0, sigma^2) weights."""
    q0, _ = task.dmp.rollout(np.zeros((1, task.dmp.n_weights)))
    q, _ = task.dmp.rollout(rng.normal(0, sigma, (n, task.dmp.n_weights)))
    return float(np.sqrt(np.mean((q - q0) ** 2)))


def dmp_span(task: ThrowTask) -> np.ndarray:
    """Orthonormal basis (2 (steps - 1), n_weights) of the desired-trajectory deviations the DMP
    weights can produce (the start sample, fixed, left out)."""
    dmp = task.dmp
    q0, _ = dmp.rollout(np.zeros((1, dmp.n_weights)))
    q, _ = dmp.rollout(np.eye(dmp.n_weights))
    basis, _ = np.linalg.qr((q - q0)[:, 1:].reshape(dmp.n_weights, -1).T)
    return basis


def energy_in_span(basis: np.ndarray, eps: np.ndarray) -> float:
    """Fraction of the energy of the perturbations ``eps`` (B, steps, 2) in the span ``basis``."""
    flat = eps[:, 1:].reshape(len(eps), -1)
    return float(np.sum((flat @ basis) ** 2) / np.sum(flat ** 2))


def _spread_mm(pos: np.ndarray) -> float:
    """RMS distance of the points (B, 2) [m] from their mean, in mm."""
    return float(1e3 * np.sqrt(np.mean(np.sum((pos - pos.mean(0)) ** 2, axis=1))))


def measure(task: ThrowTask, cfg: ExploreConfig, action_noise: float) -> dict:
    """At mu = 0, ``cfg.probe`` episodes of each noise: the landing point's spread [mm], the
    returns' mean and std, and the action noise's energy in the DMP's span."""
    dmp, n = task.dmp, cfg.probe
    rng = np.random.default_rng(cfg.measure_seed())
    rp = task.rollout(cfg.sigma * rng.standard_normal((n, dmp.n_weights)))
    q, qd = dmp.rollout(np.zeros((1, dmp.n_weights)))
    eps = action_noise * rng.standard_normal((n, dmp.steps, 2))
    eps[:, 0] = 0.0
    ra = task.rollout_desired(q + eps, np.broadcast_to(qd, eps.shape))
    out: dict = {"episodes": n, "n_weights": dmp.n_weights,
                 "action_energy_in_span": energy_in_span(dmp_span(task), eps),
                 "landing_spread_mm": {}, "return_std": {}, "return_mean": {}, "unstable": {}}
    for name, r in (("parameter", rp), ("action", ra)):
        ok = ~r.unstable
        out["landing_spread_mm"][name] = _spread_mm(r.ball_final[ok])
        out["return_std"][name] = float(r.reward[ok].std())
        out["return_mean"][name] = float(r.reward[ok].mean())
        out["unstable"][name] = int((~ok).sum())
    return out


def explore_trial(task: ThrowTask, cfg: ExploreConfig, trial: int, action_noise: float) -> dict:
    """One trial of both explorers: curves (iterations,) and the outcome spread at iteration 0."""
    dmp, d = task.dmp, task.dmp.n_weights
    rng = np.random.default_rng(cfg.seeds()[1][trial])
    curves = {"parameter": np.zeros(cfg.iterations), "action": np.zeros(cfg.iterations)}
    spread = {}
    mu_p, mu_a = np.zeros(d), np.zeros(d)
    for it in range(cfg.iterations):
        th = mu_p + cfg.sigma * rng.standard_normal((cfg.episodes, d))
        rp = task.rollout(th)
        R = rp.returns
        R = np.where(np.isfinite(R), R, np.nanmin(R[np.isfinite(R)], initial=-1e12))
        mu_p = reps_weights(R, cfg.epsilon) @ th
        curves["parameter"][it] = R.mean()

        q, qd = dmp.rollout(mu_a[None])
        eps = action_noise * rng.standard_normal((cfg.episodes, dmp.steps, 2))
        eps[:, 0] = 0.0  # the start state is given
        r = task.rollout_desired(q + eps, np.broadcast_to(qd, eps.shape))
        Ra = np.where(r.unstable, -1e12, r.reward)
        wa = reps_weights(Ra, cfg.epsilon)
        mu_a = dmp.imitate(np.tensordot(wa, q[0] + eps, axes=1))
        curves["action"][it] = Ra.mean()
        if it == 0:
            spread = {"parameter": _spread(rp.ball_pos[:, -1]),
                      "action": _spread(r.ball_pos[:, -1])}
    return {"curves": curves, "spread_at_start": spread}


def _ray_trial(unit: tuple[ThrowConfig, ExploreConfig, int, float]) -> dict:
    from thrower.experiments import worker_task

    task_config, cfg, trial, noise = unit
    return explore_trial(worker_task(task_config), cfg, trial, noise)


def compare(task: ThrowTask | ThrowConfig | None = None, cfg: ExploreConfig | None = None, *,
            ray=False, progress: bool = False) -> dict:
    """Learning curves (trials, iterations) of both explorers and the outcome spread at mu = 0
    (of trial 0). ``ray`` as for :func:`thrower.experiments.run_configs`: one task per trial,
    the same numbers bit for bit; a :class:`robokit.cluster.Backend` or any of its spellings)."""
    from robokit import cluster

    backend = cluster.Backend.of(ray)
    cfg = cfg or ExploreConfig()
    if not isinstance(task, ThrowTask):
        task = ThrowTask(task)
    s_act = matched_noise(task, cfg.sigma, np.random.default_rng(cfg.seeds()[0]))
    if not backend.ray:
        trials = range(cfg.trials)
        if progress:
            from tqdm import tqdm

            trials = tqdm(trials, unit="trial", desc="exploration")
        parts = [explore_trial(task, cfg, t, s_act) for t in trials]
    else:
        tc = dataclasses.replace(task.config, threads=1)
        with backend.session():
            parts = backend.map(_ray_trial, [(tc, cfg, t, s_act) for t in range(cfg.trials)],
                                desc="trials", progress=progress,
                                name=lambda u: f"exploration trial {u[2]}")
    curves = {k: np.stack([p["curves"][k] for p in parts]) for k in ("parameter", "action")}
    return {"curves": curves, "spread_at_start": parts[0]["spread_at_start"],
            "measurements": measure(task, cfg, s_act),
            "action_noise_rad": s_act, "sigma": cfg.sigma, "epsilon": cfg.epsilon,
            "episodes": cfg.episodes, "trials": cfg.trials, "iterations": cfg.iterations,
            "seed": cfg.seed}


def _spread(pos: np.ndarray) -> dict:
    return {"std_x_m": float(pos[:, 0].std()), "std_z_m": float(pos[:, 1].std())}


def write(out, result: dict) -> list[str]:
    """Figure and summary of :func:`compare` into folder ``out``."""
    from pathlib import Path

    from robokit.atomic import write_json
    from robokit.plotting import save, subplots
    from thrower.experiments import confidence_band

    out = Path(out)
    fig, ax = subplots(figsize=(7, 4.5))
    summary = {k: v for k, v in result.items() if k != "curves"}
    for name, c in result["curves"].items():
        mean, lo, hi, _ = confidence_band(c)
        line, = ax.plot(mean, label=f"{name} space")
        ax.fill_between(np.arange(len(mean)), lo, hi, color=line.get_color(), alpha=0.2)
        summary[f"final_mean_return_{name}"] = float(mean[-1])
    ax.set_yscale("symlog", linthresh=10.0)
    ax.set_xlabel("iteration")
    ax.set_ylabel("average return (mean over trials, 95% CI)")
    ax.set_title("5.4a exploration: parameter space vs action space (same REPS update)",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, out / "exploration.png")
    summary["figure"] = "exploration.png"
    write_json(out / "exploration.json", summary)
    return [str(out / "exploration.png"), str(out / "exploration.json")]
