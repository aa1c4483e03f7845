"""The arm's joint servo: PD feedback around an inverse-dynamics feed-forward, at 1 kHz.

``tau = RNEA(q_d, qd_d, qdd_d) + K (q_d - q) + D (qd_d - qd)``, clipped to the
effort limits: the torque the planned motion needs, from the robot's own
dynamics at the reference (pinocchio), plus a per-joint PD correction whose
stiffness ``K = kp M_ii`` and damping ``D = kd M_ii`` scale acceleration-level
gains by the joint's own inertia at the ready posture (the diagonal of the
mass matrix), so that every joint has about the same bandwidth. This is the
joint-impedance-plus-feed-forward law that real arms' servo boards run.

The robot's computer streams the servo its set-points, one per control tick:
:meth:`JointServo.setpoints` samples a reference (anything with
``sample(times_s) -> (q, qd, qdd)``) at the ticks of a window and computes their
feed-forward torques (all ticks at once). The PD law itself needs the joints at every tick, so it
runs where the encoders are: in the simulator, inside MuJoCo's actuators
(:mod:`sim.robot`), with no Python per physics step. :meth:`JointServo.torque`
states the same law for one tick, for checks. This module never imports the
simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.robot.kinematics import RobotModel
from robot_tt.robot.planner import JointState

FloatArray = NDArray[np.float64]


class ServoError(RobotTTError):
    """The servo was asked for set-points it cannot give (a bad window or period)."""


@dataclass(frozen=True)
class Gains:
    """Feedback gains on the acceleration level (1/s^2 and 1/s), per joint.

    The defaults (400, 40: 20 rad/s, critically damped) keep the joint tracking
    error of the fastest strokes below 0.01 rad at a 1 kHz servo.
    """

    kp: FloatArray = field(default_factory=lambda: np.full(9, 400.0))
    kd: FloatArray = field(default_factory=lambda: np.full(9, 40.0))


class Reference(Protocol):
    """A joint motion to follow: its positions, velocities and accelerations (each
    (N, joints)) at any absolute times (N,)."""

    def sample(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]: ...


@dataclass(frozen=True)
class ServoSetpoints:
    """What the servo follows over a window, one row per control tick.

    Attributes:
        start_time_s: Time of the first tick, s.
        period_s: Time between ticks, s.
        position: (k, 9) reference joint positions.
        velocity: (k, 9) reference joint velocities.
        feedforward: (k, 9) feed-forward torques (N m; N for the gantry).
        stiffness: (9,) PD stiffness, N m/rad (N/m for the gantry).
        damping: (9,) PD damping, N m s/rad (N s/m).
    """

    start_time_s: float
    period_s: float
    position: FloatArray
    velocity: FloatArray
    feedforward: FloatArray
    stiffness: FloatArray
    damping: FloatArray

    @property
    def ticks(self) -> int:
        """Number of ticks in the window."""
        return len(self.position)


class JointServo:
    """The arm's joint servo (see the module).

    Args:
        robot: The robot's dynamics and limits.
        posture: Where the gains' inertias are taken (the ready posture).
        gains: Acceleration-level feedback gains.
        period_s: The servo's tick, s (1 kHz on the real arm).
    """

    def __init__(
        self,
        robot: RobotModel,
        posture: ArrayLike,
        gains: Gains = Gains(),
        period_s: float = 0.001,
    ) -> None:
        if not period_s > 0.0:
            raise ServoError(f"the servo period must be positive, got {period_s}")
        self.robot, self.gains, self.period_s = robot, gains, float(period_s)
        q = np.asarray(posture, dtype=float)
        zero = np.zeros_like(q)
        bias = robot.inverse_dynamics(q, zero, zero)
        inertia = np.array(
            [robot.inverse_dynamics(q, zero, np.eye(len(q))[i])[i] - bias[i] for i in range(len(q))]
        )
        self.stiffness = gains.kp * inertia
        self.damping = gains.kd * inertia
        self.saturated = 0
        """Windows in which some tick's torque, as the encoders at the window's start
        give it, exceeds an effort limit (the arm clips it). The agent's windows reach
        a decision latency ahead (20 ms), so the count is per 20 ms of control."""

    def setpoints(
        self,
        reference: Reference,
        start_time_s: float,
        end_time_s: float,
        measured: JointState | None = None,
    ) -> ServoSetpoints:
        """The set-points of the ticks from ``start_time_s`` (included) to ``end_time_s``
        (excluded; at least one tick), with ``measured`` (the encoders now) for the
        saturation count."""
        ticks = max(1, math.ceil((end_time_s - start_time_s) / self.period_s - 1e-6))
        pos, vel, acc = reference.sample(start_time_s + self.period_s * np.arange(ticks))
        ff = self.robot.inverse_dynamics_many(pos, vel, acc)
        out = ServoSetpoints(
            start_time_s, self.period_s, pos, vel, ff, self.stiffness, self.damping
        )
        if measured is not None:
            limit = self.robot.limits.effort
            first = self.torque(measured.position, measured.velocity, out, 0, clip=False)
            if (np.abs(first) > limit).any() or (np.abs(ff) > limit).any():
                self.saturated += 1
        return out

    def torque(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        setpoints: ServoSetpoints,
        tick: int,
        clip: bool = True,
    ) -> FloatArray:
        """The servo law at one tick for the measured (q, qd), clipped to the effort limits
        unless ``clip`` is False."""
        k = min(max(tick, 0), setpoints.ticks - 1)
        tau = (
            setpoints.feedforward[k]
            + setpoints.stiffness * (setpoints.position[k] - np.asarray(q, dtype=float))
            + setpoints.damping * (setpoints.velocity[k] - np.asarray(qd, dtype=float))
        )
        if not clip:
            return tau
        limit = self.robot.limits.effort
        return np.clip(tau, -limit, limit)
