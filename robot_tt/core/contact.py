"""Contact events of the ball, shared by the ball model, the simulator and the referee."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


class Surface(enum.StrEnum):
    """What the ball touched.

    ``ROBOT_COURT`` and ``OPPONENT_COURT`` are the two halves of the playing
    surface, edges included (x < 0 and x > 0); ``TABLE_SIDE`` is the vertical
    side of the table top below the edge, which does not count as the court.
    """

    ROBOT_COURT = "robot_court"
    OPPONENT_COURT = "opponent_court"
    TABLE_SIDE = "table_side"
    NET = "net"
    FLOOR = "floor"
    ROBOT_RACKET = "robot_racket"
    OPPONENT_RACKET = "opponent_racket"
    ROBOT_BODY = "robot_body"

    @property
    def is_court(self) -> bool:
        """True for the two halves of the playing surface."""
        return self in (Surface.ROBOT_COURT, Surface.OPPONENT_COURT)

    @property
    def is_racket(self) -> bool:
        """True for either player's racket."""
        return self in (Surface.ROBOT_RACKET, Surface.OPPONENT_RACKET)


@dataclass(frozen=True, eq=False)
class ContactEvent:
    """One impact of the ball, resolved at the instant of contact.

    Attributes:
        time_s: Time of the contact, in seconds on the caller's clock.
        surface: What the ball touched.
        position_world_m: Ball centre at contact, shape (3,).
        normal_world: Unit contact normal, pointing from the surface to the ball.
        velocity_in_world_mps: Ball velocity just before the impact.
        velocity_out_world_mps: Ball velocity just after the impact.
        spin_in_world_radps: Ball angular velocity just before the impact.
        spin_out_world_radps: Ball angular velocity just after the impact.
    """

    time_s: float
    surface: Surface
    position_world_m: NDArray[np.float64]
    normal_world: NDArray[np.float64]
    velocity_in_world_mps: NDArray[np.float64]
    velocity_out_world_mps: NDArray[np.float64]
    spin_in_world_radps: NDArray[np.float64]
    spin_out_world_radps: NDArray[np.float64]

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready dictionary (lists of floats for the vectors)."""
        vectors = (
            "position_world_m",
            "normal_world",
            "velocity_in_world_mps",
            "velocity_out_world_mps",
            "spin_in_world_radps",
            "spin_out_world_radps",
        )
        return {
            "time_s": self.time_s,
            "surface": self.surface.value,
            **{k: [float(c) for c in getattr(self, k)] for k in vectors},
        }


def classify_table_contact(
    position_world_m: NDArray[np.float64], tolerance_m: float = 1e-3
) -> Surface:
    """Court or side of the table for a contact of the ball centre at ``position_world_m``.

    A ball touching the table from above (its centre above the playing surface)
    touches a court, the edges included; a ball whose centre is below the
    playing surface can only touch the side.
    """
    if position_world_m[2] < -tolerance_m:
        return Surface.TABLE_SIDE
    return Surface.ROBOT_COURT if position_world_m[0] < 0.0 else Surface.OPPONENT_COURT
