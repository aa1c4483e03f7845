"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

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


@pytest.fixture
def drill_keys() -> tuple[str, ...]:
    """The figures the README promises in ``robot-tt drill --json`` (``sim.drill.summarize``)."""
    return _DRILL_KEYS


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every test run draws the same cases."""
    return np.random.default_rng(12345)
