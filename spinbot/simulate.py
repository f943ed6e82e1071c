"""Former home of data generation, kept so that old imports keep working.

The work moved to modules with one job each: :mod:`spinbot.controller` (the PD law),
:mod:`spinbot.simulator` (batched physics), :mod:`spinbot.sensors` (noise, differentiation)
and :mod:`spinbot.generation` (the configuration and the orchestration). Import from those.
"""

from spinbot.generation import (  # noqa: F401
    CHUNK_SAMPLES,
    GenerateConfig,
    generate,
    generate_dataset,
    metadata,
    trajectory_limits,
)
from spinbot.sensors import NOISE_KEYS  # noqa: F401
from spinbot.simulator import Simulator  # noqa: F401
