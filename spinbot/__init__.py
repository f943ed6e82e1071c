"""Spinbot 2000: MJCF model, PD-controlled data generation and system identification (5.1)."""

from spinbot.dataset import Dataset, read, write
from spinbot.dynamics import gravity_compensation, inverse_dynamics
from spinbot.identify import Fit, fit
from spinbot.model import SpinbotParams, build_model, read_params
from spinbot.simulate import GenerateConfig, generate, generate_dataset

__all__ = [
    "Dataset", "Fit", "GenerateConfig", "SpinbotParams", "build_model", "fit", "generate",
    "generate_dataset", "gravity_compensation", "inverse_dynamics", "read", "read_params", "write",
]
