"""Time-optimal joint trajectories with Ruckig, checked: the one module that imports ruckig.

Ruckig gives jerk-limited trajectories that respect velocity, acceleration and
jerk limits, but two of its behaviours must be guarded:

- it ignores position limits: every plan is sampled every 2 ms and its
  per-joint position extrema are taken as well, and both are checked against
  the limits (less a margin). The sampling is not redundant: with a target
  velocity and a stretched duration, the extrema Ruckig 0.19 reports were
  seen to miss an overshoot by 7 mm (``tests/robot/test_planner.py`` samples
  accepted plans at 0.5 ms);
- asked to arrive at a time it cannot make, it silently arrives later: every
  plan's duration is checked against the requested one.

A plan that fails either check is refused with the reason, so the caller can
fall back to another target or let the ball go.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from robot_tt import RobotTTError
from robot_tt.robot.kinematics import JointLimits
from robot_tt.robot.refusal import Reason, Refusal

FloatArray = NDArray[np.float64]


class PlanningError(RobotTTError):
    """Ruckig rejected the input (for example a target velocity beyond the limits)."""


@dataclass(frozen=True)
class JointState:
    """Positions, velocities and accelerations of the joints (SI units, gantry first)."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray

    @staticmethod
    def at_rest(q: ArrayLike) -> JointState:
        """Standing still at ``q``."""
        q = np.asarray(q, dtype=float)
        return JointState(q.copy(), np.zeros_like(q), np.zeros_like(q))

    @staticmethod
    def measured(q: ArrayLike, qd: ArrayLike) -> JointState:
        """What the encoders report: positions and velocities (the acceleration is not
        measured and reads zero)."""
        q = np.asarray(q, dtype=float)
        return JointState(q, np.asarray(qd, dtype=float), np.zeros_like(q))


class Plan:
    """A checked joint trajectory from ``start_time_s`` for ``duration_s``."""

    def __init__(self, trajectory: Trajectory, start_time_s: float) -> None:
        self._trajectory = trajectory
        self.start_time_s = start_time_s
        self.duration_s = float(trajectory.duration)

    @property
    def end_time_s(self) -> float:
        """When the plan arrives."""
        return self.start_time_s + self.duration_s

    def at(self, time_s: float) -> JointState:
        """The planned state at an absolute time (held at the end after it)."""
        t = min(max(time_s - self.start_time_s, 0.0), self.duration_s)
        p, v, a = self._trajectory.at_time(t)
        return JointState(np.array(p), np.array(v), np.array(a))

    def knot_times(self) -> FloatArray:
        """Absolute times where some joint's jerk changes (its acceleration peaks
        and turns there: a torque check must look at these), sorted, unique."""
        times = [0.0, self.duration_s]
        for section in self._trajectory.profiles:
            for profile in section:
                t0 = float(profile.brake.duration)
                times.append(t0)
                times.extend(t0 + np.cumsum(profile.t))
        knots = np.unique(np.clip(np.array(times), 0.0, self.duration_s))
        return self.start_time_s + knots

    def position_extrema(self, sample_step_s: float | None = None) -> tuple[FloatArray, FloatArray]:
        """(lowest, highest) position of each joint over the whole plan.

        Ruckig's own extrema, widened by samples every ``sample_step_s`` if given
        (see the module's note on why).
        """
        ext = self._trajectory.position_extrema
        low, high = np.array([e.min for e in ext]), np.array([e.max for e in ext])
        if sample_step_s is not None:
            times = np.append(np.arange(0.0, self.duration_s, sample_step_s), self.duration_s)
            q = np.array([self._trajectory.at_time(float(t))[0] for t in times])
            low, high = np.minimum(low, q.min(axis=0)), np.maximum(high, q.max(axis=0))
        return low, high


class JointPlanner:
    """Plans jerk-limited moves to a target position and velocity, on time or not at all.

    Args:
        limits: The joint limits.
        position_margin: Distance every plan keeps from the position limits (rad or m).
        speed_fraction: Share of the velocity, acceleration and jerk limits plans use
            (headroom for the feedback controller).
        check_step_s: Sampling step of the position check, s. Between samples a
            joint can pass its sampled peak by at most ``a dt^2 / 8`` (10 um at
            the fastest joint's acceleration), far inside the margin.
        synchronize: Whether all joints arrive together (Ruckig's time
            synchronization, the default). Without, each joint arrives as soon
            as it can: a move whose end time does not matter (getting ready)
            then does not hold the fast axes back to the pace of the slowest
            joint. Moves that must arrive on time are always synchronized.
    """

    def __init__(
        self,
        limits: JointLimits,
        position_margin: float = 0.02,
        speed_fraction: float = 0.95,
        check_step_s: float = 0.002,
        synchronize: bool = True,
    ) -> None:
        self.limits = limits
        self.margin = position_margin
        self.fraction = speed_fraction
        self.check_step_s = check_step_s
        self.synchronize = synchronize
        self._dofs = int(limits.lower.shape[0])
        self._otg = Ruckig(self._dofs)

    def plan(
        self,
        start: JointState,
        target_position: ArrayLike,
        target_velocity: ArrayLike | None = None,
        arrive_in_s: float | None = None,
        start_time_s: float = 0.0,
    ) -> Plan | Refusal:
        """A move from ``start`` reaching the target (at rest by default).

        With ``arrive_in_s`` the move takes exactly that long, or is refused as
        ``late``; without, it is as fast as the limits allow.

        Raises:
            PlanningError: if Ruckig finds the input invalid.
        """
        lim, f = self.limits, self.fraction
        inp = InputParameter(self._dofs)
        inp.current_position = np.asarray(start.position, dtype=float).tolist()
        inp.current_velocity = np.asarray(start.velocity, dtype=float).tolist()
        inp.current_acceleration = np.asarray(start.acceleration, dtype=float).tolist()
        inp.target_position = np.asarray(target_position, dtype=float).tolist()
        target_v = np.zeros(self._dofs) if target_velocity is None else target_velocity
        inp.target_velocity = np.asarray(target_v, dtype=float).tolist()
        inp.target_acceleration = [0.0] * self._dofs
        inp.max_velocity = (f * lim.velocity).tolist()
        inp.max_acceleration = (f * lim.acceleration).tolist()
        inp.max_jerk = (f * lim.jerk).tolist()
        if arrive_in_s is not None:
            inp.minimum_duration = float(arrive_in_s)
        elif not self.synchronize:
            inp.synchronization = Synchronization.No
        trajectory = Trajectory(self._dofs)
        try:
            result = self._otg.calculate(inp, trajectory)
        except (RuckigError, RuntimeError) as exc:
            message = " ".join(str(exc).split())
            raise PlanningError(f"Ruckig refused the move: {message}") from exc
        if result not in (Result.Working, Result.Finished):
            raise PlanningError(f"Ruckig refused the move ({result.name})")
        plan = Plan(trajectory, start_time_s)
        if arrive_in_s is not None and plan.duration_s > arrive_in_s + 1e-6:
            return Refusal(
                Reason.LATE, f"needs {plan.duration_s:.3f} s, {arrive_in_s:.3f} s available"
            )
        low, high = plan.position_extrema(self.check_step_s)
        lo, hi = lim.lower + self.margin, lim.upper - self.margin
        bad = np.nonzero((low < lo - 1e-9) | (high > hi + 1e-9))[0]
        if bad.size:
            j = int(bad[0])
            return Refusal(
                Reason.POSITION_LIMITS,
                f"joint {j} would reach [{low[j]:.3f}, {high[j]:.3f}], limits "
                f"[{lo[j]:.3f}, {hi[j]:.3f}]",
            )
        return plan
