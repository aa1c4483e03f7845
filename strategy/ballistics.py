"""Drag-free ballistics that turn a bounce point and speed into the action's bounce angles.

The strategy scores many candidate returns per stroke, so it uses the
closed-form vacuum parabola from the hitting point to the bounce point (the
robot's planner later shoots on the full ball model). For a horizontal
distance D, a drop dz from the hitting height to the ball's centre at the
bounce and a flight time t, the speed at the bounce is::

    V(t)^2 = (D / t)^2 + (dz / t + g t / 2)^2

which is large for both very short and very long flights; the direct (short,
flat) solution is taken. A bounce speed below the minimum of V is impossible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt.core.geometry import ITTF_BALL, ITTF_TABLE

FloatArray = NDArray[np.float64]
GRAVITY_MPS2 = 9.81


@dataclass(frozen=True, eq=False)
class Shots:
    """Vacuum shots from hitting points to bounce points (arrays of N).

    Attributes:
        feasible: A direct shot with that bounce speed exists.
        flight_time_s: Time from hit to bounce.
        angle_y_rad: Horizontal direction ``atan2(v_y, v_x)`` at the bounce.
        angle_z_rad: Angle below the horizontal at the bounce.
        net_clearance_m: Height of the ball's centre above the net's top at x = 0
            (negative: into the net); NaN where infeasible.
        min_speed_mps: The slowest bounce speed any shot to that point can have.
    """

    feasible: NDArray[np.bool_]
    flight_time_s: FloatArray
    angle_y_rad: FloatArray
    angle_z_rad: FloatArray
    net_clearance_m: FloatArray
    min_speed_mps: FloatArray


def direct_shots(
    hitting_point_m: ArrayLike, target_xy_m: ArrayLike, speed_mps: ArrayLike, iterations: int = 50
) -> Shots:
    """The direct vacuum shot from each hitting point (x, y, z) to each bounce point at each speed.

    Inputs broadcast over a leading dimension N. The ball's centre is one
    radius above the table at the bounce.
    """
    h = np.atleast_2d(np.asarray(hitting_point_m, dtype=float))
    b = np.atleast_2d(np.asarray(target_xy_m, dtype=float))
    v = np.atleast_1d(np.asarray(speed_mps, dtype=float))
    n = max(h.shape[0], b.shape[0], v.shape[0])
    h = np.broadcast_to(h, (n, 3))
    b = np.broadcast_to(b, (n, 2))
    v = np.broadcast_to(v, (n,))
    delta = b - h[:, :2]
    distance = np.linalg.norm(delta, axis=1)
    drop = h[:, 2] - ITTF_BALL.radius_m
    g = GRAVITY_MPS2

    def speed2(t: FloatArray) -> FloatArray:
        return (distance / t) ** 2 + (drop / t + 0.5 * g * t) ** 2

    # V^2(t) falls then rises; its minimum lies below t_max = sqrt(4 D / g + ...): find it by
    # golden-section search, then bisect the falling branch for the requested speed.
    lo = np.full(n, 1e-3)
    hi = np.full(n, 3.0)
    ratio = 0.5 * (np.sqrt(5.0) - 1.0)
    for _ in range(iterations):
        a = hi - ratio * (hi - lo)
        c = lo + ratio * (hi - lo)
        left = speed2(a) < speed2(c)
        hi = np.where(left, c, hi)
        lo = np.where(left, lo, a)
    t_min = 0.5 * (lo + hi)
    feasible = speed2(t_min) <= v**2
    lo = np.full(n, 1e-3)
    hi = t_min.copy()
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        too_fast = speed2(mid) > v**2  # on the falling branch: a longer flight is slower
        lo = np.where(too_fast, mid, lo)
        hi = np.where(too_fast, hi, mid)
    t = 0.5 * (lo + hi)
    horizontal = distance / t
    vertical_down = drop / t + 0.5 * g * t
    angle_z = np.arctan2(vertical_down, horizontal)
    angle_y = np.arctan2(delta[:, 1], delta[:, 0])
    # Height at the net plane x = 0 (for shots that cross it).
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.clip((0.0 - h[:, 0]) / delta[:, 0], 0.0, 1.0)
    tn = s * t
    vz0 = -(drop / t) + 0.5 * g * t  # launch vertical velocity (up positive)
    z_net = h[:, 2] + vz0 * tn - 0.5 * g * tn**2
    clearance = z_net - (ITTF_TABLE.net_height_m + ITTF_BALL.radius_m)
    nan = np.full(n, np.nan)
    return Shots(
        feasible=feasible,
        flight_time_s=np.where(feasible, t, nan),
        angle_y_rad=angle_y,
        angle_z_rad=np.where(feasible, angle_z, nan),
        net_clearance_m=np.where(feasible, clearance, nan),
        min_speed_mps=np.sqrt(speed2(t_min)),
    )
