"""Reading the opponent's stroke: the spin of the ball it sends, told from its racket.

A receiver does not wait for the ball's flight to show its spin: it reads it
from the server's racket, the way the racket brushes the ball (the paper's
players do; so do the published robot players that watch the opponent's
racket). :class:`StrokeReader` is that sensor: when the opponent's racket
strikes, it reports the spin the ball leaves with, with a Gaussian error on
each axis of ``sigma_radps`` plus ``relative_sigma`` of the spin's magnitude
(a reader tells backspin from topspin and their amount within about a
quarter). The robot's tracker starts the new ball's track from that reading
(:meth:`robot_tt.robot.tracking.BallTracker.expect_spin`); where it sees the
ball still comes from the camera alone.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.robot.tracking import SpinReading
from sim import SimError


@dataclass(frozen=True)
class StrokeReaderConfig:
    """How well the robot reads the opponent's stroke.

    Attributes:
        sigma_radps: Error of the spin read about each axis, rad/s.
        relative_sigma: Extra error per axis, as a share of the spin's magnitude.
    """

    sigma_radps: float = 20.0
    relative_sigma: float = 0.25

    def __post_init__(self) -> None:
        if not (self.sigma_radps > 0.0 and self.relative_sigma >= 0.0):
            raise SimError("a stroke reader's errors must be > 0 (absolute) and >= 0 (relative)")


class StrokeReader:
    """Reads the spin of the opponent's strokes, with its error drawn from ``rng``."""

    def __init__(self, config: StrokeReaderConfig, rng: np.random.Generator) -> None:
        self.config, self._rng = config, rng

    def read(self, spin_world_radps: ArrayLike) -> SpinReading:
        """The reading of a ball that left the racket with this spin."""
        spin = np.asarray(spin_world_radps, dtype=float)
        c = self.config
        sigma = c.sigma_radps + c.relative_sigma * float(np.linalg.norm(spin))
        return SpinReading(spin + self._rng.normal(0.0, sigma, 3), sigma)

    def readings(self, events: Iterable[ContactEvent]) -> list[SpinReading]:
        """The readings of the opponent's strikes among ``events``."""
        return [
            self.read(e.spin_out_world_radps)
            for e in events
            if e.surface is Surface.OPPONENT_RACKET
        ]
