"""Shared fixtures, and the check that every test names its tier.

Tiers (the markers are declared in pyproject.toml): ``unit`` checks one module
without a MuJoCo world, ``sim`` runs the MuJoCo world, ``cli`` runs the
``robot-tt`` command. Every test carries exactly one of them, as a module's
``pytestmark`` or on the test itself; ``slow`` comes on top of a tier for the
long runs the default ``pytest`` leaves out (``pytest -m "slow or not slow"``
runs everything).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pytest

if TYPE_CHECKING:
    from robot_tt.robot.kinematics import RobotModel

TIERS = ("unit", "sim", "cli")

_DRILL_KEYS = (
    "balls",
    "legal_incoming",
    "returned",
    "return_rate",
    "racket_hits",
    "let_go",
    "landing_error_m",
    "limit_violations",
    "robot_table_contacts",
    "robot_body_hits",
    "tracker_error_m",
    "decision_ms",
    "rejected_candidates",
    "heat_map",
)


def tier_errors(items: list[pytest.Item]) -> list[str]:
    """One line per test that does not carry exactly one tier marker."""
    wrong = []
    for item in items:
        tiers = sorted({m.name for m in item.iter_markers() if m.name in TIERS})
        if len(tiers) != 1:
            wrong.append(f"  {item.nodeid}: {' and '.join(tiers) or 'no tier'}")
    return wrong


@pytest.hookimpl(tryfirst=True)  # before -m deselects: the slow tests are checked too
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    wrong = tier_errors(items)
    if wrong:
        raise pytest.UsageError(
            f"every test carries exactly one tier marker of {', '.join(TIERS)} "
            f"(pytestmark or @pytest.mark.<tier>); these do not:\n" + "\n".join(wrong)
        )


@pytest.fixture
def drill_keys() -> tuple[str, ...]:
    """The figures docs/robot.md promises in ``robot-tt drill --json`` (``sim.drill.summarize``)."""
    return _DRILL_KEYS


@pytest.fixture(scope="session")
def robot() -> RobotModel:
    """The arm's kinematics and dynamics (:class:`robot_tt.robot.kinematics.RobotModel`).

    It keeps no state between calls, so the test files share one.
    """
    from robot_tt.robot.kinematics import RobotModel

    return RobotModel()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every test run draws the same cases."""
    return np.random.default_rng(12345)


@dataclass(frozen=True)
class Ran:
    """What one ``robot-tt`` command did: its exit status and what it printed."""

    status: int
    out: str
    err: str


@pytest.fixture
def run_cli(capsys: pytest.CaptureFixture[str]) -> Callable[..., Ran]:
    """``run_cli("balls", "--n", "5")`` runs ``robot-tt balls --n 5`` in this process,
    through the console script's entry point :func:`robot_tt.app.cli.main`.

    Usage errors that argparse reports itself end in ``SystemExit``; its code is the
    status, as the console script's would be.
    """
    from robot_tt.app.cli import main

    def run(*args: str) -> Ran:
        capsys.readouterr()  # what came before is not this command's
        try:
            status = main(list(args))
        except SystemExit as exc:
            code = exc.code
            status = code if isinstance(code, int) else (0 if code is None else 1)
        out, err = capsys.readouterr()
        return Ran(int(status), out, err)

    return run
