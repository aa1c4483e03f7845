"""Constants of the ITTF Laws of Table Tennis that the referee and the players use.

Sources: ITTF Handbook, Laws 2.6 (service), 2.11 (a game), 2.12 (a match),
2.13 (order of serving).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Rules:
    """Scoring and service rules.

    Attributes:
        points_to_win_game: A game is won by the first player to reach this
            many points (law 2.11) ...
        min_lead_points: ... with at least this lead; from ``points_to_win_game
            - 1`` all, play goes on until one player leads by this many.
        serves_per_turn: Each player serves this many points in turn
            (law 2.13.3) ...
        serves_per_turn_at_deuce: ... and this many once both players have
            ``points_to_win_game - 1`` points.
        games_per_match: A match is the best of this many games (law 2.12).
        min_toss_height_m: The server projects the ball at least this high
            (law 2.6.2).
    """

    points_to_win_game: int = 11
    min_lead_points: int = 2
    serves_per_turn: int = 2
    serves_per_turn_at_deuce: int = 1
    games_per_match: int = 5
    min_toss_height_m: float = 0.16

    @property
    def games_to_win_match(self) -> int:
        """Games needed to win a match: a majority of ``games_per_match``."""
        return self.games_per_match // 2 + 1


ITTF_RULES = Rules()
