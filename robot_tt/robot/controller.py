"""Joint torque control: computed torque (pinocchio's inverse dynamics) with PD feedback.

``tau = RNEA(q, qd, qdd_ref)`` with ``qdd_ref = qdd_d + Kp (q_d - q) + Kd (qd_d - qd)``:
the planned acceleration plus a critically damped correction, turned into
torques by the robot's own dynamics, then clipped to the effort limits. It
reads joint positions and velocities and returns torques, nothing else, so
the same class could drive a real arm; it never imports the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt.robot.kinematics import RobotModel
from robot_tt.robot.planner import JointState

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Gains:
    """Feedback gains on the acceleration level (1/s^2 and 1/s), per joint.

    The defaults (400, 40: 20 rad/s, critically damped) kept the joint
    tracking error below 0.01 rad at a 0.5 ms step.
    """

    kp: FloatArray = field(default_factory=lambda: np.full(9, 400.0))
    kd: FloatArray = field(default_factory=lambda: np.full(9, 40.0))


class TorqueController:
    """Computes joint torques that follow a planned joint state.

    Args:
        robot: The robot's dynamics.
        gains: Feedback gains.
    """

    def __init__(self, robot: RobotModel, gains: Gains = Gains()) -> None:
        self.robot = robot
        self.gains = gains
        self.saturated = 0
        """Commands in which some torque had to be clipped to its limit."""

    def torque(self, q: ArrayLike, qd: ArrayLike, desired: JointState) -> FloatArray:
        """Torques (N m; N for the gantry) for the measured (q, qd) to follow ``desired``."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        g = self.gains
        reference = (
            desired.acceleration + g.kp * (desired.position - q) + g.kd * (desired.velocity - qd)
        )
        tau = self.robot.inverse_dynamics(q, qd, reference)
        limit = self.robot.limits.effort
        if (np.abs(tau) > limit).any():
            self.saturated += 1
        return np.clip(tau, -limit, limit)
