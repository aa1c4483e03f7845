"""A fast flight of the shared ball model for planning: table bounces, the net line, a plane.

:func:`robot_tt.core.ball.propagate` is the reference integrator: it knows every
obstacle as a box and caps each step at 2 cm so that no ball skips the net,
which costs hundreds of steps per flight. Shooting and stroke planning ask
hundreds of flights per stroke, and only need to know where a ball crosses the
net line, where it meets the playing surface and where it crosses a hitting
plane. :func:`fly` answers exactly that with the same equations of motion
(RK4, 10 ms steps: the flight's time scales are about a second, so the
integration error stays below a micrometre) and finds each crossing on the
step's cubic Hermite interpolant, then lands on it with an exact partial RK4
step. Bounces follow the model's :func:`robot_tt.core.ball.impact` on the table.

The flight runs one ball at a time in scalar code compiled by numba (the
first call in a fresh checkout compiles it, about ten seconds, and later runs
load it from the cache): about 40 us
per flight against 10 ms for the vectorised numpy loop it replaced, with the
same arithmetic in the same order, so the results are the same to the bit.
The two solvers a stroke plan calls for every candidate return are compiled
here too, on the same terms (bit for bit with the numpy code they replaced):
:func:`launch`, Newton's method on the launch velocity that reaches a bounce
(behind :func:`robot_tt.core.shooting.outgoing_velocity` and ``serve_velocity``),
and :func:`racket_inversion`, the racket that gives a wanted outgoing
velocity through the model's racket impact (behind
:func:`robot_tt.core.shooting.racket_for`). Together they took 80 % of a decision's
time in numpy; now a candidate costs about a millisecond.

What it leaves out, on purpose: the net is a line at ``x = 0`` that a ball
either clears (its centre more than a radius above the net top, or beside the
posts) or fails to clear (``"net"``: no net-cord physics); the table's sides and
the floor are not obstacles (a ball that comes down beside the table stops
there as ``"off_table"``). The tests hold it to :func:`propagate` wherever both
apply.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt.core.ball import DEFAULT_BALL_MODEL, BallModel, BallModelError, BallState
from robot_tt.core.compiled import kernel, kernel_array
from robot_tt.core.geometry import ITTF_TABLE, TableGeometry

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
        crossings: With ``fly(..., cross_x_m=...)``, where each ball crossed those
            planes on its way (:class:`PlaneCrossings`), else None.
        jacobian: (N, 10, 9) with ``fly(..., jacobian=True)``, else None: the
            derivatives of each ball's end state (position, velocity, spin; rows
            0 to 8) and of its end time (row 9) with respect to its start state
            (position, velocity, spin), through its bounces and its stop.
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
    jacobian: FloatArray | None = None
    crossings: PlaneCrossings | None = None


@dataclass(frozen=True)
class PlaneCrossings:
    """Where the balls of a flight crossed planes ``x = const`` on their way (K planes;
    :func:`fly`'s ``cross_x_m``): each exactly where a flight stopping at that plane
    would have ended.

    Attributes:
        x_m: (K,) the planes' x, m.
        position_world_m, velocity_world_mps, spin_world_radps: (N, K, 3) each ball
            at each crossing (NaN where it did not cross).
        time_s: (N, K) time of each crossing from the start, s (NaN: not crossed).
        bounces: (N, K) table bounces before each crossing (0 where not crossed).
    """

    x_m: FloatArray
    position_world_m: FloatArray
    velocity_world_mps: FloatArray
    spin_world_radps: FloatArray
    time_s: FloatArray
    bounces: NDArray[np.int_]


# --- the compiled kernel -------------------------------------------------------------------
# One ball at a time in scalars, compiled by numba: a
# planner asks for thousands of single-ball flights per second, and numpy's per-call
# overhead on 3-vectors cost 20 to 40 ms per shot. The arithmetic is written in the
# order of the vectorised reference it replaced, so that results stay bit for bit.


@kernel
def _accel(vx, vy, vz, wx, wy, wz, kd, km, g):  # pragma: no cover - compiled
    speed = np.sqrt(vx**2 + vy**2 + vz**2)
    ax = km * (wy * vz - wz * vy) - kd * speed * vx
    ay = km * (wz * vx - wx * vz) - kd * speed * vy
    az = km * (wx * vy - wy * vx) - g - kd * speed * vz
    return ax, ay, az


@kernel
def _rk4(p, v, w, h, kd, km, g):  # pragma: no cover - compiled
    """One RK4 step of the flight ODE for one ball: new (position, velocity).

    The stages are scalars (tuples), not arrays: the same arithmetic without the
    allocations, which were most of a step's cost."""
    k1 = _accel(v[0], v[1], v[2], w[0], w[1], w[2], kd, km, g)
    v2 = (v[0] + 0.5 * h * k1[0], v[1] + 0.5 * h * k1[1], v[2] + 0.5 * h * k1[2])
    k2 = _accel(v2[0], v2[1], v2[2], w[0], w[1], w[2], kd, km, g)
    v3 = (v[0] + 0.5 * h * k2[0], v[1] + 0.5 * h * k2[1], v[2] + 0.5 * h * k2[2])
    k3 = _accel(v3[0], v3[1], v3[2], w[0], w[1], w[2], kd, km, g)
    v4 = (v[0] + h * k3[0], v[1] + h * k3[1], v[2] + h * k3[2])
    k4 = _accel(v4[0], v4[1], v4[2], w[0], w[1], w[2], kd, km, g)
    p1, v1 = np.empty(3), np.empty(3)
    for i in range(3):
        p1[i] = p[i] + (h / 6.0) * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i])
        v1[i] = v[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return p1, v1


@kernel
def _hermite(y0, d0, y1, d1, s):  # pragma: no cover - compiled
    """Cubic Hermite interpolant at fraction ``s`` (``d`` are derivatives times the step)."""
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * y0
        + (s3 - 2 * s2 + s) * d0
        + (-2 * s3 + 3 * s2) * y1
        + (s3 - s2) * d1
    )


@kernel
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


@kernel
def _sign(x):  # pragma: no cover - compiled
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@kernel
def _impact(v, w, n_in, vs, restitution, friction, r, alpha):  # pragma: no cover - compiled
    """:func:`robot_tt.core.ball.impact` for one ball, in the same order of operations."""
    norm_n = np.sqrt(n_in[0] * n_in[0] + n_in[1] * n_in[1] + n_in[2] * n_in[2])
    n = np.empty(3)
    u = np.empty(3)
    for i in range(3):
        n[i] = n_in[i] / norm_n
        u[i] = v[i] - vs[i]
    un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
    jn = -(1.0 + restitution) * un if un < 0.0 else 0.0
    c = (w[1] * n[2] - w[2] * n[1], w[2] * n[0] - w[0] * n[2], w[0] * n[1] - w[1] * n[0])
    slip = np.empty(3)
    for i in range(3):
        slip[i] = (u[i] - un * n[i]) - r * c[i]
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


@kernel
def _table_bounce(v, w, restitution, friction, r, alpha):  # pragma: no cover - compiled
    """:func:`robot_tt.core.ball.impact` on the table (normal +z, at rest), for one ball."""
    up, still = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    return _impact(v, w, up, still, restitution, friction, r, alpha)


# --- tangents: the derivative of the kernel's own arithmetic -------------------------------
# Forward-mode derivatives of the steps above, for the Jacobian of a flight: a tangent
# holds one column per direction of the start state, and each function differentiates
# the function it is named after, line by line (the tests hold them to finite differences).


@kernel
def _accel_tangent(v, w, dv, dw, kd, km, da):  # pragma: no cover - compiled
    """Derivative of :func:`_accel` at (v, w) along tangents ``dv``, ``dw`` (3, m), into
    ``da`` (3, m)."""
    speed = np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
    m = dv.shape[1]
    for j in range(m):
        ds = 0.0  # d|v|: |v| v is smooth at rest, with derivative 0
        if speed > 0.0:
            ds = (v[0] * dv[0, j] + v[1] * dv[1, j] + v[2] * dv[2, j]) / speed
        da[0, j] = km * (dw[1, j] * v[2] + w[1] * dv[2, j] - dw[2, j] * v[1] - w[2] * dv[1, j])
        da[1, j] = km * (dw[2, j] * v[0] + w[2] * dv[0, j] - dw[0, j] * v[2] - w[0] * dv[2, j])
        da[2, j] = km * (dw[0, j] * v[1] + w[0] * dv[1, j] - dw[1, j] * v[0] - w[1] * dv[0, j])
        for i in range(3):
            da[i, j] -= kd * (ds * v[i] + speed * dv[i, j])


@kernel
def _rk4_tangent(p, v, w, h, dp, dv, dw, dh, kd, km, g):  # pragma: no cover - compiled
    """Derivative of :func:`_rk4` along tangents ``dp``, ``dv``, ``dw`` (3, m) of the state
    and ``dh`` (m,) of the step: the tangents (dp1, dv1) of the new position and velocity."""
    m = dp.shape[1]
    ks, dks = np.empty((4, 3)), np.empty((4, 3, m))
    vs, dvs = np.empty((4, 3)), np.empty((4, 3, m))
    vs[0], dvs[0] = v, dv
    for stage in range(4):
        u, k, dk = vs[stage], ks[stage], dks[stage]
        k[0], k[1], k[2] = _accel(u[0], u[1], u[2], w[0], w[1], w[2], kd, km, g)
        _accel_tangent(u, w, dvs[stage], dw, kd, km, dk)
        if stage < 3:
            c = 1.0 if stage == 2 else 0.5  # v2, v3 = v + h/2 k1, v + h/2 k2; v4 = v + h k3
            for i in range(3):
                vs[stage + 1, i] = v[i] + c * h * k[i]
                for j in range(m):
                    dvs[stage + 1, i, j] = dv[i, j] + c * (dh[j] * k[i] + h * dk[i, j])
    dp1, dv1 = np.empty((3, m)), np.empty((3, m))
    for i in range(3):
        sum_v = vs[0, i] + 2.0 * vs[1, i] + 2.0 * vs[2, i] + vs[3, i]
        sum_k = ks[0, i] + 2.0 * ks[1, i] + 2.0 * ks[2, i] + ks[3, i]
        for j in range(m):
            d_sum_v = dvs[0, i, j] + 2.0 * dvs[1, i, j] + 2.0 * dvs[2, i, j] + dvs[3, i, j]
            d_sum_k = dks[0, i, j] + 2.0 * dks[1, i, j] + 2.0 * dks[2, i, j] + dks[3, i, j]
            dp1[i, j] = dp[i, j] + (dh[j] / 6.0) * sum_v + (h / 6.0) * d_sum_v
            dv1[i, j] = dv[i, j] + (dh[j] / 6.0) * sum_k + (h / 6.0) * d_sum_k
    return dp1, dv1


@kernel
def _crossing_tangent(s, y0, d0, y1, d1, ty0, td0, ty1, td1):  # pragma: no cover - compiled
    """Derivative of :func:`_crossing`'s root ``s`` along the tangents (m,) of its
    arguments (the implicit function theorem on :func:`_hermite`)."""
    s2, s3 = s * s, s * s * s
    slope = (
        (6 * s2 - 6 * s) * y0
        + (3 * s2 - 4 * s + 1) * d0
        + (-6 * s2 + 6 * s) * y1
        + (3 * s2 - 2 * s) * d1
    )
    shift = (2 * s3 - 3 * s2 + 1) * ty0 + (s3 - 2 * s2 + s) * td0
    shift = shift + (-2 * s3 + 3 * s2) * ty1 + (s3 - s2) * td1
    if slope == 0.0:
        return np.zeros_like(shift)  # a grazing crossing: no first-order change
    return -shift / slope


@kernel
def _impact_tangent(
    v, w, n_in, vs, dv, dw, restitution, friction, r, alpha
):  # pragma: no cover - compiled
    """Derivative of :func:`_impact` along tangents ``dv``, ``dw`` (3, m) of the incoming
    velocity and spin (the surface's normal and velocity fixed): (dv_out, dw_out)."""
    m = dv.shape[1]
    norm_n = np.sqrt(n_in[0] * n_in[0] + n_in[1] * n_in[1] + n_in[2] * n_in[2])
    n = np.empty(3)
    u = np.empty(3)
    for i in range(3):
        n[i] = n_in[i] / norm_n
        u[i] = v[i] - vs[i]
    un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2]
    dun = n[0] * dv[0] + n[1] * dv[1] + n[2] * dv[2]
    jn, djn = 0.0, np.zeros(m)
    if un < 0.0:
        jn, djn = -(1.0 + restitution) * un, -(1.0 + restitution) * dun
    c = (w[1] * n[2] - w[2] * n[1], w[2] * n[0] - w[0] * n[2], w[0] * n[1] - w[1] * n[0])
    dc = np.empty((3, m))
    dc[0] = dw[1] * n[2] - dw[2] * n[1]
    dc[1] = dw[2] * n[0] - dw[0] * n[2]
    dc[2] = dw[0] * n[1] - dw[1] * n[0]
    slip, dslip = np.empty(3), np.empty((3, m))
    for i in range(3):
        slip[i] = (u[i] - un * n[i]) - r * c[i]
        dslip[i] = (dv[i] - dun * n[i]) - r * dc[i]
    slip_speed = np.sqrt(slip[0] * slip[0] + slip[1] * slip[1] + slip[2] * slip[2])
    t_hat, dt_hat = np.zeros(3), np.zeros((3, m))
    d_slip_speed = np.zeros(m)
    if slip_speed > 1e-12:
        d_slip_speed = (slip[0] * dslip[0] + slip[1] * dslip[1] + slip[2] * dslip[2]) / slip_speed
        for i in range(3):
            t_hat[i] = slip[i] / slip_speed
            dt_hat[i] = (dslip[i] - t_hat[i] * d_slip_speed) / slip_speed
    rolling = slip_speed / (1.0 + 1.0 / alpha)
    if rolling < friction * jn:  # it ends rolling: the impulse takes out the slip
        jt, djt = rolling, d_slip_speed / (1.0 + 1.0 / alpha)
    else:  # it slides throughout: Coulomb's impulse
        jt, djt = friction * jn, friction * djn
    dnt = np.empty((3, m))
    dnt[0] = n[1] * dt_hat[2] - n[2] * dt_hat[1]
    dnt[1] = n[2] * dt_hat[0] - n[0] * dt_hat[2]
    dnt[2] = n[0] * dt_hat[1] - n[1] * dt_hat[0]
    nt = (
        n[1] * t_hat[2] - n[2] * t_hat[1],
        n[2] * t_hat[0] - n[0] * t_hat[2],
        n[0] * t_hat[1] - n[1] * t_hat[0],
    )
    dv_out, dw_out = np.empty((3, m)), np.empty((3, m))
    k, dk = jt / (alpha * r), djt / (alpha * r)
    for i in range(3):
        dv_out[i] = dv[i] + djn * n[i] - djt * t_hat[i] - jt * dt_hat[i]
        dw_out[i] = dw[i] + dk * nt[i] + k * dnt[i]
    return dv_out, dw_out


@kernel
def _partial_tangent(p, v, w, h, s, ds, dh, dp, dv, dw, dt, kd, km, g):  # pragma: no cover
    """Tangents of a partial step ``_rk4(p, v, w, s * h)`` to an event at fraction ``s``
    (tangent ``ds``) of a step ``h`` (tangent ``dh``), and of the clock ``dt`` after it."""
    d_step = ds * h + s * dh
    dp1, dv1 = _rk4_tangent(p, v, w, s * h, dp, dv, dw, d_step, kd, km, g)
    return dp1, dv1, dt + d_step


@kernel
def _fly_kernel(
    p_all, v_all, w_all, physics, stop, out, bounce, b_count, b_time, jac, marks, marked
):  # pragma: no cover
    """Fly each ball of (N, 3) ``p_all``, ``v_all``, ``w_all`` in place (see :func:`fly`).

    ``physics``: drag and Magnus constants, gravity, ball radius, net top (ball
    centre), net half span, table half length and half width, table
    restitution and friction, ball inertia factor. ``stop``: max bounces, has
    a stop plane, its x, direction (-1 towards -x), stop at the apex, max
    time, step. Outputs: ``out`` (N, 3) outcome, end time, net clearance;
    ``bounce`` (5, N, B, 3) position, velocity in and out, spin in and out;
    ``b_count`` (N,); ``b_time`` (N, B); ``jac`` (N, 10, 9): the derivatives of
    the end state (position, velocity, spin) and of the end time with respect
    to the start state, or (0, 10, 9) to skip them (they do not change the flight).
    ``marks`` (K,): planes x = const whose crossings (in the stop's direction) are
    recorded on the way without stopping, into ``marked`` (N, K, 11): position,
    velocity, spin, time, bounces so far (NaN time: not crossed); each exactly what
    a flight stopping at that plane ends with (without tangents).
    """
    kd, km, g, r, net_top, net_half_span, half_length, half_width = physics[:8]
    restitution, friction, alpha = physics[8:]
    max_bounces, has_stop, stop_x, direction, stop_at_apex, max_time, dt = stop
    count = b_count
    b_pos, b_vin, b_vout, b_win, b_wout = bounce[0], bounce[1], bounce[2], bounce[3], bounce[4]
    inf = np.inf
    track = jac.shape[0] > 0
    m = 9 if track else 0
    up, still = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    for i in range(p_all.shape[0]):
        p, v, w = p_all[i].copy(), v_all[i].copy(), w_all[i].copy()
        t = 0.0
        result = TIME
        # Tangents of p, v, w (3, m) and of the clock t (m,) along the start state's axes.
        tp, tv, tw, tt = np.zeros((3, m)), np.zeros((3, m)), np.zeros((3, m)), np.zeros(m)
        if track:
            for k in range(3):
                tp[k, k], tv[k, 3 + k], tw[k, 6 + k] = 1.0, 1.0, 1.0
        while True:
            h = min(dt, max_time - t)
            p1, v1 = _rk4(p, v, w, h, kd, km, g)
            th, tp1, tv1 = np.zeros(m), tp, tv
            if track:
                if max_time - t < dt:
                    th = -tt  # the last step ends at max_time
                tp1, tv1 = _rk4_tangent(p, v, w, h, tp, tv, tw, th, kd, km, g)
            s_table = inf
            if p[2] - r > 0.0 and p1[2] - r <= 0.0:
                s_table = _crossing(p[2] - r, v[2] * h, p1[2] - r, v1[2] * h)
            s_net = inf
            if _sign(p[0]) * _sign(p1[0]) < 0.0:
                sgn = _sign(p[0])
                s_net = _crossing(sgn * p[0], sgn * v[0] * h, sgn * p1[0], sgn * v1[0] * h)
            for k in range(marks.shape[0]):
                if not np.isnan(marked[i, k, 9]):
                    continue
                d0 = direction * (marks[k] - p[0])
                d1 = direction * (marks[k] - p1[0])
                if not (d0 > 0.0 and d1 <= 0.0):
                    continue
                s_mark = _crossing(d0, -direction * v[0] * h, d1, -direction * v1[0] * h)
                if not s_mark < s_table:
                    continue  # a flight stopping there bounces first (and may cross later)
                if np.isfinite(s_net) and s_net <= s_mark:  # into the net first?
                    y = _hermite(p[1], v[1] * h, p1[1], v1[1] * h, s_net)
                    z = _hermite(p[2], v[2] * h, p1[2], v1[2] * h, s_net)
                    if not abs(y) > net_half_span + r and z < net_top:
                        continue
                pm, vm = _rk4(p, v, w, s_mark * h, kd, km, g)
                marked[i, k, :3], marked[i, k, 3:6], marked[i, k, 6:9] = pm, vm, w
                marked[i, k, 9], marked[i, k, 10] = t + s_mark * h, count[i]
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
                    if track:
                        ts = _crossing_tangent(
                            s_net,
                            sgn * p[0],
                            sgn * v[0] * h,
                            sgn * p1[0],
                            sgn * v1[0] * h,
                            sgn * tp[0],
                            sgn * (tv[0] * h + v[0] * th),
                            sgn * tp1[0],
                            sgn * (tv1[0] * h + v1[0] * th),
                        )
                        tp, tv, tt = _partial_tangent(
                            p, v, w, h, s_net, ts, th, tp, tv, tw, tt, kd, km, g
                        )
                    p, v = _rk4(p, v, w, s_net * h, kd, km, g)
                    t = t + s_net * h
                    result = NET
                    break
            # Otherwise the earliest of the table's plane and the stop plane.
            table_first = np.isfinite(s_table) and s_table <= s_plane
            plane_first = np.isfinite(s_plane) and s_plane < s_table
            if plane_first:
                if track:
                    if kind == PLANE:
                        ts = _crossing_tangent(
                            s_plane,
                            direction * (stop_x - p[0]),
                            -direction * v[0] * h,
                            direction * (stop_x - p1[0]),
                            -direction * v1[0] * h,
                            -direction * tp[0],
                            -direction * (tv[0] * h + v[0] * th),
                            -direction * tp1[0],
                            -direction * (tv1[0] * h + v1[0] * th),
                        )
                    else:
                        a0 = _accel(v[0], v[1], v[2], w[0], w[1], w[2], kd, km, g)[2]
                        a1 = _accel(v1[0], v1[1], v1[2], w[0], w[1], w[2], kd, km, g)[2]
                        ta0, ta1 = np.empty((3, m)), np.empty((3, m))
                        _accel_tangent(v, w, tv, tw, kd, km, ta0)
                        _accel_tangent(v1, w, tv1, tw, kd, km, ta1)
                        ts = _crossing_tangent(
                            s_plane,
                            v[2],
                            a0 * h,
                            v1[2],
                            a1 * h,
                            tv[2],
                            ta0[2] * h + a0 * th,
                            tv1[2],
                            ta1[2] * h + a1 * th,
                        )
                    tp, tv, tt = _partial_tangent(
                        p, v, w, h, s_plane, ts, th, tp, tv, tw, tt, kd, km, g
                    )
                p, v = _rk4(p, v, w, s_plane * h, kd, km, g)
                t = t + s_plane * h
                result = kind
                break
            if table_first:
                if track:
                    ts = _crossing_tangent(
                        s_table,
                        p[2] - r,
                        v[2] * h,
                        p1[2] - r,
                        v1[2] * h,
                        tp[2],
                        tv[2] * h + v[2] * th,
                        tp1[2],
                        tv1[2] * h + v1[2] * th,
                    )
                    tp, tv, tt = _partial_tangent(
                        p, v, w, h, s_table, ts, th, tp, tv, tw, tt, kd, km, g
                    )
                    tp[2] = 0.0  # the contact's height is the table's, whatever the start
                pe, ve = _rk4(p, v, w, s_table * h, kd, km, g)
                pe[2] = r  # exactly on the surface
                t = t + s_table * h
                if not (abs(pe[0]) <= half_length and abs(pe[1]) <= half_width):
                    p, v = pe, ve
                    result = OFF_TABLE
                    break
                if track:
                    tv, tw = _impact_tangent(
                        ve, w, up, still, tv, tw, restitution, friction, r, alpha
                    )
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
                tp, tv, tt = tp1, tv1, tt + th
                t = t + h
            if t >= max_time - 1e-12:
                result = TIME
                break
        p_all[i], v_all[i], w_all[i] = p, v, w
        out[i, 0], out[i, 1] = result, t
        if track:
            jac[i, :3], jac[i, 3:6], jac[i, 6:9], jac[i, 9] = tp, tv, tw, tt


DIRECT, SERVE = 0, 1
"""What :func:`launch` aims at: ``DIRECT``, the first bounce's (x, y) and speed;
``SERVE``, the first bounce's (x, y) on the own court and the second's x."""


@kernel
def _measured(mode, side, net_clearance, out, b_pos, b_vin, i, row):  # pragma: no cover
    """What ball ``i`` of a flown batch reached (see :data:`DIRECT`), NaN if it failed."""
    c = out[i, 2]
    ok = out[i, 0] == BOUNCED and (np.isnan(c) or c >= net_clearance)
    if mode == DIRECT:
        ok = ok and _sign(b_pos[i, 0, 0]) == side
        vin = b_vin[i, 0]
        row[0], row[1] = b_pos[i, 0, 0], b_pos[i, 0, 1]
        row[2] = np.sqrt(vin[0] * vin[0] + vin[1] * vin[1] + vin[2] * vin[2])
    else:
        ok = ok and _sign(b_pos[i, 0, 0]) == side and _sign(b_pos[i, 1, 0]) == -side
        row[0], row[1], row[2] = b_pos[i, 0, 0], b_pos[i, 0, 1], b_pos[i, 1, 0]
    if not ok:
        row[0], row[1], row[2] = np.nan, np.nan, np.nan


@kernel
def _all_finite(x):  # pragma: no cover - compiled
    for value in x.ravel():
        if not np.isfinite(value):
            return False
    return True


@kernel
def _nudge(outcome, x, goal_x):  # pragma: no cover - compiled
    """The launch's vertical step for a failed flight: down if it flew long, else up."""
    flew_past = abs(x) > abs(goal_x) and _sign(x) == _sign(goal_x)
    return -0.3 if int(outcome) == TIME or (int(outcome) == OFF_TABLE and flew_past) else 0.3


@kernel
def _launch_kernel(
    hit,
    spin,
    v0,
    goal,
    tolerances,
    mode,
    side,
    net_clearance,
    max_iterations,
    physics,
    stop,
    jac0,
):  # pragma: no cover - compiled
    """Newton's method on the launch velocity (see :func:`launch`).

    Returns whether it converged, the velocity, probe 0's bounces of the last
    batch (positions, velocities in, times, count) and the last Jacobian.
    """
    eps = 1e-3
    max_bounces = int(stop[0])
    v = v0.copy()
    nudges = 0
    values = np.empty((7, 3))
    jac = jac0.copy()
    reuse = _all_finite(jac)  # fly the velocity alone and step with the given Jacobian
    last_miss = np.inf
    for _ in range(max_iterations):
        if nudges > 3:
            break  # it keeps falling back into the net or out: no such shot
        probes = 1 if reuse else 7
        p_all = np.empty((probes, 3))
        v_all = np.empty((probes, 3))
        w_all = np.empty((probes, 3))
        for k in range(probes):
            for j in range(3):
                p_all[k, j] = hit[j]
                w_all[k, j] = spin[j]
                v_all[k, j] = v[j]
            if k >= 1:
                j = (k - 1) % 3
                v_all[k, j] = v[j] + eps if k <= 3 else v[j] - eps
        out = np.full((probes, 3), np.nan)
        bounce = np.full((5, probes, max_bounces, 3), np.nan)
        count = np.zeros(probes, dtype=np.int64)
        b_time = np.full((probes, max_bounces), np.nan)
        _fly_kernel(
            p_all,
            v_all,
            w_all,
            physics,
            stop,
            out,
            bounce,
            count,
            b_time,
            np.empty((0, 10, 9)),
            np.empty(0),
            np.empty((probes, 0, 11)),
        )
        for k in range(probes):
            _measured(mode, side, net_clearance, out, bounce[0], bounce[1], k, values[k])
        f0 = values[0]
        if not _all_finite(f0):
            v[2] += _nudge(out[0, 0], p_all[0, 0], goal[0])
            nudges += 1
            reuse = False
            continue
        error = f0 - goal
        # With a borrowed Jacobian the steps converge only linearly, each stopping short:
        # they go on to half the tolerance, about where a Newton step would land.
        if np.all(np.abs(error) < (0.5 * tolerances if reuse else tolerances)):
            return (
                True,
                v,
                bounce[0, 0].copy(),
                bounce[1, 0].copy(),
                b_time[0].copy(),
                count[0],
                jac,
            )
        if reuse:  # step with the borrowed Jacobian while it halves the miss
            miss = np.sqrt(np.dot(error, error))
            if miss > 0.5 * last_miss:  # converging too slowly: a fresh Jacobian, from here
                reuse = False
                continue
            last_miss = miss
        else:
            jac = np.empty((3, 3))
            for j in range(3):
                plus, minus = values[1 + j], values[4 + j]
                if _all_finite(plus) and _all_finite(minus):
                    jac[:, j] = (plus - minus) / (2 * eps)
                elif _all_finite(plus):
                    jac[:, j] = (plus - f0) / eps
                elif _all_finite(minus):
                    jac[:, j] = (f0 - minus) / eps
                else:
                    jac[:, j] = np.nan
            if not _all_finite(jac):
                v[2] += _nudge(out[0, 0], p_all[0, 0], goal[0])
                nudges += 1
                continue
        step = np.linalg.lstsq(jac, -error, rcond=3.0 * 2.220446049250313e-16)[0]
        size = np.sqrt(np.dot(step, step))  # as numpy's norm does it: same bits
        v = v + min(1.0, 3.0 / max(size, 1e-12)) * step
    empty = np.full((max_bounces, 3), np.nan)
    return False, v, empty, empty.copy(), np.full(max_bounces, np.nan), 0, jac


@kernel
def _racket_kernel(v_in, v_want, w_in, contact, iterations):  # pragma: no cover - compiled
    """The fixed-point racket inversion of :func:`racket_inversion`."""
    restitution, friction, r, alpha = contact
    e = restitution
    aim = v_want.copy()
    n = np.zeros(3)
    speed_n = 0.0
    for _ in range(iterations):
        change = aim - v_in
        length = np.sqrt(np.dot(change, change))  # as numpy's norm does it: same bits
        if length < 1e-9:
            return False, n, speed_n * n
        n = change / length
        speed_n = (np.dot(aim, n) + e * np.dot(v_in, n)) / (1.0 + e)
        v_out, _ = _impact(v_in, w_in, n, speed_n * n, restitution, friction, r, alpha)
        miss = v_want - v_out
        if np.sqrt(np.dot(miss, miss)) < 1e-4:
            break
        aim = aim + miss
    return True, n, speed_n * n


def _racket_contact(model: BallModel) -> tuple[float, float, float, float]:
    """The racket impact's constants for the kernels: restitution, friction, the
    ball's radius and inertia factor."""
    return (
        float(model.racket.restitution),
        float(model.racket.friction),
        float(model.ball.radius_m),
        float(model.ball.inertia_factor),
    )


def racket_impact_one(
    velocity_in_world_mps: FloatArray,
    spin_in_world_radps: FloatArray,
    normal_world: FloatArray,
    racket_velocity_world_mps: FloatArray,
    model: BallModel = DEFAULT_BALL_MODEL,
) -> tuple[FloatArray, FloatArray]:
    """:func:`robot_tt.core.ball.racket_impact` of one ball, compiled (the same bits):
    its velocity and spin after the racket."""
    restitution, friction, r, alpha = _racket_contact(model)
    return _impact(
        kernel_array(velocity_in_world_mps),
        kernel_array(spin_in_world_radps),
        kernel_array(normal_world),
        kernel_array(racket_velocity_world_mps),
        restitution,
        friction,
        r,
        alpha,
    )


def racket_inversion(
    velocity_in_world_mps: FloatArray,
    velocity_out_world_mps: FloatArray,
    spin_in_world_radps: FloatArray,
    model: BallModel = DEFAULT_BALL_MODEL,
    iterations: int = 8,
) -> tuple[FloatArray, FloatArray] | None:
    """The racket normal and velocity (m/s) that send the ball out at ``velocity_out_world_mps``.

    The frictionless inversion (normal along the velocity change, normal
    speed from the restitution), corrected by fixed-point iteration through
    the model's racket impact (with friction) until it gives the wanted
    velocity within 0.1 mm/s or ``iterations`` run out. None if the ball
    already leaves as wanted (no stroke). Compiled; the reference is
    :func:`robot_tt.core.shooting.racket_for`'s description.
    """
    contact = _racket_contact(model)
    ok, n, velocity = _racket_kernel(
        kernel_array(velocity_in_world_mps),
        kernel_array(velocity_out_world_mps),
        kernel_array(spin_in_world_radps),
        contact,
        int(iterations),
    )
    return (n, velocity) if ok else None


@kernel
def _brush_kernel(xs, frame, balls, contact):  # pragma: no cover - compiled
    """The residuals of :func:`brush_residuals` at every row of ``xs`` (K, 5)."""
    restitution, friction, r, alpha = contact
    n0, e1, e2 = frame[0], frame[1], frame[2]
    v_in, w_in, v_want, w_want = balls[0], balls[1], balls[2], balls[3]
    out_v, out_s = np.empty((xs.shape[0], 3)), np.empty((xs.shape[0], 3))
    for k in range(xs.shape[0]):
        n = n0 + xs[k, 0] * e1 + xs[k, 1] * e2
        n = n / np.sqrt(np.dot(n, n))
        v_out, w_out = _impact(v_in, w_in, n, xs[k, 2:], restitution, friction, r, alpha)
        miss = w_out - w_want
        along = np.dot(miss, n)
        for i in range(3):
            out_v[k, i] = v_out[i] - v_want[i]
            out_s[k, i] = r * (miss[i] - along * n[i])
    return out_v, out_s


def brush_residuals(
    xs: FloatArray,
    frame: FloatArray,
    balls: FloatArray,
    model: BallModel = DEFAULT_BALL_MODEL,
) -> tuple[FloatArray, FloatArray]:
    """What a brushing racket misses by, for many candidate rackets at once (compiled).

    Each row of ``xs`` (K, 5) is a racket: its normal ``n0 + x0 e1 + x1 e2``
    (normalised; ``frame`` is (n0, e1, e2), (3, 3)) and its velocity (x2, x3, x4),
    m/s. ``balls`` holds the ball's velocity and spin in, and the wanted velocity
    and spin out, (4, 3). Returns the misses of the outgoing velocity (K, 3), m/s,
    and of the spin across the normal, scaled by the ball's radius (K, 3), m/s:
    the residuals of :func:`robot_tt.core.shooting.racket_with_spin`, through the
    racket impact of :func:`robot_tt.core.ball.impact`.
    """
    contact = _racket_contact(model)
    return _brush_kernel(
        kernel_array(xs),
        kernel_array(frame),
        kernel_array(balls),
        contact,
    )


@dataclass(frozen=True)
class Launch:
    """A solved launch of :func:`launch`: the velocity and its flight's bounces.

    Attributes:
        velocity_world_mps: (3,) launch velocity, m/s.
        bounce_position_world_m: (B, 3) ball centre at each bounce, m.
        bounce_velocity_in_world_mps: (B, 3) velocity just before each bounce, m/s.
        bounce_time_s: (B,) time of each bounce from the launch, s.
        bounces: Bounces made (B).
        jacobian: (3, 3) the last Jacobian Newton stepped with (of the goal's components
            with respect to the launch velocity), to start a solve nearby; NaN if it
            took no step (the start was already within tolerance).
    """

    velocity_world_mps: FloatArray
    bounce_position_world_m: FloatArray
    bounce_velocity_in_world_mps: FloatArray
    bounce_time_s: FloatArray
    bounces: int
    jacobian: FloatArray


def launch(
    hit_point_m: FloatArray,
    spin_world_radps: FloatArray,
    initial_velocity_mps: FloatArray,
    goal: FloatArray,
    mode: int,
    tolerances: FloatArray,
    max_iterations: int,
    net_clearance_m: float,
    model: BallModel = DEFAULT_BALL_MODEL,
    dt_s: float = 0.01,
    table: TableGeometry = ITTF_TABLE,
    jacobian: FloatArray | None = None,
) -> Launch | None:
    """The launch velocity whose flight reaches ``goal``, by Newton's method; None if not found.

    Each iteration flies the current velocity and a step of 1 mm/s either
    way along each axis (a finite-difference Jacobian; near the net or an
    edge one side of a difference may fail and the other not). A flight that
    fails (into the net, off the table, out of time) is nudged up, or down if
    it flew long; more than three nudges give up. Given a ``jacobian`` (a
    solve nearby: the same shot with a little more spin), the first iterations
    fly the velocity alone and step with it, to half the tolerances, while each
    halves the miss; then they go on with fresh ones.

    Args:
        hit_point_m: (3,) where the ball leaves, m.
        spin_world_radps: (3,) its spin, rad/s.
        initial_velocity_mps: (3,) Newton's start, m/s.
        goal: With ``mode`` :data:`DIRECT`, the first bounce's x and y (m, on
            the far side of the net) and speed just before it (m/s); with
            :data:`SERVE`, the first bounce's x and y (on the hit point's side)
            and the second bounce's x, m.
        mode: :data:`DIRECT` or :data:`SERVE`.
        tolerances: (3,) how near each goal component must come (m, m/s).
        max_iterations: Newton iterations at most.
        net_clearance_m: The ball's centre must pass at least this far above
            the net top (plus a radius) where it crosses the net line, m.
        model, dt_s, table: As for :func:`fly`.
        jacobian: (3, 3) a Jacobian to start from (:attr:`Launch.jacobian`), or None.
    """
    hit = kernel_array(hit_point_m)
    goal = kernel_array(goal)
    side = float(np.sign(goal[0]) if mode == DIRECT else np.sign(hit[0]))
    bounces = 1 if mode == DIRECT else 2
    ok, v, b_pos, b_vin, b_time, count, jac = _launch_kernel(
        hit,
        kernel_array(spin_world_radps),
        kernel_array(initial_velocity_mps),
        goal,
        kernel_array(tolerances),
        mode,
        side,
        float(net_clearance_m),
        int(max_iterations),
        kernel_physics(model, table),
        _stop(bounces, None, True, False, 3.0, dt_s),
        np.full((3, 3), np.nan) if jacobian is None else kernel_array(jacobian),
    )
    if not ok:
        return None
    return Launch(v, b_pos, b_vin, b_time, int(count), jac)


def kernel_physics(model: BallModel, table: TableGeometry = ITTF_TABLE) -> tuple[float, ...]:
    """The compiled kernels' ``physics`` tuple (see :func:`_fly_kernel`): what a caller of
    :func:`transition_kernel` from its own compiled code passes."""
    return (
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


def _stop(
    max_bounces: int,
    stop_x_m: float | None,
    stop_towards_negative_x: bool,
    stop_at_apex: bool,
    max_time_s: float,
    dt_s: float,
) -> tuple[float, ...]:
    """The kernel's ``stop`` tuple (see :func:`_fly_kernel`)."""
    return (
        float(max_bounces),
        float(stop_x_m is not None),
        0.0 if stop_x_m is None else float(stop_x_m),
        -1.0 if stop_towards_negative_x else 1.0,
        float(stop_at_apex),
        float(max_time_s),
        float(dt_s),
    )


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
    jacobian: bool = False,
    cross_x_m: Sequence[float] = (),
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
        jacobian: Also differentiate each flight (:attr:`Flight.jacobian`), by
            the variational equations of the same steps: the flight itself is
            the same to the bit either way.
        cross_x_m: Planes ``x = const`` whose crossings (in the stop plane's
            direction) are recorded on the way (:attr:`Flight.crossings`), each
            to the bit what a flight stopping there ends with: one flight for
            several planes. They need a stop plane, none beyond it, and no
            ``stop_at_apex``.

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
    physics = kernel_physics(model, table)
    stop = _stop(max_bounces, stop_x_m, stop_towards_negative_x, stop_at_apex, max_time_s, dt_s)
    jac = np.full((n if jacobian else 0, 10, 9), np.nan)
    marks = np.array(cross_x_m, dtype=float).reshape(-1)
    if len(marks):
        ahead = -1.0 if stop_towards_negative_x else 1.0
        if stop_x_m is None or stop_at_apex or np.any(ahead * (marks - stop_x_m) > 0.0):
            raise BallModelError(
                "planes crossed on the way need a stop plane at or beyond them all "
                "and no stop at the apex"
            )
    marked = np.full((n, len(marks), 11), np.nan)
    _fly_kernel(p, v, w, physics, stop, out, bounce, count, b_time, jac, marks, marked)
    crossings = None
    if len(marks):
        crossings = PlaneCrossings(
            x_m=marks,
            position_world_m=marked[..., :3],
            velocity_world_mps=marked[..., 3:6],
            spin_world_radps=marked[..., 6:9],
            time_s=marked[..., 9],
            bounces=np.nan_to_num(marked[..., 10]).astype(int),
        )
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
        jacobian=jac if jacobian else None,
        crossings=crossings,
    )


# --- a filter's state transition ------------------------------------------------------------


@kernel
def transition_kernel(x, duration, physics, max_bounces, dt, jac):  # pragma: no cover
    """:func:`transition` in place, for other compiled code: ``x`` (9,) is flown for
    ``duration`` s, ``jac`` (9, 9) receives the Jacobian, and the bounces are returned.
    ``physics`` is :func:`kernel_physics`'s tuple, ``dt`` the integration step."""
    p_all, v_all, w_all = np.empty((1, 3)), np.empty((1, 3)), np.empty((1, 3))
    p_all[0], v_all[0], w_all[0] = x[:3], x[3:6], x[6:]
    out = np.full((1, 3), np.nan)
    bounce = np.full((5, 1, max_bounces, 3), np.nan)
    count = np.zeros(1, dtype=np.int64)
    b_time = np.full((1, max_bounces), np.nan)
    sens = np.empty((1, 10, 9))
    stop = (float(max_bounces), 0.0, 0.0, -1.0, 0.0, duration, dt)
    _fly_kernel(
        p_all,
        v_all,
        w_all,
        physics,
        stop,
        out,
        bounce,
        count,
        b_time,
        sens,
        np.empty(0),
        np.empty((1, 0, 11)),
    )
    p, v, w, d = p_all[0], v_all[0], w_all[0], sens[0]
    if out[0, 0] != TIME:
        # It stopped early: it flies on for the time left, through nothing, in one step
        # (whose length, and so the end, shifts with the stop's time: row 9).
        left = duration - out[0, 1]
        kd, km, g = physics[0], physics[1], physics[2]
        dp, dv = _rk4_tangent(p, v, w, left, d[:3], d[3:6], d[6:9], -d[9], kd, km, g)
        p, v = _rk4(p, v, w, left, kd, km, g)
        d[:3], d[3:6] = dp, dv
    x[:3], x[3:6], x[6:] = p, v, w
    jac[:, :] = d[:9]
    return count[0]


def transition(
    state: ArrayLike,
    duration_s: float,
    model: BallModel = DEFAULT_BALL_MODEL,
    *,
    max_bounces: int = 2,
    dt_s: float = 0.01,
    table: TableGeometry = ITTF_TABLE,
) -> tuple[FloatArray, FloatArray, int]:
    """A filter's state transition: one ball after exactly ``duration_s``, with its Jacobian.

    The state is (position, velocity, spin), (9,). The ball flies as :func:`fly`
    flies it, through up to ``max_bounces`` table bounces; if that flight stops
    early (at the net line, coming down beside the table, at the last bounce) it
    flies on for the time left as if nothing were there, in one RK4 step. The
    Jacobian is the derivative of exactly these steps, not a finite difference:
    the variational equations of each RK4 step (drag and Magnus differentiated
    with respect to velocity and spin), the shift of each event's time with the
    start state, and the derivative of the table's impact.

    Returns:
        The end state (9,), the Jacobian d(end)/d(start) (9, 9), and the table
        bounces made.
    """
    x = np.array(state, dtype=float).reshape(9)
    jac = np.empty((9, 9))
    physics = kernel_physics(model, table)
    bounces = transition_kernel(x, float(duration_s), physics, int(max_bounces), float(dt_s), jac)
    return x, jac, int(bounces)


@kernel
def _free_kernel(p, v, w, h, n, kd, km, g):  # pragma: no cover - compiled
    for _ in range(n):
        p, v = _rk4(p, v, w, h, kd, km, g)
    return p, v


def free_flight(
    position_world_m: NDArray[np.float64],
    velocity_world_mps: NDArray[np.float64],
    spin_world_radps: NDArray[np.float64],
    duration_s: float,
    model: BallModel = DEFAULT_BALL_MODEL,
    max_step_s: float = 0.005,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where one ball is (position, velocity) after ``duration_s`` of flight that touches
    nothing: the model's RK4 in steps of at most ``max_step_s`` (the spin is constant in
    flight). The caller guarantees no impact; nothing is checked here."""
    n = max(1, math.ceil(duration_s / max_step_s - 1e-9))
    return _free_kernel(
        kernel_array(position_world_m),
        kernel_array(velocity_world_mps),
        kernel_array(spin_world_radps),
        float(duration_s) / n,
        n,
        float(model.drag_k_per_m),
        float(model.magnus_k_per_rad),
        float(model.gravity_mps2),
    )


def toss_to_height(
    toss: BallState,
    height_m: float,
    model: BallModel = DEFAULT_BALL_MODEL,
    *,
    tolerance_m: float = 1e-5,
    max_iterations: int = 8,
) -> tuple[float, BallState]:
    """When a ball tossed up (one ball, rising) falls back through ``height_m``, s from
    the toss, and the ball then: flown with the full model (drag lowers the toss's top
    and slows its fall), the time found by Newton's method on the height.

    Raises:
        BallModelError: if the ball is not rising, or its top stays within
            ``tolerance_m`` of ``height_m`` or below it.
    """
    v0 = np.asarray(toss.velocity_world_mps, dtype=float).reshape(-1)
    if toss.batch_size not in (None, 1) or v0[2] <= 0.0:
        raise BallModelError("a toss is one ball thrown upwards")
    top = fly(toss, model, stop_at_apex=True, max_time_s=5.0)
    if int(top.outcome[0]) != APEX:
        raise BallModelError("the tossed ball met something before the top of its toss")
    top_z = float(top.end.position_world_m[0, 2])
    if top_z < height_m + tolerance_m:
        raise BallModelError(
            f"the toss tops out at {top_z:.3f} m, not above the {height_m:.3f} m asked for"
        )
    t = float(top.end_time_s[0]) + float(np.sqrt(2.0 * (top_z - height_m) / model.gravity_mps2))
    for _ in range(max_iterations):
        ball = fly(toss, model, max_time_s=t).end
        dz = float(ball.position_world_m[0, 2]) - height_m
        if abs(dz) <= tolerance_m:
            break
        t += dz / -float(ball.velocity_world_mps[0, 2])  # falling: vz < 0
    return t, ball[0]
