"""Time-optimal joint trajectories with Ruckig, checked: the one module that imports ruckig.

Ruckig gives jerk-limited trajectories that respect velocity, acceleration and
jerk limits, but two of its behaviours must be guarded:

- it ignores position limits: every plan's per-joint position extrema are
  checked against the limits (less a margin). They are found from the
  profiles' closed form (each joint's jerk is constant between its knots, so
  its position is a cubic there, extreme where its velocity's quadratic has a
  root), not taken from Ruckig: with a target velocity and a stretched
  duration, the extrema Ruckig 0.19 reports were seen to miss an overshoot by
  7 mm (``tests/robot/test_planner.py`` samples accepted plans at 0.5 ms). A
  plan not made of plain profiles is sampled every 2 ms instead, widening
  Ruckig's extrema;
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
from robot_tt.core.compiled import kernel, kernel_array
from robot_tt.robot.kinematics import JointLimits
from robot_tt.robot.refusal import Reason, Refusal

FloatArray = NDArray[np.float64]

POSITION_SLACK = 1e-5
"""How far into its margin a plan's exact extremum may reach, m or rad: 10 um, about what
a position check sampled every 2 ms can miss (``a dt^2 / 8`` at the fastest joint's
acceleration); see :meth:`JointPlanner.plan`."""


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
        self._cache: _Pieces | tuple[()] | None = None

    @property
    def end_time_s(self) -> float:
        """When the plan arrives."""
        return self.start_time_s + self.duration_s

    def at(self, time_s: float) -> JointState:
        """The planned state at an absolute time (held at the end after it)."""
        t = min(max(time_s - self.start_time_s, 0.0), self.duration_s)
        p, v, a = self._trajectory.at_time(t)
        return JointState(np.array(p), np.array(v), np.array(a))

    def sample(self, times_s: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The planned positions, velocities and accelerations (each (N, joints)) at
        absolute times (N,), held at the end after it: :meth:`at` at every time, in
        one compiled evaluation of the profiles' closed form (each joint's jerk
        is constant between its knots)."""
        t = np.clip(np.asarray(times_s, dtype=float) - self.start_time_s, 0.0, self.duration_s)
        pieces = self._pieces()
        if pieces is None:  # not one section of plain profiles: ask Ruckig at each time
            states = [self._trajectory.at_time(float(x)) for x in t]
            q, v, a = (np.array([s[k] for s in states]).reshape(len(t), -1) for k in range(3))
            return q, v, a
        return _integrate(t, self.duration_s, pieces)

    def _pieces(self) -> _Pieces | None:
        if self._cache is None:
            self._cache = _pieces_of(self._trajectory)
        return self._cache or None

    def knot_times(self) -> FloatArray:
        """Absolute times where some joint's jerk changes (its acceleration peaks
        and turns there: a torque check must look at these), sorted, unique."""
        pieces = self._pieces()
        if pieces is None:
            times = [0.0, self.duration_s]
            for section in self._trajectory.profiles:
                for profile in section:
                    t0 = float(profile.brake.duration)
                    times.append(t0)
                    times.extend(t0 + np.cumsum(profile.t))
            all_times = np.array(times)
        else:
            all_times = np.concatenate(
                [
                    [0.0, self.duration_s],
                    pieces.brake_s,
                    (pieces.brake_s[:, None] + pieces.t_sum).ravel(),
                ]
            )
        knots = np.unique(np.clip(all_times, 0.0, self.duration_s))
        return self.start_time_s + knots

    def position_extrema(self, sample_step_s: float | None = None) -> tuple[FloatArray, FloatArray]:
        """(lowest, highest) position of each joint over the whole plan.

        Exact, from the profiles' closed form; for a plan not made of plain
        profiles, Ruckig's own extrema, widened by samples every ``sample_step_s``
        if given (see the module's note on why).
        """
        pieces = self._pieces()
        if pieces is not None:
            return _extrema_kernel(
                self.duration_s,
                pieces.brake_s,
                pieces.brake_t,
                pieces.brake_pvaj,
                pieces.t_sum,
                pieces.pvaj,
            )
        low, high = self.reported_extrema()
        if sample_step_s is not None:
            times = np.append(np.arange(0.0, self.duration_s, sample_step_s), self.duration_s)
            q = self.sample(self.start_time_s + times)[0]
            low, high = np.minimum(low, q.min(axis=0)), np.maximum(high, q.max(axis=0))
        return low, high

    def reported_extrema(self) -> tuple[FloatArray, FloatArray]:
        """(lowest, highest) position of each joint as Ruckig reports them: positions the
        plan reaches, but it may miss an overshoot (see the module)."""
        ext = self._trajectory.position_extrema
        return np.array([e.min for e in ext]), np.array([e.max for e in ext])


@dataclass(frozen=True, eq=False)
class _Pieces:
    """One section of Ruckig profiles as arrays (D joints): per joint its optional
    two-step brake before the profile, the profile's seven constant-jerk steps, and
    the state each step starts from (the eighth: the end, held with zero jerk)."""

    brake_s: FloatArray  # (D,) the brake's duration
    brake_t: FloatArray  # (D, 2) its steps' durations
    brake_pvaj: FloatArray  # (4, D, 2) its steps' start states and jerks
    t_sum: FloatArray  # (D, 7) the profile's step ends
    pvaj: FloatArray  # (4, D, 8) its steps' start states and jerks (the 8th: the end)


def _pieces_of(trajectory: Trajectory) -> _Pieces | tuple[()]:
    """The arrays of ``trajectory``, or () if it is not one section without a final
    acceleration profile (then only Ruckig's own ``at_time`` evaluates it)."""
    if len(trajectory.profiles) != 1:
        return ()
    section = trajectory.profiles[0]
    if any(float(p.accel.duration) != 0.0 for p in section):
        return ()
    # Every joint's numbers in one row, one conversion: the profile's step durations
    # (7), jerks (7), start states (3 x 8: p, v, a), the brake's durations (2), start
    # states and jerks (4 x 2) and its total duration.
    rows = np.array(
        [
            [*p.t, *p.j, *p.p, *p.v, *p.a, *b.t, *b.p, *b.v, *b.a, *b.j, b.duration]
            for p in section
            for b in (p.brake,)
        ],
        dtype=float,
    )
    t = rows[:, 0:7]
    t_sum = np.empty_like(t)
    t_sum[:, 0] = t[:, 0]
    for i in range(1, 7):  # Ruckig's sums, in its order
        t_sum[:, i] = t_sum[:, i - 1] + t[:, i]
    pvaj = np.zeros((4, len(section), 8))
    pvaj[3, :, :7] = rows[:, 7:14]
    for k in range(3):
        pvaj[k] = rows[:, 14 + 8 * k : 22 + 8 * k]
    return _Pieces(
        brake_s=rows[:, 48].copy(),
        brake_t=np.ascontiguousarray(rows[:, 38:40]),
        brake_pvaj=np.ascontiguousarray(rows[:, 40:48].reshape(-1, 4, 2).transpose(1, 0, 2)),
        t_sum=t_sum,
        pvaj=pvaj,
    )


def _integrate(
    t: FloatArray, duration_s: float, pieces: _Pieces
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Ruckig's ``Trajectory.at_time`` at the plan times ``t`` (N,), all at once, with
    its arithmetic in its order (compiled: :func:`_integrate_kernel`)."""
    return _integrate_kernel(
        kernel_array(t),
        float(duration_s),
        pieces.brake_s,
        pieces.brake_t,
        pieces.brake_pvaj,
        pieces.t_sum,
        pieces.pvaj,
    )


@kernel
def _integrate_kernel(
    t: FloatArray,
    duration_s: float,
    brake_s: FloatArray,
    brake_t: FloatArray,
    brake_pvaj: FloatArray,
    t_sum: FloatArray,
    pvaj: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:  # pragma: no cover - compiled
    """For each time and joint: the step it is in (the brake's two, the profile's
    seven, or the end held), and the constant-jerk integration from that step's start."""
    n, dofs = t.shape[0], t_sum.shape[0]
    q, v, a = np.empty((n, dofs)), np.empty((n, dofs)), np.empty((n, dofs))
    for i in range(n):
        ti = t[i]
        for d in range(dofs):
            if ti >= duration_s:  # past the end: from the end state, its time past the profile
                x = ti - (brake_s[d] + t_sum[d, 6])
                p0, v0, a0, j = pvaj[0, d, 7], pvaj[1, d, 7], pvaj[2, d, 7], 0.0
            elif ti < brake_s[d]:  # in the brake: its first or second step
                k = 1 if ti >= brake_t[d, 0] else 0
                x = ti - brake_t[d, 0] if k == 1 else ti
                p0, v0 = brake_pvaj[0, d, k], brake_pvaj[1, d, k]
                a0, j = brake_pvaj[2, d, k], brake_pvaj[3, d, k]
            else:
                x = ti - brake_s[d] if brake_s[d] > 0.0 else ti
                step = 0
                for k in range(7):
                    if x >= t_sum[d, k]:
                        step += 1
                if step > 0:  # the time into its step (the last: past the profile's end)
                    x = x - t_sum[d, step - 1]
                p0, v0, a0 = pvaj[0, d, step], pvaj[1, d, step], pvaj[2, d, step]
                j = 0.0 if step == 7 else pvaj[3, d, step]
            q[i, d] = p0 + x * (v0 + x * (a0 / 2 + x * j / 6))
            v[i, d] = v0 + x * (a0 + x * j / 2)
            a[i, d] = a0 + x * j
    return q, v, a


@kernel
def _extend(low, high, d, p0, v0, a0, j, duration):
    """Widen joint ``d``'s (low, high) by one constant-jerk step of ``duration`` from
    (p0, v0, a0): its end, and where its velocity turns inside it."""
    if duration <= 0.0:
        return
    roots = np.empty(3)
    roots[0] = duration
    count = 1
    if j != 0.0:  # j/2 x^2 + a0 x + v0 = 0
        disc = a0 * a0 - 2.0 * j * v0
        if disc >= 0.0:
            r = np.sqrt(disc)
            roots[1], roots[2] = (-a0 + r) / j, (-a0 - r) / j
            count = 3
    elif a0 != 0.0:
        roots[1] = -v0 / a0
        count = 2
    for i in range(count):
        x = roots[i]
        if 0.0 < x <= duration:
            p = p0 + x * (v0 + x * (a0 / 2 + x * j / 6))
            low[d] = min(low[d], p)
            high[d] = max(high[d], p)


@kernel
def _extrema_kernel(
    duration_s: float,
    brake_s: FloatArray,
    brake_t: FloatArray,
    brake_pvaj: FloatArray,
    t_sum: FloatArray,
    pvaj: FloatArray,
) -> tuple[FloatArray, FloatArray]:  # pragma: no cover - compiled
    """Each joint's lowest and highest position over [0, ``duration_s``], from the
    steps :func:`_integrate_kernel` evaluates: the brake's two, the profile's seven,
    and the end held (with its velocity) up to the duration."""
    dofs = t_sum.shape[0]
    low, high = np.empty(dofs), np.empty(dofs)
    for d in range(dofs):
        left = duration_s  # of the plan, from the step's start
        if brake_s[d] > 0.0:
            start = brake_pvaj[0, d, 0]
            low[d], high[d] = start, start
            for k in range(2):
                span = min(brake_t[d, k], left)
                _extend(
                    low,
                    high,
                    d,
                    brake_pvaj[0, d, k],
                    brake_pvaj[1, d, k],
                    brake_pvaj[2, d, k],
                    brake_pvaj[3, d, k],
                    span,
                )
                left -= brake_t[d, k]
        else:
            low[d], high[d] = pvaj[0, d, 0], pvaj[0, d, 0]
        before = 0.0
        for k in range(7):
            span = min(t_sum[d, k] - before, left)
            _extend(low, high, d, pvaj[0, d, k], pvaj[1, d, k], pvaj[2, d, k], pvaj[3, d, k], span)
            left -= t_sum[d, k] - before
            before = t_sum[d, k]
        _extend(low, high, d, pvaj[0, d, 7], pvaj[1, d, 7], pvaj[2, d, 7], 0.0, left)
    return low, high


class JointPlanner:
    """Plans jerk-limited moves to a target position and velocity, on time or not at all.

    Args:
        limits: The joint limits.
        position_margin: Distance every plan keeps from the position limits (rad or m).
        speed_fraction: Share of the velocity, acceleration and jerk limits plans use
            (headroom for the feedback controller).
        acceleration_fraction: Share of the acceleration and jerk limits instead, if
            given (a gentle move that may still reach the same speeds).
        check_step_s: Sampling step of the position check of a plan not made of
            plain profiles, s (the others' extrema are exact). Between samples a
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
        acceleration_fraction: float | None = None,
    ) -> None:
        self.limits = limits
        self.margin = position_margin
        self.fraction = speed_fraction
        self.acceleration_fraction = (
            speed_fraction if acceleration_fraction is None else acceleration_fraction
        )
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
        inp.max_acceleration = (self.acceleration_fraction * lim.acceleration).tolist()
        inp.max_jerk = (self.acceleration_fraction * lim.jerk).tolist()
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
        lo, hi = lim.lower + self.margin, lim.upper - self.margin
        # 10 um into the margin is let pass: what the 2 ms sampling of the position check
        # this exact one replaced could miss (a plan's target sits on the margin when the
        # IK clipped it there).
        tol = POSITION_SLACK
        # What Ruckig reports the plan reaches refuses it at once, if it is out; else the
        # exact extrema (their arrays cost more) decide.
        low, high = plan.reported_extrema()
        bad = np.nonzero((low < lo - tol) | (high > hi + tol))[0]
        if not bad.size:
            low, high = plan.position_extrema(self.check_step_s)
            bad = np.nonzero((low < lo - tol) | (high > hi + tol))[0]
        if bad.size:
            j = int(bad[0])
            return Refusal(
                Reason.POSITION_LIMITS,
                f"joint {j} would reach [{low[j]:.3f}, {high[j]:.3f}], limits "
                f"[{lo[j]:.3f}, {hi[j]:.3f}]",
            )
        return plan
