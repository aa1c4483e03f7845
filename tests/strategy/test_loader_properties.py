"""Property-based checks of the two loaders a user feeds: whatever bytes a weight file
or a strokes.csv holds, the loader either returns values within the documented bounds
or raises the package's own error, never anything else, and never takes long."""

from __future__ import annotations

import json
import math
import string
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from strategy import StrategyError
from strategy.demos import BOUNDS, COLUMNS, MAX_COUNT, load_demonstrations
from strategy.features import FEATURE_NAMES
from strategy.weights import WEIGHT_BOUND, load_weights

pytestmark = pytest.mark.unit

T = TypeVar("T")

SETTINGS = settings(
    max_examples=150,
    deadline=1000,  # ms: every input under the cap is judged within a second
    suppress_health_check=[HealthCheck.too_slow],
)

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**400), max_value=10**400),
    st.sampled_from([1e308, -1e308, 1e6, 1e6 + 1, -0.0, 5e-324]),
)


def _loaded(data: bytes, name: str, loader: Callable[[Path], T]) -> T | None:
    """What ``loader`` makes of a file holding ``data``; None for its own error."""
    with tempfile.TemporaryDirectory(prefix="robot_tt_prop_") as folder:
        path = Path(folder) / name
        path.write_bytes(data)
        try:
            return loader(path)
        except StrategyError:
            return None


def _check_weights(data: bytes) -> None:
    weights = _loaded(data, "w.json", load_weights)
    if weights is None:
        return
    assert weights.vector.shape == (len(FEATURE_NAMES),)
    assert np.all(np.isfinite(weights.vector)) and np.all(np.abs(weights.vector) <= WEIGHT_BOUND)
    for key, value in weights.metadata.items():
        assert isinstance(key, str) and isinstance(value, str | int | float | bool)


@SETTINGS
@given(st.binary(max_size=4000))
def test_any_bytes_as_a_weight_file(data: bytes) -> None:
    _check_weights(data)


@SETTINGS
@given(
    st.fixed_dictionaries({n: st.floats(min_value=-2.0, max_value=2.0) for n in FEATURE_NAMES}),
    st.one_of(st.none(), st.tuples(st.sampled_from(FEATURE_NAMES), NUMBERS)),
    st.sampled_from([None, None, None, "drop", "extra"]),
    st.dictionaries(
        st.text(max_size=8), st.one_of(st.text(max_size=8), NUMBERS, st.none()), max_size=2
    ),
    st.booleans(),
)
def test_weight_files_of_any_values(  # type: ignore[no-untyped-def]
    weights: dict, absurd, change: str | None, metadata: dict, bom: bool
) -> None:
    # Plausible files with now and then one value of any size, a name missing or extra,
    # any metadata: many load (their values must then be within bounds), some do not.
    if absurd is not None:
        weights[absurd[0]] = absurd[1]
    if change == "drop":
        weights.pop(FEATURE_NAMES[3])
    elif change == "extra":
        weights["spin"] = 1.0
    doc = {"weights": weights, "metadata": metadata}
    text = json.dumps(doc, allow_nan=True)
    _check_weights(("\ufeff" if bom else "").encode() + text.encode("utf-8", "surrogatepass"))


def _check_demos(data: bytes) -> None:
    demos = _loaded(data, "strokes.csv", load_demonstrations)
    if demos is None:
        return
    s, a = demos.states, demos.actions
    values = {
        "bounce_x": s.bounce_xy_m[:, 0],
        "in_speed": s.in_speed_mps,
        "out_speed": a.speed_mps,
        "target_y": a.target_xy_m[:, 1],
        "out_angle_z": a.angle_z_rad,
    }
    for name, column in values.items():
        low, high = BOUNDS[name]
        finite = column[np.isfinite(column)]  # a serve has no incoming ball (NaN)
        assert np.all((finite >= low) & (finite <= high)), name
    for counts in (demos.game, demos.rally, demos.stroke):
        assert np.all((counts >= 0) & (counts <= MAX_COUNT))


@SETTINGS
@given(st.binary(max_size=4000))
def test_any_bytes_as_a_strokes_file(data: bytes) -> None:
    _check_demos(data)


CELL = st.one_of(
    st.sampled_from(["", "0", "1", "-1", "W", "L", "nice", "player_serve", "not_served"]),
    st.sampled_from(["1e300", "-1e300", "nan", "inf", "9" * 30, "-3", "45", "3.2"]),
    st.floats(allow_nan=False, min_value=-100, max_value=100).map(repr),
    st.text(alphabet=string.printable, max_size=6),
)

VALID_ROWS = [
    (
        "Expert,competitive,0,0,0,W,-0.8,0.1,6.5,0.1,0.7,-1.87,0,1.87,0.2,1.6,0.3,0,0,"
        "opponent_serve,1.0,-0.3,7.0,0.2,0.5"
    ).split(","),
    (
        "Expert,competitive,0,0,1,W,,,,,,-1.87,0,1.87,0.2,1.6,0.3,0,0,"
        "player_serve,0.9,0.4,6.0,-0.1,0.6"
    ).split(","),
    (
        "Naive 1,nice,1,3,0,L,-1.0,-0.4,5.0,-0.2,0.9,-1.87,0.1,1.87,-0.2,1.5,-0.3,0.5,-0.5,"
        "not_served,0.3,0.6,9.0,0.4,1.1"
    ).split(","),
]
"""Rows that load (the test checks that they do), to mutate one cell at a time."""


def _csv(rows: list[list[str]]) -> bytes:
    lines = [",".join(COLUMNS)]
    lines += [",".join('"' + c.replace('"', '""') + '"' for c in row) for row in rows]
    return ("\n".join(lines) + "\n").encode("utf-8")


def test_the_rows_that_are_mutated_load() -> None:
    assert _loaded(_csv(VALID_ROWS), "strokes.csv", load_demonstrations) is not None


@SETTINGS
@given(
    st.lists(
        st.tuples(st.integers(0, len(VALID_ROWS) - 1), st.integers(0, len(COLUMNS) - 1), CELL),
        max_size=2,
    )
)
def test_strokes_files_with_any_cell_changed(changes: list[tuple[int, int, str]]) -> None:
    # Valid rows with a few cells replaced by anything: every value check is reached,
    # and many of the files still load (their values must then be within bounds).
    rows = [list(r) for r in VALID_ROWS]
    for row, column, value in changes:
        rows[row][column] = value
    _check_demos(_csv(rows))


def test_the_bounds_cover_every_numeric_column() -> None:
    from strategy.demos import NUMERIC

    assert set(BOUNDS) == set(NUMERIC)
    assert all(low < high and math.isfinite(low + high) for low, high in BOUNDS.values())
