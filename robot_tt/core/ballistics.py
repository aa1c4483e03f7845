"""Drag-free shots: the vacuum parabola from a hitting point to a bounce point.

For a horizontal distance D from the hitting point to the bounce point, a drop
dz from the hitting height to the ball's centre at the bounce (one radius above
the table) and a flight time t, the drag-free ball leaves the racket with the
horizontal velocity D / t (towards the bounce point) and the vertical velocity
g t / 2 - dz / t, and bounces at the speed::

    V(t)^2 = (D / t)^2 + (dz / t + g t / 2)^2

which is large for both very short and very long flights and least at
``t* = sqrt(2 sqrt(D^2 + dz^2) / g)``. The direct (low, flat) shot at a bounce
speed V is the root below t*; below V(t*) there is none. Gravity and the ball's
radius are the ball model's (:class:`robot_tt.core.ball.BallModel`).

:func:`drag_free_shots` solves a batch of them at once: the strategy screens all
its candidate returns with it, and the robot starts the full model's Newton
(:func:`robot_tt.core.shooting.outgoing_velocity`) from the very shot its
candidate was screened with. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.core.ball import DEFAULT_BALL_MODEL, BallModel
from robot_tt.core.geometry import ITTF_TABLE, TableGeometry

FloatArray = NDArray[np.float64]


class ShootingError(RobotTTError):
    """No shot reaches the requested target (too slow, too far, or into the net)."""


@dataclass(frozen=True, eq=False)
class DragFreeShots:
    """Drag-free shots from hitting points to bounce points (arrays of N).

    Attributes:
        feasible: A direct shot bounces at the asked speed (it is no slower
            than ``slowest_mps``).
        flight_time_s: That shot's time from the hit to the bounce (NaN where
            there is none).
        angle_y_rad: Horizontal direction ``atan2(v_y, v_x)`` at the bounce.
        angle_z_rad: Angle below the horizontal at the bounce (NaN where there is
            no shot).
        net_clearance_m: Height of the ball's centre above the net's top at
            x = 0 (negative: into the net; NaN where there is no shot).
        slowest_mps: The slowest bounce speed of any drag-free shot to that point.
        launch_velocity_mps: (N, 3) The velocity that shot leaves the hitting
            point with, a start for the full model's Newton; where it is flatter
            than the flattest that passes ``net_clearance_m`` over the net, that
            one's, and where the speed is too slow, the slowest shot's (or again
            the flattest that clears the net, if that is longer).
    """

    feasible: NDArray[np.bool_]
    flight_time_s: FloatArray
    angle_y_rad: FloatArray
    angle_z_rad: FloatArray
    net_clearance_m: FloatArray
    slowest_mps: FloatArray
    launch_velocity_mps: FloatArray


def drag_free_shots(
    hitting_point_m: ArrayLike,
    target_xy_m: ArrayLike,
    bounce_speed_mps: ArrayLike,
    model: BallModel = DEFAULT_BALL_MODEL,
    drag_allowance: float = 1.0,
    net_clearance_m: float = 0.01,
    table: TableGeometry = ITTF_TABLE,
) -> DragFreeShots:
    """The low, direct drag-free shot from each hitting point (x, y, z) to each bounce
    point at each bounce speed over ``drag_allowance``.

    Inputs broadcast over a leading dimension N. Drag slows a ball by 5 to 15 %
    by its bounce, so a ``drag_allowance`` of about 0.9 aims the drag-free shot
    at the pace the real one has before drag takes it, and the full model's
    Newton started from it stays on the low branch. From the slowest shot
    (where the speed is below the slowest) Newton may well end on the high
    branch: a lob that leaves at 45 to 50 degrees, where the low shot at the
    same bounce speed leaves at 15 to 25 degrees.

    Raises:
        ShootingError: if ``drag_allowance`` is not in (0, 1].
    """
    if not 0.0 < drag_allowance <= 1.0:
        raise ShootingError(f"the drag allowance must be in (0, 1], not {drag_allowance}")
    hit, target, speed = _rows(hitting_point_m, target_xy_m, bounce_speed_mps)
    speed = speed / drag_allowance
    g, r = model.gravity_mps2, model.ball.radius_m
    delta, distance, drop = _reach(hit, target, r)
    # The bounce speed falls all the way to its least, at t_least: the low shot's
    # time is the root below it.
    t_least = np.sqrt(2.0 * np.hypot(distance, drop) / g)
    least2 = _speed2(distance, drop, t_least, g)
    speed2 = _square(speed)
    t = np.where(least2 < speed2, direct_flight_time(distance, drop, speed, g, t_least), t_least)
    launch = launch_velocity(
        delta, drop, np.maximum(t, flattest_time(hit, target, net_clearance_m, model, table)), g
    )
    feasible = least2 <= speed2
    horizontal, down = _bounce(distance, drop, t, g)
    # The ball centre's height over the net plane x = 0 (for shots that cross it).
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.clip((0.0 - hit[:, 0]) / delta[:, 0], 0.0, 1.0)
    tn = s * t
    z_net = hit[:, 2] + launch_velocity(delta, drop, t, g)[:, 2] * tn - 0.5 * g * tn**2
    nan = np.full(len(t), np.nan)
    return DragFreeShots(
        feasible=feasible,
        flight_time_s=np.where(feasible, t, nan),
        angle_y_rad=np.arctan2(delta[:, 1], delta[:, 0]),
        angle_z_rad=np.where(feasible, np.arctan2(down, horizontal), nan),
        net_clearance_m=np.where(feasible, z_net - (table.net_height_m + r), nan),
        slowest_mps=np.sqrt(least2),
        launch_velocity_mps=launch,
    )


def direct_flight_time(
    distance_m: FloatArray,
    drop_m: FloatArray,
    bounce_speed_mps: FloatArray,
    gravity_mps2: float,
    longest_s: FloatArray,
) -> FloatArray:
    """The direct flight times whose drag-free bounce speed is ``bounce_speed_mps``: the
    short branch, where the speed falls as the flight lengthens, clipped to
    [1 ms, ``longest_s``] (``longest_s`` for a speed below the slowest flight's).

    In closed form: with horizontal distance D, drop dz and flight time t, the bounce
    speed squared is (D² + dz²)/t² + g dz + g² t²/4, a quadratic in u = t² whose
    smaller root is u = 2 (D² + dz²) / (S - g dz + sqrt((S - g dz)² - g² (D² + dz²)))
    for a speed squared S (written so that it does not cancel)."""
    g = gravity_mps2
    reach2 = _square(distance_m) + _square(drop_m)
    a = _square(bounce_speed_mps) - g * np.asarray(drop_m, dtype=float)
    disc = _square(a) - g * g * reach2
    longest = np.asarray(longest_s, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.sqrt(2.0 * reach2 / (a + np.sqrt(disc)))
    real = (disc >= 0.0) & (a > 0.0)
    return np.where(real, np.clip(t, 1e-3, longest), longest)


def flattest_time(
    hitting_point_m: FloatArray,
    target_xy_m: FloatArray,
    net_clearance_m: float,
    model: BallModel = DEFAULT_BALL_MODEL,
    table: TableGeometry = ITTF_TABLE,
) -> FloatArray:
    """The shortest drag-free flights from the hitting points (N, 3) to the targets
    (N, 2) whose ball centre passes ``net_clearance_m`` over the net top (plus a
    radius) at ``x = 0``, s (1 ms for a flight that does not cross the net line):
    a longer one arcs higher."""
    g, r = model.gravity_mps2, model.ball.radius_m
    x0, x1, z0 = hitting_point_m[:, 0], target_xy_m[:, 0], hitting_point_m[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -x0 / (x1 - x0)  # fraction of the way at the net line
        need = table.net_height_m + r + net_clearance_m - (z0 + (r - z0) * s)
        t = np.sqrt(np.maximum(2.0 * need / (g * s * (1.0 - s)), 1e-6))
    return np.where(x0 * x1 >= 0.0, 1e-3, t)


def launch_velocity(
    delta_xy_m: FloatArray, drop_m: FloatArray, flight_time_s: FloatArray, gravity_mps2: float
) -> FloatArray:
    """(N, 3) The velocity of the drag-free flights that cover ``delta_xy_m`` (N, 2)
    and come down by ``drop_m`` in ``flight_time_s``."""
    t = flight_time_s
    return np.column_stack(
        [delta_xy_m[:, 0] / t, delta_xy_m[:, 1] / t, -(drop_m / t) + 0.5 * gravity_mps2 * t]
    )


def reach(
    hitting_point_m: FloatArray, target_xy_m: FloatArray, model: BallModel = DEFAULT_BALL_MODEL
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """From the hitting points (N, 3) to the targets (N, 2): the horizontal offsets
    (N, 2), their lengths and the drops to the ball's centre at the bounce (N,)."""
    return _reach(hitting_point_m, target_xy_m, model.ball.radius_m)


def direct_speed_band_mps(
    hit_point_m: ArrayLike,
    target_xy_m: ArrayLike,
    net_clearance_m: float = 0.01,
    model: BallModel = DEFAULT_BALL_MODEL,
    table: TableGeometry = ITTF_TABLE,
) -> tuple[float, float]:
    """Drag-free estimate of the slowest and fastest bounce speeds of shots that clear the net.

    For fixed end points, a longer flight arcs higher: the vacuum parabola whose
    centre passes ``net_clearance_m`` above the net top (plus a ball radius) at
    ``x = 0`` is the flattest allowed one, and its bounce speed the fastest;
    the slowest is the least bounce speed over all longer flights (up to 3 s,
    sampled). A shot that does not cross the net line has no fastest
    (infinity). Drag makes both true bounds lower: on this table by about 5 %
    (slowest) and 10 to 15 % (fastest).
    """
    hit, target, _ = _rows(hit_point_m, target_xy_m, 0.0)
    g = model.gravity_mps2
    _, distance, drop = reach(hit, target, model)
    t_flattest = float(flattest_time(hit, target, net_clearance_m, model, table)[0])
    times = np.linspace(t_flattest, max(3.0, t_flattest), 600)
    speeds = np.hypot(*_bounce(float(distance[0]), float(drop[0]), times, g))
    fastest = float(speeds[0]) if hit[0, 0] * target[0, 0] < 0.0 else float("inf")
    return float(speeds.min()), fastest


def _rows(
    hitting_point_m: ArrayLike, target_xy_m: ArrayLike, speed_mps: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    h, b = np.asarray(hitting_point_m, dtype=float), np.asarray(target_xy_m, dtype=float)
    v = np.asarray(speed_mps, dtype=float)
    if h.ndim not in (1, 2) or h.shape[-1] != 3 or b.ndim not in (1, 2) or b.shape[-1] != 2:
        raise ShootingError(
            f"hitting points (N, 3) and targets (N, 2), not {h.shape} and {b.shape}"
        )
    if v.ndim > 1:
        raise ShootingError(f"bounce speeds (N,), not {v.shape}")
    h, b, v = h.reshape(-1, 3), b.reshape(-1, 2), v.reshape(-1)
    n = max(h.shape[0], b.shape[0], v.shape[0])
    # Broadcast only what needs it (np.broadcast_to costs more than the shot of one row).
    return (
        h if h.shape[0] == n else np.broadcast_to(h, (n, 3)),
        b if b.shape[0] == n else np.broadcast_to(b, (n, 2)),
        v if v.shape[0] == n else np.broadcast_to(v, (n,)),
    )


def _reach(
    hit: FloatArray, target: FloatArray, radius_m: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    delta = target - hit[:, :2]
    # Each row's length from its dot product, (1, 2) @ (2, 1): the very bits of
    # np.linalg.norm of one row (whose dot may fuse the multiply and the add).
    distance = np.sqrt(np.matmul(delta[:, None, :], delta[:, :, None])[:, 0, 0])
    return delta, distance, hit[:, 2] - radius_m


def _bounce(
    distance: FloatArray | float, drop: FloatArray | float, t: FloatArray, g: float
) -> tuple[FloatArray, FloatArray]:
    """The horizontal and the downward speed at the bounce of the drag-free flight of time t."""
    return distance / t, drop / t + 0.5 * g * t


def _speed2(distance: FloatArray, drop: FloatArray, t: FloatArray, g: float) -> FloatArray:
    horizontal, down = _bounce(distance, drop, t, g)
    return _square(horizontal) + _square(down)


def _square(x: ArrayLike) -> FloatArray:
    """x squared by C's pow, as Python's ``float ** 2`` takes it (not always the
    rounded x * x): a batch then solves each shot to the bit as one shot in floats."""
    return np.float_power(x, 2)
