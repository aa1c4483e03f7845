"""The robot as a full player: serves, returns, the referee's count, weights that steer it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.geometry import ITTF_TABLE, Side
from robot_tt.core.rules import Rules
from robot_tt.robot.kinematics import RobotModel
from sim.drill import drill_balls, run_drill
from sim.match import MatchRecord, play_match, returns_of, summarize_match
from sim.player import VirtualPlayer, scripted_policy
from sim.rally import RallyRecord, play_rally
from sim.referee import PointResult
from sim.robot import robot_world
from sim.robot_player import RobotPlayer
from strategy.features import FEATURE_NAMES
from strategy.weights import resolve_weights

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.sim
def test_swapping_weights_moves_the_returns() -> None:
    # The example weight files that reward one cell each (README, "Swapping weights").
    balls = drill_balls(8, np.random.default_rng(3))
    landings = {}
    for cell in ("long_forehand", "short_backhand"):
        weights, _ = resolve_weights(str(EXAMPLES / "weights" / f"{cell}.json"))
        outcomes = run_drill(balls, weights, seed=3)
        landings[cell] = np.array([o.landing_xy_m for o in outcomes if o.returned])
        assert len(landings[cell]) >= 5
    for cell, wanted in (("long_forehand", (2, 2)), ("short_backhand", (0, 0))):
        cells = [ITTF_TABLE.cell_of(p) for p in landings[cell]]
        assert sum(c == wanted for c in cells) > len(cells) / 2, (cell, cells)  # most land there
    assert landings["short_backhand"][:, 0].mean() < landings["long_forehand"][:, 0].mean() - 0.6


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
    world, arm = robot_world()
    robot = RobotPlayer(RobotModel(), arm, resolve_weights("mms")[0])
    opponent = VirtualPlayer(Side.OPPONENT, scripted_policy("nice"), name="opponent")
    rules = Rules(points_to_win_game=2, min_lead_points=1, serves_per_turn=2)
    record = play_match(
        world,
        {Side.ROBOT: robot, Side.OPPONENT: opponent},  # type: ignore[dict-item]
        np.random.default_rng(1),
        games=3,
        rules=rules,
    )
    return record, robot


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
    assert summary["returned"] >= 1 and summary["points_robot"] >= 1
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
def test_one_rally_against_each_style_ends() -> None:
    world, arm = robot_world()
    robot = RobotPlayer(RobotModel(), arm, resolve_weights("random")[0])
    for style in ("cooperative", "competitive"):
        opponent = VirtualPlayer(Side.OPPONENT, scripted_policy(style), name="opponent")
        record = play_rally(
            world,
            {Side.ROBOT: robot, Side.OPPONENT: opponent},  # type: ignore[dict-item]
            Side.ROBOT,
            np.random.default_rng(0),
        )
        assert record.result.winner is not None or record.result.let  # a net serve: a let


def run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robot_tt", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )


@pytest.mark.cli
@pytest.mark.parametrize("weights", ["nosuch", "missing.json"])
def test_match_with_a_bad_weights_name_is_one_line_and_exit_2(weights: str) -> None:
    out = run("match", "--weights", weights)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.cli
def test_match_with_a_nan_weight_file_is_one_line_and_exit_2(tmp_path) -> None:  # type: ignore[no-untyped-def]
    names = {n: 0.0 for n in FEATURE_NAMES}
    path = tmp_path / "w.json"
    path.write_text(json.dumps({"weights": names}).replace("0.0", "NaN", 1))
    out = run("match", "--weights", str(path))
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr


@pytest.mark.cli
def test_match_viewer_without_a_display_says_so() -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = run("match", "--viewer", env=env)
    assert out.returncode == 1 and "needs a display" in out.stderr, out.stderr
    assert out.stderr.count("\n") == 1


@pytest.mark.unit
def test_wilson_interval_matches_the_textbook() -> None:
    from sim.evaluate import wilson_interval

    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(20, 20)[1] == 1.0
    lo, hi = wilson_interval(200, 400)
    assert hi - lo == pytest.approx(2 * 1.96 * 0.5 / np.sqrt(400), rel=0.01)


@pytest.mark.unit
def test_the_paired_difference_counts_only_the_split_points() -> None:
    from sim.evaluate import paired_difference

    # 10 points only the first file won, 2 only the second, 30 both, 58 neither.
    this = [True] * 10 + [False] * 2 + [True] * 30 + [False] * 58
    other = [False] * 10 + [True] * 2 + [True] * 30 + [False] * 58
    d = paired_difference(this, other)
    assert d.only_this == 10 and d.only_other == 2 and d.difference == pytest.approx(0.08)
    # McNemar's exact test: 2 P(X <= 2) for X ~ Binomial(12, 1/2) = 2 (1 + 12 + 66) / 4096.
    assert d.mcnemar_p == pytest.approx(2 * 79 / 4096)
    se = np.sqrt((12 / 100 - 0.08**2) / 100)
    assert d.ci95 == pytest.approx((0.08 - 1.959964 * se, 0.08 + 1.959964 * se))
    same = paired_difference(this, this)
    assert same.difference == 0.0 and same.mcnemar_p == 1.0 and same.ci95 == (0.0, 0.0)


@pytest.mark.sim
def test_evaluate_is_paired_and_does_not_depend_on_the_processes() -> None:
    from sim.evaluate import evaluate, paired_difference

    one = evaluate(["mms", "centre"], "nice", points=2, seed=4, jobs=1)
    two = evaluate(["mms", "centre"], "nice", points=2, seed=4, jobs=2)
    assert [r.to_dict() for r in one] == [r.to_dict() for r in two]
    first, second = one
    assert first.paired is None and second.against == "mms" and second.paired is not None
    assert second.paired == paired_difference(second.won_points, first.won_points)
    assert len(first.won_points) == 2 and sum(first.won_points) == first.won
    for r in one:
        assert r.points == 2 and 0.0 <= r.ci95[0] <= r.win_rate <= r.ci95[1] <= 1.0
        assert int(r.heat_map.sum()) <= r.returned


@pytest.mark.cli
def test_evaluate_json_and_bad_weights() -> None:
    out = run("evaluate", "--weights", "random", "--points", "1", "--opponent", "nice", "--json")
    assert out.returncode == 0, out.stderr
    (doc,) = json.loads(out.stdout)
    for key in ("weights", "points", "win_rate", "ci95", "return_rate"):
        assert key in doc
    bad = run("evaluate", "--weights", "mms", "--weights", "nosuch.json")
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1, bad.stderr


@pytest.mark.cli
def test_bench_json_gives_every_figure_with_its_baseline() -> None:
    out = run("bench", "--points", "1", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    rtf = doc["real_time_factor"]
    assert rtf["robot_in_the_loop"] > 0 and rtf["bare_mujoco_step"] > rtf["robot_in_the_loop"]
    assert {"p50", "p99", "replan_period_ms"} <= set(doc["decision_ms"])
    assert doc["tracker_update_us"]["per_detection"] > 0
    irl = doc["irl_s_on_10000_strokes"]
    assert {"mmg_s", "mms_s", "re_s", "features_once_s"} <= set(irl)
