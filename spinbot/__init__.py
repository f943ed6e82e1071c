"""Spinbot 2000: MJCF model, PD-controlled data generation and system identification (5.1).

Importing the package is cheap and has no side effects; names load on first use.
"""

from robokit import __version__
from robokit.lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    "Dataset": "spinbot.dataset", "read": "spinbot.dataset", "write": "spinbot.dataset",
    "gravity_compensation": "spinbot.dynamics", "inverse_dynamics": "spinbot.dynamics",
    "Fit": "spinbot.identify", "fit": "spinbot.identify",
    "SpinbotParams": "spinbot.model", "build_model": "spinbot.model",
    "read_params": "spinbot.model", "ModelOverrides": "spinbot.model",
    "GenerateConfig": "spinbot.generation", "generate": "spinbot.generation",
    "generate_dataset": "spinbot.generation",
    "PDController": "spinbot.controller", "Simulator": "spinbot.simulator",
    "course_data_path": "spinbot.data", "load_course_data": "spinbot.data",
    "replay": "spinbot.generation", "loop_margins": "spinbot.controller",
})
__all__ = [*__all__, "__version__"]
