"""What the simulated experiment (``robot-tt demos --seed 0``) must show.

The folder ``sim/data/sim_experiment`` is that command's output. Its claims about
the scoreboard (the rewards furthest from the Expert's score less than it, with
their body or its) are checked on the command's output, run again in the slow tier (about 2
minutes on two cores), which must also be the shipped folder bit for bit; in the default tier a tiny
run of the same command (tests/sim/conftest.py) writes every game those claims
read. The learned rewards are checked on the shipped folder in the slow tier
(ten draws of the held-out rallies); tests/strategy/test_evaluation.py makes the
same checks on a small synthetic folder in the default tier.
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
def regenerated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``robot-tt demos --seed 0 --jobs 2`` run again."""
    out = tmp_path_factory.mktemp("again") / "sim_experiment"
    assert main(["demos", "--out", str(out), "--seed", "0", "--jobs", "2"]) == 0
    return out


@pytest.fixture(scope="module")
def scores(regenerated: Path) -> dict:  # type: ignore[type-arg]
    return json.loads((regenerated / "scores.json").read_text())


@pytest.fixture(scope="module")
def loso():  # type: ignore[no-untyped-def]
    # What ``robot-tt loso`` reports: the means over 10 draws of the held-out rallies.
    rallies = rallies_of(load_demonstrations(SHIPPED))
    return repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(0), draws=10)


@pytest.mark.cli
@pytest.mark.slow
def test_seed_0_regenerates_the_shipped_experiment(regenerated: Path) -> None:
    for name in ("strokes.csv", "scores.json", "truth.json"):
        assert (regenerated / name).read_bytes() == (SHIPPED / name).read_bytes(), name


def _share(c: dict[str, object]) -> float:
    won, lost = int(c["points_subject"]), int(c["points_opponent"])  # type: ignore[call-overload]
    return won / (won + lost)


FAR = ("Naive 2", "Naive 3", "Naive 4", "Naive 5")
"""The subjects whose reward is furthest from the Expert's (blend 0.6 to 1)."""


@pytest.mark.cli
@pytest.mark.slow
def test_the_rewards_furthest_from_the_experts_score_less_than_it(scores) -> None:  # type: ignore[no-untyped-def]
    # On the identified table nobody beats the fixed opponent, and the rewards nearest
    # the Expert's (Skilled 1, Naive 1) score as much as it does (docs/experiment.md, "The simulated
    # experiment"). What the run shows: the subjects furthest from it score a smaller
    # share of their competitive points than the Expert.
    expert = _share(scores["subjects"][EXPERT]["competitive"])
    for name in FAR:
        assert _share(scores["subjects"][name]["competitive"]) < expert, name


@pytest.mark.cli
@pytest.mark.slow
def test_with_the_experts_body_the_furthest_rewards_still_score_less(scores) -> None:  # type: ignore[no-untyped-def]
    # The Expert's body and noise with each other subject's weights: with the rewards
    # furthest from the Expert's it scores a smaller share than with its own, and loses.
    swapped = scores["swapped"]
    assert len(swapped) == len(scores["subjects"]) - 1
    expert = _share(scores["subjects"][EXPERT]["competitive"])
    for name in FAR:
        c = swapped[f"{EXPERT} with {name}'s weights"]["competitive"]
        assert c["points_subject"] < c["points_opponent"], name
        assert _share(c) < expert, name


@pytest.mark.cli
def test_a_tiny_experiment_scores_every_game_the_two_claims_read(tiny_experiment) -> None:  # type: ignore[no-untyped-def]
    # Too few points for the claims themselves (the slow tests above): every subject's
    # competitive game and the Expert's game with each other subject's weights, each
    # decided, its points the sum of its games', one end reason per rally.
    scores = json.loads((tiny_experiment.folder / "scores.json").read_text())
    subjects, swapped = scores["subjects"], scores["swapped"]
    assert set(subjects) == set(tiny_experiment.subjects)
    others = [s for s in tiny_experiment.subjects if s != EXPERT]
    assert set(swapped) == {f"{EXPERT} with {s}'s weights" for s in others}
    assert len(swapped) == len(subjects) - 1
    assert all(set(conditions) == {"competitive"} for conditions in swapped.values())
    games = [c["competitive"] for c in subjects.values()] + [
        c["competitive"] for c in swapped.values()
    ]
    for c in games:
        a, b = c["points_subject"], c["points_opponent"]
        assert a != b and [a, b] == [sum(g[0] for g in c["games"]), sum(g[1] for g in c["games"])]
        assert a + b == c["rallies"] == sum(c["reasons"].values())


@pytest.mark.unit
@pytest.mark.slow
def test_loso_gives_the_expert_the_highest_reward_for_every_method(loso) -> None:  # type: ignore[no-untyped-def]
    assert set(loso.table1) == {"mmg", "mms", "re"}
    for method, row in loso.table1.items():
        assert len(row) == 7  # six subjects and the Expert's cooperative game
        for unit, difference in row.items():
            assert difference > 0.0, (method, unit, difference)


@pytest.mark.unit
@pytest.mark.slow
def test_every_reward_difference_rises_with_the_point_deficit(loso) -> None:  # type: ignore[no-untyped-def]
    # Measured on the shipped run (docs/experiment.md): Spearman 0.77 for
    # MMG, 0.89 for MMS and 0.71 for RE between a subject's reward difference and its
    # competitive point deficit; what is claimed is a clear positive association for
    # every method.
    rho = deficit_correlation(loso.table1, load_scores(SHIPPED))
    assert all(rho[m] > 0.5 for m in ("mmg", "mms", "re")), rho


@pytest.mark.unit
@pytest.mark.slow
def test_one_draw_is_the_papers_procedure_and_draws_differ() -> None:
    rallies = rallies_of(load_demonstrations(SHIPPED))
    one = repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3), draws=1)
    paper = leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3))
    assert one.table1 == paper.table1 and one.draws == 1
    two = repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3), draws=2)
    spread = [v for row in (two.table1_spread or {}).values() for v in row.values()]
    assert max(spread) > 0.0  # the held-out draw matters: that is why the mean is reported
