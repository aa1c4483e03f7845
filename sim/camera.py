"""A ball camera: the ball centre sampled at a fixed rate, noisy, late, sometimes missing or wrong.

Defaults: robot table tennis systems sample the ball at 125
to 200 Hz with multi-camera position errors of 2 to 7 mm and 10 to 20 ms of
latency; here 200 Hz, 3 mm per axis, 10 ms, 2 % dropped frames and 0.5 %
gross outliers (a detection 0.3 m off, as a reflection or the racket's edge
would give). The camera sees the ball through the simulator's state only;
whoever tracks the ball sees only its observations.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim import SimError

if TYPE_CHECKING:
    from sim.world import TableWorld

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CameraConfig:
    """Sampling, noise and failure rates of the ball camera.

    Attributes:
        rate_hz: Frames per second.
        noise_sigma_m: Standard deviation of the position error per axis.
        latency_s: Delay from a frame's capture to its delivery.
        drop_probability: Chance that a frame gives no detection.
        outlier_probability: Chance that a detection is a gross outlier.
        outlier_sigma_m: Standard deviation of an outlier's error per axis.
    """

    rate_hz: float = 200.0
    noise_sigma_m: float = 0.003
    latency_s: float = 0.010
    drop_probability: float = 0.02
    outlier_probability: float = 0.005
    outlier_sigma_m: float = 0.3

    def __post_init__(self) -> None:
        if not self.rate_hz > 0.0:
            raise SimError(f"rate_hz must be positive, got {self.rate_hz}")
        if self.noise_sigma_m < 0.0 or self.latency_s < 0.0 or self.outlier_sigma_m < 0.0:
            raise SimError("camera noise, latency and outlier size must be non-negative")
        for p in (self.drop_probability, self.outlier_probability):
            if not 0.0 <= p <= 1.0:
                raise SimError(f"probabilities must lie in [0, 1], got {p}")


PERFECT_CAMERA = CameraConfig(
    noise_sigma_m=0.0, latency_s=0.0, drop_probability=0.0, outlier_probability=0.0
)
"""A camera without noise, latency, drops or outliers (for checks)."""


@dataclass(frozen=True)
class BallObservation:
    """One detection of the ball.

    Attributes:
        capture_time_s: When the frame was taken (simulation clock), s.
        arrival_time_s: When it reaches the tracker, s.
        position_world_m: Measured ball centre, m.
    """

    capture_time_s: float
    arrival_time_s: float
    position_world_m: FloatArray


class Camera:
    """Samples the ball at its frame times and delivers the detections after its latency.

    Args:
        config: Rates and noise.
        rng: The generator for noise, drops and outliers (pass the match's).
        start_time_s: Time of the first frame.
    """

    def __init__(
        self, config: CameraConfig, rng: np.random.Generator, start_time_s: float = 0.0
    ) -> None:
        self.config = config
        self._rng = rng
        self._period = 1.0 / config.rate_hz
        self._next_frame = start_time_s
        self._pending: deque[BallObservation] = deque()

    def sample(self, time_s: float, ball_position_world_m: ArrayLike) -> None:
        """Take the frames due by ``time_s`` (call at every look at the world).

        A frame due since the last call takes the given position: the caller
        looks at the world at every frame time (:func:`check_camera_sync`).
        """
        c = self.config
        p = np.asarray(ball_position_world_m, dtype=float)
        while self._next_frame <= time_s + 1e-12:
            t = self._next_frame
            self._next_frame += self._period
            if self._rng.random() < c.drop_probability:
                continue
            sigma = c.outlier_sigma_m if self._rng.random() < c.outlier_probability else None
            error = self._rng.normal(0.0, sigma if sigma is not None else c.noise_sigma_m, 3)
            self._pending.append(BallObservation(t, t + c.latency_s, p + error))

    def deliver(self, time_s: float) -> list[BallObservation]:
        """The detections that have arrived by ``time_s``, oldest first."""
        out = []
        while self._pending and self._pending[0].arrival_time_s <= time_s + 1e-12:
            out.append(self._pending.popleft())
        return out


def check_camera_sync(config: CameraConfig, world: TableWorld) -> None:
    """Refuse a camera whose frames would fall between the world's sync points (its frame
    period must be a whole number of ``world.config.sync_period_s``)."""
    period, sync = 1.0 / config.rate_hz, world.config.sync_period_s
    if abs(period / sync - round(period / sync)) > 1e-6 or round(period / sync) < 1:
        raise SimError(
            f"the camera's frame period ({period * 1000:g} ms) must be a whole number of "
            f"the world's sync period ({sync * 1000:g} ms)"
        )
