"""MuJoCo backend (the default): ``robot_models/kuri/kuri.xml`` with position actuators."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from kuri_customizer.library.records import JOINT_NAMES
from kuri_customizer.robot.backends.base import RateLimitedBackend
from kuri_customizer.robot.model import mjcf_path


class MujocoBackend(RateLimitedBackend):
    """Kuri's head in MuJoCo; the position servos get the setpoint plus ``kv/kp · v``
    (velocity feed-forward), so a ramp is tracked without the servo's steady lag."""

    name = "mujoco"

    def __init__(self, *, model_path: Path | None = None, max_substep: float = 1.0 / 240.0) -> None:
        """Load the MJCF.

        Args:
            model_path: MJCF file (default: the project's Kuri).
            max_substep: Longest physics substep in seconds.
        """
        os.environ.setdefault("MUJOCO_GL", "egl")  # before the first import, for rendering
        import mujoco

        super().__init__()
        self._mj = mujoco
        self.max_substep = float(max_substep)
        self.model = mujoco.MjModel.from_xml_path(str(model_path or mjcf_path()))
        self.data = mujoco.MjData(self.model)
        jids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINT_NAMES]
        aids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in JOINT_NAMES]
        if min(jids) < 0 or min(aids) < 0:
            raise ValueError(f"{model_path}: expected joints and actuators {JOINT_NAMES}")
        self._qadr = np.array([self.model.jnt_qposadr[j] for j in jids])
        self._dadr = np.array([self.model.jnt_dofadr[j] for j in jids])
        self._aids = np.array(aids)
        kp = self.model.actuator_gainprm[self._aids, 0]
        kv = -self.model.actuator_biasprm[self._aids, 2]
        self._ff = kv / kp
        self.reset()

    def _reset_sim(self, q: np.ndarray) -> None:
        self._mj.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q
        self._mj.mj_forward(self.model, self.data)

    def _command(self, setpoint: np.ndarray, velocity: np.ndarray) -> None:
        self.data.ctrl[self._aids] = setpoint + self._ff * velocity

    def _physics_step(self, h: float) -> None:
        if self.model.opt.timestep != h:
            self.model.opt.timestep = h
        self._mj.mj_step(self.model, self.data)

    def _read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.qpos[self._qadr].copy(), self.data.qvel[self._dadr].copy()
