"""Matches between two players: best of N games by the ITTF rules, or play for a fixed time.

Seeded and deterministic: the same world, players and generator give the same
points, bit for bit (every random draw of a rally comes from the one
generator passed in).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from robot_tt.core.geometry import Side
from robot_tt.core.rules import ITTF_RULES, Rules
from sim import SimError
from sim.player import Player
from sim.rally import RallyRecord, play_rally
from sim.referee import COURT, RACKET, MatchScore
from sim.world import TableWorld

MAX_LETS_IN_A_ROW = 20
"""A point replayed this many times in a row means the players cannot finish it."""


@dataclass(frozen=True)
class MatchRecord:
    """A match or a timed session, point by point.

    Attributes:
        rallies: Every decided rally in order (lets and unfinished rallies are
            replayed and not kept; a timed session keeps the rally the end of the
            session cut short, reason ``unfinished``).
        game_of_rally: The game (from 0) each rally belongs to (0 for a timed session).
        games: Final point score of each game, (robot's end, opponent's end).
        lets: How many rallies were replayed.
        play_time_s: Simulated time of all rallies, s.
    """

    rallies: tuple[RallyRecord, ...]
    game_of_rally: tuple[int, ...]
    games: tuple[tuple[int, int], ...]
    lets: int
    play_time_s: float

    def points_of(self, side: Side) -> int:
        """Points a side won."""
        return sum(1 for r in self.rallies if r.result.winner is side)

    @property
    def winner(self) -> Side | None:
        """Who won more games (None for a tie or no games)."""
        a = sum(1 for g in self.games if g[0] > g[1])
        b = sum(1 for g in self.games if g[1] > g[0])
        return None if a == b else (Side.ROBOT if a > b else Side.OPPONENT)


Progress = Callable[[RallyRecord], None]


def _decided(
    world: TableWorld,
    players: dict[Side, Player],
    server: Side,
    rng: np.random.Generator,
    on_step: Callable[[], None] | None = None,
) -> tuple[RallyRecord, int]:
    for lets in range(MAX_LETS_IN_A_ROW):
        record = play_rally(world, players, server, rng, on_step=on_step)
        if record.result.winner is not None:
            return record, lets
    raise SimError(f"{MAX_LETS_IN_A_ROW} lets in a row: the players cannot finish a point")


def play_match(
    world: TableWorld,
    players: dict[Side, Player],
    rng: np.random.Generator,
    *,
    first_server: Side = Side.ROBOT,
    games: int = 5,
    rules: Rules = ITTF_RULES,
    progress: Progress | None = None,
    on_step: Callable[[], None] | None = None,
    on_score: Callable[[MatchScore], None] | None = None,
) -> MatchRecord:
    """Play a best-of-``games`` match (games to 11, two clear, serve every two points).

    ``progress`` is called after every decided rally, ``on_step`` after every
    world step (to film the match), ``on_score`` with the score before the first
    point and after every point (a video's caption)."""
    if games < 1 or games % 2 == 0:
        raise SimError(f"a match is the best of an odd number of games, got {games}")
    score = MatchScore(first_server=first_server, rules=replace(rules, games_per_match=games))
    rallies: list[RallyRecord] = []
    game_of: list[int] = []
    lets, start = 0, world.time_s
    if on_score is not None:
        on_score(score)
    while not score.over:
        record, replayed = _decided(world, players, score.server, rng, on_step)
        lets += replayed
        rallies.append(record)
        game_of.append(len(score.finished_games))
        assert record.result.winner is not None
        score = score.after(record.result.winner)
        if on_score is not None:
            on_score(score)
        if progress is not None:
            progress(record)
    return MatchRecord(
        tuple(rallies), tuple(game_of), score.finished_games, lets, world.time_s - start
    )


def play_for(
    world: TableWorld,
    players: dict[Side, Player],
    rng: np.random.Generator,
    duration_s: float,
    *,
    first_server: Side = Side.ROBOT,
    rules: Rules = ITTF_RULES,
    progress: Progress | None = None,
) -> MatchRecord:
    """Play rallies for ``duration_s`` of simulated time, the serve changing every two points.

    The cooperative condition of the paper: no game is kept, only rallies.
    """
    if not duration_s > 0.0:
        raise SimError(f"the duration must be positive, got {duration_s}")
    rallies: list[RallyRecord] = []
    lets, start = 0, world.time_s
    while (left := duration_s - (world.time_s - start)) > 0.0:
        turn = (len(rallies) // rules.serves_per_turn) % 2
        server = first_server if turn == 0 else first_server.other
        # A rally may last as long as the session has left (a long cooperative rally is the
        # point of it); one still going when the time is up is kept, unfinished.
        record = play_rally(world, players, server, rng, max_time_s=max(left, 1.0))
        if record.result.let:
            lets += 1
            if lets > MAX_LETS_IN_A_ROW * max(1, len(rallies)):
                raise SimError("the players cannot finish a point")
            continue
        rallies.append(record)
        if progress is not None:
            progress(record)
    return MatchRecord(tuple(rallies), (0,) * len(rallies), (), lets, world.time_s - start)


def returns_of(rallies: tuple[RallyRecord, ...] | list[RallyRecord], side: Side) -> tuple[int, int]:
    """(balls ``side`` had to return, balls it returned) over the rallies.

    A ball is to be returned when the other side's stroke (a serve after its
    bounce on the server's court) bounced on ``side``'s court; it is returned
    when ``side``'s racket met it next and it then bounced on the other court.
    """
    own, other = RACKET[side], RACKET[side.other]
    to_return = returned = 0
    for record in rallies:
        events = record.events
        first_racket = True
        for i, e in enumerate(events):
            if e.surface not in (own, other):
                continue
            serve, first_racket = first_racket, False
            if e.surface is not other:
                continue
            k = i + 1
            if serve and k < len(events) and events[k].surface is COURT[side.other]:
                k += 1  # a serve bounces on the server's court first
            if k >= len(events) or events[k].surface is not COURT[side]:
                continue
            to_return += 1
            if (
                k + 2 < len(events)
                and events[k + 1].surface is own
                and events[k + 2].surface is COURT[side.other]
            ):
                returned += 1
    return to_return, returned


@dataclass(frozen=True)
class MatchSummary:
    """The figures of a match from one side's seat (:func:`match_summary`).

    Attributes:
        games: Each game's score, (this side, the other).
        points_robot, points_opponent: Points each end won.
        win_rate: Share of the points this side won (None without points).
        balls_to_return, returned: Balls this side had to return, and returned.
        return_rate: ``returned / balls_to_return`` (None without balls to return).
        end_reasons: For each end (``robot``, ``opponent``), how it lost its points.
        rallies: Decided rallies.
        lets: Rallies replayed.
        play_time_s: Simulated time of all rallies, s (rounded to 10 ms).
    """

    games: tuple[tuple[int, int], ...]
    points_robot: int
    points_opponent: int
    win_rate: float | None
    balls_to_return: int
    returned: int
    return_rate: float | None
    end_reasons: dict[str, dict[str, int]]
    rallies: int
    lets: int
    play_time_s: float

    def to_dict(self) -> dict[str, object]:
        """The keys of ``robot-tt match --json`` (games as lists)."""
        return {
            "games": [list(g) for g in self.games],
            "points_robot": self.points_robot,
            "points_opponent": self.points_opponent,
            "win_rate": self.win_rate,
            "balls_to_return": self.balls_to_return,
            "returned": self.returned,
            "return_rate": self.return_rate,
            "end_reasons": {k: dict(v) for k, v in self.end_reasons.items()},
            "rallies": self.rallies,
            "lets": self.lets,
            "play_time_s": self.play_time_s,
        }


def match_summary(record: MatchRecord, side: Side = Side.ROBOT) -> MatchSummary:
    """The figures of a match from ``side``'s seat.

    ``win_rate`` is the share of points ``side`` won; ``return_rate`` the share
    of the balls it had to return that it returned (:func:`returns_of`);
    ``end_reasons`` counts, for each side, how it lost its points.
    """
    won, lost = record.points_of(side), record.points_of(side.other)
    to_return, returned = returns_of(record.rallies, side)
    reasons: dict[str, dict[str, int]] = {"robot": {}, "opponent": {}}
    for r in record.rallies:
        loser = r.result.loser
        if loser is None:
            continue
        key = "robot" if loser is Side.ROBOT else "opponent"
        reasons[key][r.result.reason] = reasons[key].get(r.result.reason, 0) + 1
    mine = 0 if side is Side.ROBOT else 1
    return MatchSummary(
        games=tuple((g[mine], g[1 - mine]) for g in record.games),
        points_robot=record.points_of(Side.ROBOT),
        points_opponent=record.points_of(Side.OPPONENT),
        win_rate=round(won / (won + lost), 4) if won + lost else None,
        balls_to_return=to_return,
        returned=returned,
        return_rate=round(returned / to_return, 4) if to_return else None,
        end_reasons={k: dict(sorted(v.items())) for k, v in reasons.items()},
        rallies=len(record.rallies),
        lets=record.lets,
        play_time_s=round(record.play_time_s, 2),
    )


def summarize_match(record: MatchRecord, side: Side = Side.ROBOT) -> dict[str, object]:
    """The figures of a match from ``side``'s seat as a dict (the keys of
    ``robot-tt match --json``; :func:`match_summary` gives them typed)."""
    return match_summary(record, side).to_dict()
