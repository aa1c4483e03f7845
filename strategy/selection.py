"""Choosing the return: the highest-reward action the player can actually execute.

Candidates are bounce points on the opponent's court (a grid) times bounce
speeds; their bounce angles come from the drag-free shot from the hitting
point (:func:`robot_tt.core.ballistics.drag_free_shots`), and candidates that cannot reach or do not
clear the net by a margin are dropped. The rest are scored by the reward
``w^T f(s, a)`` or, given an :class:`ExecutionNoise`, by the expected reward
under the player's landing scatter::

    E[r] = P(in) E[w^T f] + (1 - P(in)) (-w_terminal)

where P(in) is the chance that the noisy bounce point lands on the opponent's
court (a miss loses the rally: the terminal feature's -1; the net is left to
the candidates' clearance margin) and ``E[w^T f]`` a Gauss-Hermite average
over the noise in the bounce point and the speed (which matters at the smash
threshold). Feasibility (can the robot reach the
racket state in time?) is expensive, so candidates go to the caller's
``feasible`` callback best-first and the first feasible one wins: only a few
are ever checked.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import ndtr

from robot_tt.core.ballistics import drag_free_shots
from robot_tt.core.geometry import ITTF_TABLE
from strategy import StrategyError
from strategy.features import TERMINAL, features
from strategy.mdp import Actions, States
from strategy.weights import RewardWeights

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CandidateGrid:
    """Where and how fast the candidate returns bounce.

    Attributes:
        depth_fractions: Bounce x as fractions of the court's length from the net.
        width_fractions: Bounce y as fractions of the half width (negative: -y).
        speeds_mps: Ball speeds at the bounce.
        net_margin_m: Least clearance of the net (ball centre above the net's top).
        drag_allowance: Each candidate's reach, net clearance and angles come
            from the drag-free shot at its speed over this factor: drag slows a
            return by about 5 % (a slow one) to 15 % (a fast one), so a player
            who plans its shots with drag can give a bounce speed that no
            drag-free shot has (a short return needs it). 1: drag-free.
    """

    depth_fractions: tuple[float, ...] = (0.2, 0.35, 0.5, 0.65, 0.8, 0.92)
    width_fractions: tuple[float, ...] = (-0.85, -0.55, -0.25, 0.0, 0.25, 0.55, 0.85)
    speeds_mps: tuple[float, ...] = (5.0, 7.0, 9.0, 11.0, 13.0)
    net_margin_m: float = 0.03
    drag_allowance: float = 1.0

    def __post_init__(self) -> None:
        if not 0.5 <= self.drag_allowance <= 1.0:
            raise StrategyError(f"drag_allowance must lie in [0.5, 1], got {self.drag_allowance}")


@dataclass(frozen=True)
class ExecutionNoise:
    """A player's (or robot's) landing scatter, Gaussian and independent per axis.

    Attributes:
        target_sigma_m: Standard deviation of the bounce point along x and y.
        speed_sigma_mps: Standard deviation of the bounce speed.
    """

    target_sigma_m: tuple[float, float] = (0.10, 0.10)
    speed_sigma_mps: float = 0.5

    def __post_init__(self) -> None:
        if min(self.target_sigma_m) <= 0.0 or self.speed_sigma_mps < 0.0:
            raise StrategyError("execution noise needs positive target sigmas and speed sigma >= 0")

    def p_in(self, target_xy_m: FloatArray) -> FloatArray:
        """Chance that a return aimed at each target lands on the opponent's court."""
        t = ITTF_TABLE
        sx, sy = self.target_sigma_m
        x, y = target_xy_m[:, 0], target_xy_m[:, 1]
        px = ndtr((t.half_length_m - x) / sx) - ndtr((0.0 - x) / sx)
        py = ndtr((t.half_width_m - y) / sy) - ndtr((-t.half_width_m - y) / sy)
        return np.asarray(px * py, dtype=float)


@dataclass(frozen=True)
class Selection:
    """The chosen return.

    Attributes:
        action: The chosen action (an :class:`Actions` of length 1).
        reward: Its reward ``w^T f``.
        expected_reward: Its expected reward under the noise (= reward without noise).
        p_in: Chance it lands in (1 without noise).
        rank: Its place in the best-first order (0: the best candidate).
        checked: How many candidates went to the feasibility callback.
        candidates: How many candidates were scored.
    """

    action: Actions
    reward: float
    expected_reward: float
    p_in: float
    rank: int
    checked: int
    candidates: int


def candidate_actions(hitting_point_m: ArrayLike, grid: CandidateGrid = CandidateGrid()) -> Actions:
    """The grid's returns from one hitting point (x, y, z), with the ones that cannot
    reach or do not clear the net removed (see ``CandidateGrid.drag_allowance``);
    each carries the launch velocity of the drag-free shot it was screened with."""
    t = ITTF_TABLE
    xs = np.array(grid.depth_fractions) * t.half_length_m
    ys = np.array(grid.width_fractions) * t.half_width_m
    speeds = np.array(grid.speeds_mps)
    gx, gy, gv = np.meshgrid(xs, ys, speeds, indexing="ij")
    return screened_actions(
        hitting_point_m, np.column_stack([gx.ravel(), gy.ravel()]), gv.ravel(), grid
    )


def screened_actions(
    hitting_point_m: ArrayLike,
    target_xy_m: ArrayLike,
    speed_mps: ArrayLike,
    grid: CandidateGrid = CandidateGrid(),
) -> Actions:
    """The returns (bounce points (N, 2), m, and bounce speeds (N,), m/s) that the drag-free
    shot from one hitting point reaches with the grid's net margin, in their order, each
    with that shot's angles and launch velocity (see ``CandidateGrid.drag_allowance``)."""
    targets = np.atleast_2d(np.asarray(target_xy_m, dtype=float))
    v = np.atleast_1d(np.asarray(speed_mps, dtype=float))
    if targets.shape != (v.shape[0], 2):
        raise StrategyError(
            f"returns need (N, 2) bounce points and N speeds, got {targets.shape} and {v.shape}"
        )
    shots = drag_free_shots(hitting_point_m, targets, v, drag_allowance=grid.drag_allowance)
    ok = shots.feasible & (np.nan_to_num(shots.net_clearance_m, nan=-1.0) >= grid.net_margin_m)
    return Actions(
        targets[ok],
        v[ok],
        shots.angle_y_rad[ok],
        shots.angle_z_rad[ok],
        shots.launch_velocity_mps[ok],
    )


_GH_NODES, _GH_WEIGHTS = np.polynomial.hermite_e.hermegauss(3)
_GH_WEIGHTS = _GH_WEIGHTS / _GH_WEIGHTS.sum()
_GH3_NODES, _GH3_WEIGHTS = np.polynomial.hermite_e.hermegauss(3)
_GH3_WEIGHTS = _GH3_WEIGHTS / _GH3_WEIGHTS.sum()


def score_candidates(
    state: States,
    actions: Actions,
    weights: RewardWeights,
    noise: ExecutionNoise | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Reward, expected reward and chance of landing in for each candidate in one state."""
    if len(state) != 1:
        raise StrategyError(f"score one state at a time, got {len(state)}")
    n = len(actions)
    rep = state.take(np.zeros(n, dtype=int))
    reward = features(rep, actions) @ weights.vector
    if noise is None:
        return reward, reward.copy(), np.ones(n)
    # Gauss-Hermite nodes over the bounce point (3 x 3) and the speed (3), all at once.
    sx, sy = noise.target_sigma_m
    gx, gy = np.meshgrid(_GH_NODES, _GH_NODES, indexing="ij")
    qw = np.outer(_GH_WEIGHTS, _GH_WEIGHTS).ravel()
    offsets = np.column_stack([sx * gx.ravel(), sy * gy.ravel()])
    speed_nodes = _GH3_NODES if noise.speed_sigma_mps > 0.0 else np.zeros(1)
    speed_weights = _GH3_WEIGHTS if noise.speed_sigma_mps > 0.0 else np.ones(1)
    k_xy, k_v = offsets.shape[0], speed_nodes.shape[0]
    k = k_xy * k_v
    targets = (actions.target_xy_m[:, None, None, :] + offsets[None, :, None, :]).repeat(
        k_v, axis=2
    )
    speeds = np.maximum(
        actions.speed_mps[:, None, None] + noise.speed_sigma_mps * speed_nodes[None, None, :], 0.0
    ).repeat(k_xy, axis=1)
    shifted = Actions(
        targets.reshape(n * k, 2),
        speeds.reshape(n * k),
        np.repeat(actions.angle_y_rad, k),
        np.repeat(actions.angle_z_rad, k),
    )
    values = (features(state.take(np.zeros(n * k, dtype=int)), shifted) @ weights.vector).reshape(
        n, k
    )
    total = values @ np.outer(qw, speed_weights).ravel()
    p_in = noise.p_in(actions.target_xy_m)
    lose = -weights.vector[TERMINAL]
    return reward, p_in * total + (1.0 - p_in) * lose, p_in


@dataclass(frozen=True, eq=False)
class Ranking:
    """The candidate returns of one state, best first by expected reward.

    Attributes:
        actions: The candidates (:func:`candidate_actions`).
        reward, expected_reward, p_in: Each candidate's (:func:`score_candidates`).
        order: Candidate indices, best first (ties broken as :func:`rank_candidates` says).
    """

    actions: Actions
    reward: FloatArray
    expected_reward: FloatArray
    p_in: FloatArray
    order: NDArray[np.intp]

    def __len__(self) -> int:
        return len(self.actions)

    def selection(self, rank: int, checked: int) -> Selection:
        """The candidate at ``rank`` chosen after ``checked`` feasibility checks."""
        i = int(self.order[rank])
        return Selection(
            self.actions.take([i]),
            float(self.reward[i]),
            float(self.expected_reward[i]),
            float(self.p_in[i]),
            rank,
            checked,
            len(self.actions),
        )


def rank_candidates(
    state: States,
    weights: RewardWeights,
    hitting_point_m: ArrayLike,
    grid: CandidateGrid = CandidateGrid(),
    noise: ExecutionNoise | None = None,
    rng: np.random.Generator | None = None,
) -> Ranking:
    """The grid's candidates from one hitting point, scored and ordered best first.

    For a caller that checks them at its own pace; :func:`select_action` checks
    them in turn, at once.
    ``rng`` breaks ties between equally rewarded candidates at random (a zero
    reward then orders them uniformly at random); None keeps the grid's order.
    """
    actions = candidate_actions(hitting_point_m, grid)
    if len(actions) == 0:
        return Ranking(actions, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.intp))
    reward, expected, p_in = score_candidates(state, actions, weights, noise)
    if rng is None:
        order = np.argsort(-expected, kind="stable")
    else:
        order = np.lexsort((rng.random(len(actions)), -expected))
    return Ranking(actions, reward, expected, p_in, order)


SPEED_DISTANCE_M_PER_MPS = 0.2
"""How :func:`rank_near` weighs a difference in bounce speed against one in bounce point:
1 m/s counts as 0.2 m."""


def rank_near(
    state: States,
    weights: RewardWeights,
    hitting_point_m: ArrayLike,
    wanted_xy_m: ArrayLike,
    wanted_speed_mps: float,
    grid: CandidateGrid = CandidateGrid(),
    noise: ExecutionNoise | None = None,
) -> Ranking:
    """A wanted return first (if its drag-free shot clears the net: :func:`screened_actions`),
    then the grid's candidates nearest to it: by the distance of their bounce points plus
    :data:`SPEED_DISTANCE_M_PER_MPS` times the difference of their speeds (ties keep the
    grid's order). A player told what to play tries that, then what comes closest
    (not the weights' next best). Each is scored by ``weights`` as
    :func:`rank_candidates` scores them."""
    wanted_xy = np.asarray(wanted_xy_m, dtype=float).reshape(2)
    wanted = screened_actions(hitting_point_m, wanted_xy[None, :], [float(wanted_speed_mps)], grid)
    near = candidate_actions(hitting_point_m, grid)
    if len(wanted):  # a wanted return that is a grid point is tried once
        same = np.all(near.target_xy_m == wanted_xy, axis=1) & (
            near.speed_mps == float(wanted_speed_mps)
        )
        near = near.take(np.flatnonzero(~same))
    if len(wanted) == 0 and len(near) == 0:
        return Ranking(near, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.intp))
    actions = Actions.concat([wanted, near])
    distance = np.linalg.norm(actions.target_xy_m - wanted_xy, axis=1) + (
        SPEED_DISTANCE_M_PER_MPS * np.abs(actions.speed_mps - float(wanted_speed_mps))
    )
    distance[: len(wanted)] = -1.0  # the wanted return itself comes first
    reward, expected, p_in = score_candidates(state, actions, weights, noise)
    return Ranking(actions, reward, expected, p_in, np.argsort(distance, kind="stable"))


def select_action(
    state: States,
    weights: RewardWeights,
    hitting_point_m: ArrayLike,
    feasible: Callable[[Actions], bool] | None = None,
    grid: CandidateGrid = CandidateGrid(),
    noise: ExecutionNoise | None = None,
    max_checks: int | None = None,
    rng: np.random.Generator | None = None,
) -> Selection | None:
    """The best feasible return for one state, or None if none is feasible.

    Args:
        state: The deciding player's state (a :class:`States` of length 1).
        weights: The reward.
        hitting_point_m: Where the player will meet the ball (x, y, z), m.
        feasible: Called with one candidate (an ``Actions`` of length 1),
            best first, until it returns True; None accepts the best.
        grid: The candidate returns.
        noise: Score by expected reward under this landing scatter.
        max_checks: Give up after this many feasibility checks.
        rng: Breaks ties between equally rewarded candidates at random (a zero
            reward then places returns uniformly at random over the feasible
            ones); None keeps the grid's order.
    """
    ranking = rank_candidates(state, weights, hitting_point_m, grid, noise, rng)
    if len(ranking) == 0:
        return None
    if feasible is None:
        return None if max_checks is not None and max_checks <= 0 else ranking.selection(0, 0)
    for rank, i in enumerate(ranking.order):
        if max_checks is not None and rank >= max_checks:
            break
        if feasible(ranking.actions.take([i])):
            return ranking.selection(rank, rank + 1)
    return None
