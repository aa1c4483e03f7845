"""Matches and timed sessions between virtual players, under the rules."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robot_tt.core.geometry import Side
from robot_tt.core.rules import ITTF_RULES
from sim import SimError
from sim.match import play_for, play_match
from sim.player import VirtualPlayer, scripted_policy
from sim.rally import rally_world

pytestmark = pytest.mark.sim

SHORT = replace(ITTF_RULES, points_to_win_game=3)


def players() -> dict[Side, VirtualPlayer]:
    return {
        Side.ROBOT: VirtualPlayer(Side.ROBOT, scripted_policy("competitive"), name="a"),
        Side.OPPONENT: VirtualPlayer(Side.OPPONENT, scripted_policy("competitive"), name="b"),
    }


@pytest.fixture(scope="module")
def short_match():  # type: ignore[no-untyped-def]
    return play_match(rally_world(), players(), np.random.default_rng(7), games=3, rules=SHORT)


def test_a_match_is_scored_by_the_rules(short_match) -> None:  # type: ignore[no-untyped-def]
    m = short_match
    wins = {Side.ROBOT: 0, Side.OPPONENT: 0}
    for a, b in m.games:
        assert max(a, b) >= 3 and abs(a - b) >= 2  # to 3 here, two clear
        assert max(a, b) == 3 or abs(a - b) == 2  # it stops as soon as it is won
        wins[Side.ROBOT if a > b else Side.OPPONENT] += 1
    assert max(wins.values()) == 2 and len(m.games) in (2, 3)  # best of three
    assert m.winner is max(wins, key=wins.__getitem__)
    assert sum(a + b for a, b in m.games) == len(m.rallies)
    assert m.points_of(Side.ROBOT) == sum(a for a, _ in m.games)
    assert list(m.game_of_rally) == sorted(m.game_of_rally)
    assert all(r.result.winner is not None for r in m.rallies)  # lets are replayed


def test_the_serve_changes_every_two_points(short_match) -> None:  # type: ignore[no-untyped-def]
    first_game = [
        r for r, g in zip(short_match.rallies, short_match.game_of_rally, strict=True) if g == 0
    ]
    servers = [r.events[0].surface.value for r in first_game]
    for k, s in enumerate(servers[:4]):  # before deuce: A A B B
        expected = "robot_racket" if (k // 2) % 2 == 0 else "opponent_racket"
        assert s == expected


def test_same_seed_same_match() -> None:
    def run() -> list[tuple[str, str, int]]:
        m = play_match(rally_world(), players(), np.random.default_rng(3), games=1, rules=SHORT)
        return [(str(r.result.winner), r.result.reason, r.result.strokes) for r in m.rallies]

    assert run() == run()


def test_a_timed_session_plays_for_its_duration() -> None:
    world = rally_world()
    ps = {
        Side.ROBOT: VirtualPlayer(Side.ROBOT, scripted_policy("cooperative")),
        Side.OPPONENT: VirtualPlayer(Side.OPPONENT, scripted_policy("cooperative")),
    }
    session = play_for(world, ps, np.random.default_rng(0), 6.0)
    assert session.play_time_s >= 6.0
    assert session.play_time_s - session.rallies[-1].duration_s < 6.0  # no rally after the end
    assert session.games == () and set(session.game_of_rally) == {0}
    last = session.rallies[-1]  # two cooperative players: the end of the session cuts a rally
    assert last.result.reason == "unfinished" and last.result.winner is None
    assert sum(s.struck for s in last.strokes[Side.ROBOT]) >= 2  # its strokes are kept


def test_match_arguments_are_checked() -> None:
    with pytest.raises(SimError, match="odd"):
        play_match(rally_world(), players(), np.random.default_rng(0), games=2)
    with pytest.raises(SimError, match="positive"):
        play_for(rally_world(), players(), np.random.default_rng(0), 0.0)
