"""Ball tracking from camera detections: an extended Kalman filter on filterpy.

The state is the ball centre, velocity and spin in the world frame, (x, y, z,
vx, vy, vz, wx, wy, wz) in m, m/s and rad/s. A camera does not see spin, but
the filter does not need to: between detections the state is flown with the
full shared ball model (gravity, drag and the Magnus force of its spin)
through the table bounce, so the spin shows in the curvature of the flight
(the Magnus force of 100 rad/s at 5 m/s is about 3 m/s^2) and in how the
bounce turns the velocity (the table's friction acts on the spin). A new
track starts from the mean spin of real rally strokes, with their spread
(:attr:`TrackerConfig.prior_spin_radps`); the spin about the line of flight
gives no Magnus force and stays near that prior. The transition's Jacobian
is taken by central differences over one batch flight; small white
acceleration and spin noise cover what the model leaves out, and extra noise
at a bounce covers the table's contact. Each detection is gated by its
Mahalanobis distance before the update (a gross outlier is rejected, not
averaged in); a non-finite one is rejected outright; gaps are bridged by
prediction, and a track that keeps rejecting detections or has not seen one
for too long starts over. :meth:`BallTracker.predict_crossing` flies the
estimate and its uncertainty (by sigma points) to a hitting plane.

This module is the only one that imports filterpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.core.ball import DEFAULT_BALL_MODEL, BallModel, BallState, rk4_step
from robot_tt.core.flight import PLANE, TIME, fly
from robot_tt.core.geometry import ITTF_TABLE

_N = 9  # state: position, velocity, spin

FloatArray = NDArray[np.float64]


class TrackingError(RobotTTError):
    """The tracker was asked for an estimate it does not have."""


@dataclass(frozen=True)
class TrackerConfig:
    """Noise model and gates of the tracker.

    Attributes:
        measurement_sigma_m: Detection noise per axis (the camera's).
        accel_sigma_mps2: White acceleration noise of the flight (what the
            model leaves out: the sim's and the real air differ a little).
        spin_sigma_radps: Random walk of the spin, rad/s per square root of s.
        bounce_velocity_sigma_mps: Velocity noise added at a table bounce.
        bounce_spin_sigma_radps: Spin noise added at a table bounce, rad/s.
        gate_chi2: Largest squared Mahalanobis distance of a detection that is
            accepted (16.3: 99.9 % of good detections, three degrees of freedom).
        max_rejections: Consecutive rejected detections after which the track
            starts over (the ball was hit or the track is lost).
        max_gap_s: Longest time without a detection before the track starts over.
        init_detections: Detections fitted to start a track.
        model: The ball model of the filter and of its predictions.
        prior_spin_radps: Mean spin of a new track, rad/s, in the ball's path
            frame: about the line of flight, about the horizontal axis across
            it (positive: topspin), about the vertical. The mean over the
            shipped real post-hit states.
        prior_spin_sigma_radps: Their standard deviations, rad/s, same frame.
    """

    measurement_sigma_m: float = 0.003
    accel_sigma_mps2: float = 0.3
    spin_sigma_radps: float = 5.0
    bounce_velocity_sigma_mps: float = 0.05
    bounce_spin_sigma_radps: float = 10.0
    gate_chi2: float = 16.27
    max_rejections: int = 4
    max_gap_s: float = 0.1
    init_detections: int = 3
    model: BallModel = DEFAULT_BALL_MODEL
    prior_spin_radps: tuple[float, float, float] = (-0.9, 36.2, -1.7)
    prior_spin_sigma_radps: tuple[float, float, float] = (26.1, 38.1, 25.7)


@dataclass(frozen=True)
class BallEstimate:
    """The tracked ball at a time.

    Attributes:
        time_s: Time of the estimate, s.
        position_world_m, velocity_world_mps, spin_world_radps: Mean state.
        covariance: (9, 9) covariance of (position, velocity, spin).
    """

    time_s: float
    position_world_m: FloatArray
    velocity_world_mps: FloatArray
    spin_world_radps: FloatArray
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
        bounce_x_m: Where along x each of them is predicted, m (the sign says whose court).
        spin_world_radps: The spin the ball is predicted to have there (rad/s),
            the estimate carried through the table bounce.
    """

    time_s: float
    position_world_m: FloatArray
    velocity_world_mps: FloatArray
    position_covariance: FloatArray
    time_sigma_s: float
    bounces: int
    spin_world_radps: FloatArray
    bounce_x_m: tuple[float, ...] = ()


class BallTracker:
    """Tracks one ball from detections given in capture-time order.

    Args:
        config: Noise model and gates.
    """

    def __init__(self, config: TrackerConfig = TrackerConfig()) -> None:
        self.config = config
        self._kf = KalmanFilter(dim_x=_N, dim_z=3)
        self._kf.H = np.hstack([np.eye(3), np.zeros((3, _N - 3))])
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
        self.bounce_x_m: list[float] = []
        """Where along x each of those bounces was, about (m; the sign says whose court)."""

    # --- state -------------------------------------------------------------------------

    @property
    def tracking(self) -> bool:
        """Whether a track is running (enough detections have been fitted)."""
        return self._time is not None

    @property
    def spin_world_radps(self) -> FloatArray:
        """The estimated spin at the last detection, rad/s (zero without a track)."""
        return np.zeros(3) if self._time is None else self._kf.x[6:, 0].copy()

    def reset(self) -> None:
        """Forget the ball (for example after it was struck)."""
        self._forget()
        self.bounces = 0
        self.bounce_x_m = []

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
        return BallEstimate(t, x[:3], x[3:6], x[6:], p)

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
        if bounced:
            self.bounces += 1
            self.bounce_x_m.append(float(x[0]))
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
        # The fit leaves out drag and the Magnus force (up to about 5 m/s^2 over the span).
        var_v = 2.0 * var_p / max(span, 1e-3) ** 2 + (5.0 * span) ** 2
        spin, spin_cov = self._spin_prior(coef[1])
        self._kf.x = np.concatenate([coef[0], coef[1], spin])[:, None]
        p0 = np.zeros((_N, _N))
        p0[:6, :6] = np.diag([var_p] * 3 + [var_v] * 3)
        p0[6:, 6:] = spin_cov
        self._kf.P = p0
        self._time = t
        self._seed.clear()
        self.accepted += c.init_detections
        return True

    def _spin_prior(self, velocity_world_mps: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Mean and covariance of a new track's spin, from the prior in the path
        frame of a ball with this velocity (rad/s)."""
        c = self.config
        along = np.array([velocity_world_mps[0], velocity_world_mps[1], 0.0])
        length = float(np.linalg.norm(along))
        along = along / length if length > 1e-9 else np.array([1.0, 0.0, 0.0])
        up = np.array([0.0, 0.0, 1.0])
        frame = np.column_stack([along, np.cross(up, along), up])  # path frame to world
        mean = frame @ np.asarray(c.prior_spin_radps, dtype=float)
        cov = frame @ np.diag(np.asarray(c.prior_spin_sigma_radps, dtype=float) ** 2) @ frame.T
        return mean, cov

    def _flight(self, states: FloatArray, dt: float) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Fly (N, 9) states for ``dt``; also whether each bounced on the table."""
        model = self.config.model
        states = states.copy()
        # An update can pull the estimate of a ball that is bouncing down to the table's
        # surface or into it; the flight would then miss the bounce (it looks for the
        # surface being crossed), so such a state starts just above the surface.
        r = model.ball.radius_m
        into = (states[:, 2] < r + 1e-6) & (states[:, 5] < 0.0) & ITTF_TABLE.on_surface(states)
        states[into, 2] = r + 1e-6
        ball = BallState(states[:, :3], states[:, 3:6], states[:, 6:])
        f = fly(ball, model, max_bounces=2, max_time_s=dt, dt_s=min(0.01, max(dt, 1e-4)))
        end = np.hstack([f.end.position_world_m, f.end.velocity_world_mps, f.end.spin_world_radps])
        off = f.outcome != TIME  # beside the table or at the net: fly on without obstacles
        if np.any(off):
            left = dt - f.end_time_s[off]
            p, v = rk4_step(end[off, :3], end[off, 3:6], end[off, 6:], left[:, None], model)
            end[off, :6] = np.hstack([p, v])
        return end, f.bounces > 0

    def _propagate(
        self, x: FloatArray, p: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray, bool]:
        """Mean and covariance after ``dt`` (Jacobian by central differences), and
        whether the mean bounced on the table."""
        if dt <= 0.0:
            return x.copy(), p.copy(), False
        c = self.config
        eps = np.array([1e-4] * 3 + [1e-3] * 3 + [0.1] * 3)
        probes = np.vstack([x, x + np.diag(eps), x - np.diag(eps)])
        out, bounced = self._flight(probes, dt)
        jac = (out[1 : _N + 1] - out[_N + 1 :]).T / (2.0 * eps)
        q = np.zeros((_N, _N))
        block = np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]]) * c.accel_sigma_mps2**2
        q[:6, :6] = np.kron(block, np.eye(3))
        q[6:, 6:] = np.eye(3) * c.spin_sigma_radps**2 * dt
        if bounced[0]:
            q[3:6, 3:6] += np.eye(3) * c.bounce_velocity_sigma_mps**2
            q[6:, 6:] += np.eye(3) * c.bounce_spin_sigma_radps**2
        return out[0], jac @ p @ jac.T + q, bool(bounced[0])

    # --- prediction --------------------------------------------------------------------

    def predict_crossing(
        self,
        x_plane_m: float,
        towards_negative_x: bool = True,
        max_time_s: float = 2.0,
    ) -> Crossing | None:
        """Where the ball will cross ``x = x_plane_m``, from the latest estimate.

        The mean and covariance are carried by 19 sigma points (the unscented
        transform, spin included) through the flight, table bounces included.
        None if no track is running or the mean does not reach the plane.
        """
        if self._time is None:
            return None
        x = self._kf.x[:, 0]
        n = _N
        kappa = 1.0
        root = np.linalg.cholesky((n + kappa) * (self._kf.P + 1e-12 * np.eye(n)))
        points = np.vstack([x, x + root.T, x - root.T])
        weights = np.full(2 * n + 1, 0.5 / (n + kappa))
        weights[0] = kappa / (n + kappa)
        ball = BallState(points[:, :3], points[:, 3:6], points[:, 6:])
        f = fly(
            ball,
            self.config.model,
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
            bounce_x_m=tuple(float(b) for b in f.bounce_position_world_m[0, : f.bounces[0], 0]),
        )
