"""The return drill end to end: real incoming balls, the robot's returns, its limits."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robot_tt.core.ball_data import R_WORLD_DATA
from robot_tt.core.geometry import ITTF_TABLE
from robot_tt.core.shooting import serve_velocity
from robot_tt.robot.agent import AgentConfig
from sim.drill import DrillConfig, drill_balls, file_balls, run_drill, served_balls, summarize
from strategy.synthetic import expert_weights
from strategy.weights import resolve_weights

pytestmark = pytest.mark.sim

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_the_drill_returns_real_balls_within_the_limits(drill_keys: tuple[str, ...]) -> None:
    balls = drill_balls(4, np.random.default_rng(5))
    outcomes = run_drill(balls, expert_weights(), seed=5)
    doc = summarize(outcomes)
    for key in drill_keys:
        assert key in doc, key
    assert doc["balls"] == 4 and doc["legal_incoming"] == 4
    assert doc["return_rate"] >= 0.5  # 3 of 4 here; the 200-ball figure is in docs/robot.md
    assert doc["limit_violations"]["total"] == 0 and doc["robot_table_contacts"] == 0
    # The same seed plays the same drill.
    again = summarize(run_drill(balls, expert_weights(), seed=5))
    assert {k: v for k, v in again.items() if k != "decision_ms"} == {
        k: v for k, v in doc.items() if k != "decision_ms"
    }


def test_searches_that_find_nothing_back_off() -> None:
    balls = drill_balls(1, np.random.default_rng(5))
    # Every search finds nothing, and costs only the base latency: without back-off the
    # robot would search at every re-planning tick.
    never = DrillConfig(agent=AgentConfig(max_checks=0, search_cost_s=0.0))
    backed_off = run_drill(balls, expert_weights(), seed=5, config=never)[0]
    every = DrillConfig(agent=replace(never.agent, search_backoff_max_s=0.0))  # every re-plan
    eager = run_drill(balls, expert_weights(), seed=5, config=every)[0]
    assert backed_off.target_xy_m is None and eager.target_xy_m is None  # nothing chosen
    assert 3 <= len(backed_off.search_ms) < len(eager.search_ms) / 2


def test_swapping_weights_moves_the_returns() -> None:
    # The example weight files that reward one cell each (README, "2. Swap the weights").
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
    # On average the two land more than a cell's depth apart.
    cell_depth = ITTF_TABLE.half_length_m / 3.0
    short, long = landings["short_backhand"][:, 0].mean(), landings["long_forehand"][:, 0].mean()
    assert short < long - cell_depth


def write_serves(path: Path, n: int) -> None:
    """``n`` serves from the opponent's end in the shipped data's format and frame: each
    bounces on the server's court 0.4 m in front of the hit, then deep on the robot's."""
    rng = np.random.default_rng(2)
    records = []
    for k in range(n):
        hit = np.array([1.6, rng.uniform(-0.4, 0.4), 0.15])
        target = np.array([rng.uniform(-1.1, -0.7), rng.uniform(-0.5, 0.5)])
        v = serve_velocity(hit, target, 0.4).velocity_world_mps
        p, v = R_WORLD_DATA.T @ hit, R_WORLD_DATA.T @ v  # the data's frame
        fields = ("pos_x", "pos_y", "pos_z", "vel_x", "vel_y", "vel_z")
        record = {"id": k, **dict(zip(fields, [*p, *v], strict=True))}
        records.append(record | {"w_vel_x": 0.0, "w_vel_y": 0.0, "w_vel_z": 0.0})
    path.write_text(json.dumps(records))


def test_a_file_of_serves_is_scored_as_serves(tmp_path: Path) -> None:
    """A serve bounces on the server's court first: legal as a serve, not as a rally ball;
    the robot, told it is a serve, returns it all the same."""
    path = tmp_path / "serves.json"
    write_serves(path, 2)
    balls = file_balls(str(path), None, np.random.default_rng(0))
    assert balls.batch_size == 2 and np.all(balls.velocity_world_mps[:, 0] < 0.0)
    served = run_drill(balls, expert_weights(), seed=1, config=DrillConfig(serves=True))
    rally = run_drill(balls, expert_weights(), seed=1)
    assert all(o.legal_incoming for o in served) and not any(o.legal_incoming for o in rally)
    assert sum(o.returned for o in served) >= 1  # 9 of 10 such long serves in a longer run
    assert all(o.limit_violations == {"position": 0, "velocity": 0, "torque": 0} for o in served)


def test_short_serves_are_met_over_the_table_clear_of_it() -> None:
    """The virtual opponent's short backspin serves would bounce twice on the robot's
    court before its planes behind the end line: the robot meets them over the table
    (from a posture brought forward as the ball comes), never touching the table."""
    balls = served_balls("short_backspin", 6, np.random.default_rng(2))
    outcomes = run_drill(balls, expert_weights(), seed=2, config=DrillConfig(serves=True))
    struck = [o for o in outcomes if o.hit_point_m is not None]
    assert sum(o.returned for o in outcomes) >= 1  # 23 % of 200 in docs/robot.md's run
    assert struck and all(o.hit_point_m[0] > -ITTF_TABLE.half_length_m for o in struck)
    assert all(o.table_contacts == 0 for o in outcomes)
    assert all(sum(o.limit_violations.values()) == 0 for o in outcomes)
