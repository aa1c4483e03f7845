"""Speed figures, each beside the baseline that gives it meaning, measured in the same run.

Run by hand (``robot-tt bench``), never as a timed test: machines are shared
and noisy, and only the ratios to the same run's baselines carry over.

- Real-time factor of play with the robot in the loop (simulated seconds per
  wall second over a few points against the scripted opponent), beside the
  bare MuJoCo step rate of the same scene (``mj_step`` alone, as a real-time
  factor at the 0.5 ms step) and the world's own stepping without a robot
  controller: one step at a time (every step's aerodynamics and contact
  checks in Python) and in sync periods (chunks in C where no impact can
  happen, the play's mode).
- Decision wall time: p50, p99 and max of what each control tick of that play
  spent deciding (a long search goes on over several ticks, a few checks a
  tick), beside the modelled decision latency it must not exceed; and of whole
  decisions (the first searches for a stroke, the costliest, among them),
  beside each one's own modelled latency (the robot's decisions take effect
  that long after they start, whatever they really cost: the model is honest
  where none took longer), and the re-planning period.
- A best-of-five match (``robot-tt match``'s defaults: the default weights
  against the nice opponent, seed 0): wall time and simulated time.
- Evaluation throughput: points per second on one process
  (``robot-tt evaluate``'s paired points against the competitive opponent).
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
from sim.world import WorldConfig


def _bare_step_rate(steps: int) -> tuple[float, float, float, float]:
    """(mj_step steps/s, world steps/s one at a time, world steps/s in sync periods, step s)
    of the robot scene with balls in flight (relaunched every 0.4 s, before they land)."""
    from sim.robot import robot_world

    world, _ = robot_world()
    ball = BallState([1.4, 0.1, 0.3], [-5.0, 0.2, 1.0], [0.0, -50.0, 0.0])
    flight = round(0.4 / world.timestep_s)
    world.launch_ball(ball)
    world.step(world.sync_steps)  # load the compiled kernels before any timing
    world.step()
    world.launch_ball(ball)
    start = time.perf_counter()
    world.bare_steps(steps)
    raw = steps / (time.perf_counter() - start)
    start = time.perf_counter()
    for k in range(steps):
        if k % flight == 0:
            world.launch_ball(ball)
        world.step()
    stepped = steps / (time.perf_counter() - start)
    sync = world.sync_steps
    start = time.perf_counter()
    for k in range(0, steps, sync):
        if k % flight < sync:
            world.launch_ball(ball)
        world.step(sync)
    chunked = steps / (time.perf_counter() - start)
    return raw, stepped, chunked, world.timestep_s


def _play(
    points: int, seed: int
) -> tuple[float, float, list[tuple[float, float]], list[float], list[float]]:
    """(simulated s, wall s, (wall, modelled) time of each decision in ms, first searches'
    wall times in ms, each deciding tick's wall time in ms) of ``points`` points with
    the robot."""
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
    wall = time.perf_counter() - start
    stats = setup.robot.stats
    decisions = list(zip(stats.decision_ms, stats.latency_ms, strict=True))
    return simulated, wall, decisions, list(stats.first_search_ms), list(stats.tick_ms)


def _match(games: int, points_to_win: int, seed: int) -> MatchTime:
    """A match of ``robot-tt match``'s defaults (or shorter), timed."""
    from dataclasses import replace

    from robot_tt.core.rules import ITTF_RULES
    from sim.match import play_match
    from sim.scenario import robot_vs_opponent
    from strategy.weights import DEFAULT, resolve_weights

    setup = robot_vs_opponent(resolve_weights(DEFAULT)[0], "nice")
    rules = replace(ITTF_RULES, points_to_win_game=points_to_win)
    start = time.perf_counter()
    record = play_match(
        setup.world, setup.players, np.random.default_rng(seed), games=games, rules=rules
    )
    wall = time.perf_counter() - start
    return MatchTime(
        best_of=games,
        points_to_win=points_to_win,
        points=len(record.rallies),
        wall_s=round(wall, 2),
        simulated_s=round(record.play_time_s, 2),
    )


def _evaluate_rate(points: int, seed: int) -> EvaluateThroughput:
    """Points per second of ``robot-tt evaluate`` on one process."""
    from sim.evaluate import evaluate
    from strategy.weights import DEFAULT

    start = time.perf_counter()
    evaluate([DEFAULT], "competitive", points, seed, jobs=1)
    wall = time.perf_counter() - start
    return EvaluateThroughput(
        points=points, wall_s=round(wall, 2), points_per_s_per_process=round(points / wall, 3)
    )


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


def _irl_times(strokes: int, seed: int, repeat: int = 1) -> IrlTimes:
    """Each IRL method's best time of ``repeat`` runs on ``strokes`` synthetic strokes."""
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
        runs = []
        for _ in range(repeat):
            start = time.perf_counter()
            learn(rallies, expert.name, method)
            runs.append(time.perf_counter() - start)
        method_s[method] = min(runs)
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
    world_one_step_at_a_time: float
    world_in_sync_periods: float
    share_of_bare_step: float
    points: int
    simulated_s: float
    wall_s: float


@dataclass(frozen=True)
class DecisionLatency:
    """Decision wall times of the robot's play, ms, beside the modelled latency they must
    fit in and the re-planning period.

    Attributes:
        p50, p99, max: Of the whole wall times of the decisions (a long search's over
            all the ticks it went on in); ``count``: decisions.
        tick_p50, tick_p99, tick_max: Of what each of the agent's ticks that decided
            spent on it (a long search goes on over the ticks, a few checks a tick:
            :class:`robot_tt.robot.agent.RobotAgent`); ``ticks``: those ticks.
        first_search_p99: p99 of the whole wall times of the first searches for a
            stroke (a serve's included).
        modelled_latency_ms: The base latency of every decision (a re-plan's,
            ``AgentConfig.decision_latency_s``). ``p99_within_latency``: the whole
            decisions' p99 <= it (a search may take longer: it is modelled to, see
            ``over_model_share``); ``tick_p99_within_latency``: the ticks' p99 <= it.
        tick_period_ms: How often the agent is asked (the world's sync period);
            ``tick_p99_within_period``: the ticks' p99 <= it (a robot whose every
            tick thinks no longer than the tick lasts never falls behind).
        check_cost_ms, approach_check_cost_ms, shot_check_cost_ms, search_cost_ms: What
            each further check adds, or one that ends before the follow-through or at
            the shot, and a search's scoring (``AgentConfig.check_cost_s``,
            ``approach_check_cost_s``, ``shot_check_cost_s``, ``search_cost_s``).
        modelled_p99: p99 of the decisions' modelled latencies.
        over_model_share: Share of the decisions whose whole wall time exceeded their
            own modelled latency (the model is honest on this machine where it is 0).
        replan_period_ms: The re-planning period.
    """

    p50: float
    p99: float
    max: float
    count: int
    tick_p50: float
    tick_p99: float
    tick_max: float
    ticks: int
    first_search_p99: float
    modelled_latency_ms: float
    p99_within_latency: bool
    tick_p99_within_latency: bool
    tick_period_ms: float
    tick_p99_within_period: bool
    check_cost_ms: float
    approach_check_cost_ms: float
    shot_check_cost_ms: float
    search_cost_ms: float
    modelled_p99: float
    over_model_share: float
    replan_period_ms: float


@dataclass(frozen=True)
class MatchTime:
    """A match's wall and simulated time, s."""

    best_of: int
    points_to_win: int
    points: int
    wall_s: float
    simulated_s: float


@dataclass(frozen=True)
class EvaluateThroughput:
    """``robot-tt evaluate``'s points per second on one process."""

    points: int
    wall_s: float
    points_per_s_per_process: float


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
    match: MatchTime | None
    evaluate: EvaluateThroughput | None
    tracker_update_us: TrackerCost
    irl_s: IrlTimes
    seed: int = 0

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt bench --json`` object."""
        return {
            "seed": self.seed,
            "real_time_factor": asdict(self.real_time_factor),
            "decision_ms": asdict(self.decision_ms),
            "match": None if self.match is None else asdict(self.match),
            "evaluate": None if self.evaluate is None else asdict(self.evaluate),
            "tracker_update_us": asdict(self.tracker_update_us),
            "irl_s": self.irl_s.to_dict(),
        }


def run_bench(
    points: int = 6,
    seed: int = 0,
    steps: int = 20000,
    match_games: int = 5,
    match_points_to_win: int = 11,
    evaluate_points: int = 20,
    irl_strokes: int = 10000,
    irl_repeat: int = 1,
) -> BenchReport:
    """Every figure of the module's list (``match_games`` or ``evaluate_points`` 0: skip
    that figure); the IRL methods on ``irl_strokes`` strokes, best of ``irl_repeat``."""
    raw, stepped, chunked, dt = _bare_step_rate(steps)
    # One untimed point first: on a fresh install the compiled kernels of the flight,
    # the tracker and the players are built (and cached) on their first call.
    _play(1, seed + 1)
    simulated, wall, decisions, searches, ticks = _play(points, seed)
    match = _match(match_games, match_points_to_win, seed) if match_games else None
    rate = _evaluate_rate(evaluate_points, seed) if evaluate_points else None
    per_update, period = _tracker_cost(2000, seed)
    irl = _irl_times(irl_strokes, seed, irl_repeat)
    agent = AgentConfig()
    pairs = np.array(decisions) if decisions else np.full((1, 2), np.nan)
    d, modelled = pairs[:, 0], pairs[:, 1]
    first = np.array(searches) if searches else np.full(1, np.nan)
    tick = np.array(ticks) if ticks else np.full(1, np.nan)
    latency_ms = 1000.0 * agent.decision_latency_s
    period_ms = 1000.0 * WorldConfig().sync_period_s
    p99, tick_p99 = float(np.percentile(d, 99)), float(np.percentile(tick, 99))
    robot_rtf = simulated / wall
    return BenchReport(
        real_time_factor=RealTimeFactor(
            robot_in_the_loop=round(robot_rtf, 3),
            bare_mujoco_step=round(raw * dt, 1),
            world_one_step_at_a_time=round(stepped * dt, 1),
            world_in_sync_periods=round(chunked * dt, 1),
            share_of_bare_step=round(robot_rtf / (raw * dt), 3),
            points=points,
            simulated_s=round(simulated, 2),
            wall_s=round(wall, 2),
        ),
        decision_ms=DecisionLatency(
            p50=round(float(np.percentile(d, 50)), 3),
            p99=round(p99, 3),
            max=round(float(np.max(d)), 3),
            count=len(decisions),
            tick_p50=round(float(np.percentile(tick, 50)), 3),
            tick_p99=round(tick_p99, 3),
            tick_max=round(float(np.max(tick)), 3),
            ticks=len(ticks),
            first_search_p99=round(float(np.percentile(first, 99)), 3),
            modelled_latency_ms=round(latency_ms, 3),
            p99_within_latency=bool(p99 <= latency_ms),
            tick_p99_within_latency=bool(tick_p99 <= latency_ms),
            tick_period_ms=round(period_ms, 3),
            tick_p99_within_period=bool(tick_p99 <= period_ms),
            check_cost_ms=round(1000.0 * agent.check_cost_s, 3),
            approach_check_cost_ms=round(1000.0 * agent.approach_check_cost_s, 3),
            shot_check_cost_ms=round(1000.0 * agent.shot_check_cost_s, 3),
            search_cost_ms=round(1000.0 * agent.search_cost_s, 3),
            modelled_p99=round(float(np.percentile(modelled, 99)), 3),
            over_model_share=round(float(np.mean(d > modelled)), 4),
            replan_period_ms=round(1000.0 * agent.replan_every_s, 1),
        ),
        match=match,
        evaluate=rate,
        tracker_update_us=TrackerCost(
            per_detection=round(1e6 * per_update, 1),
            camera_period_us=round(1e6 * period, 1),
        ),
        irl_s=irl,
        seed=seed,
    )
