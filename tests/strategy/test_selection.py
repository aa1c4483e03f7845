"""Action selection: best-first feasibility, expected reward under execution noise."""

from __future__ import annotations

import numpy as np
import pytest

from robot_tt.core.ballistics import drag_free_shots
from robot_tt.core.geometry import ITTF_TABLE
from strategy import StrategyError
from strategy.features import FEATURE_NAMES
from strategy.mdp import Actions
from strategy.selection import (
    SPEED_DISTANCE_M_PER_MPS,
    CandidateGrid,
    ExecutionNoise,
    candidate_actions,
    rank_candidates,
    rank_near,
    score_candidates,
    screened_actions,
    select_action,
)
from strategy.synthetic import expert_weights, hitting_points, random_states
from strategy.weights import RewardWeights

pytestmark = pytest.mark.unit

HIT = np.array([-1.5, 0.0, 0.25])


def only(feature: str, value: float = 1.0, terminal: float = 1.0) -> RewardWeights:
    w = dict.fromkeys(FEATURE_NAMES, 0.0)
    w[feature] = value
    w["terminal"] = terminal
    return RewardWeights.from_mapping(w)


def test_vacuum_shot_lands_where_aimed() -> None:
    shots = drag_free_shots(HIT, [[0.8, 0.3]], [8.0])
    t = shots.flight_time_s[0]
    # Recover the launch velocity from the shot and fly it: it lands on the target.
    d = np.array([0.8 - HIT[0], 0.3 - HIT[1]])
    u = d / t
    drop = HIT[2] - 0.02
    vz0 = -(drop / t) + 0.5 * 9.81 * t
    z_end = HIT[2] + vz0 * t - 0.5 * 9.81 * t**2
    assert z_end == pytest.approx(0.02, abs=1e-9)
    speed = np.hypot(np.linalg.norm(u), vz0 - 9.81 * t)
    assert speed == pytest.approx(8.0, rel=1e-6)
    assert shots.angle_y_rad[0] == pytest.approx(np.arctan2(0.3, 2.3))
    assert np.allclose(shots.launch_velocity_mps[0], [*u, vz0])
    assert not drag_free_shots(HIT, [[0.8, 0.3]], [1.0]).feasible[0]  # too slow to get there


def test_candidates_land_in_and_clear_the_net() -> None:
    a = candidate_actions(HIT)
    assert len(a) > 20
    assert np.all((a.target_xy_m[:, 0] > 0) & (a.target_xy_m[:, 0] < ITTF_TABLE.half_length_m))
    assert np.all(np.abs(a.target_xy_m[:, 1]) < ITTF_TABLE.half_width_m)
    shots = drag_free_shots(HIT, a.target_xy_m, a.speed_mps)
    assert np.all(shots.net_clearance_m >= CandidateGrid().net_margin_m)
    # Each carries the shot it was screened with, for the player who plays it.
    assert np.array_equal(a.launch_velocity_mps, shots.launch_velocity_mps)
    assert np.array_equal(a.take([3]).launch_velocity_mps, shots.launch_velocity_mps[[3]])
    mixed = Actions.concat([a.take([0]), Actions([[0.8, 0.0]], [6.0], [0.0], [0.2])])
    assert mixed.launch_velocity_mps is None  # not known for every part


def test_highest_reward_feasible_action_is_chosen_best_first() -> None:
    state = random_states(1, np.random.default_rng(0))
    w = only("edge_x")
    checked_rewards: list[float] = []

    def feasible(a: Actions) -> bool:
        checked_rewards.append(float(score_candidates(state, a, w)[0][0]))
        return len(checked_rewards) >= 3  # the first two are infeasible

    sel = select_action(state, w, HIT, feasible=feasible)
    assert sel is not None and sel.checked == 3 and sel.rank == 2
    # Best-first: the first checked is the best of all, and rewards never increase.
    reward, _, _ = score_candidates(state, candidate_actions(HIT), w)
    assert checked_rewards[0] == pytest.approx(reward.max())
    assert checked_rewards == sorted(checked_rewards, reverse=True)
    assert sel.reward == pytest.approx(checked_rewards[-1])
    best = select_action(state, w, HIT)
    assert best is not None and best.rank == 0 and best.checked == 0
    assert best.action.target_xy_m[0, 0] == pytest.approx(0.92 * ITTF_TABLE.half_length_m)


def test_no_feasible_action_returns_none() -> None:
    state = random_states(1, np.random.default_rng(0))
    assert select_action(state, expert_weights(), HIT, feasible=lambda a: False) is None
    assert (
        select_action(state, expert_weights(), HIT, feasible=lambda a: False, max_checks=2) is None
    )


def test_noise_makes_the_player_aim_away_from_the_edges() -> None:
    state = random_states(1, np.random.default_rng(0))
    w = only("edge_y", 1.0, terminal=3.0)
    exact = select_action(state, w, HIT)
    noisy = select_action(state, w, HIT, noise=ExecutionNoise((0.12, 0.12), 0.5))
    assert exact is not None and noisy is not None
    assert abs(noisy.action.target_xy_m[0, 1]) < abs(exact.action.target_xy_m[0, 1])
    assert noisy.p_in > 0.9 > exact_p_in(exact)


def exact_p_in(sel) -> float:  # type: ignore[no-untyped-def]
    return float(ExecutionNoise((0.12, 0.12), 0.5).p_in(sel.action.target_xy_m)[0])


def test_p_in_of_the_court_centre_and_beyond_the_edge() -> None:
    n = ExecutionNoise((0.05, 0.05), 0.0)
    p = n.p_in(np.array([[0.7, 0.0], [ITTF_TABLE.half_length_m, 0.0], [3.0, 0.0]]))
    assert p[0] == pytest.approx(1.0, abs=1e-6)
    assert p[1] == pytest.approx(0.5, abs=1e-6)
    assert p[2] == pytest.approx(0.0, abs=1e-9)


def test_selection_uses_the_state(rng: np.random.Generator) -> None:
    # With a weight on the distance from the opponent in y, the target moves away from it.
    w = only("opponent_distance_y")
    states = random_states(40, rng)
    for i in range(40):
        s = states.take([i])
        sel = select_action(s, w, hitting_points(s)[0])
        assert sel is not None
        assert (
            np.sign(sel.action.target_xy_m[0, 1]) != np.sign(s.opponent_xy_m[0, 1])
            or abs(s.opponent_xy_m[0, 1]) < 0.05
        )


def test_speed_noise_matters_at_the_smash_threshold() -> None:
    state = random_states(1, np.random.default_rng(0))
    actions = Actions([[0.8, 0.0], [0.8, 0.0]], [9.9, 6.0], [0.0, 0.0], [0.2, 0.2])
    w = only("smash")
    _, quiet, _ = score_candidates(state, actions, w, ExecutionNoise((0.05, 0.05), 0.0))
    _, noisy, _ = score_candidates(state, actions, w, ExecutionNoise((0.05, 0.05), 1.0))
    assert quiet[0] == pytest.approx(0.0, abs=1e-6)  # 9.9 m/s is no smash ...
    assert noisy[0] > 0.1  # ... but with 1 m/s of scatter it often is
    assert noisy[1] == pytest.approx(0.0, abs=1e-3)  # 6 m/s never gets there


def test_a_drag_allowance_admits_the_slow_short_returns() -> None:
    short = CandidateGrid(depth_fractions=(0.3,), speeds_mps=(4.3,))
    assert len(candidate_actions(HIT, short)) == 0  # no drag-free shot is that slow
    allowed = candidate_actions(HIT, CandidateGrid((0.3,), speeds_mps=(4.3,), drag_allowance=0.9))
    assert len(allowed) > 0 and np.all(allowed.speed_mps == 4.3)
    with pytest.raises(StrategyError, match="drag_allowance"):
        CandidateGrid(drag_allowance=1.5)


def test_a_ranking_checked_in_turn_chooses_what_select_action_chooses() -> None:
    states = random_states(12, np.random.default_rng(3))
    w = expert_weights()
    noise = ExecutionNoise()
    for i in range(len(states)):
        s = states.take([i])
        hit = hitting_points(s)[0]

        # Feasible: only returns to the forehand half (y > 0); at most 15 checks.
        def feasible(a: Actions) -> bool:
            return bool(a.target_xy_m[0, 1] > 0.0)

        chosen = select_action(
            s, w, hit, feasible, noise=noise, max_checks=15, rng=np.random.default_rng(i)
        )
        ranking = rank_candidates(s, w, hit, noise=noise, rng=np.random.default_rng(i))
        first = next(
            (
                r
                for r, k in enumerate(ranking.order[:15])
                if ranking.actions.target_xy_m[k, 1] > 0.0
            ),
            None,
        )
        if first is None:
            assert chosen is None
            continue
        assert chosen is not None and chosen.rank == first and chosen.checked == first + 1
        expected = ranking.selection(first, first + 1)
        assert np.array_equal(chosen.action.target_xy_m, expected.action.target_xy_m)
        assert chosen.expected_reward == expected.expected_reward
        # Best first: no candidate ranked before it has a higher expected reward.
        assert np.all(np.diff(ranking.expected_reward[ranking.order]) <= 1e-12)


def test_rows_taken_are_the_rows_a_checked_batch_holds() -> None:
    a = candidate_actions(HIT)
    even = np.arange(len(a)) % 2 == 0
    cases = [([3], [3]), (3, [3]), ([0, 2, 2], [0, 2, 2]), (even, np.flatnonzero(even)), ([], [])]
    names = ("target_xy_m", "speed_mps", "angle_y_rad", "angle_z_rad", "launch_velocity_mps")
    for index, rows in cases:
        taken = a.take(index)
        rows = np.asarray(rows, dtype=int)
        checked = Actions(*(getattr(a, name)[rows] for name in names))
        for name in names:
            got, want = getattr(taken, name), getattr(checked, name)
            assert got.shape == want.shape and np.array_equal(got, want), name
    for bad in ([[0], [1]], 0.5, True):
        with pytest.raises(StrategyError):
            a.take(bad)


def test_a_wanted_return_comes_first_then_the_grid_nearest_to_it() -> None:
    state = random_states(1, np.random.default_rng(4))
    w = expert_weights()
    wanted_xy, wanted_v = np.array([0.9, 0.35]), 5.3
    ranking = rank_near(state, w, HIT, wanted_xy, wanted_v)
    a = ranking.actions
    first = int(ranking.order[0])
    assert np.array_equal(a.target_xy_m[first], wanted_xy) and a.speed_mps[first] == wanted_v
    assert len(a) == len(candidate_actions(HIT)) + 1
    rest = ranking.order[1:]
    distance = np.linalg.norm(a.target_xy_m[rest] - wanted_xy, axis=1) + (
        SPEED_DISTANCE_M_PER_MPS * np.abs(a.speed_mps[rest] - wanted_v)
    )
    assert np.all(np.diff(distance) >= 0.0)  # nearest first
    # Scored as rank_candidates scores them: the same reward for the same candidate.
    by_weights = rank_candidates(state, w, HIT)
    k = int(by_weights.order[0])
    same = np.flatnonzero(
        np.all(a.target_xy_m == by_weights.actions.target_xy_m[k], axis=1)
        & (a.speed_mps == by_weights.actions.speed_mps[k])
    )
    assert ranking.reward[same[0]] == pytest.approx(by_weights.reward[k])


def test_a_wanted_return_on_the_grid_is_tried_once() -> None:
    grid = candidate_actions(HIT)
    xy, v = grid.target_xy_m[5], float(grid.speed_mps[5])
    ranking = rank_near(random_states(1, np.random.default_rng(4)), expert_weights(), HIT, xy, v)
    assert len(ranking.actions) == len(grid)
    a = ranking.actions
    assert np.array_equal(a.target_xy_m[ranking.order[0]], xy)
    assert not np.array_equal(a.target_xy_m[ranking.order[1]], xy) or (
        a.speed_mps[ranking.order[1]] != v
    )


def test_a_wanted_return_into_the_net_is_left_out() -> None:
    low_hit = np.array([-1.4, 0.0, 0.02])  # barely over the table: a fast short shot nets
    assert len(screened_actions(low_hit, [[0.3, 0.0]], [6.0])) == 0
    ranking = rank_near(
        random_states(1, np.random.default_rng(4)), expert_weights(), low_hit, [0.3, 0.0], 6.0
    )
    assert len(ranking.actions) == len(candidate_actions(low_hit))
    with pytest.raises(StrategyError, match="bounce points and N speeds"):
        screened_actions(HIT, [[0.3, 0.0], [0.5, 0.1]], [6.0])
