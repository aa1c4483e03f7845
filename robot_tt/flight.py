"""A fast flight of the shared ball model for planning: table bounces, the net line, a plane.

:func:`robot_tt.ball.propagate` is the reference integrator: it knows every
obstacle as a box and caps each step at 2 cm so that no ball skips the net,
which costs hundreds of steps per flight. Shooting and stroke planning ask
hundreds of flights per stroke, and only need to know where a ball crosses the
net line, where it meets the playing surface and where it crosses a hitting
plane. :func:`fly` answers exactly that with the same equations of motion
(RK4, 10 ms steps: the flight's time scales are about a second, so the
integration error stays below a micrometre) and finds each crossing on the
step's cubic Hermite interpolant, then lands on it with an exact partial RK4
step. Bounces follow the model's :func:`robot_tt.ball.impact` on the table.

The flight runs one ball at a time in scalar code compiled by numba (this is
the only module that uses numba; the first call in a fresh checkout compiles
it, about ten seconds, and later runs load it from the cache): about 40 us
per flight against 10 ms for the vectorised numpy loop it replaced, with the
same arithmetic in the same order, so the results are the same to the bit.

What it leaves out, on purpose: the net is a line at ``x = 0`` that a ball
either clears (its centre more than a radius above the net top, or beside the
posts) or fails to clear (``"net"``: no net-cord physics); the table's sides and
the floor are not obstacles (a ball that comes down beside the table stops
there as ``"off_table"``). The tests hold it to :func:`propagate` wherever both
apply.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from robot_tt.ball import DEFAULT_BALL_MODEL, BallModel, BallState
from robot_tt.geometry import ITTF_TABLE, TableGeometry

FloatArray = NDArray[np.float64]

OUTCOMES = ("bounced", "plane", "net", "off_table", "time", "apex")
"""How a flight of :func:`fly` ended, indexed by :attr:`Flight.outcome`:

- ``bounced``: it made ``max_bounces`` bounces on the playing surface;
- ``plane``: it crossed the stop plane;
- ``net``: it did not clear the net (stopped at the net line);
- ``off_table``: it came down to the table's height beside the table;
- ``time``: ``max_time_s`` ran out;
- ``apex``: it reached the top of its flight (with ``stop_at_apex``).
"""
BOUNCED, PLANE, NET, OFF_TABLE, TIME, APEX = range(6)


@dataclass(frozen=True)
class Flight:
    """Result of :func:`fly` for a batch of N balls (B = ``max_bounces``).

    Attributes:
        outcome: (N,) index into :data:`OUTCOMES`.
        end: Each ball's state where it stopped (after its last bounce for
            ``bounced``, at the crossing for ``plane``, ``net`` and ``off_table``).
        end_time_s: (N,) time of the stop from the start, s.
        bounces: (N,) number of bounces on the playing surface.
        bounce_position_world_m: (N, B, 3) ball centre at each bounce (NaN after the last).
        bounce_velocity_in_world_mps: (N, B, 3) velocity just before each bounce.
        bounce_velocity_out_world_mps: (N, B, 3) velocity just after each bounce.
        bounce_spin_in_world_radps: (N, B, 3) spin just before each bounce.
        bounce_spin_out_world_radps: (N, B, 3) spin just after each bounce.
        bounce_time_s: (N, B) time of each bounce from the start, s.
        net_clearance_m: (N,) height of the ball's lowest point above the net top
            where it crossed the net line (NaN if it did not cross, or crossed
            beside the posts).
    """

    outcome: NDArray[np.int_]
    end: BallState
    end_time_s: FloatArray
    bounces: NDArray[np.int_]
    bounce_position_world_m: FloatArray
    bounce_velocity_in_world_mps: FloatArray
    bounce_velocity_out_world_mps: FloatArray
    bounce_spin_in_world_radps: FloatArray
    bounce_spin_out_world_radps: FloatArray
    bounce_time_s: FloatArray
    net_clearance_m: FloatArray


# --- the compiled kernel -------------------------------------------------------------------
# One ball at a time in scalars, compiled by numba (the only module that uses it): a
# planner asks for thousands of single-ball flights per second, and numpy's per-call
# overhead on 3-vectors cost 20 to 40 ms per shot. The arithmetic is written in the
# order of the vectorised reference it replaced, so that results stay bit for bit.


@njit(cache=True)
def _accel(vx, vy, vz, wx, wy, wz, kd, km, g):  # pragma: no cover - compiled
    speed = np.sqrt(vx**2 + vy**2 + vz**2)
    ax = km * (wy * vz - wz * vy) - kd * speed * vx
    ay = km * (wz * vx - wx * vz) - kd * speed * vy
    az = km * (wx * vy - wy * vx) - g - kd * speed * vz
    return ax, ay, az


@njit(cache=True)
def _rk4(p, v, w, h, kd, km, g):  # pragma: no cover - compiled
    """One RK4 step of the flight ODE for one ball: new (position, velocity)."""
    k1 = _accel(v[0], v[1], v[2], w[0], w[1], w[2], kd, km, g)
    v2 = np.empty(3)
    for i in range(3):
        v2[i] = v[i] + 0.5 * h * k1[i]
    k2 = _accel(v2[0], v2[1], v2[2], w[0], w[1], w[2], kd, km, g)
    v3 = np.empty(3)
    for i in range(3):
        v3[i] = v[i] + 0.5 * h * k2[i]
    k3 = _accel(v3[0], v3[1], v3[2], w[0], w[1], w[2], kd, km, g)
    v4 = np.empty(3)
    for i in range(3):
        v4[i] = v[i] + h * k3[i]
    k4 = _accel(v4[0], v4[1], v4[2], w[0], w[1], w[2], kd, km, g)
    p1, v1 = np.empty(3), np.empty(3)
    for i in range(3):
        p1[i] = p[i] + (h / 6.0) * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        v1[i] = v[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return p1, v1


@njit(cache=True)
def _hermite(y0, d0, y1, d1, s):  # pragma: no cover - compiled
    """Cubic Hermite interpolant at fraction ``s`` (``d`` are derivatives times the step)."""
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * y0
        + (s3 - 2 * s2 + s) * d0
        + (-2 * s3 + 3 * s2) * y1
        + (s3 - s2) * d1
    )


@njit(cache=True)
def _crossing(y0, d0, y1, d1):  # pragma: no cover - compiled
    """Fraction of the step where the interpolant goes from y0 > 0 to y1 <= 0 (bisection)."""
    lo, hi = 0.0, 1.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if _hermite(y0, d0, y1, d1, mid) <= 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def _sign(x):  # pragma: no cover - compiled
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@njit(cache=True)
def _table_bounce(v, w, restitution, friction, r, alpha):  # pragma: no cover - compiled
    """:func:`robot_tt.ball.impact` on the table (normal +z, at rest), for one ball."""
    n = (0.0, 0.0, 1.0)
    un = v[0] * n[0] + v[1] * n[1] + v[2] * n[2]
    jn = -(1.0 + restitution) * un if un < 0.0 else 0.0
    c = (w[1] * n[2] - w[2] * n[1], w[2] * n[0] - w[0] * n[2], w[0] * n[1] - w[1] * n[0])
    slip = np.empty(3)
    for i in range(3):
        slip[i] = (v[i] - un * n[i]) - r * c[i]
    slip_speed = np.sqrt(slip[0] * slip[0] + slip[1] * slip[1] + slip[2] * slip[2])
    jt = min(friction * jn, slip_speed / (1.0 + 1.0 / alpha))
    t_hat = np.zeros(3)
    if slip_speed > 1e-12:
        for i in range(3):
            t_hat[i] = slip[i] / slip_speed
    nt = (
        n[1] * t_hat[2] - n[2] * t_hat[1],
        n[2] * t_hat[0] - n[0] * t_hat[2],
        n[0] * t_hat[1] - n[1] * t_hat[0],
    )
    v_out, w_out = np.empty(3), np.empty(3)
    k = jt / (alpha * r)
    for i in range(3):
        v_out[i] = v[i] + jn * n[i] - jt * t_hat[i]
        w_out[i] = w[i] + k * nt[i]
    return v_out, w_out


@njit(cache=True)
def _fly_kernel(
    p_all, v_all, w_all, physics, stop, out, bounce, b_count, b_time
):  # pragma: no cover
    """Fly each ball of (N, 3) ``p_all``, ``v_all``, ``w_all`` in place (see :func:`fly`).

    ``physics``: drag and Magnus constants, gravity, ball radius, net top (ball
    centre), net half span, table half length and half width, table
    restitution and friction, ball inertia factor. ``stop``: max bounces, has
    a stop plane, its x, direction (-1 towards -x), stop at the apex, max
    time, step. Outputs: ``out`` (N, 3) outcome, end time, net clearance;
    ``bounce`` (5, N, B, 3) position, velocity in and out, spin in and out;
    ``b_count`` (N,); ``b_time`` (N, B).
    """
    kd, km, g, r, net_top, net_half_span, half_length, half_width = physics[:8]
    restitution, friction, alpha = physics[8:]
    max_bounces, has_stop, stop_x, direction, stop_at_apex, max_time, dt = stop
    count = b_count
    b_pos, b_vin, b_vout, b_win, b_wout = bounce[0], bounce[1], bounce[2], bounce[3], bounce[4]
    inf = np.inf
    for i in range(p_all.shape[0]):
        p, v, w = p_all[i].copy(), v_all[i].copy(), w_all[i].copy()
        t = 0.0
        result = TIME
        while True:
            h = min(dt, max_time - t)
            p1, v1 = _rk4(p, v, w, h, kd, km, g)
            s_table = inf
            if p[2] - r > 0.0 and p1[2] - r <= 0.0:
                s_table = _crossing(p[2] - r, v[2] * h, p1[2] - r, v1[2] * h)
            s_net = inf
            if _sign(p[0]) * _sign(p1[0]) < 0.0:
                sgn = _sign(p[0])
                s_net = _crossing(sgn * p[0], sgn * v[0] * h, sgn * p1[0], sgn * v1[0] * h)
            s_plane = inf
            if has_stop > 0.0:
                d0 = direction * (stop_x - p[0])  # > 0 before the crossing
                d1 = direction * (stop_x - p1[0])
                if d0 > 0.0 and d1 <= 0.0:
                    s_plane = _crossing(d0, -direction * v[0] * h, d1, -direction * v1[0] * h)
            kind = PLANE
            if stop_at_apex > 0.0 and v[2] > 0.0 and v1[2] <= 0.0:
                a0 = _accel(v[0], v[1], v[2], w[0], w[1], w[2], kd, km, g)[2]
                a1 = _accel(v1[0], v1[1], v1[2], w[0], w[1], w[2], kd, km, g)[2]
                s_top = _crossing(v[2], a0 * h, v1[2], a1 * h)
                if s_top < s_plane:
                    s_plane, kind = s_top, APEX
            # The net line: judged where the ball crosses it, whatever else the step holds.
            if np.isfinite(s_net) and s_net <= min(s_table, s_plane):
                y = _hermite(p[1], v[1] * h, p1[1], v1[1] * h, s_net)
                z = _hermite(p[2], v[2] * h, p1[2], v1[2] * h, s_net)
                beside = abs(y) > net_half_span + r
                out[i, 2] = np.nan if beside else z - net_top
                if not beside and z < net_top:
                    p, v = _rk4(p, v, w, s_net * h, kd, km, g)
                    t = t + s_net * h
                    result = NET
                    break
            # Otherwise the earliest of the table's plane and the stop plane.
            table_first = np.isfinite(s_table) and s_table <= s_plane
            plane_first = np.isfinite(s_plane) and s_plane < s_table
            if plane_first:
                p, v = _rk4(p, v, w, s_plane * h, kd, km, g)
                t = t + s_plane * h
                result = kind
                break
            if table_first:
                pe, ve = _rk4(p, v, w, s_table * h, kd, km, g)
                pe[2] = r  # exactly on the surface
                t = t + s_table * h
                if not (abs(pe[0]) <= half_length and abs(pe[1]) <= half_width):
                    p, v = pe, ve
                    result = OFF_TABLE
                    break
                v_out, w_out = _table_bounce(ve, w, restitution, friction, r, alpha)
                c = count[i]
                b_pos[i, c], b_vin[i, c], b_win[i, c] = pe, ve, w
                b_vout[i, c], b_wout[i, c], b_time[i, c] = v_out, w_out, t
                p, v, w = pe, v_out, w_out
                count[i] += 1
                if count[i] >= max_bounces:
                    result = BOUNCED
                    break
            else:
                p, v = p1, v1
                t = t + h
            if t >= max_time - 1e-12:
                result = TIME
                break
        p_all[i], v_all[i], w_all[i] = p, v, w
        out[i, 0], out[i, 1] = result, t


def fly(
    state: BallState,
    model: BallModel = DEFAULT_BALL_MODEL,
    *,
    max_bounces: int = 1,
    stop_x_m: float | None = None,
    stop_towards_negative_x: bool = True,
    stop_at_apex: bool = False,
    max_time_s: float = 3.0,
    dt_s: float = 0.01,
    table: TableGeometry = ITTF_TABLE,
) -> Flight:
    """Fly balls through up to ``max_bounces`` table bounces, or to the plane ``x = stop_x_m``.

    Args:
        state: A batch of N balls (a single ball is treated as a batch of one).
        model: The ball model.
        max_bounces: Stop right after this many bounces on the playing surface.
        stop_x_m: If given, stop where the ball crosses ``x = stop_x_m`` moving
            towards -x (or +x if ``stop_towards_negative_x`` is False).
        stop_at_apex: Stop where the ball stops rising (its vertical velocity
            turns negative), whichever stop comes first.
        max_time_s: Longest flight, s.
        dt_s: Integration step, s.
        table: The table.

    Returns:
        A :class:`Flight` (see :data:`OUTCOMES` for how each ball's flight ended).
    """
    p = np.atleast_2d(np.asarray(state.position_world_m, dtype=float)).copy()
    v = np.atleast_2d(np.asarray(state.velocity_world_mps, dtype=float)).copy()
    w = np.atleast_2d(np.asarray(state.spin_world_radps, dtype=float)).copy()
    n = p.shape[0]
    out = np.full((n, 3), np.nan)
    bounce = np.full((5, n, max_bounces, 3), np.nan)
    count = np.zeros(n, dtype=np.int64)
    b_time = np.full((n, max_bounces), np.nan)
    physics = (
        float(model.drag_k_per_m),
        float(model.magnus_k_per_rad),
        float(model.gravity_mps2),
        float(model.ball.radius_m),
        float(table.net_height_m + model.ball.radius_m),
        float(table.net_half_span_m),
        float(table.half_length_m),
        float(table.half_width_m),
        float(model.table.restitution),
        float(model.table.friction),
        float(model.ball.inertia_factor),
    )
    stop = (
        float(max_bounces),
        float(stop_x_m is not None),
        0.0 if stop_x_m is None else float(stop_x_m),
        -1.0 if stop_towards_negative_x else 1.0,
        float(stop_at_apex),
        float(max_time_s),
        float(dt_s),
    )
    _fly_kernel(p, v, w, physics, stop, out, bounce, count, b_time)
    return Flight(
        outcome=out[:, 0].astype(int),
        end=BallState(p, v, w),
        end_time_s=out[:, 1].copy(),
        bounces=count,
        bounce_position_world_m=bounce[0],
        bounce_velocity_in_world_mps=bounce[1],
        bounce_velocity_out_world_mps=bounce[2],
        bounce_spin_in_world_radps=bounce[3],
        bounce_spin_out_world_radps=bounce[4],
        bounce_time_s=b_time,
        net_clearance_m=out[:, 2].copy(),
    )
