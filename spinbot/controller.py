"""The Spinbot's tracking controller: PD with gravity compensation.

    u = kp (q_des - q) + kd (qd_des - qd) + g_comp,      g_comp = [(m1 + m2) g, 0, 0]

The feedback runs inside MuJoCo's step (affine actuators, ``u = ctrl - kp q - kd qd``, see
``models/spinbot/spinbot.xml``); the controller's part outside the physics is the actuators'
``ctrl``, computed here from the desired trajectory.
"""

from __future__ import annotations

import numpy as np

from spinbot.dynamics import gravity_compensation
from spinbot.model import SpinbotParams

DESCRIPTION = "PD + gravity compensation: u = kp (q_des - q) + kd (qd_des - qd) + g_comp"


class PDController:
    """PD + gravity compensation with the gains of a compiled model's actuators."""

    description = DESCRIPTION

    def __init__(self, params: SpinbotParams):
        self.kp = np.asarray(params.kp)
        self.kd = np.asarray(params.kd)
        self.g_comp = gravity_compensation(params)

    def ctrl(self, q_des: np.ndarray, qd_des: np.ndarray) -> np.ndarray:
        """Actuator ctrl (..., 3) for desired positions and velocities (..., 3)."""
        c = self.kp * q_des
        c += self.kd * qd_des
        c += self.g_comp
        return c

    def torque(self, q: np.ndarray, qd: np.ndarray, q_des: np.ndarray,
               qd_des: np.ndarray) -> np.ndarray:
        """The joint forces u (..., 3) the controller applies in state (q, qd)."""
        return self.kp * (q_des - q) + self.kd * (qd_des - qd) + self.g_comp
