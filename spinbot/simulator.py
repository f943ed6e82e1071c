"""Batched physics of the PD-controlled Spinbot: ``mujoco.batch`` rollouts, no Python per step.

Each logged sample holds the state *before* a step and that step's acceleration and actuator
force, all from one ``mj_forward``, so that for every sample

    u = inverse_dynamics(q, qd, qdd)      (+ damping and friction terms when enabled)
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from robokit.errors import InputError
from spinbot.controller import PDController
from spinbot.model import JOINTS, read_params

_SENSORS = tuple(f"{j}_pos" for j in JOINTS) + tuple(f"{j}_vel" for j in JOINTS)
#: what a rollout records per sample
RECORD = ("sensordata", "qacc", "actuator_force")


class Simulator:
    """Runs batches of PD-tracking simulations of one compiled model.

    ``run(q_des, qd_des, ids)`` continues simulations ``ids`` for as many steps as the desired
    trajectory has samples and returns the logged signals; state persists between calls, so
    long trajectories run in pieces.
    """

    def __init__(self, model: mujoco.MjModel, nsim: int, threads: int = 0):
        self.model = model
        self.params = read_params(model)
        if self.params.friction == (0.0, 0.0, 0.0):
            # no frictionloss: the only constraints would be joint limits, which the
            # trajectories keep clear of (checked after each run); skipping the constraint
            # pipeline makes the step cheaper
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        self.batch = mjbatch.Batch(model, nsim=nsim, nthread=threads)
        self.controller = PDController(self.params)
        self._sens = [model.sensor(s).adr[0] for s in _SENSORS]

    def buffers(self, b: int, n: int) -> dict[str, np.ndarray]:
        """Empty record buffers for ``b`` simulations of ``n`` samples."""
        m = self.model
        return {"sensordata": np.empty((b, n, m.nsensordata)), "qacc": np.empty((b, n, m.nv)),
                "actuator_force": np.empty((b, n, m.nu))}

    def reset(self, q0: np.ndarray, qd0: np.ndarray, ids: np.ndarray | None = None) -> None:
        ids = np.arange(q0.shape[0]) if ids is None else np.asarray(ids)
        self.batch.reset(ids=ids, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self.batch.qpos[ids] = q0
        self.batch.qvel[ids] = qd0

    def run(self, q_des: np.ndarray, qd_des: np.ndarray, ids: np.ndarray | None = None,
            out: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Step simulations ``ids`` (default 0..B-1) along desired (B, n, 3) trajectories,
        one step a sample; ``out`` may give C-contiguous buffers (see :meth:`buffers`)."""
        b, n, _ = q_des.shape
        ids = np.arange(b) if ids is None else np.asarray(ids)
        ctrl = self.controller.ctrl(q_des, qd_des)
        rec = self.batch.rollout(n, control=ctrl, record=RECORD, ids=ids, out=out)
        status = self.batch.status[ids]
        if np.any(status != 0):
            bad = int(ids[np.flatnonzero(status)[0]])
            raise InputError(
                f"simulation {bad} failed: {self.batch.error(bad) or 'MuJoCo warning'}"
            )
        return rec

    def split(self, rec: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Views q, qd, qdd, u (B, n, 3) of recorded buffers (no copies)."""
        sens = rec["sensordata"]
        p, v = self._sens[0], self._sens[3]
        return {"q": sens[..., p : p + 3], "qd": sens[..., v : v + 3],
                "qdd": rec["qacc"][..., :3], "u": rec["actuator_force"]}


def check_ranges(q: np.ndarray, rng: np.ndarray) -> None:
    """InputError if logged positions (B, n, 3) leave the joint ranges (3, 2)."""
    lo, hi = q.min(axis=(0, 1)), q.max(axis=(0, 1))
    for j in range(3):
        if lo[j] < rng[j, 0] or hi[j] > rng[j, 1]:
            raise InputError(
                f"joint {JOINTS[j]} left its range {list(rng[j])} ([{lo[j]:.3f}, {hi[j]:.3f}]);"
                " lower --fmax or raise --margin"
            )
