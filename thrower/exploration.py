"""5.4a: exploration in parameter space against exploration in action space.

Both explorers use the same update: REPS weights (KL bound epsilon) on the episode returns.

* parameter space: theta_i ~ N(mu, sigma^2 I) once per episode; mu <- sum_i w_i theta_i.
* action space: white Gaussian noise added to the commanded position at every control step
  (the PD turns it into torque noise Kp * eps), around the DMP trajectory of mu; the
  reward-weighted average of the perturbed trajectories is projected back onto the DMP by
  least squares (DMP.imitate), giving the new mu.

The per-step noise is scaled so both perturb the commanded trajectory by the same RMS at the
start, so the comparison is of where the exploration goes, not how much of it there is.
"""

from __future__ import annotations

import numpy as np

from thrower.search import reps_weights
from thrower.task import ThrowTask


def matched_noise(task: ThrowTask, sigma: float, rng: np.random.Generator, n: int = 200) -> float:
    """Per-step std [rad] whose RMS perturbation of q_des equals that of N(0, sigma^2) weights."""
    q0, _ = task.dmp.rollout(np.zeros((1, task.dmp.n_weights)))
    q, _ = task.dmp.rollout(rng.normal(0, sigma, (n, task.dmp.n_weights)))
    return float(np.sqrt(np.mean((q - q0) ** 2)))


def compare(task: ThrowTask | None = None, *, iterations: int = 60, episodes: int = 25,
            trials: int = 5, sigma: float = 10.0, epsilon: float = 1.0, seed: int = 0) -> dict:
    """Learning curves (trials, iterations) of both explorers and the outcome spread at mu = 0."""
    task = task or ThrowTask()
    dmp, d = task.dmp, task.dmp.n_weights
    rng = np.random.default_rng(seed)
    s_act = matched_noise(task, sigma, rng)
    curves = {"parameter": np.zeros((trials, iterations)), "action": np.zeros((trials, iterations))}
    spread = {}
    for t in range(trials):
        mu_p, mu_a = np.zeros(d), np.zeros(d)
        for it in range(iterations):
            th = mu_p + sigma * rng.standard_normal((episodes, d))
            R = task.rewards(th)
            R = np.where(np.isfinite(R), R, np.nanmin(R[np.isfinite(R)], initial=-1e12))
            w = reps_weights(R, epsilon)
            mu_p = w @ th
            curves["parameter"][t, it] = R.mean()

            q, qd = dmp.rollout(mu_a[None])
            eps = s_act * rng.standard_normal((episodes, dmp.steps, 2))
            eps[:, 0] = 0.0  # the start state is given
            r = task.rollout_desired(q + eps, np.broadcast_to(qd, eps.shape))
            Ra = np.where(r["unstable"], -1e12, r["reward"])
            wa = reps_weights(Ra, epsilon)
            mu_a = dmp.imitate(np.tensordot(wa, q[0] + eps, axes=1))
            curves["action"][t, it] = Ra.mean()
            if t == 0 and it == 0:
                spread["parameter"] = _spread(task.rollout(th)["ball_pos"][:, -1])
                spread["action"] = _spread(r["ball_pos"][:, -1])
    return {"curves": curves, "spread_at_start": spread, "action_noise_rad": s_act,
            "sigma": sigma, "epsilon": epsilon, "episodes": episodes, "trials": trials}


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
    fig_path = save(fig, out / "exploration.png")
    summary["figure"] = fig_path
    write_json(out / "exploration.json", summary)
    return [fig_path, str(out / "exploration.json")]
