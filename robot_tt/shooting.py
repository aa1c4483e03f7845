"""Inverse ballistics and impact inversion on the shared ball model (DESIGN section 7).

Given where the ball is struck and where and how fast it should bounce on the
other court, :func:`outgoing_velocity` (for a serve, :func:`serve_velocity`)
finds the velocity it must leave the racket with, shooting on the full flight
model (drag, Magnus with the given spin). :func:`racket_for` finds the racket
normal and velocity that turn the incoming ball into that outgoing one: first
with the frictionless closed form of DESIGN section 7, then corrected through
the model's own impact (which has friction), so that the ball really leaves
as wanted. Pure numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.ball import DEFAULT_BALL_MODEL, BallModel, BallState, impact, propagate
from robot_tt.contact import ContactEvent, Surface

FloatArray = NDArray[np.float64]


class ShootingError(RobotTTError):
    """No shot reaches the requested target (too slow, too far, or into the net)."""


@dataclass(frozen=True)
class Shot:
    """A solved shot.

    Attributes:
        velocity_world_mps: Ball velocity just after the racket.
        bounce_xy_m: Where the model says it bounces (within tolerance of the target).
        bounce_speed_mps: Its speed there.
        flight_time_s: Time from the racket to the bounce.
        bounce_velocity_world_mps: Velocity just before the bounce.
    """

    velocity_world_mps: FloatArray
    bounce_xy_m: FloatArray
    bounce_speed_mps: float
    flight_time_s: float
    bounce_velocity_world_mps: FloatArray


def _vacuum_guess(
    hit: FloatArray, target_xy: FloatArray, speed: float, g: float, r: float
) -> FloatArray:
    d = target_xy - hit[:2]
    dist = float(np.linalg.norm(d))
    drop = hit[2] - r
    # The direct flight time whose bounce speed matches (short branch), by bisection.
    lo, hi = 1e-3, max(0.05, 2.0 * dist / max(speed, 0.5) + 0.5)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        v2 = (dist / mid) ** 2 + (drop / mid + 0.5 * g * mid) ** 2
        lo, hi = (mid, hi) if v2 > speed**2 else (lo, mid)
    t = 0.5 * (lo + hi)
    horizontal = d / t
    vz = -(drop / t) + 0.5 * g * t
    return np.array([horizontal[0], horizontal[1], vz])


def _newton(
    hit: FloatArray,
    spin: FloatArray,
    v0: FloatArray,
    goal: FloatArray,
    measure: Callable[[tuple[ContactEvent, ...]], FloatArray | None],
    model: BallModel,
    stops: frozenset[Surface],
    tolerances: FloatArray,
    max_iterations: int,
) -> tuple[FloatArray, tuple[ContactEvent, ...], float] | None:
    """Newton's method on the launch velocity with a finite-difference Jacobian.

    ``measure`` turns the events of a roll-out into the three measured
    quantities (None: the shot failed, e.g. into the net); each iteration rolls
    out the current velocity and three perturbed ones as one batch.
    """
    eps = 1e-3
    v = v0.copy()
    basis = np.eye(3)
    for _ in range(max_iterations):
        # The current velocity and a step either way along each axis, as one batch:
        # near the net or an edge one side of a difference may fail, the other not.
        probes = np.vstack([v, v + eps * basis, v - eps * basis])
        states = BallState(np.tile(hit, (7, 1)), probes, np.tile(spin, (7, 1)))
        result = propagate(states, 3.0, model, dt_s=2e-3, stop_surfaces=stops)
        values = np.full((7, 3), np.nan)
        for i, ev in enumerate(result.events):
            m = measure(ev)
            if m is not None:
                values[i] = m
        f0 = values[0]
        if not np.all(np.isfinite(f0)):
            v = v + _nudge(result.events[0], goal)
            continue
        error = f0 - goal
        if np.all(np.abs(error) < tolerances):
            return v, result.events[0], float(np.atleast_1d(result.time_s)[0])
        jac = np.empty((3, 3))
        for j in range(3):
            plus, minus = values[1 + j], values[4 + j]
            if np.all(np.isfinite(plus)) and np.all(np.isfinite(minus)):
                jac[:, j] = (plus - minus) / (2 * eps)
            elif np.all(np.isfinite(plus)):
                jac[:, j] = (plus - f0) / eps
            elif np.all(np.isfinite(minus)):
                jac[:, j] = (f0 - minus) / eps
            else:
                jac[:, j] = np.nan
        if not np.all(np.isfinite(jac)):
            v = v + _nudge(result.events[0], goal)
            continue
        step = np.linalg.lstsq(jac, -error, rcond=None)[0]
        v = v + min(1.0, 3.0 / max(float(np.linalg.norm(step)), 1e-12)) * step
    return None


def _nudge(events: tuple[ContactEvent, ...], goal: FloatArray) -> FloatArray:
    """A step for a failed shot: up if it met the net or fell short, down if it flew long."""
    if not events:
        return np.array([0.0, 0.0, -0.3])
    first = events[-1]
    x = float(first.position_world_m[0])
    flew_past = abs(x) > abs(float(goal[0])) and np.sign(x) == np.sign(goal[0])
    if first.surface in (Surface.FLOOR, Surface.TABLE_SIDE) and flew_past:
        return np.array([0.0, 0.0, -0.3])
    return np.array([0.0, 0.0, 0.3])


def _courts(target_x: float) -> tuple[Surface, Surface]:
    """(the striker's own court, the court it aims at) for a target at x."""
    if target_x > 0.0:
        return Surface.ROBOT_COURT, Surface.OPPONENT_COURT
    return Surface.OPPONENT_COURT, Surface.ROBOT_COURT


def outgoing_velocity(
    hit_point_m: ArrayLike,
    target_xy_m: ArrayLike,
    bounce_speed_mps: float,
    spin_world_radps: ArrayLike = (0.0, 0.0, 0.0),
    model: BallModel = DEFAULT_BALL_MODEL,
    tolerance_m: float = 0.005,
    max_iterations: int = 12,
    initial_velocity_mps: ArrayLike | None = None,
) -> Shot:
    """The velocity off the racket that lands the ball at ``target_xy_m`` with ``bounce_speed_mps``.

    Newton's method on (bounce x, bounce y, bounce speed), every evaluation a
    batch roll-out of the shared model, from ``initial_velocity_mps`` (for
    example the solution without spin) or the drag-free solution.

    Raises:
        ShootingError: if no such shot is found (for example, it would hit the net).
    """
    hit = np.asarray(hit_point_m, dtype=float)
    target = np.asarray(target_xy_m, dtype=float)
    own, far = _courts(float(target[0]))

    def measure(events: tuple[ContactEvent, ...]) -> FloatArray | None:
        if len(events) != 1 or events[0].surface is not far:
            return None
        e = events[0]
        return np.array([*e.position_world_m[:2], np.linalg.norm(e.velocity_in_world_mps)])

    g, r = model.gravity_mps2, model.ball.radius_m
    solved = _newton(
        hit,
        np.asarray(spin_world_radps, dtype=float),
        (
            np.asarray(initial_velocity_mps, dtype=float)
            if initial_velocity_mps is not None
            else _vacuum_guess(hit, target, float(bounce_speed_mps), g, r)
        ),
        np.array([target[0], target[1], float(bounce_speed_mps)]),
        measure,
        model,
        frozenset({own, far, Surface.NET, Surface.FLOOR, Surface.TABLE_SIDE}),
        np.array([tolerance_m, tolerance_m, 0.05]),
        max_iterations,
    )
    if solved is None:
        raise ShootingError(
            f"no shot from {np.round(hit, 3).tolist()} lands at {np.round(target, 3).tolist()} "
            f"at {bounce_speed_mps:.1f} m/s"
        )
    return _shot(*solved)


def serve_velocity(
    hit_point_m: ArrayLike,
    target_xy_m: ArrayLike,
    first_bounce_depth_m: float = 0.4,
    spin_world_radps: ArrayLike = (0.0, 0.0, 0.0),
    model: BallModel = DEFAULT_BALL_MODEL,
    tolerance_m: float = 0.005,
    max_iterations: int = 15,
    initial_velocity_mps: ArrayLike | None = None,
) -> Shot:
    """A serve: first bounce on the server's own court, second bounce at ``target_xy_m``.

    The first bounce is placed ``first_bounce_depth_m`` in front of the
    hitting point along the line to the target (a serve is struck down onto
    the own court near its end); Newton's method matches that bounce point
    and the second bounce's distance along x. The speed follows from them.
    """
    hit = np.asarray(hit_point_m, dtype=float)
    target = np.asarray(target_xy_m, dtype=float)
    own, far = _courts(float(target[0]))
    direction = (target - hit[:2]) / max(float(np.linalg.norm(target - hit[:2])), 1e-9)
    first = hit[:2] + first_bounce_depth_m * direction

    def measure(events: tuple[ContactEvent, ...]) -> FloatArray | None:
        if len(events) != 2 or events[0].surface is not own or events[1].surface is not far:
            return None
        return np.array([*events[0].position_world_m[:2], events[1].position_world_m[0]])

    g, r = model.gravity_mps2, model.ball.radius_m
    starts = [_vacuum_guess(hit, first, speed, g, r) for speed in (6.0, 8.0, 5.0, 10.0)]
    if initial_velocity_mps is not None:
        starts.insert(0, np.asarray(initial_velocity_mps, dtype=float))
    for start in starts:  # drag-free starts onto the first bounce point
        solved = _newton(
            hit,
            np.asarray(spin_world_radps, dtype=float),
            start,
            np.array([first[0], first[1], target[0]]),
            measure,
            model,
            frozenset({far, Surface.NET, Surface.FLOOR, Surface.TABLE_SIDE}),
            np.array([tolerance_m, tolerance_m, 2 * tolerance_m]),
            max_iterations,
        )
        if solved is not None:
            return _shot(*solved)
    raise ShootingError(
        f"no serve from {np.round(hit, 3).tolist()} bounces at {np.round(first, 3).tolist()} "
        f"and then at x = {target[0]:.2f} m"
    )


def _shot(v: FloatArray, events: tuple[ContactEvent, ...], time_s: float) -> Shot:
    e = events[-1]
    return Shot(
        velocity_world_mps=v,
        bounce_xy_m=np.asarray(e.position_world_m[:2]).copy(),
        bounce_speed_mps=float(np.linalg.norm(e.velocity_in_world_mps)),
        flight_time_s=time_s,
        bounce_velocity_world_mps=np.asarray(e.velocity_in_world_mps).copy(),
    )


@dataclass(frozen=True)
class RacketState:
    """The racket at impact.

    Attributes:
        normal_world: Unit normal of the face that meets the ball (pointing to it).
        velocity_world_mps: Racket velocity at impact.
    """

    normal_world: FloatArray
    velocity_world_mps: FloatArray


def racket_for(
    velocity_in_world_mps: ArrayLike,
    velocity_out_world_mps: ArrayLike,
    spin_in_world_radps: ArrayLike = (0.0, 0.0, 0.0),
    model: BallModel = DEFAULT_BALL_MODEL,
    iterations: int = 8,
) -> RacketState:
    """Racket normal and velocity that send the ball out at ``velocity_out_world_mps``.

    Frictionless inversion (DESIGN section 7): ``n = (v_out - v_in) / |v_out -
    v_in|``, normal racket speed ``(v_out . n + e v_in . n) / (1 + e)``, no
    tangential racket velocity. The model's racket has friction, so the wanted
    outgoing velocity is then corrected by fixed-point iteration through
    :func:`robot_tt.ball.impact` until the simulated impact gives it.
    """
    v_in = np.asarray(velocity_in_world_mps, dtype=float)
    v_want = np.asarray(velocity_out_world_mps, dtype=float)
    w_in = np.asarray(spin_in_world_radps, dtype=float)
    e = model.racket.restitution
    aim = v_want.copy()
    racket = None
    for _ in range(iterations):
        change = aim - v_in
        length = float(np.linalg.norm(change))
        if length < 1e-9:
            raise ShootingError("the ball already leaves as wanted: no stroke needed")
        n = change / length
        speed_n = (float(aim @ n) + e * float(v_in @ n)) / (1.0 + e)
        racket = RacketState(n, speed_n * n)
        v_out, _ = impact(v_in, w_in, n, model.racket, model.ball, racket.velocity_world_mps)
        miss = v_want - v_out
        if float(np.linalg.norm(miss)) < 1e-4:
            break
        aim = aim + miss
    assert racket is not None
    return racket
