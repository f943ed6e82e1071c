"""CMA-ES on robolearn/ThrowerEpisodic-v0, CleanRL style: one file, the settings on top.

Run: python examples/cma_episodic.py   (about 2 s)
"""

import cma
import gymnasium as gym
import numpy as np

import robolearn  # noqa: F401  (registers the robolearn/ ids)

SEED, GENERATIONS, POPSIZE, SIGMA0 = 1, 60, 16, 100.0  # SIGMA0 in DMP-weight units


def train(seed: int = SEED, generations: int = GENERATIONS) -> tuple[float, np.ndarray]:
    env = gym.make("robolearn/ThrowerEpisodic-v0", si_actions=True)  # actions: weights as-is
    es = cma.CMAEvolutionStrategy(np.zeros(10), SIGMA0, {"popsize": POPSIZE, "seed": seed,
                                                         "verbose": -9})
    best, best_theta = -np.inf, None
    for _ in range(generations):
        thetas = np.array(es.ask())
        _, rewards, *_ = env.unwrapped.step(thetas)  # extension: the population in one call
        es.tell(list(thetas), list(-rewards))        # CMA-ES minimizes
        if rewards.max() > best:
            best, best_theta = float(rewards.max()), thetas[rewards.argmax()]
    # check the best throw as an ordinary one-step Gymnasium episode
    env.reset(seed=seed)
    _, reward, terminated, truncated, _ = env.step(best_theta)
    assert terminated and reward == best
    return best, best_theta


if __name__ == "__main__":
    best, theta = train()
    print(f"best R(theta) after {GENERATIONS} generations of {POPSIZE}: {best:.4g}")
