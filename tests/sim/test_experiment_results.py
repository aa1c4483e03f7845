"""What the shipped simulated experiment (``robot-tt demos --seed 0``) must show.

The folder ``sim/data/sim_experiment`` is that command's output; the slow
test regenerates it and checks that it is the same, bit for bit.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import sim
from robot_tt.app.cli import main
from sim.experiment import EXPERT
from strategy.demos import load_demonstrations, rallies_of
from strategy.evaluation import (
    deficit_correlation,
    leave_one_subject_out,
    load_scores,
    repeated_leave_one_subject_out,
)

SHIPPED = Path(sim.__file__).parent / "data" / "sim_experiment"


@pytest.fixture(scope="module")
def scores() -> dict:  # type: ignore[type-arg]
    return json.loads((SHIPPED / "scores.json").read_text())


@pytest.fixture(scope="module")
def loso():  # type: ignore[no-untyped-def]
    # What ``robot-tt loso`` reports: the means over 10 draws of the held-out rallies.
    rallies = rallies_of(load_demonstrations(SHIPPED))
    return repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(0), draws=10)


@pytest.mark.unit
def test_only_the_expert_wins_its_competitive_game(scores) -> None:  # type: ignore[no-untyped-def]
    for name, conditions in scores["subjects"].items():
        c = conditions["competitive"]
        won = c["points_subject"] > c["points_opponent"]
        assert won == (name == EXPERT), (name, c["points_subject"], c["points_opponent"])


@pytest.mark.unit
def test_the_expert_wins_by_its_strategy_not_its_noise(scores) -> None:  # type: ignore[no-untyped-def]
    # The Expert's body and noise with each other subject's weights: all lose.
    swapped = scores["swapped"]
    assert len(swapped) == len(scores["subjects"]) - 1
    expert = scores["subjects"][EXPERT]["competitive"]
    for name, conditions in swapped.items():
        c = conditions["competitive"]
        assert c["points_subject"] < c["points_opponent"], name
        share = c["points_subject"] / (c["points_subject"] + c["points_opponent"])
        assert share < expert["points_subject"] / (
            expert["points_subject"] + expert["points_opponent"]
        )


@pytest.mark.unit
def test_loso_gives_the_expert_the_highest_reward_for_every_method(loso) -> None:  # type: ignore[no-untyped-def]
    assert set(loso.table1) == {"mmg", "mms", "re"}
    for method, row in loso.table1.items():
        assert len(row) == 7  # six subjects and the Expert's cooperative game
        for unit, difference in row.items():
            assert difference > 0.0, (method, unit, difference)


@pytest.mark.unit
def test_the_re_reward_ranks_the_subjects_as_the_scoreboard(loso) -> None:  # type: ignore[no-untyped-def]
    rho = deficit_correlation(loso.table1, load_scores(SHIPPED))
    assert rho["re"] >= 0.7, rho


@pytest.mark.unit
def test_the_mms_reward_ranks_the_subjects_as_the_scoreboard(loso) -> None:  # type: ignore[no-untyped-def]
    rho = deficit_correlation(loso.table1, load_scores(SHIPPED))
    assert rho["mms"] >= 0.7, rho


@pytest.mark.unit
def test_one_draw_is_the_papers_procedure_and_draws_differ() -> None:
    rallies = rallies_of(load_demonstrations(SHIPPED))
    one = repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3), draws=1)
    paper = leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3))
    assert one.table1 == paper.table1 and one.draws == 1
    two = repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3), draws=2)
    spread = [v for row in (two.table1_spread or {}).values() for v in row.values()]
    assert max(spread) > 0.0  # the held-out draw matters: that is why the mean is reported


@pytest.mark.cli
@pytest.mark.slow
def test_seed_0_regenerates_the_shipped_experiment(tmp_path: Path) -> None:
    out = tmp_path / "again"
    assert main(["demos", "--out", str(out), "--seed", "0", "--jobs", "2"]) == 0
    for name in ("strokes.csv", "scores.json", "truth.json"):
        assert (out / name).read_bytes() == (SHIPPED / name).read_bytes(), name
