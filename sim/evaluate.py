"""Win rates of reward weight files: the robot plays N points against the scripted opponent.

Every point is an independent trial in a fresh world, seeded ``[seed, k]``
for point ``k`` and served by the robot on even ``k`` and by the opponent on
odd ``k``: every weight file meets the same points (a paired comparison), and
a point's result does not depend on how the points are shared among
processes. A let is replayed within its point (the same generator goes on).

The point win rate comes with its 95 % Wilson score interval, which stays
honest near 0 and 1 and for a few dozen points, where the normal
approximation does not. As the points are paired, each file after the first
is also compared with the first point by point (:func:`paired_difference`):
only the points that one file won and the other lost carry the difference,
which gives a narrower interval than two separate intervals do, and
McNemar's exact test says how likely so lopsided a split is by chance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from robot_tt.core.contact import Surface
from robot_tt.core.geometry import CELL_COLUMNS, CELL_ROWS, ITTF_TABLE, Side
from sim import SimError
from sim.match import MAX_LETS_IN_A_ROW, returns_of
from sim.parallel import Backend, LocalBackend

if TYPE_CHECKING:
    from robot_tt.robot.kinematics import RobotModel
    from strategy.weights import RewardWeights

FloatArray = NDArray[np.float64]


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default)."""
    if trials <= 0:
        return (0.0, 1.0)
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2.0 * trials)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / trials + z * z / (4.0 * trials * trials)) / denominator
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class PairedDifference:
    """Point by point, how much more often one weight file won than another.

    Attributes:
        difference: Its win rate minus the other's.
        ci95: 95 % interval of the difference (Wald, on the paired points).
        only_this, only_other: Points that only this file won, and only the other.
        mcnemar_p: McNemar's exact two-sided p-value: the chance of a split of the
            discordant points at least this uneven if both files were as good.
    """

    difference: float
    ci95: tuple[float, float]
    only_this: int
    only_other: int
    mcnemar_p: float


def paired_difference(
    this: Sequence[bool], other: Sequence[bool], z: float = 1.959964
) -> PairedDifference:
    """Compare two files' results on the same points (``this[k]``: this file won point k)."""
    if len(this) != len(other) or not this:
        raise SimError("a paired comparison needs the same points, at least one, for both")
    from scipy.stats import binom

    n = len(this)
    b = sum(1 for x, y in zip(this, other, strict=True) if x and not y)
    c = sum(1 for x, y in zip(this, other, strict=True) if y and not x)
    d = (b - c) / n
    half = z * math.sqrt(max((b + c) / n - d * d, 0.0) / n)
    p = 1.0 if b + c == 0 else min(1.0, 2.0 * float(binom.cdf(min(b, c), b + c, 0.5)))
    return PairedDifference(d, (max(-1.0, d - half), min(1.0, d + half)), b, c, p)


def paired_to_dict(d: PairedDifference, against: str) -> dict[str, object]:
    """A paired comparison as ``--json`` prints it (``paired_vs_first``)."""
    return {
        "against": against,
        "difference": round(d.difference, 4),
        "ci95": [round(d.ci95[0], 4), round(d.ci95[1], 4)],
        "only_this_won": d.only_this,
        "only_first_won": d.only_other,
        "mcnemar_p": float(f"{d.mcnemar_p:.3g}"),
    }


@dataclass(frozen=True)
class PointOutcome:
    """One point of an evaluation.

    Attributes:
        won: The robot won it.
        reason: How it ended (the referee's reason, from the loser's side).
        to_return, returned: Balls the robot had to return, and returned.
        landings_xy_m: Where the robot's returns bounced on the opponent's court, m.
    """

    won: bool
    reason: str
    to_return: int
    returned: int
    landings_xy_m: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class WeightsEvaluation:
    """The points one weight file played.

    Attributes:
        weights: Its name or path.
        points: Points played.
        won: Points the robot won.
        ci95: 95 % Wilson interval of the point win rate.
        to_return, returned: Balls the robot had to return, and returned.
        heat_map: (3, 3) counts of its returns' bounces per cell, rows from the
            net (short, mid, long), columns from the backhand side.
        end_reasons: How the robot lost its points, and the opponent its.
        won_points: Whether the robot won each point, in point order.
        paired: Against the first file of the evaluation (None for the first).
        against: The first file's name (None for the first).
    """

    weights: str
    points: int
    won: int
    ci95: tuple[float, float]
    to_return: int
    returned: int
    heat_map: NDArray[np.int_]
    end_reasons: dict[str, dict[str, int]] = field(default_factory=dict)
    won_points: tuple[bool, ...] = ()
    paired: PairedDifference | None = None
    against: str | None = None

    @property
    def win_rate(self) -> float:
        """Share of the points the robot won."""
        return self.won / self.points if self.points else float("nan")

    @property
    def return_rate(self) -> float:
        """Share of the balls it had to return that it returned."""
        return self.returned / self.to_return if self.to_return else float("nan")

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt evaluate --json`` object."""
        return {
            "weights": self.weights,
            "points": self.points,
            "won": self.won,
            "win_rate": round(self.win_rate, 4),
            "ci95": [round(self.ci95[0], 4), round(self.ci95[1], 4)],
            "balls_to_return": self.to_return,
            "returned": self.returned,
            "return_rate": None if not self.to_return else round(self.return_rate, 4),
            "heat_map": {
                "rows": list(CELL_ROWS),
                "columns": list(CELL_COLUMNS),
                "counts": self.heat_map.tolist(),
            },
            "end_reasons": self.end_reasons,
            "won_points": [int(w) for w in self.won_points],
            "paired_vs_first": None
            if self.paired is None or self.against is None
            else paired_to_dict(self.paired, self.against),
        }


def play_point(weights: RewardWeights, opponent: str, seed: int, k: int) -> PointOutcome:
    """Point ``k``: a fresh world, the robot with ``weights`` against the ``opponent``
    style, the generator seeded ``[seed, k]``."""
    from sim.rally import play_rally
    from sim.scenario import robot_vs_opponent

    setup = robot_vs_opponent(weights, opponent, model=_robot_model())
    rng = np.random.default_rng([seed, k])
    server = Side.ROBOT if k % 2 == 0 else Side.OPPONENT
    for _ in range(MAX_LETS_IN_A_ROW):
        record = play_rally(setup.world, setup.players, server, rng)
        if record.result.winner is not None:
            break
    else:
        raise SimError(f"point {k}: {MAX_LETS_IN_A_ROW} lets in a row")
    to_return, returned = returns_of([record], Side.ROBOT)
    events = record.events
    landings = tuple(
        (float(events[i + 1].position_world_m[0]), float(events[i + 1].position_world_m[1]))
        for i, e in enumerate(events[:-1])
        if e.surface is Surface.ROBOT_RACKET and events[i + 1].surface is Surface.OPPONENT_COURT
    )
    return PointOutcome(
        won=record.result.winner is Side.ROBOT,
        reason=record.result.reason,
        to_return=to_return,
        returned=returned,
        landings_xy_m=landings,
    )


_MODEL: dict[str, RobotModel] = {}


def _robot_model() -> RobotModel:
    """One robot model per process (loading the description takes a while)."""
    if "model" not in _MODEL:
        from robot_tt.robot.kinematics import RobotModel

        _MODEL["model"] = RobotModel()
    return _MODEL["model"]


def _task(args: tuple[RewardWeights, str, int, int]) -> PointOutcome:
    return play_point(*args)


def evaluate(
    weights: Sequence[str | tuple[str, RewardWeights]],
    opponent: str,
    points: int,
    seed: int,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    backend: Backend | None = None,
    on_file: Callable[[WeightsEvaluation], None] | None = None,
) -> list[WeightsEvaluation]:
    """Play ``points`` points per weight file, on ``backend`` (None: ``jobs`` local
    processes); the results do not depend on which, or on how many processes.

    Args:
        weights: Weight files (shipped names or paths), or (label, weights) pairs.
        progress: Called with (points done, points in all) as points finish.
        on_file: Called with each file's evaluation as soon as its last point is in
            (so a long run can keep what it has: ``robot-tt sweep``); its
            comparison with the first file, which comes before it, is in.
    """
    from strategy.weights import resolve_weights

    if points < 1:
        raise SimError(f"play at least one point, got {points}")
    named = [resolve_weights(w) if isinstance(w, str) else (w[1], w[0]) for w in weights]
    tasks = [(w, opponent, seed, k) for w, _ in named for k in range(points)]
    outcomes: list[PointOutcome] = []
    results: list[WeightsEvaluation] = []

    def done(i: int, outcome: PointOutcome) -> None:
        outcomes.append(outcome)
        if progress is not None:
            progress(i + 1, len(tasks))
        if (i + 1) % points == 0:  # a file's last point: its evaluation is complete
            j = i // points
            first = None if j == 0 else (results[0].won_points, results[0].weights)
            results.append(_summary(named[j][1], outcomes[j * points :], first))
            if on_file is not None:
                on_file(results[-1])

    (LocalBackend(jobs) if backend is None else backend).map(_task, tasks, done)
    return results


def _summary(
    name: str, mine: Sequence[PointOutcome], first: tuple[tuple[bool, ...], str] | None
) -> WeightsEvaluation:
    """One file's evaluation from its points (compared with the first file's, if given)."""
    won_points = tuple(o.won for o in mine)
    won = sum(won_points)
    reasons: dict[str, dict[str, int]] = {"robot": {}, "opponent": {}}
    for o in mine:
        side = "opponent" if o.won else "robot"
        reasons[side][o.reason] = reasons[side].get(o.reason, 0) + 1
    return WeightsEvaluation(
        weights=name,
        points=len(mine),
        won=won,
        ci95=wilson_interval(won, len(mine)),
        to_return=sum(o.to_return for o in mine),
        returned=sum(o.returned for o in mine),
        heat_map=ITTF_TABLE.heat_map([xy for o in mine for xy in o.landings_xy_m]),
        end_reasons={k: dict(sorted(v.items())) for k, v in reasons.items()},
        won_points=won_points,
        paired=None if first is None else paired_difference(won_points, first[0]),
        against=None if first is None else first[1],
    )
