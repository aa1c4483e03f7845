"""The simulated experiment: subjects, recording, files, and the command that writes them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robot_tt.app.cli import main
from sim import SimError
from sim.experiment import (
    EXPERT,
    SUBJECT_NAMES,
    ExperimentConfig,
    paper_subjects,
    play_condition,
)
from strategy.demos import load_demonstrations, rallies_of
from strategy.synthetic import cooperative_weights, expert_weights

QUICK = ExperimentConfig(games=1, points_per_game=3, cooperative_s=4.0)


@pytest.mark.unit
def test_subjects_are_the_papers_with_skill_in_their_noise() -> None:
    subjects = paper_subjects(0)
    assert tuple(s.name for s in subjects) == SUBJECT_NAMES
    expert = subjects[-1]
    assert expert.name == EXPERT and expert.blend == 0.0
    assert np.array_equal(expert.weights.vector, expert_weights().vector)
    for s in subjects:
        assert np.array_equal(s.cooperative.vector, cooperative_weights().vector)
        assert s.params.aim_sigma_m == pytest.approx(expert.params.aim_sigma_m + 0.1 * s.blend)
        # Same body for everyone: skill is strategy and execution noise, not legs.
        assert s.params.max_speed_mps == expert.params.max_speed_mps
        assert s.params.reaction_time_s == expert.params.reaction_time_s
    skilled = next(s for s in subjects if s.name == "Skilled 1")
    assert 0.0 < skilled.blend < min(s.blend for s in subjects if s.name.startswith("Naive"))
    assert paper_subjects(0)[2].weights.vector.tolist() == subjects[2].weights.vector.tolist()


@pytest.mark.unit
def test_config_is_checked() -> None:
    for bad in ({"games": 2}, {"points_per_game": 0}, {"cooperative_s": 0.0}, {"conditions": ()}):
        with pytest.raises(SimError):
            ExperimentConfig(**bad)  # type: ignore[arg-type]
    with pytest.raises(SimError, match="condition"):
        ExperimentConfig(conditions=("friendly",))


@pytest.mark.sim
def test_a_condition_records_the_subjects_struck_strokes() -> None:
    expert = paper_subjects(0)[-1]
    r = play_condition(expert, "competitive", (0, 6, 2), QUICK)
    assert r.points_subject + r.points_opponent == r.rallies == sum(r.reasons.values())
    assert max(r.points_subject, r.points_opponent) >= 3
    assert r.strokes == len(r.rows) > 0
    for row in r.rows:
        x, y, speed, _, angle_z = row["action"]  # type: ignore[misc]
        assert 0.0 < x < 3.0 and abs(y) < 2.0 and speed > 0.0 and abs(angle_z) < np.pi / 2
    again = play_condition(expert, "competitive", (0, 6, 2), QUICK)
    assert [row["action"] for row in again.rows] == [row["action"] for row in r.rows]


def check_demonstration_folder(out: Path, subjects: tuple[str, ...]) -> None:
    """What ``robot-tt demos`` writes: every subject's strokes, scores and truth."""
    demos = load_demonstrations(out)
    scores = json.loads((out / "scores.json").read_text())
    truth = json.loads((out / "truth.json").read_text())
    assert set(demos.subjects) == set(subjects) == set(scores["subjects"])
    assert set(truth["subjects"]) == set(subjects) and truth["expert"] == EXPERT
    for name, conditions in scores["subjects"].items():
        assert set(conditions) == {"cooperative", "nice", "competitive"}
        recorded = int(np.sum(demos.subject == name))
        assert recorded == sum(c["strokes_recorded"] for c in conditions.values())
        for c in ("nice", "competitive"):
            assert max(conditions[c]["points_subject"], conditions[c]["points_opponent"]) >= 2
    # Every rally's outcome is the subject's point, as the referee gave it.
    rallies = rallies_of(demos)
    expert_comp = [r for r in rallies if r.subject == EXPERT and r.condition == "competitive"]
    assert (
        sum(r.won for r in expert_comp)
        <= scores["subjects"][EXPERT]["competitive"]["points_subject"]
    )


@pytest.mark.cli
def test_demos_writes_a_demonstration_folder(tiny_experiment) -> None:  # type: ignore[no-untyped-def]
    # Two subjects (tests/sim/conftest.py); the seven are the slow test below.
    check_demonstration_folder(tiny_experiment.folder, tiny_experiment.subjects)


@pytest.mark.cli
@pytest.mark.slow
def test_demos_writes_a_demonstration_folder_of_the_seven_subjects(tmp_path: Path) -> None:
    out = tmp_path / "demos"
    status = main(
        [
            "demos",
            "--out",
            str(out),
            "--games",
            "1",
            "--points",
            "2",
            "--cooperative-s",
            "3",
            "--no-swap",
            "--jobs",
            "2",
        ]
    )
    assert status == 0
    check_demonstration_folder(out, SUBJECT_NAMES)


@pytest.mark.cli
@pytest.mark.parametrize(
    "argv",
    [
        ["demos", "--out", "x", "--games", "2"],
        ["demos", "--out", "x", "--cooperative-s", "-1"],
        ["demos", "--out", "x", "--cooperative-s", "nan"],
        ["demos", "--out", "x", "--jobs", "0"],
        ["demos", "--out", "x", "--points", "zero"],
    ],
)
def test_demos_refuses_bad_values_in_one_line(argv: list[str], capsys) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error" in err
