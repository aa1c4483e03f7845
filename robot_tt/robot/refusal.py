"""Why the robot's solvers decline a request: one small type for IK, planner and striker.

A solver that cannot do what it is asked for (a target out of reach, a move
that cannot arrive in time, a stroke whose torques are too high) returns a
:class:`Refusal` in place of its result, as Ruckig returns a ``Result``: the
caller tries the next candidate. Exceptions are kept for input that is wrong
(a malformed target) and for faults of the robot's description.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Reason(enum.Enum):
    """Why a request was refused (the values are the names the reports print)."""

    SCREENED = "screened"
    """The cheap pre-check found the blade velocity out of reach or its tilt too steep."""
    NO_SHOT = "no_shot"
    """No ball flight reaches the target (or its spin does not settle)."""
    UNREACHABLE = "unreachable"
    """The blade cannot be put at the hitting point with the wanted normal."""
    TOO_FAST = "too_fast"
    """The joint velocity at the impact is past the limits."""
    LATE = "late"
    """The move cannot arrive in the time left."""
    POSITION_LIMITS = "position_limits"
    """The move would take a joint past its position limits."""
    NO_FOLLOW_THROUGH = "no_follow_through"
    """No brake from the impact back to the ready posture fits the limits."""
    TORQUE = "torque"
    """The move needs more torque than the joints give."""
    TABLE = "table"
    """The racket would come too close to the table."""
    PLANNER_ERROR = "planner_error"
    """Ruckig found the move's input invalid (for this candidate only)."""
    NO_CANDIDATES = "no_candidates"
    """Nothing was asked for (an empty candidate list)."""

    @property
    def words(self) -> str:
        """The reason in plain words, for text output (``--json`` prints its value)."""
        return _WORDS[self]


_WORDS = {
    Reason.SCREENED: "turned away by the quick pre-check",
    Reason.NO_SHOT: "no flight reaches the target",
    Reason.UNREACHABLE: "the blade cannot be put there",
    Reason.TOO_FAST: "more joint speed than the arm has",
    Reason.LATE: "the arm cannot get there in time",
    Reason.POSITION_LIMITS: "a joint would pass its limit",
    Reason.NO_FOLLOW_THROUGH: "no follow-through within the limits",
    Reason.TORQUE: "more torque than the joints have",
    Reason.TABLE: "the racket would touch the table",
    Reason.PLANNER_ERROR: "the motion planner refused the move",
    Reason.NO_CANDIDATES: "nothing to try",
}


@dataclass(frozen=True)
class Refusal:
    """A declined request: its reason and a line of detail for people.

    Attributes:
        reason: Why.
        detail: What exactly (numbers, the joint concerned), for logs and errors.
    """

    reason: Reason
    detail: str = ""

    def __str__(self) -> str:
        return f"{self.reason.value}: {self.detail}" if self.detail else self.reason.value
