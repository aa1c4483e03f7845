"""Virtual players and rallies in the MuJoCo world."""

from __future__ import annotations

import numpy as np
import pytest

from robot_tt.core.geometry import Side
from sim import SimError
from sim.player import HUMAN, VirtualPlayer, scripted_policy, strategy_policy
from sim.rally import play_rally, rally_world
from strategy.mdp import RallyState
from strategy.synthetic import expert_weights


def players(style: str = "nice") -> dict[Side, VirtualPlayer]:
    return {
        Side.ROBOT: VirtualPlayer(
            Side.ROBOT, strategy_policy(expert_weights()), name="subject", trace=[]
        ),
        Side.OPPONENT: VirtualPlayer(
            Side.OPPONENT, scripted_policy(style), name="opponent", trace=[]
        ),
    }


@pytest.fixture(scope="module")
def four_rallies():  # type: ignore[no-untyped-def]
    world, ps, rng = rally_world(), players(), np.random.default_rng(0)
    records = [play_rally(world, ps, Side.ROBOT if k < 2 else Side.OPPONENT, rng) for k in range(4)]
    return records, ps, world.timestep_s


@pytest.mark.sim
def test_rallies_are_played_and_decided(four_rallies) -> None:  # type: ignore[no-untyped-def]
    records, _, _ = four_rallies
    for r in records:
        assert r.result.winner is not None or r.result.let
        assert r.events[0].surface.is_racket
    assert max(r.result.strokes for r in records) >= 2  # somebody returned a ball


@pytest.mark.sim
def test_the_body_never_teleports(four_rallies) -> None:  # type: ignore[no-untyped-def]
    _, ps, dt = four_rallies
    for p in ps.values():
        trace = np.array(p.trace)
        assert len(trace) > 1000
        for segment in np.split(trace, np.nonzero(np.isnan(trace[:, 0]))[0]):
            seg = segment[~np.isnan(segment[:, 0])]
            y, v = seg[:, 0], seg[:, 1]
            assert np.all(np.abs(v) <= HUMAN.max_speed_mps + 1e-9)
            assert np.all(np.abs(np.diff(v)) <= HUMAN.max_accel_mps2 * dt + 1e-9)
            assert np.all(np.abs(np.diff(y)) <= HUMAN.max_speed_mps * dt + 1e-9)


@pytest.mark.sim
def test_same_seed_same_rally_bit_for_bit() -> None:
    runs = []
    for _ in range(2):
        record = play_rally(
            rally_world(), players("competitive"), Side.OPPONENT, np.random.default_rng(3)
        )
        runs.append([(e.surface, e.time_s, tuple(e.position_world_m)) for e in record.events])
    assert runs[0] == runs[1]


@pytest.mark.sim
def test_strokes_are_recorded_in_the_strikers_view(four_rallies) -> None:  # type: ignore[no-untyped-def]
    records, _, _ = four_rallies
    strokes = [s for r in records for side in r.strokes for s in r.strokes[side]]
    assert strokes
    kinds = {int(s.state.rally_state[0]) for s in strokes}
    assert int(RallyState.PLAYER_SERVE) in kinds
    if any(r.result.strokes >= 2 for r in records):
        assert int(RallyState.OPPONENT_SERVE) in kinds  # the return of a serve
    for s in strokes:
        assert s.state.self_xy_m[0, 0] < 0.0  # every player sees itself at x < 0
        assert s.intended.target_xy_m[0] > 0.0
        if s.realised_xy_m is not None:
            assert s.realised_xy_m[0] > 0.0


@pytest.mark.unit
def test_unknown_style_is_refused() -> None:
    with pytest.raises(SimError, match="unknown style"):
        scripted_policy("aggressive")


@pytest.mark.unit
@pytest.mark.parametrize(
    ("y", "v", "goal"),
    [(0.0, 0.0, 0.1), (0.0, 0.0, 1.5), (0.0, 2.5, 1.0), (0.0, -2.5, 1.0), (0.0, 3.0, 0.2)],
)
def test_time_to_reach_is_the_bodys_own(y: float, v: float, goal: float) -> None:
    from sim.player import _Body

    p = VirtualPlayer(Side.ROBOT, scripted_policy("nice"))
    p.body = _Body(y, v, goal)
    predicted = p._time_to_reach(goal)
    dt, t = 5e-4, 0.0
    while not (p.body.y_m == goal and p.body.v_mps == 0.0):
        p._advance_body(dt)
        t += dt
        assert t < 5.0
    assert abs(t - predicted) < 0.05 * predicted + 0.01


@pytest.mark.sim
def test_a_mujoco_warning_fails_the_rally() -> None:
    import mujoco

    world, ps = rally_world(), players()
    world.data.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number = 1
    with pytest.raises(SimError, match="MuJoCo warned"):
        play_rally(world, ps, Side.ROBOT, np.random.default_rng(0))


@pytest.mark.sim
def test_a_rally_whose_ball_keeps_touching_ends_unfinished() -> None:
    """A ball that makes too many contacts (one trapped between the net and the table
    bounces on for ever) ends the rally without a winner, at once, not after a minute."""
    from sim.rally import UNFINISHED

    world, ps = rally_world(), players()
    record = play_rally(world, ps, Side.ROBOT, np.random.default_rng(0), max_contacts=3)
    assert record.result.winner is None and record.result.reason == UNFINISHED
    assert len(record.events) == 3 and record.duration_s < 3.0
