"""Ball tracking from camera detections: an extended Kalman filter on filterpy.

The state is the ball centre and velocity in the world frame, (x, y, z, vx,
vy, vz) in m and m/s. Between detections it is flown with the shared ball
model without spin (:meth:`robot_tt.ball.BallModel.without_spin_effects`: a
camera does not see spin), through the table bounce; the spin the model
leaves out is covered by white acceleration noise in flight and by extra
velocity noise at a bounce. The transition's Jacobian is taken by central
differences over one batch flight. Each detection is gated by its Mahalanobis
distance before the update (a gross outlier is rejected, not averaged in); a
non-finite one is rejected outright; gaps are bridged by prediction, and a
track that keeps rejecting detections or has not seen one for too long
starts over. :meth:`BallTracker.predict_crossing` flies the estimate and its
uncertainty (by sigma points) to a hitting plane with the full model. The
camera cannot see spin, but two things about it are known: an incoming ball
carries on average the topspin of real rally strokes
(:attr:`TrackerConfig.prior_topspin_radps`), and the table bounce adds to it
(a fast ball leaves the table with 100 rad/s or more of topspin). The filter
bounces the ball with that spin (its flight between detections stays
without Magnus force: the process noise covers it), and the prediction flies
that spin on to the plane with the Magnus force. What a particular ball's
spin differs from that stays unseen.

This module is the only one that imports filterpy.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.ball import DEFAULT_BALL_MODEL, BallModel, BallState, rk4_step
from robot_tt.flight import PLANE, TIME, fly

FloatArray = NDArray[np.float64]


class TrackingError(RobotTTError):
    """The tracker was asked for an estimate it does not have."""


@dataclass(frozen=True)
class TrackerConfig:
    """Noise model and gates of the tracker.

    Attributes:
        measurement_sigma_m: Detection noise per axis (the camera's).
        accel_sigma_mps2: White acceleration noise of the flight, for the
            unmodelled Magnus force (chosen on simulated tracks: larger values
            follow spinning balls no better and make the velocity noisier).
        bounce_velocity_sigma_mps: Velocity noise added at a table bounce
            (the unknown spin changes the bounce).
        gate_chi2: Largest squared Mahalanobis distance of a detection that is
            accepted (16.3: 99.9 % of good detections, three degrees of freedom).
        max_rejections: Consecutive rejected detections after which the track
            starts over (the ball was hit or the track is lost).
        max_gap_s: Longest time without a detection before the track starts over.
        init_detections: Detections fitted to start a track.
        model: The filter's flight model between detections (without the Magnus
            force; the spin still acts at a table bounce).
        prediction_model: The model of :meth:`BallTracker.predict_crossing`
            (with spin: the spin of a bounce is predictable).
        prior_topspin_radps: Topspin assumed for an incoming ball before its
            bounce, rad/s, about the horizontal axis across its path: the mean
            over the shipped real post-hit states (36 rad/s, standard deviation
            38; their mean sidespin is under 2 rad/s). Against a zero prior it
            cuts the error of the spin predicted at the hitting plane from 43
            to 30 rad/s RMS and of the height there from 6 to 4 cm.
    """

    measurement_sigma_m: float = 0.003
    accel_sigma_mps2: float = 1.0
    bounce_velocity_sigma_mps: float = 0.3
    gate_chi2: float = 16.27
    max_rejections: int = 4
    max_gap_s: float = 0.1
    init_detections: int = 3
    model: BallModel = field(default_factory=DEFAULT_BALL_MODEL.without_spin_effects)
    prediction_model: BallModel = DEFAULT_BALL_MODEL
    prior_topspin_radps: float = 36.0


@dataclass(frozen=True)
class BallEstimate:
    """The tracked ball at a time.

    Attributes:
        time_s: Time of the estimate, s.
        position_world_m, velocity_world_mps: Mean state.
        covariance: (6, 6) covariance of (position, velocity).
    """

    time_s: float
    position_world_m: FloatArray
    velocity_world_mps: FloatArray
    covariance: FloatArray


@dataclass(frozen=True)
class Crossing:
    """Where and when the tracked ball is predicted to cross a hitting plane.

    Attributes:
        time_s: Predicted crossing time, s (absolute).
        position_world_m, velocity_world_mps: Predicted ball state there.
        position_covariance: (3, 3) covariance of the crossing point, m^2.
        time_sigma_s: Standard deviation of the crossing time, s.
        bounces: Table bounces predicted before the plane.
        spin_world_radps: The spin the ball is predicted to have there (rad/s):
            the prior topspin carried through the table bounce, the part of its
            real spin that can be predicted without seeing it.
    """

    time_s: float
    position_world_m: FloatArray
    velocity_world_mps: FloatArray
    position_covariance: FloatArray
    time_sigma_s: float
    bounces: int
    spin_world_radps: FloatArray


class BallTracker:
    """Tracks one ball from detections given in capture-time order.

    Args:
        config: Noise model and gates.
    """

    def __init__(self, config: TrackerConfig = TrackerConfig()) -> None:
        self.config = config
        self._kf = KalmanFilter(dim_x=6, dim_z=3)
        self._kf.H = np.hstack([np.eye(3), np.zeros((3, 3))])
        self._kf.R = np.eye(3) * config.measurement_sigma_m**2
        self._time: float | None = None
        self._seed: list[tuple[float, FloatArray]] = []
        self._rejections = 0
        self.accepted = 0
        """Detections used."""
        self.rejected_outliers = 0
        """Detections rejected by the gate."""
        self.rejected_nonfinite = 0
        """Detections with a NaN or infinite coordinate, rejected."""
        self.restarts = 0
        """Times the track started over."""
        self.bounces = 0
        """Table bounces the track has gone through since the last :meth:`reset`."""
        self.spin_world_radps = np.zeros(3)
        """The spin its last bounce gave the ball (rad/s; zero before a bounce)."""

    # --- state -------------------------------------------------------------------------

    @property
    def tracking(self) -> bool:
        """Whether a track is running (enough detections have been fitted)."""
        return self._time is not None

    def reset(self) -> None:
        """Forget the ball (for example after it was struck)."""
        self._forget()
        self.bounces = 0
        self.spin_world_radps = np.zeros(3)

    def _forget(self) -> None:
        self._time = None
        self._seed.clear()
        self._rejections = 0

    def estimate(self, time_s: float | None = None) -> BallEstimate:
        """The ball now (``time_s``; default the last detection's time).

        Raises:
            TrackingError: if no track is running.
        """
        if self._time is None:
            raise TrackingError("no ball is being tracked yet")
        x = self._kf.x[:, 0].copy()
        p = self._kf.P.copy()
        t = self._time
        if time_s is not None and time_s > t:
            x, p, _ = self._propagate(x, p, time_s - t)
            t = time_s
        return BallEstimate(t, x[:3], x[3:], p)

    # --- filtering ---------------------------------------------------------------------

    def update(self, capture_time_s: float, position_world_m: ArrayLike) -> bool:
        """Fuse one detection; returns whether it was used.

        A detection with a non-finite coordinate, one older than the track,
        or one outside the gate is rejected (and counted).
        """
        z = np.asarray(position_world_m, dtype=float).reshape(-1)
        if z.shape != (3,) or not np.all(np.isfinite(z)) or not np.isfinite(capture_time_s):
            self.rejected_nonfinite += 1
            return False
        c = self.config
        if self._time is None:
            return self._seed_track(capture_time_s, z)
        dt = capture_time_s - self._time
        if dt < 0.0:
            self.rejected_outliers += 1  # out of order: the track is already past it
            return False
        if dt > c.max_gap_s:
            self._restart()
            return self._seed_track(capture_time_s, z)
        x, p, bounced = self._propagate(self._kf.x[:, 0], self._kf.P, dt)
        if bounced is not None:
            self.bounces += 1
            self.spin_world_radps = bounced
        innovation = z - x[:3]
        s = p[:3, :3] + self._kf.R
        d2 = float(innovation @ np.linalg.solve(s, innovation))
        self._kf.x, self._kf.P, self._time = x[:, None], p, capture_time_s
        if d2 > c.gate_chi2:
            self.rejected_outliers += 1
            self._rejections += 1
            if self._rejections >= c.max_rejections:
                self._restart()
            return False
        self._rejections = 0
        self._kf.update(z)
        self.accepted += 1
        return True

    def _restart(self) -> None:
        self.restarts += 1
        self._forget()  # the same ball: its bounces so far still count

    def _seed_track(self, t: float, z: FloatArray) -> bool:
        """Collect detections and start a track from a fit of the last few."""
        c = self.config
        self._seed = [(ts, zs) for ts, zs in self._seed if t - ts <= c.max_gap_s]
        self._seed.append((t, z))
        if len(self._seed) < c.init_detections:
            return True
        times = np.array([ts for ts, _ in self._seed]) - t
        points = np.array([zs for _, zs in self._seed])
        g = np.array([0.0, 0.0, -c.model.gravity_mps2])
        # Least squares p(tau) = p0 + v tau + g tau^2 / 2 about the newest detection.
        a = np.column_stack([np.ones_like(times), times])
        rhs = points - 0.5 * np.outer(times**2, g)
        coef, *_ = np.linalg.lstsq(a, rhs, rcond=None)
        residual = rhs - a @ coef
        if float(np.max(np.abs(residual))) > 6.0 * c.measurement_sigma_m + 0.01:
            self._seed.pop(0)  # an outlier among them: try again with the next detection
            return False
        span = float(times.max() - times.min())
        var_p = c.measurement_sigma_m**2
        var_v = 2.0 * var_p / max(span, 1e-3) ** 2 + (c.accel_sigma_mps2 * span) ** 2
        self._kf.x = np.concatenate([coef[0], coef[1]])[:, None]
        self._kf.P = np.diag([var_p] * 3 + [var_v] * 3)
        self._time = t
        self._seed.clear()
        self.accepted += c.init_detections
        return True

    def _spin_for(self, velocities: FloatArray) -> FloatArray:
        """(N, 3) spins for balls at these velocities: the prior topspin before the
        track's bounce, the bounce's spin after it."""
        if self.bounces:
            return np.tile(self.spin_world_radps, (velocities.shape[0], 1))
        across = np.cross(np.array([0.0, 0.0, 1.0]), velocities)
        length = np.linalg.norm(across, axis=1, keepdims=True)
        return self.config.prior_topspin_radps * across / np.maximum(length, 1e-9)

    def _flight(
        self, states: FloatArray, dt: float
    ) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
        """Fly (N, 6) states for ``dt``; also whether each bounced on the table, and
        the spin of each after its bounce (zero without one)."""
        model = self.config.model
        ball = BallState(states[:, :3], states[:, 3:], self._spin_for(states[:, 3:]))
        f = fly(ball, model, max_bounces=2, max_time_s=dt, dt_s=min(0.01, max(dt, 1e-4)))
        end = np.hstack([f.end.position_world_m, f.end.velocity_world_mps])
        off = f.outcome != TIME  # beside the table or at the net: fly on without obstacles
        if np.any(off):
            left = dt - f.end_time_s[off]
            p, v = end[off, :3], end[off, 3:]
            p, v = rk4_step(p, v, np.zeros_like(p), left[:, None], model)
            end[off] = np.hstack([p, v])
        return end, f.bounces > 0, f.end.spin_world_radps

    def _propagate(
        self, x: FloatArray, p: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        """Mean and covariance after ``dt`` (Jacobian by central differences), and
        the spin of the mean's table bounce (None if it did not bounce)."""
        if dt <= 0.0:
            return x.copy(), p.copy(), None
        eps = np.array([1e-4] * 3 + [1e-3] * 3)
        probes = np.vstack([x, x + np.diag(eps), x - np.diag(eps)])
        out, bounced, spin = self._flight(probes, dt)
        jac = (out[1:7] - out[7:13]).T / (2.0 * eps)
        q = self.config.accel_sigma_mps2**2
        block = np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]]) * q
        big_q = np.kron(block, np.eye(3))
        if bounced[0]:
            big_q[3:, 3:] += np.eye(3) * self.config.bounce_velocity_sigma_mps**2
        return out[0], jac @ p @ jac.T + big_q, (spin[0].copy() if bounced[0] else None)

    # --- prediction --------------------------------------------------------------------

    def predict_crossing(
        self,
        x_plane_m: float,
        towards_negative_x: bool = True,
        max_time_s: float = 2.0,
    ) -> Crossing | None:
        """Where the ball will cross ``x = x_plane_m``, from the latest estimate.

        The mean and covariance are carried by 13 sigma points (the unscented
        transform) through the flight, table bounces included. None if no
        track is running or the mean does not reach the plane.
        """
        if self._time is None:
            return None
        x = self._kf.x[:, 0]
        n = 6
        kappa = 3.0 - n
        root = np.linalg.cholesky((n + kappa) * (self._kf.P + 1e-12 * np.eye(n)))
        points = np.vstack([x, x + root.T, x - root.T])
        weights = np.full(2 * n + 1, 0.5 / (n + kappa))
        weights[0] = kappa / (n + kappa)
        ball = BallState(points[:, :3], points[:, 3:], self._spin_for(points[:, 3:]))
        f = fly(
            ball,
            self.config.prediction_model,
            max_bounces=2,
            stop_x_m=x_plane_m,
            stop_towards_negative_x=towards_negative_x,
            max_time_s=max_time_s,
        )
        if f.outcome[0] != PLANE:
            return None
        ok = f.outcome == PLANE
        w = np.where(ok, weights, 0.0)
        w = w / w.sum() if w.sum() > 0 else weights
        pos, vel, t = f.end.position_world_m, f.end.velocity_world_mps, f.end_time_s
        mean_p, mean_t = pos[0], float(t[0])  # the mean's own flight: sigma points can miss
        dp = np.where(ok[:, None], pos - mean_p, 0.0)
        cov = (w[:, None] * dp).T @ dp
        dt = np.where(ok, t - mean_t, 0.0)
        return Crossing(
            time_s=self._time + mean_t,
            position_world_m=mean_p.copy(),
            velocity_world_mps=vel[0].copy(),
            position_covariance=cov,
            time_sigma_s=float(np.sqrt(max(float(w @ dt**2), 0.0))),
            bounces=int(f.bounces[0]),
            spin_world_radps=f.end.spin_world_radps[0].copy(),
        )
