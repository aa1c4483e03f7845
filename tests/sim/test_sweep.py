"""Weight sweeps: a grid of perturbations, one line per weight set as it finishes, and a
record that resumes where an interrupted sweep stopped."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sim import SimError
from sim.evaluate import evaluate
from sim.parallel import LocalBackend
from sim.sweep import SweepEntry, parse_scales, perturbations, read_record, run_sweep
from strategy.features import FEATURE_NAMES
from strategy.weights import resolve_weights


class Counting(LocalBackend):
    """Local processes, counting the points it is handed."""

    def __init__(self) -> None:
        super().__init__(1)
        object.__setattr__(self, "handed", [])

    def map(self, fn: Any, tasks: Any, on_result: Any = None) -> list[Any]:
        self.handed.append(len(tasks))  # type: ignore[attr-defined]
        return super().map(fn, tasks, on_result)


@pytest.mark.unit
def test_a_grid_scales_each_feature_in_turn_and_leaves_out_what_changes_nothing() -> None:
    base, _ = resolve_weights("mms")
    entries, skipped = perturbations("mms", base, [0.0, 2.0])
    nonzero = int(np.count_nonzero(base.vector))
    assert len(entries) == 1 + 2 * nonzero and skipped == 2 * (len(FEATURE_NAMES) - nonzero)
    assert entries[0].label == "mms" and entries[0].weights is base
    speed = next(e for e in entries if e.label == "mms: speed x 2")
    i = FEATURE_NAMES.index("speed")
    assert speed.weights.vector[i] == 2.0 * base.vector[i]
    others = np.arange(len(FEATURE_NAMES)) != i
    assert np.array_equal(speed.weights.vector[others], base.vector[others])
    # A zero weight scaled by -1 is -0.0: the same weights, left out too.
    negated, skipped = perturbations("mms", base, [-1.0])
    assert len(negated) == 1 + nonzero and skipped == len(FEATURE_NAMES) - nonzero
    assert parse_scales("-1, 0,2") == [-1.0, 0.0, 2.0]
    for bad in ("", "a,b", "1,nan"):
        with pytest.raises(SimError):
            parse_scales(bad)
    with pytest.raises(SimError, match="within"):
        perturbations("mms", base, [1e9])


@pytest.mark.sim
def test_a_sweep_writes_a_line_per_set_and_resumes_where_it_stopped(tmp_path: Path) -> None:
    entries = [SweepEntry(n, resolve_weights(n)[0]) for n in ("mms", "centre", "random")]
    out = tmp_path / "sweep.jsonl"
    lines, record = run_sweep(entries, "nice", 2, 3, out, backend=(first := Counting()))
    assert first.handed == [6] and not record.done  # type: ignore[attr-defined]
    written = [json.loads(x) for x in out.read_text().splitlines()]
    assert written == lines and [d["label"] for d in lines] == ["mms", "centre", "random"]
    # The same as evaluate's own results, and paired with the first set.
    expected = evaluate(["mms", "centre", "random"], "nice", 2, 3)
    for doc, e in zip(lines, expected, strict=True):
        assert doc["won_points"] == [int(w) for w in e.won_points] and doc["points"] == 2
        assert doc["label"] == e.weights
        assert doc["weights"] == resolve_weights(e.weights)[0].as_dict()
        assert doc["paired_vs_first"] == e.to_dict()["paired_vs_first"]
        assert (doc["opponent"], doc["seed"]) == ("nice", 3)
    # Interrupted while writing its last line: that set is played again, nothing else.
    out.write_text(out.read_text()[:-25])
    again, record = run_sweep(entries, "nice", 2, 3, out, backend=(second := Counting()))
    assert record.cut and sorted(record.done) == ["centre", "mms"]
    assert second.handed == [2] and again == lines  # type: ignore[attr-defined]
    assert [json.loads(x) for x in out.read_text().splitlines()] == lines
    # Finished: nothing to play.
    third = Counting()
    assert run_sweep(entries, "nice", 2, 3, out, backend=third)[0] == lines
    assert third.handed == []  # type: ignore[attr-defined]
    with pytest.raises(SimError, match="other settings"):
        read_record(out, {"opponent": "nice", "seed": 3, "points": 5})
    # A set of the same name whose weights changed since is not taken for the old one.
    edited = [SweepEntry("centre", resolve_weights("random")[0]), *entries[::2]]
    with pytest.raises(SimError, match="'centre' with other weights"):
        run_sweep(edited, "nice", 2, 3, out, backend=Counting())
    out.write_text("not json\n")
    with pytest.raises(SimError, match="line 1: not a line of a sweep record"):
        read_record(out, {"opponent": "nice", "seed": 3, "points": 2})
    no_weights = {"label": "mms", "opponent": "nice", "seed": 3, "points": 2, "won_points": [1]}
    out.write_text(json.dumps(no_weights) + "\n")
    with pytest.raises(SimError, match="line 1: not a line of a sweep record"):
        read_record(out, {"opponent": "nice", "seed": 3, "points": 2})


@pytest.mark.cli
def test_the_sweep_command_prints_plots_and_refuses_bad_input_in_one_line(
    run_cli: Any, tmp_path: Path
) -> None:
    out, png = tmp_path / "s.jsonl", tmp_path / "s.png"
    args = ("sweep", "--weights", "mms", "--weights", "centre", "--points", "1", "--out", str(out))
    ran = run_cli(*args, "--opponent", "nice", "--plot", str(png), "--json")
    assert ran.status == 0, ran.err
    doc = json.loads(ran.out)
    assert [d["label"] for d in doc] == ["mms", "centre"] and png.stat().st_size > 10_000
    text = run_cli(*args, "--opponent", "nice")
    assert text.status == 0 and "2 read back" in text.out and "0 played now" in text.out
    out.write_text(out.read_text()[:-10])  # interrupted while writing its last line
    text = run_cli(*args, "--opponent", "nice")
    assert text.status == 0 and "was cut off" in text.out and "1 played now" in text.out
    for bad, message in (
        (("sweep", "--out", str(out)), "--weights (one or more) or --grid"),
        (("sweep", "--grid", "mms", "--out", str(out)), "expected WEIGHTS:SCALES"),
        (("sweep", "--grid", "mms:1e9", "--out", str(out)), "within"),
        (("sweep", "--weights", "mms", "--out", str(tmp_path)), "not a regular file"),
        ((*args, "--points", "3"), "other settings"),
    ):
        ran = run_cli(*bad)
        assert ran.status == 2 and message in ran.err and len(ran.err.strip().splitlines()) == 1
