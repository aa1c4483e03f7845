"""Weight files and demonstration files: round trips and every bad-input case."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from strategy.demos import (
    COLUMNS,
    DemonstrationError,
    load_demonstrations,
    rallies_of,
    write_demonstrations,
)
from strategy.features import FEATURE_NAMES, TERMINAL
from strategy.synthetic import paper_like_players, synthesise
from strategy.weights import RewardWeights, WeightsError, load_weights

pytestmark = pytest.mark.unit


def good_weights() -> dict[str, float]:
    return {n: 0.1 * i for i, n in enumerate(FEATURE_NAMES)}


def test_weights_round_trip(tmp_path: Path) -> None:
    w = RewardWeights.from_mapping(good_weights(), method="re", data="x", date="2026-12-14")
    back = load_weights(w.save(tmp_path / "w.json"))
    assert np.array_equal(back.vector, w.vector)
    assert dict(back.metadata) == {"method": "re", "data": "x", "date": "2026-12-14"}


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["weights"].update({"spin": 1.0}), "unknown feature 'spin'"),
        (lambda d: d["weights"].pop("elbow"), "missing feature 'elbow'"),
        (lambda d: d["weights"].update({"elbow": "1"}), "must be a number, got str"),
        (lambda d: d["weights"].update({"elbow": True}), "must be a number, got bool"),
        (lambda d: d["weights"].update({"elbow": None}), "must be a number"),
        (lambda d: d.update({"weights": [1, 2]}), "expected an object"),
        (lambda d: d.update({"extra": 1}), "unexpected top-level key"),
        (lambda d: d.update({"metadata": {"nested": {"a": 1}}}), "metadata 'nested'"),
        (lambda d: d["weights"].update({"elbow": 1e308}), r"'elbow' is 1e\+308, beyond \+-1e\+06"),
        (lambda d: d["weights"].update({"elbow": -1e6 - 1}), r"beyond \+-1e\+06"),
    ],
)
def test_bad_weight_files(tmp_path: Path, mutate, message: str) -> None:  # type: ignore[no-untyped-def]
    doc = {"weights": good_weights(), "metadata": {"method": "mmg"}}
    mutate(doc)
    f = tmp_path / "w.json"
    f.write_text(json.dumps(doc))
    with pytest.raises(WeightsError, match=message) as info:
        load_weights(f)
    assert "\n" not in str(info.value) and str(f) in str(info.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "not valid JSON"),
        ('{"weights": {"elbow": NaN}}', "NaN is not a finite number"),
        ('{"weights": {"elbow": Infinity}}', "Infinity is not a finite number"),
    ],
)
def test_weight_files_that_are_not_json(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "w.json"
    f.write_text(text)
    with pytest.raises(WeightsError, match=message):
        load_weights(f)


def test_weights_within_the_bound_load_and_beyond_it_are_refused(tmp_path: Path) -> None:
    values = good_weights() | {"elbow": 1e6, "smash": -1e6}
    assert load_weights(RewardWeights.from_mapping(values).save(tmp_path / "w.json"))
    with pytest.raises(WeightsError, match="within"):
        RewardWeights.from_mapping(values | {"elbow": 2e6})


def test_a_byte_order_mark_is_accepted_as_in_strokes_files(tmp_path: Path) -> None:
    f = tmp_path / "w.json"
    f.write_bytes(b"\xef\xbb\xbf" + json.dumps({"weights": good_weights()}).encode())
    assert np.allclose(load_weights(f).vector, list(good_weights().values()))


def test_a_long_number_is_not_echoed_in_full(tmp_path: Path) -> None:
    f = tmp_path / "w.json"
    f.write_text('{"weights": {"elbow": 1' + "0" * 5000 + ".0}}")
    with pytest.raises(WeightsError, match="not a finite number") as info:
        load_weights(f)
    assert len(str(info.value)) < 200


def test_weights_never_unpickle(tmp_path: Path) -> None:
    import pickle

    f = tmp_path / "w.json"
    f.write_bytes(pickle.dumps({"weights": good_weights()}))
    with pytest.raises(WeightsError):
        load_weights(f)


@pytest.fixture(scope="module")
def demos():  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(3)
    players, expert = paper_like_players(rng)
    return synthesise([*players[:2], expert], expert, 30, rng)


def test_demonstrations_round_trip(tmp_path: Path, demos) -> None:  # type: ignore[no-untyped-def]
    write_demonstrations(demos, tmp_path)
    back = load_demonstrations(tmp_path)
    assert len(back) == len(demos)

    def order(d):  # type: ignore[no-untyped-def]
        return np.lexsort((d.stroke, d.rally, d.game, d.condition, d.subject))

    a, b = order(back), order(demos)
    assert np.array_equal(back.subject[a], demos.subject[b])
    assert np.allclose(back.actions.target_xy_m[a], demos.actions.target_xy_m[b], atol=1e-5)
    assert np.allclose(back.states.opponent_xy_m[a], demos.states.opponent_xy_m[b], atol=1e-5)
    serves = back.states.rally_state == 0
    assert serves.any() and np.all(np.isnan(back.states.in_speed_mps[serves]))
    rallies = rallies_of(back)
    assert sum(r.strokes for r in rallies) == len(back)
    assert all(r.features[-1, TERMINAL] == (1.0 if r.won else -1.0) for r in rallies)


def corrupt(tmp_path: Path, demos, column: str, value: str, row: int = 3) -> Path:  # type: ignore[no-untyped-def]
    write_demonstrations(demos, tmp_path)
    f = tmp_path / "strokes.csv"
    lines = f.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row].split(",")
    cells[header.index(column)] = value
    lines[row] = ",".join(cells)
    f.write_text("\n".join(lines) + "\n")
    return f


@pytest.mark.parametrize(
    ("column", "value", "message"),
    [
        ("condition", "friendly", "unknown condition 'friendly'"),
        ("out_speed", "fast", "out_speed must be a number, got 'fast'"),
        ("target_x", "nan", "target_x must be finite"),
        ("game", "1.5", "game must be an integer"),
        ("rally_outcome", "D", "rally_outcome must be W or L"),
        ("rally_state", "serving", "unknown rally_state 'serving'"),
        ("subject", "", "empty subject"),
        ("out_speed", "-3", r"out_speed must lie within \[0, 40\], got -3"),
        ("in_speed", "1e300", r"in_speed must lie within \[0, 40\], got 1e\+300"),
        ("target_x", "-12", r"target_x must lie within \[-10, 10\]"),
        ("out_angle_y", "7", r"out_angle_y must lie within \[-3.14159, 3.14159\]"),
        ("game", "-1", "game must lie from 0 to 1,000,000,000, got -1"),
        ("rally", "9" * 5000, r"rally must be an integer, got '9999.*\(5,000 characters\)"),
        ("opp_vx", "9" * 5000, r"opp_vx must be finite, got '9999.*\(5,000 characters\)"),
    ],
)
def test_malformed_demonstrations_name_file_and_line(  # type: ignore[no-untyped-def]
    tmp_path: Path, demos, column: str, value: str, message: str
) -> None:
    f = corrupt(tmp_path, demos, column, value)
    with pytest.raises(DemonstrationError, match=message) as info:
        load_demonstrations(tmp_path)
    assert str(info.value).startswith(f"{f}:4:") and "\n" not in str(info.value)


def test_missing_incoming_ball_only_on_a_serve(tmp_path: Path, demos) -> None:  # type: ignore[no-untyped-def]
    not_serve = next(i for i in range(len(demos)) if demos.states.rally_state[i] != 0) + 1
    corrupt(tmp_path, demos, "in_speed", "", row=not_serve)
    with pytest.raises(DemonstrationError, match="in_speed must be a number"):
        load_demonstrations(tmp_path)


def test_missing_column_empty_set_and_missing_file(tmp_path: Path) -> None:
    f = tmp_path / "strokes.csv"
    f.write_text(",".join(c for c in COLUMNS if c != "opp_vy") + "\n")
    with pytest.raises(DemonstrationError, match="missing column 'opp_vy'"):
        load_demonstrations(tmp_path)
    f.write_text(",".join(COLUMNS) + "\n")
    with pytest.raises(DemonstrationError, match="empty"):
        load_demonstrations(tmp_path)
    with pytest.raises(DemonstrationError, match="cannot read"):
        load_demonstrations(tmp_path / "nowhere")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"weights": {"elbow": 1e999}}', "not a finite number"),
        ('{"weights": {"elbow": ' + "9" * 400 + "}}", "more than 300 digits"),
        ('{"weights": {"elbow": 1, "elbow": 2}}', "'elbow' appears twice"),
        ("[" * 100000 + "]" * 100000, "nested too deeply"),
        ('{"weights": {}, "metadata": {"x": 1e999}}', "not a finite number"),
    ],
)
def test_weight_files_that_would_crash_a_naive_loader(
    tmp_path: Path, text: str, message: str
) -> None:
    f = tmp_path / "w.json"
    f.write_text(text)
    with pytest.raises(WeightsError, match=message):
        load_weights(f)


def test_duplicates_bom_and_partial_serves(tmp_path: Path, demos) -> None:  # type: ignore[no-untyped-def]
    f = write_demonstrations(demos, tmp_path)
    lines = f.read_text().splitlines()
    f.write_text("\n".join([*lines, lines[2]]) + "\n")
    with pytest.raises(DemonstrationError, match="the same stroke appears twice"):
        load_demonstrations(tmp_path)
    f.write_text("\n".join([lines[0] + ",subject", *(x + ",X" for x in lines[1:])]) + "\n")
    with pytest.raises(DemonstrationError, match="column 'subject' appears twice"):
        load_demonstrations(tmp_path)
    f.write_text("\ufeff" + "\n".join(lines) + "\n", encoding="utf-8")
    assert len(load_demonstrations(tmp_path)) == len(demos)
    serve = next(i for i in range(len(demos)) if demos.states.rally_state[i] == 0)
    header = lines[0].split(",")
    row_index = next(
        k
        for k, x in enumerate(lines[1:], start=1)
        if x.split(",")[header.index("rally_state")] == "player_serve"
    )
    assert serve >= 0
    cells = lines[row_index].split(",")
    cells[header.index("in_speed")] = "5.0"
    bad = [*lines]
    bad[row_index] = ",".join(cells)
    f.write_text("\n".join(bad) + "\n")
    with pytest.raises(DemonstrationError, match="all empty or all given"):
        load_demonstrations(tmp_path)


def test_rallies_come_in_the_order_of_their_keys_whatever_the_rows_order(demos) -> None:  # type: ignore[no-untyped-def]
    from strategy.demos import Demonstrations

    idx = np.random.default_rng(3).permutation(len(demos))
    shuffled = Demonstrations(
        subject=demos.subject[idx],
        condition=demos.condition[idx],
        game=demos.game[idx],
        rally=demos.rally[idx],
        stroke=demos.stroke[idx],
        won=demos.won[idx],
        states=demos.states.take(idx),
        actions=demos.actions.take(idx),
    )
    a, b = rallies_of(demos), rallies_of(shuffled)
    assert [(r.subject, r.condition, r.game) for r in a] == [
        (r.subject, r.condition, r.game) for r in b
    ]
    assert all(np.array_equal(x.features, y.features) for x, y in zip(a, b, strict=True))
