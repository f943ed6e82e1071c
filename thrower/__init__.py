"""Ball throwing on MuJoCo (homework 5.3): DMPs, batched rollouts, episodic policy search."""

from thrower.dmp import DMP, desired_trajectory
from thrower.task import ThrowConfig, ThrowTask

__all__ = ["DMP", "ThrowConfig", "ThrowTask", "desired_trajectory"]
