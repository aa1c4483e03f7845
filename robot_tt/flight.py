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
step. Bounces use the model's own :func:`robot_tt.ball.impact`.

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
from numpy.typing import NDArray

from robot_tt.ball import DEFAULT_BALL_MODEL, BallModel, BallState, impact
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


def _acceleration(v: FloatArray, w: FloatArray, kd: float, km: float, g: float) -> FloatArray:
    speed = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2 + v[:, 2] ** 2)[:, None]
    a = np.empty_like(v)
    a[:, 0] = km * (w[:, 1] * v[:, 2] - w[:, 2] * v[:, 1])
    a[:, 1] = km * (w[:, 2] * v[:, 0] - w[:, 0] * v[:, 2])
    a[:, 2] = km * (w[:, 0] * v[:, 1] - w[:, 1] * v[:, 0]) - g
    a -= kd * speed * v
    return a


def _rk4(
    p: FloatArray, v: FloatArray, w: FloatArray, h: FloatArray, kd: float, km: float, g: float
) -> tuple[FloatArray, FloatArray]:
    """One RK4 step of the flight ODE; ``h`` has shape (N, 1)."""
    k1 = _acceleration(v, w, kd, km, g)
    v2 = v + 0.5 * h * k1
    k2 = _acceleration(v2, w, kd, km, g)
    v3 = v + 0.5 * h * k2
    k3 = _acceleration(v3, w, kd, km, g)
    v4 = v + h * k3
    k4 = _acceleration(v4, w, kd, km, g)
    return p + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4), v + (h / 6.0) * (
        k1 + 2.0 * k2 + 2.0 * k3 + k4
    )


def _hermite(y0: FloatArray, d0: FloatArray, y1: FloatArray, d1: FloatArray, s: FloatArray):
    """Cubic Hermite interpolant at fractions ``s`` (``d`` are derivatives times the step)."""
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * y0
        + (s3 - 2 * s2 + s) * d0
        + (-2 * s3 + 3 * s2) * y1
        + (s3 - s2) * d1
    )


def _crossing(y0: FloatArray, d0: FloatArray, y1: FloatArray, d1: FloatArray) -> FloatArray:
    """Fraction of the step where the interpolant goes from y0 > 0 to y1 <= 0 (bisection)."""
    lo, hi = np.zeros_like(y0), np.ones_like(y0)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        below = _hermite(y0, d0, y1, d1, mid) <= 0.0
        hi = np.where(below, mid, hi)
        lo = np.where(below, lo, mid)
    return 0.5 * (lo + hi)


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
    kd, km, g = model.drag_k_per_m, model.magnus_k_per_rad, model.gravity_mps2
    r = model.ball.radius_m
    net_top = table.net_height_m + r
    t = np.zeros(n)
    outcome = np.full(n, TIME)
    active = np.ones(n, dtype=bool)
    count = np.zeros(n, dtype=int)
    nan3 = np.full((n, max_bounces, 3), np.nan)
    b_pos, b_vin, b_vout = nan3.copy(), nan3.copy(), nan3.copy()
    b_win, b_wout = nan3.copy(), nan3.copy()
    b_time = np.full((n, max_bounces), np.nan)
    clearance = np.full(n, np.nan)
    direction = -1.0 if stop_towards_negative_x else 1.0
    normal_up = np.array([0.0, 0.0, 1.0])

    while np.any(active):
        idx = np.nonzero(active)[0]
        h = np.minimum(dt_s, max_time_s - t[idx])[:, None]
        p0, v0, w0 = p[idx], v[idx], w[idx]
        p1, v1 = _rk4(p0, v0, w0, h, kd, km, g)
        hs = h[:, 0]
        # Fraction of the step of each kind of crossing (inf: none in this step).
        s_table = np.full(idx.size, np.inf)
        down = (p0[:, 2] - r > 0.0) & (p1[:, 2] - r <= 0.0)
        if np.any(down):
            k = np.nonzero(down)[0]
            s_table[k] = _crossing(p0[k, 2] - r, v0[k, 2] * hs[k], p1[k, 2] - r, v1[k, 2] * hs[k])
        s_net = np.full(idx.size, np.inf)
        across = np.sign(p0[:, 0]) * np.sign(p1[:, 0]) < 0.0
        if np.any(across):
            k = np.nonzero(across)[0]
            sgn = np.sign(p0[k, 0])
            s_net[k] = _crossing(
                sgn * p0[k, 0], sgn * v0[k, 0] * hs[k], sgn * p1[k, 0], sgn * v1[k, 0] * hs[k]
            )
        s_plane = np.full(idx.size, np.inf)
        if stop_x_m is not None:
            d0 = direction * (stop_x_m - p0[:, 0])  # > 0 before the crossing
            d1 = direction * (stop_x_m - p1[:, 0])
            cross = (d0 > 0.0) & (d1 <= 0.0)
            if np.any(cross):
                k = np.nonzero(cross)[0]
                s_plane[k] = _crossing(
                    d0[k], -direction * v0[k, 0] * hs[k], d1[k], -direction * v1[k, 0] * hs[k]
                )
        plane_kind = np.full(idx.size, PLANE)
        if stop_at_apex:
            top = (v0[:, 2] > 0.0) & (v1[:, 2] <= 0.0)
            if np.any(top):
                k = np.nonzero(top)[0]
                a0 = _acceleration(v0[k], w0[k], kd, km, g)[:, 2]
                a1 = _acceleration(v1[k], w0[k], kd, km, g)[:, 2]
                s_top = _crossing(v0[k, 2], a0 * hs[k], v1[k, 2], a1 * hs[k])
                earlier = s_top < s_plane[k]
                s_plane[k[earlier]] = s_top[earlier]
                plane_kind[k[earlier]] = APEX
        # The net line: judged where the ball crosses it, whatever else the step holds.
        net_first = np.isfinite(s_net) & (s_net <= np.minimum(s_table, s_plane))
        if np.any(net_first):
            k = np.nonzero(net_first)[0]
            s = s_net[k]
            y = _hermite(p0[k, 1], v0[k, 1] * hs[k], p1[k, 1], v1[k, 1] * hs[k], s)
            z = _hermite(p0[k, 2], v0[k, 2] * hs[k], p1[k, 2], v1[k, 2] * hs[k], s)
            beside = np.abs(y) > table.net_half_span_m + r
            clearance[idx[k]] = np.where(beside, np.nan, z - net_top)
            caught = ~beside & (z < net_top)
            if np.any(caught):
                kk = k[caught]
                pe, ve = _rk4(p0[kk], v0[kk], w0[kk], (s[caught] * hs[kk])[:, None], kd, km, g)
                gi = idx[kk]
                p[gi], v[gi], t[gi] = pe, ve, t[gi] + s[caught] * hs[kk]
                outcome[gi], active[gi] = NET, False
                s_table[kk], s_plane[kk] = np.inf, np.inf
        # Otherwise the earliest of the table's plane and the stop plane.
        moving = active[idx]
        table_first = moving & np.isfinite(s_table) & (s_table <= s_plane)
        plane_first = moving & np.isfinite(s_plane) & (s_plane < s_table)
        plain = moving & ~table_first & ~plane_first
        gi = idx[plain]
        p[gi], v[gi], t[gi] = p1[plain], v1[plain], t[gi] + hs[plain]
        if np.any(plane_first):
            k = np.nonzero(plane_first)[0]
            pe, ve = _rk4(p0[k], v0[k], w0[k], (s_plane[k] * hs[k])[:, None], kd, km, g)
            gi = idx[k]
            p[gi], v[gi], t[gi] = pe, ve, t[gi] + s_plane[k] * hs[k]
            outcome[gi], active[gi] = plane_kind[k], False
        if np.any(table_first):
            k = np.nonzero(table_first)[0]
            pe, ve = _rk4(p0[k], v0[k], w0[k], (s_table[k] * hs[k])[:, None], kd, km, g)
            pe[:, 2] = r  # exactly on the surface
            gi = idx[k]
            t[gi] = t[gi] + s_table[k] * hs[k]
            on = table.on_surface(pe)
            off = gi[~on]
            p[off], v[off], outcome[off], active[off] = pe[~on], ve[~on], OFF_TABLE, False
            hit = gi[on]
            if hit.size:
                v_out, w_out = impact(ve[on], w0[k][on], normal_up, model.table, model.ball)
                c = count[hit]
                b_pos[hit, c], b_vin[hit, c], b_win[hit, c] = pe[on], ve[on], w[hit]
                b_vout[hit, c], b_wout[hit, c], b_time[hit, c] = v_out, w_out, t[hit]
                p[hit], v[hit], w[hit] = pe[on], v_out, w_out
                count[hit] += 1
                done = hit[count[hit] >= max_bounces]
                outcome[done], active[done] = BOUNCED, False
        ran_out = active & (t >= max_time_s - 1e-12)
        outcome[ran_out], active[ran_out] = TIME, False
    return Flight(
        outcome=outcome,
        end=BallState(p, v, w),
        end_time_s=t,
        bounces=count,
        bounce_position_world_m=b_pos,
        bounce_velocity_in_world_mps=b_vin,
        bounce_velocity_out_world_mps=b_vout,
        bounce_spin_in_world_radps=b_win,
        bounce_spin_out_world_radps=b_wout,
        bounce_time_s=b_time,
        net_clearance_m=clearance,
    )
