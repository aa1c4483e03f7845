"""The robot as a full player: serves, returns, the referee's count; the match command's errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.geometry import Side
from robot_tt.core.rules import Rules
from robot_tt.robot.kinematics import RobotModel
from sim.match import MatchRecord, play_match, returns_of, summarize_match
from sim.rally import RallyRecord, play_rally
from sim.referee import PointResult
from sim.robot_player import RobotPlayer
from sim.scenario import robot_vs_opponent
from strategy.features import FEATURE_NAMES
from strategy.weights import resolve_weights


def _events(*surfaces: Surface) -> tuple[ContactEvent, ...]:
    z = np.zeros(3)
    return tuple(ContactEvent(0.1 * k, s, z, z, z, z, z, z) for k, s in enumerate(surfaces))


@pytest.mark.unit
def test_returns_are_counted_from_the_contacts() -> None:
    r, o = Surface.ROBOT_RACKET, Surface.OPPONENT_RACKET
    rc, oc = Surface.ROBOT_COURT, Surface.OPPONENT_COURT
    result = PointResult(Side.OPPONENT, "missed", 3, 1.0)
    rallies = [
        # The opponent serves (its court, then the robot's); the robot returns it, the
        # opponent returns, the robot misses.
        RallyRecord(result, _events(o, oc, rc, r, oc, o, rc, Surface.FLOOR), {}, 1.0),
        # The robot serves; the opponent's return goes long: nothing to return.
        RallyRecord(result, _events(r, rc, oc, o, Surface.FLOOR), {}, 1.0),
    ]
    assert returns_of(rallies, Side.ROBOT) == (2, 1)
    assert returns_of(rallies, Side.OPPONENT) == (2, 1)


def short_match() -> tuple[MatchRecord, RobotPlayer]:
    """A best of 3 to 2 points (one clear) of the robot with mms against a nice opponent."""
    setup = robot_vs_opponent(resolve_weights("mms")[0], "nice")
    rules = Rules(points_to_win_game=2, min_lead_points=1, serves_per_turn=2)
    record = play_match(setup.world, setup.players, np.random.default_rng(1), games=3, rules=rules)
    return record, setup.robot


@pytest.fixture(scope="module")
def robot_match() -> tuple[dict, RobotPlayer]:
    record, robot = short_match()
    return {"record": record, "summary": summarize_match(record)}, robot


@pytest.mark.sim
def test_the_robot_serves_returns_and_is_scored_within_its_limits(robot_match) -> None:  # type: ignore[no-untyped-def]
    played, robot = robot_match
    record, summary = played["record"], played["summary"]
    served = [r for r in record.rallies if r.events and r.events[0].surface is Surface.ROBOT_RACKET]
    assert served, "the robot never served"
    for r in served:  # a serve bounces on its own court, then on the opponent's
        surfaces = [e.surface for e in r.events[:3]]
        assert surfaces == [Surface.ROBOT_RACKET, Surface.ROBOT_COURT, Surface.OPPONENT_COURT]
    assert summary["returned"] >= 1
    # The games' scores add up to the points each side won (the robot wins about 1 in
    # 10 against the nice opponent: a match this short may give it none).
    assert sum(a for a, _ in record.games) == summary["points_robot"]
    assert sum(b for _, b in record.games) == summary["points_opponent"]
    assert summary["points_robot"] + summary["points_opponent"] == len(record.rallies)
    assert robot.stats.limit_violations == {"position": 0, "velocity": 0, "torque": 0}


@pytest.mark.sim
def test_the_same_seed_plays_the_same_match(robot_match) -> None:  # type: ignore[no-untyped-def]
    played, _ = robot_match
    again, _ = short_match()
    assert summarize_match(again) == played["summary"]
    first = [e.time_s for r in played["record"].rallies for e in r.events]
    assert first == [e.time_s for r in again.rallies for e in r.events]


@pytest.mark.sim
def test_one_rally_against_each_style_ends(robot: RobotModel) -> None:
    for style in ("cooperative", "competitive"):
        setup = robot_vs_opponent(resolve_weights("random")[0], style, model=robot)
        record = play_rally(setup.world, setup.players, Side.ROBOT, np.random.default_rng(0))
        assert record.result.winner is not None or record.result.let  # a net serve: a let


@pytest.mark.cli
@pytest.mark.parametrize("weights", ["nosuch", "missing.json"])
def test_match_with_a_bad_weights_name_is_one_line_and_exit_2(run_cli, weights: str) -> None:  # type: ignore[no-untyped-def]
    out = run_cli("match", "--weights", weights)
    assert out.status == 2 and out.err.count("\n") == 1, out.err
    assert "Traceback" not in out.err


@pytest.mark.cli
def test_match_with_a_nan_weight_file_is_one_line_and_exit_2(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    names = {n: 0.0 for n in FEATURE_NAMES}
    path = tmp_path / "w.json"
    path.write_text(json.dumps({"weights": names}).replace("0.0", "NaN", 1))
    out = run_cli("match", "--weights", str(path))
    assert out.status == 2 and out.err.count("\n") == 1, out.err


@pytest.mark.cli
def test_match_viewer_without_a_display_says_so(run_cli, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    import sim.scenario

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("the world was loaded before the arguments were checked")

    monkeypatch.setattr(sim.scenario, "robot_vs_opponent", never)
    out = run_cli("match", "--viewer")
    assert out.status == 2 and "needs a display" in out.err, out.err
    assert out.err.count("\n") == 1
