"""The referee: decides rallies from the ball's contact events, and keeps the score.

Rally rules (ITTF Laws 2.5 to 2.10), for the two sides of
the world (the robot at x < 0, the opponent at x > 0):

- A serve is struck by the server and must touch the server's court, then,
  passing over or around the net, the receiver's court. A serve that misses
  the server's court, bounces twice there, or does not reach the receiver's
  court is a fault (``bad_serve``). A serve that touches the net and then lands
  on the receiver's court is a ``let``: the point is replayed.
- A return must touch the opponent's court directly or after touching the
  net (a net touch is allowed in a rally). A return that lands on the
  striker's own court is ``own_court``; one that touches the floor or the side
  of the table first is ``out``.
- After the ball bounces on a player's court, that player must strike it
  before it touches anything but the net: a second bounce there is
  ``double_bounce``; the ball touching the floor, the other court or anything
  else is ``missed`` (Law 2.10.1.3).
- A serve that touched the net and is then obstructed by the receiver is a
  ``let`` as well (Law 2.9.1.1).
- Striking the ball before it bounced on one's own court while it is over the
  playing surface (or a body touching it there) is ``volley``; beyond the
  table the ball was already out, so the striker's opponent loses (``out``).
- Striking the ball twice in succession is ``double_hit``; a robot's body
  touching the ball is ``body`` (Law 2.10.1.6).
- A rally whose events stop before a decision: the player who had to strike
  the ball did not (``missed``), or, if the ball was still in flight from a
  stroke, the stroke did not land (``out``).

Edges count as part of the court: the world classifies an edge touch as a
court touch and only a touch below the playing surface as the table's side.

Scoring (Laws 2.11 to 2.13): games to 11 with a two-point lead; the serve
changes every two points, and every point from 10:10; the player who served
first in a game receives first in the next; a match is the best of five.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.geometry import ITTF_TABLE, Side, TableGeometry
from robot_tt.core.rules import ITTF_RULES, Rules

COURT = {Side.ROBOT: Surface.ROBOT_COURT, Side.OPPONENT: Surface.OPPONENT_COURT}
RACKET = {Side.ROBOT: Surface.ROBOT_RACKET, Side.OPPONENT: Surface.OPPONENT_RACKET}
REASONS = (
    "bad_serve",
    "own_court",
    "out",
    "double_bounce",
    "missed",
    "volley",
    "double_hit",
    "body",
)

UNFINISHED = "unfinished"
"""The reason of a rally stopped by its time limit while the ball was in play."""

REASON_WORDS = {
    "bad_serve": "served a fault",
    "own_court": "hit the ball onto its own side",
    "out": "hit the ball out",
    "double_bounce": "let the ball bounce twice",
    "missed": "did not return the ball",
    "volley": "struck the ball before it bounced",
    "double_hit": "hit the ball twice",
    "body": "was hit by the ball (body or arm)",
    "let": "a let: the point is replayed",
    UNFINISHED: "unfinished: the rally ran out of time",
}
"""What each of :data:`REASONS` (and a let, an unfinished rally) says the loser did, in
plain words for text output (``--json`` keeps the short names)."""


@dataclass(frozen=True)
class PointResult:
    """How a rally ended.

    Attributes:
        winner: Who won the point (None for a let: replay it).
        reason: One of :data:`REASONS`, or ``"let"``.
        loser: Who lost it (None for a let).
        strokes: Legal strokes played, the serve included.
        time_s: Time of the deciding event (NaN if the events ran out).
    """

    winner: Side | None
    reason: str
    strokes: int
    time_s: float

    @property
    def loser(self) -> Side | None:
        """The side that lost the point."""
        return None if self.winner is None else self.winner.other

    @property
    def let(self) -> bool:
        """The point is replayed."""
        return self.reason == "let"


def _side_of_racket(surface: Surface) -> Side | None:
    if surface is Surface.ROBOT_RACKET:
        return Side.ROBOT
    if surface is Surface.OPPONENT_RACKET:
        return Side.OPPONENT
    return None


def _court_side(surface: Surface) -> Side | None:
    if surface is Surface.ROBOT_COURT:
        return Side.ROBOT
    if surface is Surface.OPPONENT_COURT:
        return Side.OPPONENT
    return None


def decide_rally(
    events: Sequence[ContactEvent],
    server: Side,
    table: TableGeometry = ITTF_TABLE,
) -> PointResult:
    """Decide one rally from its contact events (in time order), starting with the serve.

    The first event must be the server's racket striking the ball (the toss is
    not an event). Events after the deciding one are ignored.
    """

    def lose(side: Side, reason: str, event: ContactEvent | None) -> PointResult:
        return PointResult(side.other, reason, strokes, event.time_s if event else float("nan"))

    def over_table(event: ContactEvent) -> bool:
        return bool(table.on_surface(np.asarray(event.position_world_m)[:2]))

    strokes = 0
    if not events or _side_of_racket(events[0].surface) is not server:
        return lose(server, "bad_serve", events[0] if events else None)
    striker = server
    serving = True
    bounced_own = False  # the serve's bounce on the server's court
    net_on_serve = False
    bounced: Side | None = None  # court the ball bounced on since the last stroke
    strokes = 1
    for event in events[1:]:
        s = event.surface
        receiver = striker.other
        hitter = _side_of_racket(s)
        court = _court_side(s)
        if s is Surface.ROBOT_BODY:
            if bounced is not None:
                # A good return (or serve) touched the robot: if the robot had to strike it,
                # it lost by touching it with its body; otherwise its striker had done well.
                return lose(bounced, "body" if bounced is Side.ROBOT else "missed", event)
            if serving and net_on_serve and bounced_own and striker is not Side.ROBOT:
                return PointResult(None, "let", strokes, event.time_s)  # obstructed let
            if striker is Side.ROBOT or over_table(event):
                return lose(Side.ROBOT, "body", event)
            return lose(striker, "out", event)
        if serving and bounced is None:
            # The serve, before it reaches the receiver's court.
            if court is server:
                if bounced_own:
                    return lose(server, "bad_serve", event)
                bounced_own = True
                continue
            if s is Surface.NET:
                if not bounced_own:
                    return lose(server, "bad_serve", event)
                net_on_serve = True
                continue
            if court is receiver:
                if not bounced_own:
                    return lose(server, "bad_serve", event)
                if net_on_serve:
                    return PointResult(None, "let", strokes, event.time_s)
                bounced = receiver
                serving = False
                continue
            if hitter is receiver:
                if net_on_serve and bounced_own:
                    # A serve that touched the net, obstructed: a let (Law 2.9.1.1).
                    return PointResult(None, "let", strokes, event.time_s)
                if over_table(event):
                    return lose(receiver, "volley", event)
                return lose(server, "bad_serve", event)
            if hitter is server:
                return lose(server, "double_hit", event)
            return lose(server, "bad_serve", event)  # floor or the table's side
        if bounced is None:
            # A return in flight, not yet on a court.
            if s is Surface.NET:
                continue
            if court is receiver:
                bounced = receiver
                continue
            if court is striker:
                return lose(striker, "own_court", event)
            if hitter is receiver:
                if over_table(event):
                    return lose(receiver, "volley", event)
                return lose(striker, "out", event)
            if hitter is striker:
                return lose(striker, "double_hit", event)
            return lose(striker, "out", event)  # floor or the table's side
        # The ball has bounced on the receiver's court: the receiver must strike it now.
        if hitter is receiver:
            striker = receiver
            bounced = None
            strokes += 1
            continue
        if court is receiver:
            return lose(receiver, "double_bounce", event)
        if s is Surface.NET:
            continue  # still in play: the receiver may yet strike it (Law 2.10.1.3)
        # Anything else (the floor, the side, the other court, the striker's racket)
        # touched a good return before the receiver struck it: the striker scores.
        return lose(receiver, "missed", event)
    # The events ran out before a decision.
    if bounced is not None:
        return lose(bounced, "missed", None)
    if serving:
        return lose(server, "bad_serve", None)
    return lose(striker, "out", None)


@dataclass(frozen=True)
class MatchScore:
    """The score of a match, immutable: :meth:`after` gives the next one.

    Attributes:
        first_server: Who served the first point of the match.
        points: Points in the current game, robot's then opponent's.
        games: Games won, robot's then opponent's.
        finished_games: Final point scores of the games played.
        rules: Scoring rules.
    """

    first_server: Side = Side.ROBOT
    points: tuple[int, int] = (0, 0)
    games: tuple[int, int] = (0, 0)
    finished_games: tuple[tuple[int, int], ...] = ()
    rules: Rules = field(default=ITTF_RULES)

    @staticmethod
    def _index(side: Side) -> int:
        return 0 if side is Side.ROBOT else 1

    def points_of(self, side: Side) -> int:
        """Points of a side in the current game."""
        return self.points[self._index(side)]

    def games_of(self, side: Side) -> int:
        """Games a side has won."""
        return self.games[self._index(side)]

    @property
    def match_winner(self) -> Side | None:
        """Who won the match, once it is over."""
        need = self.rules.games_to_win_match
        for side in Side:
            if self.games_of(side) >= need:
                return side
        return None

    @property
    def over(self) -> bool:
        """The match is decided."""
        return self.match_winner is not None

    @property
    def server(self) -> Side:
        """Who serves the next point (Law 2.13)."""
        r = self.rules
        game_first = (
            self.first_server if len(self.finished_games) % 2 == 0 else self.first_server.other
        )
        a, b = self.points
        played = a + b
        deuce_from = 2 * (r.points_to_win_game - 1)
        if played < deuce_from:
            turns = played // r.serves_per_turn
        else:
            turns = (
                deuce_from // r.serves_per_turn
                + (played - deuce_from) // r.serves_per_turn_at_deuce
            )
        return game_first if turns % 2 == 0 else game_first.other

    def after(self, winner: Side) -> MatchScore:
        """The score after ``winner`` won a point."""
        if self.over:
            raise ValueError("the match is already over")
        pts = list(self.points)
        pts[self._index(winner)] += 1
        a, b = pts
        r = self.rules
        if max(a, b) >= r.points_to_win_game and abs(a - b) >= r.min_lead_points:
            games = list(self.games)
            games[self._index(winner)] += 1
            return replace(
                self,
                points=(0, 0),
                games=(games[0], games[1]),
                finished_games=(*self.finished_games, (a, b)),
            )
        return replace(self, points=(a, b))
