"""Demonstrations: the recorded strokes of players, read from and written to ``strokes.csv``.

A demonstration folder holds ``strokes.csv``, one row per stroke of the
recorded player, with the columns of :data:`COLUMNS`, in the world frame as
seen by the recorded player (its own court x < 0), SI units:

- ``subject`` (name), ``condition`` (``cooperative``, ``nice`` or
  ``competitive``), ``game``, ``rally``, ``stroke`` (integers; strokes are
  ordered within a rally), ``rally_outcome`` (``W`` or ``L`` for the recorded
  player);
- the state: ``bounce_x, bounce_y, in_speed, in_angle_y, in_angle_z`` (the
  incoming ball's bounce on the player's court; empty on the player's own
  serve), ``self_x, self_y``, ``opp_x, opp_y`` (opponent's racket hand),
  ``opp_elbow_x, opp_elbow_y``, ``opp_vx, opp_vy``, ``rally_state``
  (``player_serve``, ``opponent_serve`` or ``not_served``);
- the action: ``target_x, target_y, out_speed, out_angle_y, out_angle_z``.

Every value must lie within the table's world (:data:`BOUNDS`): positions
within 10 m of the table's centre, speeds from 0 to 40 m/s, angles within
[-pi, pi], game, rally and stroke numbers from 0 to 10^9. The file must be a
regular file of at most :data:`DEMOS_FILE_CAP_BYTES` (4 GiB, room for ten million
strokes of about 250 bytes), UTF-8 with or without a byte-order mark. Reading
checks every row and stops at the first problem with a one-line message naming
the file and line.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robot_tt.core.files import FileError, atomic_output, excerpt, open_text_capped
from strategy import StrategyError
from strategy.features import features, terminal_features
from strategy.mdp import Actions, RallyState, States

COLUMNS = (
    "subject",
    "condition",
    "game",
    "rally",
    "stroke",
    "rally_outcome",
    "bounce_x",
    "bounce_y",
    "in_speed",
    "in_angle_y",
    "in_angle_z",
    "self_x",
    "self_y",
    "opp_x",
    "opp_y",
    "opp_elbow_x",
    "opp_elbow_y",
    "opp_vx",
    "opp_vy",
    "rally_state",
    "target_x",
    "target_y",
    "out_speed",
    "out_angle_y",
    "out_angle_z",
)
CONDITIONS = ("cooperative", "nice", "competitive")
INCOMING = ("bounce_x", "bounce_y", "in_speed", "in_angle_y", "in_angle_z")
NUMERIC = tuple(c for c in COLUMNS[6:] if c != "rally_state")
STROKES_FILE = "strokes.csv"

DEMOS_FILE_CAP_BYTES = 4 << 30
"""The largest ``strokes.csv`` read: ten million strokes of about 250 bytes fit."""

MAX_COUNT = 10**9
"""The largest game, rally or stroke number."""

_POSITIONS = ("bounce_x", "bounce_y", "self_x", "self_y", "opp_x", "opp_y")
_POSITIONS += ("opp_elbow_x", "opp_elbow_y", "target_x", "target_y")
BOUNDS: dict[str, tuple[float, float]] = {
    **dict.fromkeys(_POSITIONS, (-10.0, 10.0)),
    **dict.fromkeys(("in_speed", "out_speed"), (0.0, 40.0)),
    **dict.fromkeys(("opp_vx", "opp_vy"), (-40.0, 40.0)),
    **dict.fromkeys(("in_angle_y", "in_angle_z", "out_angle_y"), (-math.pi, math.pi)),
    "out_angle_z": (-math.pi, math.pi),
}
"""Each numeric column's closed range (m, m/s, rad): the table's world, generously."""


class DemonstrationError(StrategyError):
    """A demonstration file is missing or malformed."""


@dataclass(frozen=True, eq=False)
class Demonstrations:
    """Strokes of one or more players (arrays of N rows, ordered by rally and stroke).

    Attributes:
        subject, condition: Names per stroke (N,).
        game, rally, stroke: Integers per stroke (N,).
        won: Whether the recorded player won the stroke's rally (N,).
        states, actions: The MDP state and the action of each stroke.
    """

    subject: NDArray[np.str_]
    condition: NDArray[np.str_]
    game: NDArray[np.int_]
    rally: NDArray[np.int_]
    stroke: NDArray[np.int_]
    won: NDArray[np.bool_]
    states: States
    actions: Actions

    def __len__(self) -> int:
        return int(self.subject.shape[0])

    @property
    def subjects(self) -> list[str]:
        """Subject names in order of first appearance."""
        return list(dict.fromkeys(self.subject.tolist()))


@dataclass(frozen=True, eq=False)
class Rally:
    """One rally of one player as feature rows, ready for inverse RL.

    Attributes:
        subject, condition, game: Who played it, and in which game.
        won: Whether the player won it.
        features: (T + 1, 20): the T strokes, then the terminal state.
        state_vectors: (T, 16): the strokes' states as vectors (see ``States.vector``).
    """

    subject: str
    condition: str
    game: int
    won: bool
    features: NDArray[np.float64]
    state_vectors: NDArray[np.float64]

    @property
    def strokes(self) -> int:
        """Number of strokes T."""
        return int(self.state_vectors.shape[0])


def stroke_key(
    subject: str, condition: str, game: int, rally: int, stroke: int = 0
) -> tuple[str, int, int, int, int]:
    """The order of strokes and rallies everywhere (subject, condition as in
    :data:`CONDITIONS`, game, rally, stroke): learning never sees the rows' order."""
    return (str(subject), CONDITIONS.index(str(condition)), int(game), int(rally), int(stroke))


def rallies_of(demos: Demonstrations) -> list[Rally]:
    """Group strokes into rallies (by subject, condition, game and rally), in the order of
    those keys, so what is learned from them never depends on the order of the rows."""
    f = features(demos.states, demos.actions)
    vectors = demos.states.vector()
    keys = list(zip(demos.subject, demos.condition, demos.game, demos.rally, strict=True))
    groups: dict[tuple[str, str, int, int], list[int]] = {}
    for i, key in enumerate(keys):
        groups.setdefault(key, []).append(i)
    out = []
    for (subject, condition, game, _), rows in sorted(
        groups.items(), key=lambda g: stroke_key(*g[0])
    ):
        idx = np.array(sorted(rows, key=lambda i: demos.stroke[i]))
        won = bool(demos.won[idx[0]])
        out.append(
            Rally(
                str(subject),
                str(condition),
                int(game),
                won,
                np.vstack([f[idx], terminal_features([won])]),
                vectors[idx],
            )
        )
    return out


def _fail(file: Path, line: int, message: str) -> DemonstrationError:
    return DemonstrationError(f"{file}:{line}: {message}")


def strokes_file(folder: Path | str) -> Path:
    """The ``strokes.csv`` of a demonstration folder (or the CSV file itself)."""
    path = Path(folder)
    return path / STROKES_FILE if path.is_dir() else path


def inputs_of(folder: Path | str) -> list[Path]:
    """The files a demonstration folder's readers take in (that no output may replace)."""
    file = strokes_file(folder)
    return [file, file.with_name("scores.json"), file.with_name("truth.json")]


def load_demonstrations(folder: Path | str) -> Demonstrations:
    """Read ``strokes.csv`` from a demonstration folder (or the CSV file itself)."""
    file = strokes_file(folder)
    try:
        handle = open_text_capped(file, DEMOS_FILE_CAP_BYTES, encoding="utf-8-sig", newline="")
    except FileError as exc:
        raise DemonstrationError(str(exc)) from None
    with handle:
        reader = csv.DictReader(handle)
        try:
            header = reader.fieldnames or []
        except UnicodeDecodeError as exc:
            raise _fail(file, 1, "not UTF-8 text") from exc
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            raise _fail(file, 1, f"missing column {missing[0]!r}")
        twice = sorted({c for c in header if header.count(c) > 1})
        if twice:
            raise _fail(file, 1, f"column {twice[0]!r} appears twice")
        rows: list[dict[str, object]] = []
        outcome_of: dict[tuple[str, str, int, int], str] = {}
        seen: set[tuple[object, ...]] = set()
        try:
            for raw in reader:
                row = _parse_row(raw, file, reader.line_num, outcome_of)
                key = tuple(row[k] for k in ("subject", "condition", "game", "rally", "stroke"))
                if key in seen:
                    raise _fail(file, reader.line_num, "the same stroke appears twice")
                seen.add(key)
                rows.append(row)
        except UnicodeDecodeError as exc:
            raise _fail(file, reader.line_num + 1, "not UTF-8 text") from exc
        except csv.Error as exc:
            raise _fail(file, reader.line_num, f"not valid CSV ({exc})") from exc
        except FileError as exc:
            raise DemonstrationError(str(exc)) from None
    if not rows:
        raise DemonstrationError(f"{file}: no strokes (the demonstration set is empty)")
    return _assemble(rows)


def _parse_row(
    raw: dict[str, str | None],
    file: Path,
    line: int,
    outcome_of: dict[tuple[str, str, int, int], str],
) -> dict[str, object]:
    if None in raw or any(v is None for v in raw.values()):
        raise _fail(file, line, "wrong number of fields")
    row: dict[str, object] = {}
    subject = (raw["subject"] or "").strip()
    if not subject:
        raise _fail(file, line, "empty subject")
    row["subject"] = subject
    condition = (raw["condition"] or "").strip()
    if condition not in CONDITIONS:
        raise _fail(
            file, line, f"unknown condition {condition!r} (expected {', '.join(CONDITIONS)})"
        )
    row["condition"] = condition
    for name in ("game", "rally", "stroke"):
        text = (raw[name] or "").strip()
        try:
            count = int(text) if len(text) <= 20 else None
        except ValueError:
            count = None
        if count is None:
            raise _fail(file, line, f"{name} must be an integer, got {excerpt(text)}")
        if not 0 <= count <= MAX_COUNT:
            raise _fail(file, line, f"{name} must lie from 0 to {MAX_COUNT:,}, got {count}")
        row[name] = count
    outcome = (raw["rally_outcome"] or "").strip()
    if outcome not in ("W", "L"):
        raise _fail(file, line, f"rally_outcome must be W or L, got {outcome!r}")
    key = (subject, condition, int(row["game"]), int(row["rally"]))  # type: ignore[call-overload]
    if outcome_of.setdefault(key, outcome) != outcome:
        raise _fail(file, line, "rally_outcome differs from earlier strokes of the same rally")
    row["won"] = outcome == "W"
    try:
        rally_state = RallyState.from_label((raw["rally_state"] or "").strip())
    except StrategyError as exc:
        raise _fail(file, line, str(exc)) from None
    row["rally_state"] = int(rally_state)
    empty = [(raw[c] or "").strip() == "" for c in INCOMING]
    no_incoming = rally_state is RallyState.PLAYER_SERVE and all(empty)
    if rally_state is RallyState.PLAYER_SERVE and any(empty) and not all(empty):
        raise _fail(file, line, "on a serve the incoming-ball columns are all empty or all given")
    for name in NUMERIC:
        text = (raw[name] or "").strip()
        if no_incoming and name in INCOMING:
            row[name] = math.nan
            continue
        try:
            value = float(text)
        except ValueError:
            raise _fail(file, line, f"{name} must be a number, got {excerpt(text)}") from None
        if not math.isfinite(value):
            raise _fail(file, line, f"{name} must be finite, got {excerpt(text)}")
        low, high = BOUNDS[name]
        if not low <= value <= high:
            raise _fail(file, line, f"{name} must lie within [{low:g}, {high:g}], got {value:.6g}")
        row[name] = value
    return row


def _assemble(rows: list[dict[str, object]]) -> Demonstrations:
    def col(name: str) -> NDArray[np.float64]:
        return np.array([r[name] for r in rows], dtype=float)

    def pair(a: str, b: str) -> NDArray[np.float64]:
        return np.column_stack([col(a), col(b)])

    states = States(
        bounce_xy_m=pair("bounce_x", "bounce_y"),
        in_speed_mps=col("in_speed"),
        in_angle_y_rad=col("in_angle_y"),
        in_angle_z_rad=col("in_angle_z"),
        self_xy_m=pair("self_x", "self_y"),
        opponent_xy_m=pair("opp_x", "opp_y"),
        opponent_elbow_xy_m=pair("opp_elbow_x", "opp_elbow_y"),
        opponent_velocity_xy_mps=pair("opp_vx", "opp_vy"),
        rally_state=np.array([r["rally_state"] for r in rows], dtype=int),
    )
    actions = Actions(
        target_xy_m=pair("target_x", "target_y"),
        speed_mps=col("out_speed"),
        angle_y_rad=col("out_angle_y"),
        angle_z_rad=col("out_angle_z"),
    )
    order = sorted(
        range(len(rows)),
        key=lambda i: stroke_key(
            *(rows[i][k] for k in ("subject", "condition", "game", "rally", "stroke"))  # type: ignore[arg-type]
        ),
    )
    idx = np.array(order)
    return Demonstrations(
        subject=np.array([rows[i]["subject"] for i in order]),
        condition=np.array([rows[i]["condition"] for i in order]),
        game=np.array([rows[i]["game"] for i in order], dtype=int),
        rally=np.array([rows[i]["rally"] for i in order], dtype=int),
        stroke=np.array([rows[i]["stroke"] for i in order], dtype=int),
        won=np.array([rows[i]["won"] for i in order], dtype=bool),
        states=states.take(idx),
        actions=actions.take(idx),
    )


def write_demonstrations(demos: Demonstrations, folder: Path | str) -> Path:
    """Write ``strokes.csv`` into ``folder`` (created if needed; the file is written
    atomically: a failed write leaves the previous one); returns the file's path."""
    out_dir = Path(folder)
    file = out_dir / STROKES_FILE
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with atomic_output(file, "w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(COLUMNS)
            s, a = demos.states, demos.actions
            for i in range(len(demos)):
                serve = int(s.rally_state[i]) == RallyState.PLAYER_SERVE
                incoming = [
                    s.bounce_xy_m[i, 0],
                    s.bounce_xy_m[i, 1],
                    s.in_speed_mps[i],
                    s.in_angle_y_rad[i],
                    s.in_angle_z_rad[i],
                ]
                writer.writerow(
                    [
                        demos.subject[i],
                        demos.condition[i],
                        int(demos.game[i]),
                        int(demos.rally[i]),
                        int(demos.stroke[i]),
                        "W" if demos.won[i] else "L",
                        *("" if serve and not np.isfinite(v) else _num(v) for v in incoming),
                        *(_num(v) for v in s.self_xy_m[i]),
                        *(_num(v) for v in s.opponent_xy_m[i]),
                        *(_num(v) for v in s.opponent_elbow_xy_m[i]),
                        *(_num(v) for v in s.opponent_velocity_xy_mps[i]),
                        RallyState(int(s.rally_state[i])).label,
                        *(_num(v) for v in a.target_xy_m[i]),
                        _num(a.speed_mps[i]),
                        _num(a.angle_y_rad[i]),
                        _num(a.angle_z_rad[i]),
                    ]
                )
    except OSError as exc:
        raise DemonstrationError(
            f"cannot write demonstrations to {out_dir}: {exc.strerror}"
        ) from exc
    except FileError as exc:
        raise DemonstrationError(str(exc)) from None
    return file


def _num(v: float) -> str:
    return f"{float(v):.6g}"
