"""A short RL-style loop on the suite's environments (run: python examples/env_loop.py).

1. spinbot/tracking: a PD policy with gravity compensation on the observations.
2. thrower/episodic: (1+1) random search over the 10 DMP weights, one step per episode.
"""

import numpy as np

from robolearn import suite


def track(seed: int = 0) -> float:
    env = suite.load("spinbot", "tracking", task_kwargs={"random": seed})
    spec = env.action_spec()
    kp, kd = np.array([1000.0, 200.0, 1000.0]), np.array([100.0, 18.0, 77.0])
    gravity = np.array([2.5 * 9.81, 0.0, 0.0])
    ts, total = env.reset(), 0.0
    while not ts.last():
        o = ts.observation
        u = kp * (o["reference"] - o["position"]) + kd * (o["reference_velocity"] - o["velocity"])
        ts = env.step(np.clip(u + gravity, spec.minimum, spec.maximum))
        total += ts.reward
    return total


def random_search(episodes: int = 30, seed: int = 0) -> float:
    env = suite.load("thrower", "episodic", task_kwargs={"random": seed})
    rng = np.random.default_rng(seed)
    best_theta, best = np.zeros(10), -np.inf
    for _ in range(episodes):
        theta = best_theta + rng.normal(0, 100, 10)
        env.reset()
        r = env.step(theta).reward
        if r > best:
            best, best_theta = r, theta
    return best


if __name__ == "__main__":
    print(f"spinbot/tracking: return {track():.1f} of at most 1000 (1000 steps)")
    print(f"thrower/episodic: best reward after 30 episodes of random search {random_search():.4g}")
