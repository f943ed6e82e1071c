"""Gridworld planning (homework 5.2): finite-horizon, discounted and noisy MDPs on grid maps."""

from gridworld.maps import APARTMENT, load_map, parse_map
from gridworld.mdp import ACTIONS, GridMDP, Noise, build
from gridworld.solvers import finite_horizon, policy_iteration, q_learning, value_iteration

__all__ = ["ACTIONS", "APARTMENT", "GridMDP", "Noise", "build", "finite_horizon", "load_map",
           "parse_map", "policy_iteration", "q_learning", "value_iteration"]
