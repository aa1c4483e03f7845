"""Speed figures, each beside the baseline that gives it meaning, measured in the same run.

Run by hand (``robot-tt bench``), never as a timed test: machines are shared
and noisy, and only the ratios to the same run's baselines carry over.

- Real-time factor of play with the robot in the loop (simulated seconds per
  wall second over a few points against the scripted opponent), beside the
  bare MuJoCo step rate of the same scene (``mj_step`` alone, as a real-time
  factor at the 0.5 ms step) and the world's step (``mj_step`` plus the
  ball's contact events and aerodynamics) without a robot controller.
- Decision latency (p50, p99 of tracking-to-plan wall time per decision in
  that play), beside the re-planning period it has to fit in.
- Tracker update cost per camera detection, beside the camera's frame period.
- Each IRL method's time on 10,000 synthetic strokes, beside the time to
  compute the reward features of those strokes once (``rallies_of``).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from robot_tt.core.ball import BallState, sample_trajectory
from robot_tt.robot.agent import AgentConfig
from robot_tt.robot.tracking import BallTracker, TrackerConfig
from sim.camera import Camera, CameraConfig


def _bare_step_rate(steps: int) -> tuple[float, float, float]:
    """(mj_step steps/s, world steps/s, step s) of the robot scene with a ball in flight."""
    from sim.robot import robot_world

    world, _ = robot_world()
    ball = BallState([1.4, 0.1, 0.3], [-5.0, 0.2, 1.0], [0.0, -50.0, 0.0])
    world.launch_ball(ball)
    start = time.perf_counter()
    world.bare_steps(steps)
    raw = steps / (time.perf_counter() - start)
    world.launch_ball(ball)
    start = time.perf_counter()
    for _ in range(steps):
        world.step()
    stepped = steps / (time.perf_counter() - start)
    return raw, stepped, world.timestep_s


def _play(points: int, seed: int) -> tuple[float, float, list[float]]:
    """(simulated s, wall s, decision times in ms) of ``points`` points with the robot."""
    from robot_tt.core.geometry import Side
    from sim.rally import play_rally
    from sim.scenario import robot_vs_opponent
    from strategy.weights import DEFAULT, resolve_weights

    setup = robot_vs_opponent(resolve_weights(DEFAULT)[0], "nice")
    rng = np.random.default_rng(seed)
    simulated = 0.0
    start = time.perf_counter()
    for k in range(points):
        server = Side.ROBOT if k % 2 == 0 else Side.OPPONENT
        simulated += play_rally(setup.world, setup.players, server, rng).duration_s
    return simulated, time.perf_counter() - start, list(setup.robot.stats.decision_ms)


def _tracker_cost(detections: int, seed: int) -> tuple[float, float]:
    """(s per tracker update, camera frame period s)."""
    camera = CameraConfig()
    rng = np.random.default_rng(seed)
    period = 1.0 / camera.rate_hz
    ball = BallState([1.4, 0.1, 0.3], [-6.0, 0.2, 0.5], [0.0, -50.0, 0.0])
    times = np.arange(0.0, 0.45, 0.0005)
    positions, _ = sample_trajectory(ball, times)
    observations = []
    cam = Camera(camera, rng)
    for t, p in zip(times, positions, strict=True):
        cam.sample(float(t), p)
        observations += cam.deliver(float(t))
    total, count = 0.0, 0
    while count < detections:
        tracker = BallTracker(TrackerConfig(measurement_sigma_m=camera.noise_sigma_m))
        start = time.perf_counter()
        for obs in observations:
            tracker.update(obs.capture_time_s, obs.position_world_m)
        total += time.perf_counter() - start
        count += len(observations)
    return total / count, period


def _irl_times(strokes: int, seed: int) -> IrlTimes:
    from strategy.demos import rallies_of
    from strategy.irl import METHODS, learn
    from strategy.synthetic import paper_like_players, synthesise

    rng = np.random.default_rng(seed)
    players, expert = paper_like_players(rng)
    demos = synthesise(players, expert, max(1, round(strokes / (len(players) * 3))), rng)
    start = time.perf_counter()
    rallies = rallies_of(demos)  # every stroke's 20 reward features, computed once
    features_once_s = time.perf_counter() - start
    method_s: dict[str, float] = {}
    for method in METHODS:
        start = time.perf_counter()
        learn(rallies, expert.name, method)
        method_s[method] = time.perf_counter() - start
    return IrlTimes(
        strokes=len(demos),
        features_once_s=round(features_once_s, 4),
        method_s={m: round(v, 4) for m, v in method_s.items()},
    )


@dataclass(frozen=True)
class RealTimeFactor:
    """Simulated seconds per wall second, with the robot and without (baselines)."""

    robot_in_the_loop: float
    bare_mujoco_step: float
    world_step_without_robot_control: float
    points: int
    simulated_s: float
    wall_s: float


@dataclass(frozen=True)
class DecisionLatency:
    """Decision times of the robot's play, ms, beside its re-planning period."""

    p50: float
    p99: float
    count: int
    replan_period_ms: float


@dataclass(frozen=True)
class TrackerCost:
    """The tracker's cost per camera detection beside the camera's frame period, us."""

    per_detection: float
    camera_period_us: float


@dataclass(frozen=True)
class IrlTimes:
    """Each IRL method's seconds on ``strokes`` synthetic strokes, beside computing
    their features once."""

    strokes: int
    features_once_s: float
    method_s: dict[str, float]

    def to_dict(self) -> dict[str, float]:
        return {
            "strokes": float(self.strokes),
            "features_once_s": self.features_once_s,
            **{f"{m}_s": v for m, v in self.method_s.items()},
        }


@dataclass(frozen=True)
class BenchReport:
    """Every figure of the module's list (``robot-tt bench``)."""

    real_time_factor: RealTimeFactor
    decision_ms: DecisionLatency
    tracker_update_us: TrackerCost
    irl_s_on_10000_strokes: IrlTimes

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt bench --json`` object."""
        return {
            "real_time_factor": asdict(self.real_time_factor),
            "decision_ms": asdict(self.decision_ms),
            "tracker_update_us": asdict(self.tracker_update_us),
            "irl_s_on_10000_strokes": self.irl_s_on_10000_strokes.to_dict(),
        }


def run_bench(points: int = 6, seed: int = 0, steps: int = 20000) -> BenchReport:
    """Every figure of the module's list."""
    raw, stepped, dt = _bare_step_rate(steps)
    simulated, wall, decisions = _play(points, seed)
    per_update, period = _tracker_cost(2000, seed)
    irl = _irl_times(10000, seed)
    replan = AgentConfig().replan_every_s
    d = np.array(decisions) if decisions else np.full(1, np.nan)
    return BenchReport(
        real_time_factor=RealTimeFactor(
            robot_in_the_loop=round(simulated / wall, 3),
            bare_mujoco_step=round(raw * dt, 1),
            world_step_without_robot_control=round(stepped * dt, 1),
            points=points,
            simulated_s=round(simulated, 2),
            wall_s=round(wall, 2),
        ),
        decision_ms=DecisionLatency(
            p50=round(float(np.percentile(d, 50)), 3),
            p99=round(float(np.percentile(d, 99)), 3),
            count=len(decisions),
            replan_period_ms=round(1000.0 * replan, 1),
        ),
        tracker_update_us=TrackerCost(
            per_detection=round(1e6 * per_update, 1),
            camera_period_us=round(1e6 * period, 1),
        ),
        irl_s_on_10000_strokes=irl,
    )
