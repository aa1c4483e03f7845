"""Inverse ballistics and impact inversion on the shared ball model (DESIGN section 7).

Given where the ball is struck and where and how fast it should bounce on the
other court, :func:`outgoing_velocity` finds the velocity it must leave the
racket with (shooting on the full flight model: drag, Magnus with the given
spin); :func:`racket_for` finds the racket normal and velocity that turn the
incoming ball into that outgoing one, first with the frictionless closed form
of DESIGN section 7, then corrected through the model's own impact (which has
friction), so that the ball really leaves as wanted. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.ball import DEFAULT_BALL_MODEL, BallModel, BallState, fly_to_first_contact, impact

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


def outgoing_velocity(
    hit_point_m: ArrayLike,
    target_xy_m: ArrayLike,
    bounce_speed_mps: float,
    spin_world_radps: ArrayLike = (0.0, 0.0, 0.0),
    model: BallModel = DEFAULT_BALL_MODEL,
    tolerance_m: float = 0.005,
    max_iterations: int = 12,
) -> Shot:
    """The velocity off the racket that lands the ball at ``target_xy_m`` with ``bounce_speed_mps``.

    Newton's method on (bounce x, bounce y, bounce speed) with a
    finite-difference Jacobian, every evaluation a batch roll-out of the
    shared model; starts from the drag-free solution.

    Raises:
        ShootingError: if no such shot is found (for example, it would hit the net).
    """
    hit = np.asarray(hit_point_m, dtype=float)
    target = np.asarray(target_xy_m, dtype=float)
    spin = np.asarray(spin_world_radps, dtype=float)
    goal = np.array([target[0], target[1], float(bounce_speed_mps)])
    v = _vacuum_guess(hit, target, float(bounce_speed_mps), model.gravity_mps2, model.ball.radius_m)
    eps = 1e-3

    def evaluate(velocities: FloatArray) -> tuple[FloatArray, list[object]]:
        n = velocities.shape[0]
        states = BallState(np.tile(hit, (n, 1)), velocities, np.tile(spin, (n, 1)))
        r = fly_to_first_contact(states, model, max_time_s=3.0, dt_s=2e-3)
        out = np.full((n, 3), np.nan)
        for i, ev in enumerate(r.events):
            if ev and ev[-1].surface.is_court:
                e = ev[-1]
                out[i] = [
                    e.position_world_m[0],
                    e.position_world_m[1],
                    np.linalg.norm(e.velocity_in_world_mps),
                ]
        return out, list(zip(r.events, np.atleast_1d(r.time_s), strict=True))

    for _ in range(max_iterations):
        probes = np.vstack([v, v + np.diag([eps, eps, eps])])
        values, info = evaluate(probes)
        f0 = values[0]
        if not np.all(np.isfinite(f0)):
            # Into the net or off the table: lift the shot a little and try again.
            v = v + np.array([0.0, 0.0, 0.3])
            continue
        error = f0 - goal
        if abs(error[0]) < tolerance_m and abs(error[1]) < tolerance_m and abs(error[2]) < 0.05:
            events, time_s = info[0]
            e = events[-1]  # type: ignore[index]
            return Shot(
                velocity_world_mps=v,
                bounce_xy_m=f0[:2].copy(),
                bounce_speed_mps=float(f0[2]),
                flight_time_s=float(time_s),  # type: ignore[arg-type]
                bounce_velocity_world_mps=np.asarray(e.velocity_in_world_mps).copy(),
            )
        jac = (values[1:] - f0).T / eps
        if not np.all(np.isfinite(jac)):
            v = v + np.array([0.0, 0.0, 0.1])
            continue
        step = np.linalg.lstsq(jac, -error, rcond=None)[0]
        scale = min(1.0, 3.0 / max(float(np.linalg.norm(step)), 1e-12))
        v = v + scale * step
    raise ShootingError(
        f"no shot from {np.round(hit, 3).tolist()} lands at {np.round(target, 3).tolist()} "
        f"at {bounce_speed_mps:.1f} m/s"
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
