"""The camera model and the ball tracker against known trajectories."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from robot_tt.core.ball import DEFAULT_BALL_MODEL, BallState, sample_trajectory
from robot_tt.core.flight import PLANE, fly
from robot_tt.robot.tracking import BallTracker, SpinReading, TrackerConfig, TrackingError
from sim import SimError
from sim.camera import PERFECT_CAMERA, Camera, CameraConfig

pytestmark = pytest.mark.unit

SPIN_FREE = DEFAULT_BALL_MODEL.without_spin_effects()
HIT_PLANE_X = -1.6


def incoming(rng: np.random.Generator) -> BallState:
    """A return from the opponent's end that bounces once on the robot's court, then
    reaches the hitting plane (with and without spin)."""
    while True:
        ball = BallState(
            [rng.uniform(1.4, 1.6), rng.uniform(-0.5, 0.5), rng.uniform(0.2, 0.35)],
            [-rng.uniform(5.0, 8.0), rng.uniform(-1.0, 1.0), rng.uniform(0.0, 1.2)],
            [0.0, 0.0, 0.0],
        )
        spun = BallState(ball.position_world_m, ball.velocity_world_mps, [0.0, -80.0, 20.0])
        if all(
            (f := fly(b, m, max_bounces=2, stop_x_m=HIT_PLANE_X)).outcome[0] == PLANE
            and f.bounces[0] == 1
            and f.bounce_position_world_m[0, 0, 0] < 0.0
            for b, m in ((ball, SPIN_FREE), (spun, DEFAULT_BALL_MODEL))
        ):
            return ball


def with_spin_from_the_prior(ball: BallState, rng: np.random.Generator) -> BallState:
    """The ball with a spin drawn from the tracker's prior (real strokes' spread)."""
    c = TrackerConfig()
    v = np.asarray(ball.velocity_world_mps, dtype=float)
    along = np.array([v[0], v[1], 0.0]) / np.hypot(v[0], v[1])
    up = np.array([0.0, 0.0, 1.0])
    frame = np.column_stack([along, np.cross(up, along), up])
    spin = frame @ (
        np.array(c.prior_spin_radps) + np.array(c.prior_spin_sigma_radps) * rng.normal(size=3)
    )
    return BallState(ball.position_world_m, v, spin)


def spun_incoming(rng: np.random.Generator) -> tuple[BallState, float]:
    """An incoming ball with prior spin that bounces once, then reaches the plane;
    and the time of its bounce."""
    while True:
        ball = with_spin_from_the_prior(incoming(rng), rng)
        f = fly(ball, DEFAULT_BALL_MODEL, max_bounces=2, stop_x_m=HIT_PLANE_X)
        if f.outcome[0] == PLANE and f.bounces[0] == 1:
            return ball, float(f.bounce_time_s[0, 0])


def true_crossing(ball: BallState, model=DEFAULT_BALL_MODEL) -> tuple[float, np.ndarray]:  # type: ignore[no-untyped-def]
    f = fly(ball, model, max_bounces=2, stop_x_m=HIT_PLANE_X)
    assert f.outcome[0] == PLANE and f.bounces[0] == 1
    return float(f.end_time_s[0]), f.end.position_world_m[0]


def track(
    ball: BallState,
    camera: CameraConfig,
    rng: np.random.Generator,
    until_s: float,
    model=DEFAULT_BALL_MODEL,  # type: ignore[no-untyped-def]
    tracker: BallTracker | None = None,
) -> BallTracker:
    tracker = tracker or BallTracker(
        TrackerConfig(measurement_sigma_m=max(camera.noise_sigma_m, 1e-4))
    )
    times = np.arange(0.0, until_s, 0.0005)
    positions, _ = sample_trajectory(ball, times, model)
    cam = Camera(camera, rng)
    for t, p in zip(times, positions, strict=True):
        cam.sample(float(t), p)
        for obs in cam.deliver(float(t)):
            tracker.update(obs.capture_time_s, obs.position_world_m)
    return tracker


def test_a_noise_free_camera_converges_to_the_truth(rng: np.random.Generator) -> None:
    # Spinning balls flown with the full model: once the filter has seen the bounce,
    # the prediction of the crossing and of the spin there converge to the truth.
    for _ in range(4):
        ball, t_bounce = spun_incoming(rng)
        t_cross, p_cross = true_crossing(ball)
        tracker = track(ball, PERFECT_CAMERA, rng, 0.5 * (t_bounce + t_cross))
        assert tracker.bounces == 1
        pred = tracker.predict_crossing(HIT_PLANE_X)
        assert pred is not None and pred.bounces == 0  # the bounce is behind it now
        assert np.linalg.norm(pred.position_world_m - p_cross) < 4e-3
        assert abs(pred.time_s - t_cross) < 1e-3
        spin = fly(ball, max_bounces=2, stop_x_m=HIT_PLANE_X).end.spin_world_radps[0]
        assert np.linalg.norm(pred.spin_world_radps - spin) < 15.0
    tracker.reset()
    assert tracker.bounces == 0 and not np.any(tracker.spin_world_radps)


def test_one_prediction_for_several_planes_is_each_planes_own(
    rng: np.random.Generator,
) -> None:
    # The agent predicts all its hitting planes from one flight of the sigma points:
    # each crossing is the one-plane prediction's, to the bit (a plane behind the ball
    # gives None in both).
    planes = (-1.35, -1.45, -1.55, -1.65, 0.5)
    for _ in range(3):
        ball, t_bounce = spun_incoming(rng)
        tracker = track(ball, CameraConfig(), rng, t_bounce - 0.05)
        together = tracker.predict_crossings(planes)
        for x, crossing in zip(planes, together, strict=True):
            alone = tracker.predict_crossing(x)
            assert (crossing is None) == (alone is None)
            if alone is None or crossing is None:
                continue
            assert crossing.time_s == alone.time_s and crossing.bounces == alone.bounces
            assert crossing.bounce_x_m == alone.bounce_x_m
            assert crossing.time_sigma_s == alone.time_sigma_s
            for a, b in (
                (crossing.position_world_m, alone.position_world_m),
                (crossing.velocity_world_mps, alone.velocity_world_mps),
                (crossing.spin_world_radps, alone.spin_world_radps),
                (crossing.position_covariance, alone.position_covariance),
            ):
                assert np.array_equal(a, b)
        assert together[0] is not None and together[-1] is None
    assert tracker.predict_crossings(()) == []


def test_the_mean_alone_is_predicted_to_the_bit_without_its_spread(
    rng: np.random.Generator,
) -> None:
    # A re-plan flies only the mean (spread=False): its crossings must be the full
    # prediction's, bounces included, with no covariance claimed.
    planes = (-1.35, -1.55, 0.5)
    for _ in range(3):
        ball, t_bounce = spun_incoming(rng)
        tracker = track(ball, CameraConfig(), rng, t_bounce - 0.05)
        full = tracker.predict_crossings(planes)
        mean = tracker.predict_crossings(planes, spread=False)
        for a, b in zip(full, mean, strict=True):
            assert (a is None) == (b is None)
            if a is None or b is None:
                continue
            assert (a.time_s, a.bounces, a.bounce_x_m) == (b.time_s, b.bounces, b.bounce_x_m)
            for x, y in (
                (a.position_world_m, b.position_world_m),
                (a.velocity_world_mps, b.velocity_world_mps),
                (a.spin_world_radps, b.spin_world_radps),
            ):
                assert np.array_equal(x, y)
            assert np.isnan(b.position_covariance).all() and np.isnan(b.time_sigma_s)
            assert np.all(np.isfinite(a.position_covariance))


def test_the_spin_is_estimated_from_the_flight(rng: np.random.Generator) -> None:
    # A camera sees no spin, but the Magnus force bends the flight and the table's
    # friction turns the bounce: with the default camera the spin predicted at the
    # plane is far closer to the truth than the prior's guess.
    errors, prior_errors = [], []
    c = TrackerConfig()
    for _ in range(8):
        ball, _ = spun_incoming(rng)
        t_cross, _ = true_crossing(ball)
        tracker = track(ball, CameraConfig(), rng, t_cross - 0.1)
        pred = tracker.predict_crossing(HIT_PLANE_X)
        assert pred is not None
        truth = fly(ball, max_bounces=2, stop_x_m=HIT_PLANE_X).end.spin_world_radps[0]
        v = np.asarray(ball.velocity_world_mps)
        along = np.array([v[0], v[1], 0.0]) / np.hypot(v[0], v[1])
        frame = np.column_stack([along, np.cross([0.0, 0.0, 1.0], along), [0.0, 0.0, 1.0]])
        guess = BallState(ball.position_world_m, v, frame @ np.array(c.prior_spin_radps))
        prior = fly(guess, max_bounces=2, stop_x_m=HIT_PLANE_X).end.spin_world_radps[0]
        errors.append(float(np.linalg.norm(pred.spin_world_radps - truth)))
        prior_errors.append(float(np.linalg.norm(prior - truth)))
    rms, prior_rms = (float(np.sqrt(np.mean(np.square(e)))) for e in (errors, prior_errors))
    assert rms < 20.0 and rms < 0.5 * prior_rms


def test_noise_drops_and_outliers_do_not_derail_it(rng: np.random.Generator) -> None:
    camera = CameraConfig(drop_probability=0.10, outlier_probability=0.05)
    errors = []
    for _ in range(5):
        ball = incoming(rng)
        t_cross, p_cross = true_crossing(ball)
        tracker = track(ball, camera, rng, t_cross - 0.1)  # 100 ms before the plane
        pred = tracker.predict_crossing(HIT_PLANE_X)
        assert pred is not None
        errors.append(float(np.linalg.norm(pred.position_world_m - p_cross)))
        assert tracker.rejected_outliers >= 1
        # The predicted uncertainty is honest: the error is within a few sigmas.
        sigma = float(np.sqrt(np.trace(pred.position_covariance)))
        assert errors[-1] < 4.0 * sigma + 0.005
    assert float(np.sqrt(np.mean(np.square(errors)))) < 0.025


def test_a_ball_with_a_spin_far_from_the_prior_is_still_tracked(
    rng: np.random.Generator,
) -> None:
    errors = []
    for _ in range(4):
        b = incoming(rng)
        ball = BallState(b.position_world_m, b.velocity_world_mps, [0.0, -80.0, 20.0])
        t_cross, p_cross = true_crossing(ball, DEFAULT_BALL_MODEL)
        tracker = track(ball, CameraConfig(), rng, t_cross - 0.1, model=DEFAULT_BALL_MODEL)
        pred = tracker.predict_crossing(HIT_PLANE_X)
        assert pred is not None
        errors.append(float(np.linalg.norm(pred.position_world_m - p_cross)))
    assert max(errors) < 0.03


def test_nan_detections_are_rejected_not_propagated(rng: np.random.Generator) -> None:
    ball = incoming(rng)
    tracker = track(ball, PERFECT_CAMERA, rng, 0.1)
    before = tracker.estimate()
    assert not tracker.update(0.101, [np.nan, 0.0, 0.3])
    assert not tracker.update(0.102, [np.inf, 0.0, 0.3])
    assert not tracker.update(np.nan, [0.0, 0.0, 0.3])
    assert tracker.rejected_nonfinite == 3
    after = tracker.estimate(0.11)
    assert np.all(np.isfinite(after.position_world_m)) and np.all(np.isfinite(after.covariance))
    assert after.time_s > before.time_s


def test_a_long_gap_or_a_struck_ball_restarts_the_track(rng: np.random.Generator) -> None:
    ball = incoming(rng)
    tracker = track(ball, PERFECT_CAMERA, rng, 0.1)
    assert tracker.tracking
    # The ball is struck back: every new detection lies off the predicted path.
    p = tracker.estimate().position_world_m
    for k in range(TrackerConfig().max_rejections):
        tracker.update(0.1 + 0.005 * (k + 1), p + np.array([0.2 + 0.04 * k, 0.0, 0.0]))
    assert tracker.restarts == 1 and not tracker.tracking
    with pytest.raises(TrackingError):
        tracker.estimate()


def test_camera_rate_latency_and_config() -> None:
    cam = Camera(replace(PERFECT_CAMERA, latency_s=0.01), np.random.default_rng(0))
    got = []
    for k in range(200):  # 0.1 s at 0.5 ms
        t = k * 0.0005
        cam.sample(t, [t, 0.0, 0.0])
        got += cam.deliver(t)
    assert len(got) == 18  # frames at 0, 5, ..., 85 ms have arrived by 99.5 ms
    assert all(abs(o.arrival_time_s - o.capture_time_s - 0.01) < 1e-12 for o in got)
    assert all(abs(o.position_world_m[0] - o.capture_time_s) < 1e-9 for o in got)
    for bad in ({"rate_hz": 0.0}, {"drop_probability": 1.5}, {"latency_s": -1.0}):
        with pytest.raises(SimError):
            CameraConfig(**bad)  # type: ignore[arg-type]


def test_a_read_spin_starts_the_track_and_sharpens_an_early_prediction(
    rng: np.random.Generator,
) -> None:
    # A backspin ball far from the prior of rally strokes (topspin): 0.2 s after the
    # strike, before the bounce, a track started from the spin read (with its error)
    # predicts the plane better than one started from the prior.
    errors: dict[bool, list[float]] = {False: [], True: []}
    balls: list[BallState] = []
    while len(balls) < 6:  # slow enough to bounce well inside the court with backspin
        ball = BallState(
            [1.5, rng.uniform(-0.4, 0.4), rng.uniform(0.2, 0.35)],
            [-rng.uniform(4.0, 5.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5)],
            [0.0, 120.0, 0.0],
        )
        f = fly(ball, DEFAULT_BALL_MODEL, max_bounces=2, stop_x_m=HIT_PLANE_X)
        bounce_x = f.bounce_position_world_m[0, 0, 0]
        if f.outcome[0] == PLANE and f.bounces[0] == 1 and -1.1 < bounce_x < -0.3:
            balls.append(ball)
    for ball in balls:
        _, p_cross = true_crossing(ball, DEFAULT_BALL_MODEL)
        read = SpinReading(np.array([0.0, 120.0, 0.0]) + rng.normal(0.0, 40.0, 3), 40.0)
        for reads in (False, True):
            tracker = BallTracker()
            if reads:
                tracker.expect_spin(read)
            tracker = track(ball, CameraConfig(), rng, 0.2, tracker=tracker)
            pred = tracker.predict_crossing(HIT_PLANE_X)  # None: into the net, it thinks
            miss = 1.0 if pred is None else float(np.linalg.norm(pred.position_world_m - p_cross))
            errors[reads].append(miss)
    assert np.median(errors[True]) < 0.5 * np.median(errors[False])
    seeded = BallTracker()  # its track starts from the reading's spin and spread
    seeded.expect_spin(read)
    start = track(balls[-1], CameraConfig(), rng, 0.06, tracker=seeded).estimate()
    assert np.allclose(np.diag(start.covariance)[6:], 40.0**2, rtol=0.1)
    tracker.reset()  # a new ball: the reading is forgotten, the prior is back
    again = track(ball, CameraConfig(), rng, 0.06, tracker=tracker).estimate()
    prior = np.array(TrackerConfig().prior_spin_sigma_radps) ** 2
    assert np.allclose(np.sort(np.diag(again.covariance)[6:]), np.sort(prior), rtol=0.5)
