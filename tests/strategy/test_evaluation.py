"""Leave-one-subject-out on a small synthetic demonstration folder.

The same checks as tests/sim/test_experiment_results.py makes on the shipped
experiment (slow: ten draws of its held-out rallies), here on seven paper-like
synthetic players (:func:`strategy.synthetic.paper_like_players`, about 1,900
strokes) with their scoreboard: the competitive rallies each won and lost.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from strategy.demos import load_demonstrations, rallies_of, write_demonstrations
from strategy.evaluation import (
    LosoResult,
    deficit_correlation,
    leave_one_subject_out,
    load_scores,
    repeated_leave_one_subject_out,
)
from strategy.synthetic import paper_like_players, synthesise

pytestmark = pytest.mark.unit

EXPERT = "Expert"


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """strokes.csv of the synthetic players, and a scores.json of their rallies' outcomes."""
    rng = np.random.default_rng(1)
    players, expert = paper_like_players(rng)
    demos = synthesise(players, expert, 90, rng)
    out = tmp_path_factory.mktemp("synthetic")
    write_demonstrations(demos, out)
    subjects: dict[str, dict[str, dict[str, int]]] = {}
    for r in rallies_of(demos):
        points = subjects.setdefault(r.subject, {}).setdefault(
            r.condition, {"points_subject": 0, "points_opponent": 0}
        )
        points["points_subject" if r.won else "points_opponent"] += 1
    (out / "scores.json").write_text(json.dumps({"expert": EXPERT, "subjects": subjects}))
    return out


@pytest.fixture(scope="module")
def rallies(folder: Path):  # type: ignore[no-untyped-def]
    return rallies_of(load_demonstrations(folder))


@pytest.fixture(scope="module")
def loso(rallies) -> LosoResult:  # type: ignore[no-untyped-def]
    return repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3), draws=2)


def test_loso_gives_the_expert_the_highest_reward_for_every_method(loso: LosoResult) -> None:
    assert set(loso.table1) == {"mmg", "mms", "re"}
    for method, row in loso.table1.items():
        assert len(row) == 7  # six players and the Expert's cooperative game
        for unit, difference in row.items():
            assert difference > 0.0, (method, unit, difference)


def test_the_re_reward_ranks_the_players_as_the_scoreboard(loso: LosoResult, folder: Path) -> None:
    rho = deficit_correlation(loso.table1, load_scores(folder))  # type: ignore[arg-type]
    assert rho["re"] >= 0.7, rho


def test_the_mms_reward_ranks_the_players_as_the_scoreboard(loso: LosoResult, folder: Path) -> None:
    rho = deficit_correlation(loso.table1, load_scores(folder))  # type: ignore[arg-type]
    assert rho["mms"] >= 0.7, rho


def test_one_draw_is_the_papers_procedure_and_draws_differ(rallies, loso: LosoResult) -> None:  # type: ignore[no-untyped-def]
    one = repeated_leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3), draws=1)
    paper = leave_one_subject_out(rallies, EXPERT, np.random.default_rng(3))
    assert one.table1 == paper.table1 and one.draws == 1
    two = loso  # two draws from the same generator's seed
    assert two.draws == 2
    spread = [v for row in (two.table1_spread or {}).values() for v in row.values()]
    assert max(spread) > 0.0  # the held-out draw matters: that is why the mean is reported
