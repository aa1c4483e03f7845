"""Ball tracking from camera detections: an extended Kalman filter.

The state is the ball centre, velocity and spin in the world frame, (x, y, z,
vx, vy, vz, wx, wy, wz) in m, m/s and rad/s. A camera does not see spin, but
the filter does not need to: between detections the state is flown with the
full shared ball model (gravity, drag and the Magnus force of its spin)
through the table bounce, so the spin shows in the curvature of the flight
(the Magnus force of 100 rad/s at 5 m/s is about 3 m/s^2) and in how the
bounce turns the velocity (the table's friction acts on the spin). A new
track starts from the mean spin of real rally strokes, with their spread
(:attr:`TrackerConfig.prior_spin_radps`), or from the spin read from the
opponent's stroke if the robot read one (:meth:`BallTracker.expect_spin`); the
spin about the line of flight gives no Magnus force and stays near that prior.
The transition and its Jacobian come from
:func:`robot_tt.core.flight.transition_kernel`: the derivative of the
flight's own RK4 steps (the variational equations of drag and Magnus in
velocity and spin), of its bounce times and of the table's
impact, not a finite difference; small white acceleration and spin noise cover
what the model leaves out, and extra noise at a bounce covers the table's
contact. Each detection is gated by its Mahalanobis distance before the
update (a gross outlier is rejected, not averaged in; the update itself is
the Joseph form); a non-finite one is rejected outright; gaps are bridged by
prediction, and a track that keeps rejecting detections or has not seen one
for too long starts over. :meth:`BallTracker.predict_crossings` flies the
estimate and its uncertainty (by sigma points) once past all hitting planes,
recording each crossing on the way.

A detection's whole filter step (flight, Jacobian, covariance, gate and
update) is one compiled call (numba, like the flight it calls): a few
microseconds, at the camera's 200 Hz. The prediction to the hitting planes is an
unscented transform on filterpy's sigma points; this module is the only one
that imports filterpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import JulierSigmaPoints
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.core.ball import DEFAULT_BALL_MODEL, BallModel, BallState
from robot_tt.core.compiled import kernel
from robot_tt.core.flight import fly, kernel_physics, transition_kernel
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
class SpinReading:
    """The spin read from the opponent's stroke (the motion of its racket) as the ball
    leaves it.

    Attributes:
        spin_world_radps: The spin read, rad/s.
        sigma_radps: Its standard deviation about each axis, rad/s.
    """

    spin_world_radps: FloatArray
    sigma_radps: float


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
        position_covariance: (3, 3) covariance of the crossing point, m^2 (NaN for
            a prediction of the mean alone, ``spread=False``).
        time_sigma_s: Standard deviation of the crossing time, s (NaN likewise).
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


# --- the compiled filter step --------------------------------------------------------------

_MAX_BOUNCES = 2  # table bounces a transition flies through (two: within 100 ms, plenty)
_STEP_S = 0.01  # the flight's integration step (fly's)


@kernel
def _sandwich(a, p, q):  # pragma: no cover - compiled
    """``a @ p @ a.T + q`` into ``p`` (9, 9), symmetric by construction; loops, which beat
    BLAS calls at this size."""
    ap = np.empty((_N, _N))
    for i in range(_N):
        for j in range(_N):
            acc = 0.0
            for k in range(_N):
                acc += a[i, k] * p[k, j]
            ap[i, j] = acc
    for i in range(_N):
        for j in range(i, _N):
            acc = q[i, j]
            for k in range(_N):
                acc += ap[i, k] * a[j, k]
            p[i, j] = p[j, i] = acc


@kernel
def _predict_kernel(x, p, dt, physics, surface, noise):  # pragma: no cover - compiled
    """Fly the mean ``x`` (9,) and covariance ``p`` (9, 9) in place for ``dt`` > 0 s;
    returns whether the mean bounced on the table.

    ``surface``: the ball's radius, the table's half length and half width;
    ``noise``: the variances of the acceleration, of the spin's random walk and
    of the velocity and spin at a bounce (:class:`TrackerConfig`).
    """
    # An update can pull the estimate of a ball that is bouncing down to the table's
    # surface or into it; the flight would then miss the bounce (it looks for the
    # surface being crossed), so such a state starts just above the surface.
    r, half_length, half_width = surface
    into = x[2] < r + 1e-6 and x[5] < 0.0 and abs(x[0]) <= half_length
    into = into and abs(x[1]) <= half_width
    if into:
        x[2] = r + 1e-6
    jac = np.empty((9, 9))
    bounced = transition_kernel(x, dt, physics, _MAX_BOUNCES, _STEP_S, jac) > 0
    if into:
        jac[:, 2] = 0.0  # the start's height was replaced: the flight no longer depends on it
    accel_var, spin_var, bounce_velocity_var, bounce_spin_var = noise
    q = np.zeros((9, 9))
    for i in range(3):  # white acceleration (position and velocity), spin random walk
        q[i, i] = dt**3 / 3.0 * accel_var
        q[i, 3 + i] = q[3 + i, i] = dt**2 / 2.0 * accel_var
        q[3 + i, 3 + i] = dt * accel_var + (bounce_velocity_var if bounced else 0.0)
        q[6 + i, 6 + i] = spin_var * dt + (bounce_spin_var if bounced else 0.0)
    _sandwich(jac, p, q)
    return bounced


@kernel
def _update_kernel(x, p, z, variance, gate):  # pragma: no cover - compiled
    """Gate the detection ``z`` (3,) of the position (noise ``variance`` per axis) and,
    if it passes, fuse it into ``x``, ``p`` in place (Joseph form). Returns the squared
    Mahalanobis distance of its innovation and whether it was fused."""
    s = p[:3, :3] + variance * np.eye(3)  # the innovation's covariance, H P H^T + R
    s_inv = np.linalg.inv(s)
    y = z - x[:3]
    d2 = 0.0
    for a in range(3):
        for b in range(3):
            d2 += y[a] * s_inv[a, b] * y[b]
    if d2 > gate:
        return d2, False
    gain = np.zeros((_N, 3))  # K = P H^T S^-1
    for i in range(_N):
        for a in range(3):
            for b in range(3):
                gain[i, a] += p[i, b] * s_inv[b, a]
    keep = np.eye(_N)  # I - K H, with H = [I 0]
    for i in range(_N):
        for a in range(3):
            x[i] += gain[i, a] * y[a]
            keep[i, a] -= gain[i, a]
    noise = variance * (gain @ gain.T)  # K R K^T
    _sandwich(keep, p, noise)
    return d2, True


@kernel
def _step_kernel(x, p, z, dt, physics, surface, noise, variance, gate):  # pragma: no cover
    """One detection: predict to it (:func:`_predict_kernel`), then gate and fuse it
    (:func:`_update_kernel`). Returns whether the mean bounced, the predicted x, and
    the innovation's squared distance and whether it was fused."""
    bounced = _predict_kernel(x, p, dt, physics, surface, noise)
    x_predicted = x[0]
    d2, fused = _update_kernel(x, p, z, variance, gate)
    return bounced, x_predicted, d2, fused


_KAPPA = 1.0  # the sigma points' spread: n + kappa = 10


def _sigma_root(a: FloatArray) -> FloatArray:
    """The upper Cholesky factor U of ``a`` (U^T U = a), with a floor for a covariance
    that has become singular (a filterpy square root: its rows span the sigma points)."""
    return np.linalg.cholesky(a + (_N + _KAPPA) * 1e-12 * np.eye(_N)).T


class BallTracker:
    """Tracks one ball from detections given in capture-time order.

    Args:
        config: Noise model and gates.
    """

    def __init__(self, config: TrackerConfig = TrackerConfig()) -> None:
        self.config = config
        model = config.model
        self._physics = kernel_physics(model, ITTF_TABLE)
        self._surface = (
            float(model.ball.radius_m),
            float(ITTF_TABLE.half_length_m),
            float(ITTF_TABLE.half_width_m),
        )
        self._noise = (
            float(config.accel_sigma_mps2) ** 2,
            float(config.spin_sigma_radps) ** 2,
            float(config.bounce_velocity_sigma_mps) ** 2,
            float(config.bounce_spin_sigma_radps) ** 2,
        )
        self._variance = float(config.measurement_sigma_m) ** 2
        # Julier's symmetric sigma points (kappa 1) carry the estimate to a hitting plane.
        self._sigma = JulierSigmaPoints(_N, kappa=_KAPPA, sqrt_method=_sigma_root)
        self._x = np.zeros(_N)  # mean and covariance of the state at self._time
        self._p = np.zeros((_N, _N))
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
        self._expected_spin: SpinReading | None = None

    # --- state -------------------------------------------------------------------------

    @property
    def tracking(self) -> bool:
        """Whether a track is running (enough detections have been fitted)."""
        return self._time is not None

    @property
    def spin_world_radps(self) -> FloatArray:
        """The estimated spin at the last detection, rad/s (zero without a track)."""
        return np.zeros(3) if self._time is None else self._x[6:].copy()

    def reset(self) -> None:
        """Forget the ball (for example after it was struck)."""
        self._forget()
        self.bounces = 0
        self.bounce_x_m = []
        self._expected_spin = None

    def expect_spin(self, reading: SpinReading) -> None:
        """Start the next track (and any restart of it before the ball's first table
        bounce, which changes the spin) from the spin read from the opponent's
        stroke, with its uncertainty, instead of the prior of real rally strokes.
        A track already running keeps its estimate; :meth:`reset` forgets the reading."""
        self._expected_spin = reading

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
        x = self._x.copy()
        p = self._p.copy()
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
        if (
            z.shape != (3,)
            or not all(map(math.isfinite, z.tolist()))
            or not math.isfinite(capture_time_s)
        ):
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
        if dt > 0.0:
            bounced, x_predicted, _, fused = _step_kernel(
                self._x,
                self._p,
                z,
                dt,
                self._physics,
                self._surface,
                self._noise,
                self._variance,
                c.gate_chi2,
            )
        else:  # the same capture time again: nothing to fly
            bounced, x_predicted = False, 0.0
            fused = _update_kernel(self._x, self._p, z, self._variance, c.gate_chi2)[1]
        self._time = capture_time_s
        if bounced:
            self.bounces += 1
            self.bounce_x_m.append(x_predicted)
        if not fused:
            self.rejected_outliers += 1
            self._rejections += 1
            if self._rejections >= c.max_rejections:
                self._restart()
            return False
        self._rejections = 0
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
        # Least squares p(tau) = p0 + v tau + g tau^2 / 2 about the newest detection: with
        # the fall taken out, a straight line in tau (its normal equations, solved).
        rhs = points.copy()
        rhs[:, 2] += 0.5 * c.model.gravity_mps2 * times**2
        mean_time = float(times.mean())
        offsets = times - mean_time
        spread = float(offsets @ offsets)
        span = float(times.max() - times.min())
        velocity = offsets @ rhs / spread if spread > 0.0 else np.zeros(3)
        position = rhs.mean(axis=0) - mean_time * velocity
        residual = rhs - position - np.outer(times, velocity)
        if float(np.abs(residual).max()) > 6.0 * c.measurement_sigma_m + 0.01:
            self._seed.pop(0)  # an outlier among them: try again with the next detection
            return False
        var_p = c.measurement_sigma_m**2
        # The fit leaves out drag and the Magnus force (up to about 5 m/s^2 over the span).
        var_v = 2.0 * var_p / max(span, 1e-3) ** 2 + (5.0 * span) ** 2
        spin, spin_cov = self._spin_prior(velocity)
        self._x = np.concatenate([position, velocity, spin])
        p0 = np.zeros((_N, _N))
        p0[:3, :3] = np.eye(3) * var_p
        p0[3:6, 3:6] = np.eye(3) * var_v
        p0[6:, 6:] = spin_cov
        self._p = p0
        self._time = t
        self._seed.clear()
        self.accepted += c.init_detections
        return True

    def _spin_prior(self, velocity_world_mps: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Mean and covariance of a new track's spin, from the prior in the path
        frame of a ball with this velocity (rad/s), or the spin read (if any)."""
        c = self.config
        read = self._expected_spin
        if read is not None and self.bounces == 0:
            return np.asarray(read.spin_world_radps, dtype=float).copy(), np.eye(3) * float(
                read.sigma_radps
            ) ** 2
        vx, vy = float(velocity_world_mps[0]), float(velocity_world_mps[1])
        length = math.hypot(vx, vy)
        ax, ay = (vx / length, vy / length) if length > 1e-9 else (1.0, 0.0)
        # Path frame to world: columns along the flight, across it (up x along), up.
        frame = np.array([[ax, -ay, 0.0], [ay, ax, 0.0], [0.0, 0.0, 1.0]])
        mean = frame @ np.asarray(c.prior_spin_radps, dtype=float)
        cov = (frame * np.asarray(c.prior_spin_sigma_radps, dtype=float) ** 2) @ frame.T
        return mean, cov

    def _propagate(
        self, x: FloatArray, p: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray, bool]:
        """Mean and covariance after ``dt`` (Jacobian of the flight, see the module), and
        whether the mean bounced on the table."""
        x, p = np.array(x, dtype=float), np.array(p, dtype=float)
        if dt <= 0.0:
            return x, p, False
        bounced = _predict_kernel(x, p, float(dt), self._physics, self._surface, self._noise)
        return x, p, bool(bounced)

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
        return self.predict_crossings((x_plane_m,), towards_negative_x, max_time_s)[0]

    def predict_crossings(
        self,
        planes_x_m: Sequence[float],
        towards_negative_x: bool = True,
        max_time_s: float = 2.0,
        *,
        spread: bool = True,
    ) -> list[Crossing | None]:
        """:meth:`predict_crossing` of each plane, from one flight of the sigma points
        through them all (each crossing the same to the bit as its own prediction).

        ``spread=False`` flies the mean alone (the first sigma point is the mean, and each
        ball flies on its own, so it is the same to the bit) for a nineteenth of the
        cost: the crossings' covariances and time sigmas are then NaN.
        """
        if self._time is None or not len(planes_x_m):
            return [None] * len(planes_x_m)
        points = self._sigma.sigma_points(self._x, self._p) if spread else self._x[None, :].copy()
        ball = BallState(points[:, :3], points[:, 3:6], points[:, 6:])
        planes = [float(x) for x in planes_x_m]
        # The flight stops at the last plane on the way (in the ball's direction).
        last = min(planes) if towards_negative_x else max(planes)
        f = fly(
            ball,
            self.config.model,
            max_bounces=2,
            stop_x_m=last,
            stop_towards_negative_x=towards_negative_x,
            max_time_s=max_time_s,
            cross_x_m=planes,
        )
        assert f.crossings is not None
        c = f.crossings
        out: list[Crossing | None] = []
        for k in range(len(planes)):
            t = c.time_s[:, k]
            ok = ~np.isnan(t)
            if not ok[0]:  # the mean does not reach the plane
                out.append(None)
                continue
            pos = c.position_world_m[:, k]
            mean_p, mean_t = pos[0], float(t[0])  # the mean's own flight: sigma points can miss
            if spread:
                weights = self._sigma.Wm
                w = np.where(ok, weights, 0.0)
                w = w / w.sum() if w.sum() > 0 else weights
                dp = np.where(ok[:, None], pos - mean_p, 0.0)
                cov = (w[:, None] * dp).T @ dp
                dt = np.where(ok, t - mean_t, 0.0)
                time_sigma = float(np.sqrt(max(float(w @ dt**2), 0.0)))
            else:
                cov, time_sigma = np.full((3, 3), np.nan), float("nan")
            bounces = int(c.bounces[0, k])
            out.append(
                Crossing(
                    time_s=self._time + mean_t,
                    position_world_m=mean_p.copy(),
                    velocity_world_mps=c.velocity_world_mps[0, k].copy(),
                    position_covariance=cov,
                    time_sigma_s=time_sigma,
                    bounces=bounces,
                    spin_world_radps=c.spin_world_radps[0, k].copy(),
                    bounce_x_m=tuple(float(b) for b in f.bounce_position_world_m[0, :bounces, 0]),
                )
            )
        return out
