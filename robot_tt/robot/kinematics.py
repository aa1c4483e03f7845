"""Robot kinematics and dynamics from ``urdf/robot.urdf``: the one module that imports pinocchio.

Configuration ``q`` (9,): the gantry carriage's position along y (m), the
slide's along x (m), then the Panda's seven joint angles (rad); velocities and
accelerations alike. Frames follow the
world frame (``docs/architecture.md``); ``T_world_racket`` is the blade centre's pose
with its z axis along the blade normal (the forehand face).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.robot.description import URDF_PATH

FloatArray = NDArray[np.float64]

RACKET_FRAME = "racket_blade"


class KinematicsError(RobotTTError):
    """The robot description cannot be loaded, or a configuration is malformed."""


@dataclass(frozen=True)
class JointLimits:
    """Limits per joint (arrays of 9, the gantry's two axes first; SI units: m or rad per second^k).

    Attributes:
        lower, upper: Position limits.
        velocity, acceleration, jerk: Symmetric limits of the derivatives.
        effort: Force (gantry, N) or torque (arm, N m) limit.
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray
    effort: FloatArray


class RobotModel:
    """Forward kinematics, Jacobians and inverse dynamics of the robot.

    Args:
        urdf_path: The description; ``limits.json`` must lie beside it.
    """

    def __init__(self, urdf_path: Path | str = URDF_PATH) -> None:
        path = Path(urdf_path)
        try:
            self._model = pin.buildModelFromUrdf(str(path))
            extra = json.loads(path.with_name("limits.json").read_text(encoding="utf-8"))["joints"]
        except (OSError, ValueError, KeyError, RuntimeError) as exc:
            raise KinematicsError(
                f"cannot load the robot description {path} ({exc}); run from a source "
                "checkout installed with `pip install -e .`, or regenerate it with "
                "`python urdf/make_urdf.py`"
            ) from exc
        self._data = self._model.createData()
        self._nq = int(self._model.nq)
        self.joint_names: tuple[str, ...] = tuple(self._model.names[1:])
        self._frame = self._model.getFrameId(RACKET_FRAME)
        if self._frame >= self._model.nframes:
            raise KinematicsError(f"{path} has no frame {RACKET_FRAME!r}")
        m = self._model
        self.limits = JointLimits(
            lower=np.array(m.lowerPositionLimit, dtype=float),
            upper=np.array(m.upperPositionLimit, dtype=float),
            velocity=np.array(m.velocityLimit, dtype=float),
            acceleration=np.array([extra[j]["acceleration"] for j in self.joint_names]),
            jerk=np.array([extra[j]["jerk"] for j in self.joint_names]),
            effort=np.array(m.effortLimit, dtype=float),
        )

    @property
    def nq(self) -> int:
        """Number of joints (9)."""
        return int(self._model.nq)

    def _q(self, q: ArrayLike) -> FloatArray:
        a = np.asarray(q, dtype=float).reshape(-1)
        if a.shape != (self._nq,) or not np.isfinite(a).all():
            raise KinematicsError(f"a configuration has {self.nq} finite values, got {a.shape}")
        return a

    def racket_pose(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(position of the blade centre (3,), rotation R_world_racket (3, 3)) at ``q``."""
        pin.framesForwardKinematics(self._model, self._data, self._q(q))
        T = self._data.oMf[self._frame]
        return T.translation.copy(), T.rotation.copy()

    def racket_poses(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """:meth:`racket_pose` at every row of ``q`` (N, 9): the blade centres (N, 3)
        and rotations (N, 3, 3)."""
        rows = self._rows(q)
        centres, rotations = np.empty((len(rows), 3)), np.empty((len(rows), 3, 3))
        model, data, frame = self._model, self._data, self._frame
        for i, qi in enumerate(rows):
            pin.forwardKinematics(model, data, qi)
            T = pin.updateFramePlacement(model, data, frame)
            centres[i], rotations[i] = T.translation, T.rotation
        return centres, rotations

    def racket_jacobian(self, q: ArrayLike) -> FloatArray:
        """(6, 9) Jacobian of the blade centre: linear velocity (m/s) then angular (rad/s),
        both in world axes."""
        qq = self._q(q)
        pin.computeJointJacobians(self._model, self._data, qq)
        pin.updateFramePlacements(self._model, self._data)
        return pin.getFrameJacobian(
            self._model, self._data, self._frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()

    def racket_pose_and_jacobian(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`racket_pose` and :meth:`racket_jacobian` at ``q`` from one pass of the
        kinematics: (blade centre (3,), rotation (3, 3), Jacobian (6, 9))."""
        qq = self._q(q)
        pin.computeJointJacobians(self._model, self._data, qq)
        T = pin.updateFramePlacement(self._model, self._data, self._frame)
        jac = pin.getFrameJacobian(
            self._model, self._data, self._frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return T.translation.copy(), T.rotation.copy(), jac.copy()

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """Joint forces and torques (N, N m) for acceleration ``a`` at (q, v) (RNEA)."""
        return np.array(
            pin.rnea(self._model, self._data, self._q(q), self._q(v), self._q(a)), dtype=float
        )

    def inverse_dynamics_many(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """:meth:`inverse_dynamics` at every row of ``q``, ``v`` and ``a`` (each (N, 9)):
        the forces and torques (N, 9)."""
        qs, vs, accs = self._rows(q), self._rows(v), self._rows(a)
        if not qs.shape == vs.shape == accs.shape:
            raise KinematicsError(
                f"positions, velocities and accelerations of as many states, got "
                f"{qs.shape}, {vs.shape} and {accs.shape}"
            )
        tau = np.empty(qs.shape)
        model, data = self._model, self._data
        for i in range(len(qs)):
            tau[i] = pin.rnea(model, data, qs[i], vs[i], accs[i])
        return tau

    def _rows(self, q: ArrayLike) -> FloatArray:
        a = np.ascontiguousarray(q, dtype=float)
        if a.ndim != 2 or a.shape[1] != self._nq or not np.isfinite(a).all():
            raise KinematicsError(
                f"configurations are rows of {self.nq} finite values, got {a.shape}"
            )
        return a

    def neutral(self) -> FloatArray:
        """The middle of every joint's range."""
        return 0.5 * (self.limits.lower + self.limits.upper)
