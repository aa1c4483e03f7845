"""Weight sweeps: many weight files (or perturbations of one) evaluated on the same points,
one JSON line per file as it finishes, so that an interrupted sweep resumes.

A sweep plays every entry's points as ``robot-tt evaluate`` does (point k seeded
``[seed, k]`` in a fresh world, on local processes or Ray), so its entries are
paired: each line after the first also says how the entry did against the first,
point by point. :func:`perturbations` makes the entries of a grid around one file:
each feature's weight in turn scaled by each factor.

The record (``--out``, JSON lines; :class:`SweepRecord`) holds one object per entry
finished: its label and weights, the sweep's settings, and its evaluation. A sweep
started again with the same settings and ``--out`` skips the entries already there;
a last line cut off by an interruption is dropped (it is played again). Each line is
written whole and flushed to disk before the next entry's points count.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robot_tt.core.files import FileError, PendingFile, read_capped
from sim import SimError
from sim.evaluate import WeightsEvaluation, evaluate, paired_difference, paired_to_dict
from sim.parallel import Backend
from strategy.features import FEATURE_NAMES
from strategy.weights import RewardWeights, WeightsError

RECORD_CAP_BYTES = 64 << 20
"""The largest sweep record read back (about 100,000 entries of 400 points)."""

SETTINGS = ("opponent", "seed", "points")
"""What must match for a record to be resumed."""


def sweep_settings(opponent: str, seed: int, points: int) -> dict[str, Any]:
    """A sweep's settings (:data:`SETTINGS`), as its record holds them."""
    return {"opponent": opponent, "seed": seed, "points": points}


@dataclass(frozen=True)
class SweepEntry:
    """One set of weights a sweep evaluates.

    Attributes:
        label: Its name in the record and the plot (unique within a sweep).
        weights: The weights.
    """

    label: str
    weights: RewardWeights


def perturbations(
    base_label: str, base: RewardWeights, scales: Sequence[float]
) -> tuple[list[SweepEntry], int]:
    """The base, then each feature's weight scaled by each of ``scales`` in turn (labels
    ``"<base>: <feature> x <scale>"``); a perturbation that leaves the weights as they
    are (a zero weight scaled, a scale of 1) is left out. The entries and how many were
    left out.

    Raises:
        SimError: if no scale is given, or a scaled weight leaves the weights' bounds.
    """
    if not scales:
        raise SimError("a grid needs at least one scale")
    entries = [SweepEntry(base_label, base)]
    seen = {base.vector.tobytes()}
    skipped = 0
    for i, name in enumerate(FEATURE_NAMES):
        for s in scales:
            v = base.vector.copy()
            v[i] *= float(s)
            v += 0.0  # a zero weight scaled by a negative factor is -0.0: the same weights
            if v.tobytes() in seen:
                skipped += 1
                continue
            seen.add(v.tobytes())
            try:
                w = RewardWeights(v, {"perturbed": base_label, "feature": name, "scale": s})
            except WeightsError as exc:
                raise SimError(f"{name} x {s:g}: {exc}") from None
            entries.append(SweepEntry(f"{base_label}: {name} x {s:g}", w))
    return entries, skipped


def parse_scales(text: str) -> list[float]:
    """``"-1,0,2"`` -> [-1.0, 0.0, 2.0] (finite numbers, comma-separated)."""
    try:
        scales = [float(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise SimError(f"scales must be numbers separated by commas, got {text!r}") from None
    if not scales or not all(np.isfinite(scales)):
        raise SimError(f"scales must be finite numbers separated by commas, got {text!r}")
    return scales


@dataclass(frozen=True)
class SweepRecord:
    """The entries a record file holds already (see the module).

    Attributes:
        path: The file.
        done: Each finished entry's line, by label.
        cut: Whether a last line cut off by an interruption was dropped.
    """

    path: Path
    done: dict[str, dict[str, Any]]
    cut: bool


def read_record(path: Path | str, settings: dict[str, Any]) -> SweepRecord:
    """What the record at ``path`` holds (nothing if there is no such file); a cut-off
    last line is dropped from the file (rewritten in place, atomically).

    Raises:
        SimError: if the file is not a sweep record, or one of other ``settings``.
    """
    path = Path(path)
    if not path.exists():
        return SweepRecord(path, {}, False)
    try:
        text = read_capped(path, RECORD_CAP_BYTES).decode("utf-8")
    except (FileError, UnicodeDecodeError) as exc:
        raise SimError(f"{path}: cannot resume from it ({exc})") from None
    lines = text.split("\n")
    cut = lines[-1] != ""  # every line written whole ends in a newline
    whole = lines[:-1]
    done: dict[str, dict[str, Any]] = {}
    for n, line in enumerate(whole, start=1):
        try:
            entry = json.loads(line)
            label = entry["label"]
            mine = {k: entry[k] for k in SETTINGS}
            _won(entry)
            if not isinstance(entry["weights"], dict):
                raise TypeError("weights")
        except (ValueError, KeyError, TypeError):
            raise SimError(f"{path}, line {n}: not a line of a sweep record") from None
        if mine != settings:
            raise SimError(
                f"{path} holds a sweep with other settings ({_settings(mine)}, not "
                f"{_settings(settings)}): give another --out, or the same settings"
            )
        done[str(label)] = entry
    if cut:
        try:
            with PendingFile(path) as pending, pending.open("w", encoding="utf-8") as out:
                out.write("".join(line + "\n" for line in whole))
                out.flush()
                os.fsync(out.fileno())
        except (OSError, FileError) as exc:
            raise SimError(f"cannot drop the cut-off last line of {path}: {exc}") from None
    return SweepRecord(path, done, cut)


def _won(doc: dict[str, Any]) -> tuple[bool, ...]:
    """A record line's points won, in point order."""
    return tuple(bool(x) for x in doc["won_points"])


def check_resumable(record: SweepRecord, entries: Sequence[SweepEntry]) -> int:
    """How many of ``entries`` the record holds already.

    Raises:
        SimError: if it holds one of their labels with other weights (a file edited
            since, or another file of the same name).
    """
    kept = 0
    for e in entries:
        doc = record.done.get(e.label)
        if doc is None:
            continue
        if doc["weights"] != e.weights.as_dict():
            raise SimError(
                f"{record.path} holds {e.label!r} with other weights: give another --out, or "
                "the weights it was played with"
            )
        kept += 1
    return kept


def _settings(s: dict[str, Any]) -> str:
    return ", ".join(f"{k} {s[k]}" for k in SETTINGS)


def entry_line(
    entry: SweepEntry,
    evaluation: WeightsEvaluation,
    settings: dict[str, Any],
    first: tuple[str, tuple[bool, ...]] | None,
) -> dict[str, Any]:
    """The record's object for one finished entry (paired with the first, if given)."""
    doc = evaluation.to_dict()
    doc.pop("weights")
    doc = {"label": entry.label, "weights": entry.weights.as_dict(), **settings, **doc}
    return _paired(doc, first)


def _paired(doc: dict[str, Any], first: tuple[str, tuple[bool, ...]] | None) -> dict[str, Any]:
    """``doc`` with its comparison with the first entry (None for the first itself)."""
    won = _won(doc)
    paired = (
        None
        if first is None or first[0] == doc["label"]
        else paired_to_dict(paired_difference(won, first[1]), first[0])
    )
    return {**doc, "paired_vs_first": paired}


def append_line(path: Path, doc: dict[str, Any]) -> None:
    """Append one whole line to the record and flush it to disk."""
    try:
        with open(path, "a", encoding="utf-8") as out:
            out.write(json.dumps(doc) + "\n")
            out.flush()
            os.fsync(out.fileno())
    except OSError as exc:
        raise SimError(f"cannot write {path}: {exc.strerror}") from None


def run_sweep(
    entries: Sequence[SweepEntry],
    opponent: str,
    points: int,
    seed: int,
    out: Path | str,
    backend: Backend | None = None,
    progress: Callable[[int, int], None] | None = None,
    record: SweepRecord | None = None,
) -> tuple[list[dict[str, Any]], SweepRecord]:
    """Evaluate every entry not in the record at ``out`` yet, appending a line for each as
    it finishes; every entry's line in entry order (those read back with their pairing
    against this sweep's first entry) and what the record held before (``record``, if
    the caller read it already with :func:`read_record`).

    ``progress(done, total)`` counts the points this run plays.

    Raises:
        SimError: if two entries share a label, or the record cannot be resumed (other
            settings, or an entry of the same label with other weights).
    """
    labels = [e.label for e in entries]
    if len(set(labels)) != len(labels):
        raise SimError("every entry of a sweep needs its own label")
    settings = sweep_settings(opponent, seed, points)
    if record is None:
        record = read_record(out, settings)
    check_resumable(record, entries)
    todo = [e for e in entries if e.label not in record.done]
    first_label = entries[0].label
    first = (first_label, _won(record.done[first_label])) if first_label in record.done else None
    lines = dict(record.done)
    path = Path(out)

    def finished(evaluation: WeightsEvaluation) -> None:
        nonlocal first
        entry = next(e for e in todo if e.label == evaluation.weights)
        if first is None and entry.label == first_label:
            first = (first_label, evaluation.won_points)
        doc = entry_line(entry, evaluation, settings, first)
        append_line(path, doc)
        lines[entry.label] = doc

    if todo:
        evaluate(
            [(e.label, e.weights) for e in todo],
            opponent,
            points,
            seed,
            progress=progress,
            backend=backend,
            on_file=finished,
        )
    return [_paired(lines[label], first) for label in labels if label in lines], record
