"""Fixtures that several files of tests/sim share."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import pytest


class TinyExperiment(NamedTuple):
    """The folder ``robot-tt demos`` wrote, and the subjects it played."""

    folder: Path
    subjects: tuple[str, ...]


@pytest.fixture(scope="session")
def tiny_experiment(tmp_path_factory: pytest.TempPathFactory) -> TinyExperiment:
    """``robot-tt demos --games 1 --points 2 --cooperative-s 5 --jobs 2``, weight swaps
    included, with two of the seven subjects: Naive 4 and the Expert.

    All seven take a minute or more even at this size (most nice games rally on;
    these two subjects' are short); the seven are played in the slow tier. The
    command is the same: only :func:`sim.experiment.paper_subjects`, which it
    calls, answers with two.
    """
    import sim.experiment
    from robot_tt.app.cli import main

    names = ("Naive 4", sim.experiment.EXPERT)
    every = sim.experiment.paper_subjects

    def two(*args: object, **kwargs: object) -> tuple[sim.experiment.Subject, ...]:
        return tuple(s for s in every(*args, **kwargs) if s.name in names)  # type: ignore[arg-type]

    out = tmp_path_factory.mktemp("tiny_experiment") / "demos"
    argv = ["demos", "--out", str(out), "--games", "1", "--points", "2", "--cooperative-s", "5"]
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sim.experiment, "paper_subjects", two)
        assert main([*argv, "--jobs", "2"]) == 0
    return TinyExperiment(out, names)
