"""The 20 reward features of Muelling et al. (2014), section 2.3.3, vectorised.

Every feature is scaled by fixed bounds, never by the data, so that a weight
file means the same on any data set: each lies in [0, 1], except the
horizontal bounce angle and the opponent's movement direction, which lie in
[-1, 1]. Positions are in the deciding player's view of the world frame
(``docs/architecture.md``): its opponent's court is x in [0, 1.37] m.

The features, in order (:data:`FEATURE_NAMES`):

- ``cell_<row>_<column>`` (9): preference for each of 3 x 3 cells of the
  opponent's court, ``softmax(-|p_b - c_i|)`` over the cell centres ``c_i``;
  rows ``short``, ``mid``, ``long`` by distance from the net; columns
  ``backhand`` (y < 0), ``middle``, ``forehand`` (y > 0), as for a
  right-handed opponent facing the player. They sum to one.
- ``bounce_angle_y``: horizontal bounce angle ``atan2(v_y, v_x)`` of the
  return, over ``ANGLE_Y_BOUND_RAD`` (45 degrees), clipped to [-1, 1].
- ``bounce_angle_z``: vertical bounce angle below the horizontal, over 45
  degrees, clipped (0 is perfectly flat; returns come in at 5 to 40 degrees).
- ``edge_x``: closeness to the end line, ``exp(-1.5 |1.37 - p_bx|)``.
- ``edge_y``: closeness to the nearer side line, ``exp(-1.5 (0.7625 - |p_by|))``.
- ``speed``: ball speed at the bounce over ``SPEED_BOUND_MPS`` (15 m/s), clipped
  (faster balls are smashes, which the next feature marks).
- ``smash``: 1 if that speed exceeds 10 m/s.
- ``opponent_distance_x`` / ``opponent_distance_y``: ``|p_o - p_b|`` along x
  and y, from the bounce point to the opponent's racket hand, over 3 m and
  2 m (a player stands at most about 3 m behind its end line and 1 m beside
  its side line), clipped.
- ``elbow``: closeness to the opponent's elbow along the ball's line,
  ``exp(-|e_oy - p_by - tan(theta_y) (e_ox - p_bx)|)``. (The paper prints
  ``+ tan``; with y measured as here the ball's line reaches the elbow's x at
  ``p_by + tan(theta_y) (e_ox - p_bx)``, which is what the feature means.)
- ``opponent_movement``: ``(p_oy - p_by) v_oy`` over ``MOVEMENT_BOUND`` (2 m
  times 3 m/s, a lateral step's speed), clipped: positive when the ball goes
  against the opponent's movement.
- ``terminal``: +1 for a won rally's terminal state, -1 for a lost one, 0 for
  every stroke.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt.core.geometry import CELL_COLUMNS, CELL_ROWS, ITTF_TABLE
from strategy import StrategyError
from strategy.mdp import Actions, States

FloatArray = NDArray[np.float64]

CELL_NAMES = tuple(f"cell_{r}_{c}" for r in CELL_ROWS for c in CELL_COLUMNS)
FEATURE_NAMES: tuple[str, ...] = (
    *CELL_NAMES,
    "bounce_angle_y",
    "bounce_angle_z",
    "edge_x",
    "edge_y",
    "speed",
    "smash",
    "opponent_distance_x",
    "opponent_distance_y",
    "elbow",
    "opponent_movement",
    "terminal",
)
N_FEATURES = len(FEATURE_NAMES)
TERMINAL = FEATURE_NAMES.index("terminal")
NON_TERMINAL = np.array([i for i in range(N_FEATURES) if i != TERMINAL])

ANGLE_Y_BOUND_RAD = np.pi / 4
ANGLE_Z_BOUND_RAD = np.pi / 4
SPEED_BOUND_MPS = 15.0
SMASH_SPEED_MPS = 10.0
DISTANCE_X_BOUND_M = 3.0
DISTANCE_Y_BOUND_M = 2.0
MOVEMENT_BOUND = 2.0 * 3.0
EDGE_DECAY_PER_M = 1.5
POSITION_LIMIT_M = 1000.0

FEATURE_BOUNDS: dict[str, tuple[float, float]] = {
    name: (
        (-1.0, 1.0) if name in ("bounce_angle_y", "opponent_movement", "terminal") else (0.0, 1.0)
    )
    for name in FEATURE_NAMES
}
"""Documented range of every feature."""


def cell_centres() -> FloatArray:
    """Centres of the nine cells on the opponent's court, (9, 2), in the order of CELL_NAMES."""
    t = ITTF_TABLE
    xs = (np.arange(3) + 0.5) * t.half_length_m / 3.0
    ys = (np.arange(3) - 1.0) * t.width_m / 3.0
    return np.array([[x, y] for x in xs for y in ys])


_CENTRES = cell_centres()


def features(states: States, actions: Actions) -> FloatArray:
    """The reward features of N state-action pairs (strokes), shape (N, 20); terminal = 0."""
    if len(states) != len(actions):
        raise StrategyError(f"{len(states)} states but {len(actions)} actions")
    t = ITTF_TABLE
    # Positions far beyond any table (1 km) add nothing but overflow: clip them.
    pb = np.clip(actions.target_xy_m, -POSITION_LIMIT_M, POSITION_LIMIT_M)
    n = len(actions)
    out = np.zeros((n, N_FEATURES))

    dist = np.linalg.norm(pb[:, None, :] - _CENTRES[None, :, :], axis=2)
    logits = -dist
    logits -= logits.max(axis=1, keepdims=True)
    e = np.exp(logits)
    out[:, :9] = e / e.sum(axis=1, keepdims=True)

    theta_y = actions.angle_y_rad
    out[:, 9] = np.clip(theta_y / ANGLE_Y_BOUND_RAD, -1.0, 1.0)
    out[:, 10] = np.clip(actions.angle_z_rad / ANGLE_Z_BOUND_RAD, 0.0, 1.0)
    out[:, 11] = np.exp(-EDGE_DECAY_PER_M * np.abs(t.half_length_m - pb[:, 0]))
    out[:, 12] = np.exp(-EDGE_DECAY_PER_M * np.abs(t.half_width_m - np.abs(pb[:, 1])))
    speed = actions.speed_mps
    out[:, 13] = np.clip(speed / SPEED_BOUND_MPS, 0.0, 1.0)
    out[:, 14] = (speed > SMASH_SPEED_MPS).astype(float)
    po = np.clip(states.opponent_xy_m, -POSITION_LIMIT_M, POSITION_LIMIT_M)
    out[:, 15] = np.clip(np.abs(po[:, 0] - pb[:, 0]) / DISTANCE_X_BOUND_M, 0.0, 1.0)
    out[:, 16] = np.clip(np.abs(po[:, 1] - pb[:, 1]) / DISTANCE_Y_BOUND_M, 0.0, 1.0)
    eo = np.clip(states.opponent_elbow_xy_m, -POSITION_LIMIT_M, POSITION_LIMIT_M)
    slope = np.tan(np.clip(theta_y, -1.5, 1.5))
    out[:, 17] = np.exp(-np.abs(eo[:, 1] - pb[:, 1] - slope * (eo[:, 0] - pb[:, 0])))
    v_oy = np.clip(states.opponent_velocity_xy_mps[:, 1], -POSITION_LIMIT_M, POSITION_LIMIT_M)
    movement = (po[:, 1] - pb[:, 1]) * v_oy
    out[:, 18] = np.clip(movement / MOVEMENT_BOUND, -1.0, 1.0)
    return out


def terminal_features(won: ArrayLike) -> FloatArray:
    """Feature rows of terminal states: zero but ``terminal`` = +1 (won) or -1 (lost)."""
    w = np.atleast_1d(np.asarray(won, dtype=bool))
    out = np.zeros((w.shape[0], N_FEATURES))
    out[:, TERMINAL] = np.where(w, 1.0, -1.0)
    return out
