"""The paper's MDP of table tennis strategy (Muelling et al. 2014, section 2.3).

A state is what a player knows when it starts its stroke; an action is where
and how its return should bounce on the opponent's court. Both are given in
the world frame *as seen by the deciding player*: its own court is x < 0, the
opponent's court x > 0 (a player at the other end mirrors its view with
:func:`mirror_xy`). Units: metres, metres per second, radians.

Batches are structures of arrays (:class:`States`, :class:`Actions`): the
reward features and the IRL methods work on thousands of strokes at once.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from strategy import StrategyError

FloatArray = NDArray[np.float64]


class RallyState(enum.IntEnum):
    """The state of the rally when the stroke is chosen (the paper's g)."""

    PLAYER_SERVE = 0
    OPPONENT_SERVE = 1
    NOT_SERVED = 2

    @property
    def label(self) -> str:
        """Its name in demonstration files."""
        return ("player_serve", "opponent_serve", "not_served")[int(self)]

    @classmethod
    def from_label(cls, label: str) -> RallyState:
        """Parse a label of a demonstration file."""
        for s in cls:
            if s.label == label:
                return s
        raise StrategyError(
            f"unknown rally_state {label!r} (expected player_serve, opponent_serve or not_served)"
        )


def _column(x: ArrayLike, name: str, width: int | None) -> FloatArray:
    a = np.asarray(x, dtype=float)
    if width is None:
        a = np.atleast_1d(a)
        if a.ndim != 1:
            raise StrategyError(f"{name} must be one number per stroke, got shape {a.shape}")
    else:
        a = np.atleast_2d(a)
        if a.ndim != 2 or a.shape[1] != width:
            raise StrategyError(f"{name} must have shape (N, {width}), got {a.shape}")
    return a


@dataclass(frozen=True, eq=False)
class States:
    """N states of the deciding player (arrays with a leading dimension N).

    Attributes:
        bounce_xy_m: Where the incoming ball bounced on the player's own court (N, 2);
            NaN on a serve (no incoming ball).
        in_speed_mps: Speed of the incoming ball at that bounce (N,); NaN on a serve.
        in_angle_y_rad: Its horizontal bounce angle, ``atan2(v_y, -v_x)`` (N,).
        in_angle_z_rad: Its vertical bounce angle below the horizontal (N,).
        self_xy_m: The player's own position (N, 2).
        opponent_xy_m: The opponent's racket-hand position (N, 2).
        opponent_elbow_xy_m: The opponent's elbow (N, 2).
        opponent_velocity_xy_mps: The opponent's velocity (N, 2).
        rally_state: :class:`RallyState` values (N,).
    """

    bounce_xy_m: FloatArray
    in_speed_mps: FloatArray
    in_angle_y_rad: FloatArray
    in_angle_z_rad: FloatArray
    self_xy_m: FloatArray
    opponent_xy_m: FloatArray
    opponent_elbow_xy_m: FloatArray
    opponent_velocity_xy_mps: FloatArray
    rally_state: NDArray[np.int_]

    def __post_init__(self) -> None:
        widths = {
            "bounce_xy_m": 2,
            "self_xy_m": 2,
            "opponent_xy_m": 2,
            "opponent_elbow_xy_m": 2,
            "opponent_velocity_xy_mps": 2,
        }
        n = None
        for f in fields(self):
            if f.name == "rally_state":
                a = np.atleast_1d(np.asarray(self.rally_state, dtype=int))
                if np.any((a < 0) | (a > 2)):
                    raise StrategyError("rally_state values must be 0, 1 or 2")
            else:
                a = _column(getattr(self, f.name), f.name, widths.get(f.name))
            object.__setattr__(self, f.name, a)
            if n is None:
                n = a.shape[0]
            elif a.shape[0] != n:
                raise StrategyError(f"{f.name} has {a.shape[0]} rows, expected {n}")
        for name in (
            "self_xy_m",
            "opponent_xy_m",
            "opponent_elbow_xy_m",
            "opponent_velocity_xy_mps",
        ):
            if not np.all(np.isfinite(getattr(self, name))):
                raise StrategyError(f"{name} must be finite")

    def __len__(self) -> int:
        return int(self.rally_state.shape[0])

    def take(self, index: ArrayLike) -> States:
        """The states at ``index`` (integer indices or a boolean mask)."""
        idx = _index(index)
        return _rows_of(self, {f.name: getattr(self, f.name)[idx] for f in _STATE_FIELDS})

    def vector(self) -> FloatArray:
        """Each state as one numeric vector (N, 16), for nearest-neighbour search.

        The incoming-ball entries of a serve (unknown) are zero; the rally
        state enters one-hot, so serves are near serves.
        """
        incoming = np.column_stack(
            [self.bounce_xy_m, self.in_speed_mps, self.in_angle_y_rad, self.in_angle_z_rad]
        )
        incoming = np.where(np.isfinite(incoming), incoming, 0.0)
        one_hot = np.eye(3)[self.rally_state]
        return np.column_stack(
            [
                incoming,
                self.self_xy_m,
                self.opponent_xy_m,
                self.opponent_elbow_xy_m,
                self.opponent_velocity_xy_mps,
                one_hot,
            ]
        )

    @staticmethod
    def concat(parts: list[States]) -> States:
        """One batch from several."""
        return States(
            **{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(States)}
        )


_STATE_FIELDS = fields(States)
_ACTION_WIDTHS = {"target_xy_m": 2, "launch_velocity_mps": 3}


_Batch = TypeVar("_Batch")


def _index(index: ArrayLike) -> NDArray[Any]:
    """``index`` as rows to take: integers (one or a list) or a mask over the rows."""
    idx = np.asarray(index)
    if idx.ndim == 0 and idx.dtype.kind in "iu":
        return idx.reshape(1)
    if idx.ndim == 1 and idx.size == 0:
        return idx.astype(np.intp)
    if idx.ndim != 1 or idx.dtype.kind not in "iub":
        raise StrategyError(f"take rows by integers or a mask, not {idx.dtype} {idx.shape}")
    return idx


def _rows_of(batch: _Batch, columns: dict[str, Any]) -> _Batch:
    """A batch of the same kind as ``batch`` with these columns, rows of its own: they
    passed its checks already, so it is built without them (a decision takes one
    candidate at a time from hundreds)."""
    out = object.__new__(type(batch))
    for name, column in columns.items():
        object.__setattr__(out, name, column)
    return out


def _rows_at(column: Any, index: NDArray[Any]) -> Any:
    """``column[index]``; None for a column that is not known."""
    return None if column is None else column[index]


def _joined(columns: list[Any]) -> Any:
    """The columns one after another; None if one of them is not known."""
    return None if any(c is None for c in columns) else np.concatenate(columns)


@dataclass(frozen=True, eq=False)
class Actions:
    """N return actions (the paper's a = [p_b, |v_b|, theta_oy, theta_oz]).

    Attributes:
        target_xy_m: Bounce point on the opponent's court (N, 2).
        speed_mps: Ball speed at that bounce (N,).
        angle_y_rad: Horizontal bounce angle ``atan2(v_y, v_x)`` (N,): zero
            straight down the table, positive towards +y.
        angle_z_rad: Vertical bounce angle below the horizontal (N,): small is flat.
        launch_velocity_mps: Not part of the paper's action: the launch velocity
            of the drag-free shot each was screened with (N, 3; see
            :func:`strategy.selection.candidate_actions`), so that the player
            who plays it need not solve it again; None where not known.
    """

    target_xy_m: FloatArray
    speed_mps: FloatArray
    angle_y_rad: FloatArray
    angle_z_rad: FloatArray
    launch_velocity_mps: FloatArray | None = None

    def __post_init__(self) -> None:
        n = None
        for f in fields(self):
            if getattr(self, f.name) is None:  # the launch velocity, where not known
                continue
            a = _column(getattr(self, f.name), f.name, _ACTION_WIDTHS.get(f.name))
            if not np.all(np.isfinite(a)):
                raise StrategyError(f"{f.name} must be finite")
            object.__setattr__(self, f.name, a)
            if n is None:
                n = a.shape[0]
            elif a.shape[0] != n:
                raise StrategyError(f"{f.name} has {a.shape[0]} rows, expected {n}")

    def __len__(self) -> int:
        return int(self.speed_mps.shape[0])

    def take(self, index: ArrayLike) -> Actions:
        """The actions at ``index``."""
        idx = _index(index)
        return _rows_of(
            self, {f.name: _rows_at(getattr(self, f.name), idx) for f in _ACTION_FIELDS}
        )

    @staticmethod
    def concat(parts: list[Actions]) -> Actions:
        """One batch from several (the launch velocity only if every part has it)."""
        return Actions(
            **{f.name: _joined([getattr(p, f.name) for p in parts]) for f in fields(Actions)}
        )


_ACTION_FIELDS = fields(Actions)


def mirror_xy(xy: ArrayLike) -> FloatArray:
    """The same points seen from the other end of the table: (x, y) -> (-x, -y)."""
    return -np.asarray(xy, dtype=float)
