"""Gridworld planning (homework 5.2): finite-horizon, discounted and noisy MDPs on grid maps.

Importing the package is cheap and has no side effects; names load on first use.
"""

from robokit import __version__
from robokit.lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "APARTMENT": "gridworld.maps", "load_map": "gridworld.maps", "parse_map": "gridworld.maps",
    "ACTIONS": "gridworld.mdp", "GridMDP": "gridworld.mdp", "Noise": "gridworld.mdp",
    "build": "gridworld.mdp",
    "finite_horizon": "gridworld.solvers", "policy_iteration": "gridworld.solvers",
    "q_learning": "gridworld.solvers", "value_iteration": "gridworld.solvers",
    "ModelConfig": "gridworld.config", "SolveConfig": "gridworld.config",
    "HorizonConfig": "gridworld.config", "Solution": "gridworld.problem",
    "solve": "gridworld.problem", "horizon_sweep": "gridworld.problem",
})
__all__ = [*__all__, "__version__"]
