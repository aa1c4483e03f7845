"""The return drill: real incoming balls, a camera, the tracker, the strategy, IK, Ruckig, torques.

Each ball is a real post-hit state from the shipped data
(:mod:`robot_tt.core.ball_data`), turned to travel towards the robot and launched
in the MuJoCo world with its real spin. The robot's side sees it only through
the camera (:mod:`sim.camera`) and predicts it with the Kalman tracker
(:mod:`robot_tt.robot.tracking`, which knows no spin). Once the prediction says the
ball will bounce on the robot's court and cross a hitting plane within
``decide_margin_s``, the robot picks its return with the reward weights
(:func:`strategy.selection.select_action`, best first, with the stroke planner
of :mod:`robot_tt.robot.striking` as the feasibility check), and the computed-torque
controller follows the Ruckig plan. While the ball comes, the same return is
re-planned from the planned state as the prediction sharpens; after the
impact the arm follows through back to its ready posture. A ball no stroke
can reach is let go, the arm staying at ready.

Every ball starts with the arm at rest in the ready posture and a fresh
track (each ball is an independent trial). The outcome comes from the
world's contact events, as the referee would see them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from robot_tt.core.ball import BallState
from robot_tt.core.ball_data import load_real_ball_states
from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.geometry import CELL_COLUMNS, CELL_ROWS, ITTF_TABLE
from robot_tt.robot.controller import TorqueController
from robot_tt.robot.kinematics import RobotModel
from robot_tt.robot.planner import JointState, Plan
from robot_tt.robot.striking import Striker, StrikerConfig, Stroke, StrokeTarget
from robot_tt.robot.tracking import BallTracker, Crossing, TrackerConfig
from sim import SimError
from sim.camera import BallObservation, Camera, CameraConfig
from sim.robot import RobotInterface, robot_world
from sim.world import TableWorld
from strategy.mdp import Actions, RallyState, States
from strategy.selection import CandidateGrid, ExecutionNoise, select_action
from strategy.weights import RewardWeights

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DrillConfig:
    """How the robot plays the drill.

    Attributes:
        camera: The camera model.
        hitting_planes_x_m: Planes where the robot may meet the ball. Of those
            the ball is predicted to cross after one bounce on its court, it
            takes the one where the ball is nearest ``hitting_height_m`` (the
            arm then barely changes its height, the slow part of a stroke), or
            if no stroke fits there the next best, and keeps it while it
            re-plans.
        hitting_height_m: The height of the ball the robot prefers to meet, m.
        decide_margin_s: Plan once the predicted impact is at most this far ahead, s,
            and the prediction is sharp (``decide_sigma_m``), or at the latest
            ``commit_margin_s`` ahead.
        decide_sigma_m: Largest uncertainty (square root of the trace of the
            predicted impact point's covariance, m) to commit to a first plan.
        commit_margin_s: Plan at this time ahead however uncertain, s.
        moved_m: A re-plan whose ball has moved this far from the planned hitting
            point, and whose return can no longer be re-planned, picks a new
            return from scratch (m).
        replan_every_s: Re-plan this often while the ball comes, s.
        search_backoff_max_s: After a first decision finds no stroke, the next
            try waits twice as long as the last wait (from ``replan_every_s``), up
            to this, s: a ball that cannot be played costs a few searches, not
            one every re-plan (the carriage keeps moving to it meanwhile).
        freeze_before_s: Stop re-planning this long before the impact, s.
        control_period_s: The torque controller's period, s (1 kHz, as on the
            real arm; the physics steps at 0.5 ms and the arm holds its torques
            in between).
        max_time_s: Longest a ball is followed, s.
        max_checks: Candidate returns tried per decision, best first.
        grid: The robot's candidate returns: two depths in each third of the
            court, and the bounce speeds it can give, slow ones included (from
            behind its end line a ball that drops into the short third bounces
            at 4.1 to 4.6 m/s with drag, slower than any drag-free shot); its
            ``drag_allowance`` is the striker's (``StrikerConfig.drag_allowance``),
            so that the strategy screens candidates with the shot the striker plays.
        noise: The robot's landing scatter, for the expected reward (about what
            the drill measures: it keeps the robot's aim off the lines).
        opponent_xy_m: Where the (absent) opponent is assumed to stand, m.
    """

    camera: CameraConfig = field(default_factory=CameraConfig)
    hitting_planes_x_m: tuple[float, ...] = (-1.65, -1.55, -1.45, -1.35)
    hitting_height_m: float = 0.25
    decide_margin_s: float = 0.7
    decide_sigma_m: float = 0.04
    commit_margin_s: float = 0.55
    moved_m: float = 0.04
    replan_every_s: float = 0.02
    search_backoff_max_s: float = 0.1
    freeze_before_s: float = 0.08
    control_period_s: float = 0.001
    max_time_s: float = 2.5
    max_checks: int = 40
    grid: CandidateGrid = field(
        default_factory=lambda: CandidateGrid(
            depth_fractions=(0.2, 0.3, 0.42, 0.58, 0.75, 0.9),
            speeds_mps=(4.1, 4.3, 4.5, 5.0, 5.5, 6.0),
            drag_allowance=StrikerConfig().drag_allowance,
        )
    )
    noise: ExecutionNoise = field(default_factory=lambda: ExecutionNoise((0.15, 0.15), 0.5))
    opponent_xy_m: tuple[float, float] = (1.9, 0.3)


@dataclass
class BallOutcome:
    """What happened to one ball.

    Attributes:
        legal_incoming: Its first contact was the robot's court.
        racket_hit: The robot's blade touched it.
        returned: After the blade, its first contact was the opponent's court.
        target_xy_m: The return the robot chose (None if it let the ball go).
        landing_xy_m: Where a returned ball first bounced.
        landing_error_m: Distance from the target to the landing, m.
        tracker_error_m: Prediction error of the crossing of the hitting plane,
            from the prediction made 100 and 300 ms before the true crossing, m.
        decision_ms: Wall time of every decision (first and re-plans), ms.
        limit_violations: Control steps with a joint past its position limit,
            past its velocity limit, or a torque demand past its effort limit
            (clipped before it reaches the arm), by kind.
        table_contacts: Checks (every 10 ms) that found a robot link touching the table.
        body_hits: Ball impacts on a robot link that is not the blade.
        rejected: Candidate strokes refused, by reason.
    """

    legal_incoming: bool = False
    racket_hit: bool = False
    returned: bool = False
    target_xy_m: FloatArray | None = None
    landing_xy_m: FloatArray | None = None
    landing_error_m: float = float("nan")
    tracker_error_m: dict[str, float] = field(
        default_factory=lambda: {"100ms": float("nan"), "300ms": float("nan")}
    )
    decision_ms: list[float] = field(default_factory=list)
    limit_violations: dict[str, int] = field(
        default_factory=lambda: {"position": 0, "velocity": 0, "torque": 0}
    )
    table_contacts: int = 0
    body_hits: int = 0
    rejected: dict[str, int] = field(default_factory=dict)


def robot_state(
    carriage_y_m: float, opponent_xy_m: tuple[float, float], hit_point_m: FloatArray
) -> States:
    """The strategy's state for the robot deciding a return (its court is x < 0).

    In the drill no one plays the far side: a nominal opponent stands still at
    ``opponent_xy_m``, elbow 0.25 m towards the table's centre line.
    """
    ox, oy = opponent_xy_m
    return States(
        bounce_xy_m=np.full((1, 2), np.nan),
        in_speed_mps=[np.nan],
        in_angle_y_rad=[np.nan],
        in_angle_z_rad=[np.nan],
        self_xy_m=np.array([[float(hit_point_m[0]) - 0.3, carriage_y_m]]),
        opponent_xy_m=np.array([[ox, oy]]),
        opponent_elbow_xy_m=np.array([[ox - 0.1, oy - 0.25 * np.sign(oy or 1.0)]]),
        opponent_velocity_xy_mps=np.zeros((1, 2)),
        rally_state=[int(RallyState.NOT_SERVED)],
    )


class _StrokePlayback:
    """The arm's reference: a plan, then (after the impact) the stroke's follow-through."""

    def __init__(self, plan: Plan) -> None:
        self.plan = plan
        self.stroke: Stroke | None = None

    def set_stroke(self, stroke: Stroke) -> None:
        self.stroke, self.plan = stroke, stroke.plan

    def at(self, time_s: float) -> JointState:
        s = self.stroke
        if s is not None and time_s >= s.impact_time_s:
            return s.follow_through.at(time_s)
        return self.plan.at(time_s)

    def released(self, time_s: float) -> _StrokePlayback:
        """What the arm is following at ``time_s``, without the stroke (for a new ball)."""
        s = self.stroke
        active = s.follow_through if s is not None and time_s >= s.impact_time_s else self.plan
        return _StrokePlayback(active)


@dataclass
class Incoming:
    """What the robot knows and has planned about the ball coming to it.

    Attributes:
        tracker: Its track of the ball.
        reference: The arm's reference (a hold, a move across, a stroke).
        plane: The hitting plane of the stroke (once there is one), m.
        stroke: The stroke planned for the ball, if any.
        last_plan_s: When it last planned, s.
        predictions: Every prediction of each plane's crossing, (time, point).
        decision_ms: Wall time of every decision, ms.
        bounced: The camera has seen the ball at the table's surface over the
            robot's court (a track started after the bounce cannot count it).
        failed_searches: First decisions that found no stroke so far.
        next_search_s: No first decision before this time, s.
    """

    tracker: BallTracker
    reference: _StrokePlayback
    plane: float
    stroke: Stroke | None = None
    last_plan_s: float = -np.inf
    predictions: dict[float, list[tuple[float, FloatArray]]] = field(default_factory=dict)
    decision_ms: list[float] = field(default_factory=list)
    bounced: bool = False
    failed_searches: int = 0
    next_search_s: float = -np.inf


class DrillRobot:
    """The robot's side of the drill: from camera detections to joint torques.

    Args:
        robot: Kinematics, dynamics and limits.
        arm: The simulated arm's interface (observations in, torques out).
        weights: The reward that picks the return.
        config: How it plays.
    """

    def __init__(
        self,
        robot: RobotModel,
        arm: RobotInterface,
        weights: RewardWeights,
        config: DrillConfig = DrillConfig(),
    ) -> None:
        self.robot, self.arm, self.weights, self.config = robot, arm, weights, config
        self.striker = Striker(robot)
        self.control = TorqueController(robot)
        self.view: Callable[[JointState, FloatArray], States] | None = None
        """The strategy's state for a return met at a hitting point, from the arm's
        state (None: the drill's nominal opponent, :func:`robot_state`)."""
        self.rng: np.random.Generator | None = None
        """Breaks ties between equally rewarded returns at random (None: grid order)."""
        self._last_command_s = -np.inf
        # A detection this low over the robot's court is the ball at its bounce
        # (its centre a radius above the surface, plus the camera's noise).
        self._bounce_height_m = (
            self.striker.model.ball.radius_m + 3.0 * config.camera.noise_sigma_m + 0.005
        )

    def play(
        self,
        world: TableWorld,
        ball: BallState,
        rng: np.random.Generator,
        on_step: Callable[[], None] | None = None,
    ) -> BallOutcome:
        """Follow one ball from its launch until it is decided; return what happened.

        Args:
            world: The world with this robot in it.
            ball: The ball's launch state (one ball).
            rng: The camera's generator.
            on_step: Called after every physics step (to record a video).
        """
        c = self.config
        out = BallOutcome()
        ready = self.striker.ready_posture(0.0)
        self.arm.set_configuration(ready)
        start = world.time_s
        world.launch_ball(ball)
        camera = Camera(c.camera, rng, start_time_s=start)
        incoming = self.incoming(JointState.at_rest(ready), start)
        saturated = self.control.saturated
        crossed: dict[float, tuple[float, FloatArray]] = {}
        rejections_before = dict(self.striker.rejections)
        previous_ball = world.ball_position_m()
        steps = 0
        done_at: float | None = None
        while world.time_s - start < c.max_time_s:
            now = world.time_s
            camera.sample(now, world.ball_position_m())
            self.react(now, incoming, camera.deliver(now), out.racket_hit)
            self.command(now, incoming.reference, out.limit_violations)
            events = world.step()
            steps += 1
            if on_step is not None:
                on_step()
            ball_now = world.ball_position_m()
            for x in c.hitting_planes_x_m:  # the truth, for the tracker's error
                if x not in crossed and previous_ball[0] > x >= ball_now[0]:
                    s = (previous_ball[0] - x) / (previous_ball[0] - ball_now[0])
                    crossed[x] = (
                        world.time_s - (1.0 - s) * world.timestep_s,
                        previous_ball + s * (ball_now - previous_ball),
                    )
            previous_ball = ball_now
            for e in events:
                if e.surface is Surface.ROBOT_RACKET:
                    out.racket_hit = True
                elif e.surface is Surface.ROBOT_BODY:
                    out.body_hits += 1
            if steps % 20 == 0:
                out.table_contacts += len(self.arm.table_contacts()) > 0
            if done_at is None and self._decided(world.events, ball_now):
                done_at = world.time_s
            if done_at is not None and world.time_s - done_at > 0.05:
                break
        out.limit_violations["torque"] += self.control.saturated - saturated
        out.rejected = {
            k: v - rejections_before.get(k, 0)
            for k, v in self.striker.rejections.items()
            if v - rejections_before.get(k, 0)
        }
        out.decision_ms = incoming.decision_ms
        if incoming.stroke is not None:
            out.target_xy_m = incoming.stroke.target.target_xy_m
        self._score(out, list(world.events), incoming, crossed)
        return out

    def incoming(self, now: JointState, now_s: float) -> Incoming:
        """A fresh track and a hold of the arm's ``now`` posture, for a new ball.

        Raises:
            SimError: if the arm cannot hold it.
        """
        c = self.config
        tracker = BallTracker(TrackerConfig(measurement_sigma_m=max(c.camera.noise_sigma_m, 1e-4)))
        rest = self.striker.planner.plan(now, now.position, start_time_s=now_s)
        if not isinstance(rest, Plan):
            raise SimError(f"the robot cannot hold its posture ({rest.detail})")
        return Incoming(
            tracker,
            _StrokePlayback(rest),
            c.hitting_planes_x_m[0],
            predictions={x: [] for x in c.hitting_planes_x_m},
        )

    def react(
        self,
        now: float,
        incoming: Incoming,
        detections: Iterable[BallObservation],
        struck: bool,
    ) -> None:
        """Take new camera detections and, while the ball comes (not yet ``struck``),
        move across, plan, or re-plan: every ``replan_every_s`` until
        ``freeze_before_s`` before the impact."""
        c = self.config
        tracker = incoming.tracker
        for obs in detections:
            tracker.update(obs.capture_time_s, obs.position_world_m)
            p = obs.position_world_m
            if (
                p[2] < self._bounce_height_m
                and -ITTF_TABLE.half_length_m <= p[0] < 0.0
                and abs(p[1]) <= ITTF_TABLE.half_width_m
            ):
                incoming.bounced = True
        stroke = incoming.stroke
        if (
            struck
            or not tracker.tracking
            or now - incoming.last_plan_s < c.replan_every_s - 1e-9
            or (stroke is not None and stroke.impact_time_s - now <= c.freeze_before_s)
        ):
            return
        incoming.last_plan_s = now
        reference = incoming.reference
        ranked = self._predict(
            tracker,
            incoming.predictions,
            now,
            None if stroke is None else incoming.plane,
            incoming.bounced,
        )
        crossing = ranked[0][1] if ranked else None
        legal = bool(ranked) and ranked[0][2]
        if crossing is not None and stroke is None:  # meanwhile, get ready for the ball
            across = self.striker.plan_return(
                reference.at(now), now, float(crossing.position_world_m[1]), hurry=True
            )
            if across is not None:
                reference.plan = across
        ahead = np.inf if crossing is None else crossing.time_s - now
        sharp = crossing is not None and (
            stroke is not None
            or ahead <= c.commit_margin_s
            or float(np.sqrt(np.trace(crossing.position_covariance))) <= c.decide_sigma_m
        )
        if not (legal and sharp and ahead <= c.decide_margin_s):
            return
        if stroke is None and now < incoming.next_search_s - 1e-9:
            return
        t0 = time.perf_counter()
        # A first decision falls back to the other planes the ball crosses legally.
        for x, option, ok in ranked if stroke is None else ranked[:1]:
            if not ok or option.time_s - now > c.decide_margin_s:
                continue
            new = self._decide(now, reference.at(now), option, stroke)
            if new is not None:
                incoming.stroke, incoming.plane = new, x
                reference.set_stroke(new)
                break
        if stroke is None and incoming.stroke is None:
            incoming.failed_searches += 1
            wait = c.replan_every_s * 2.0**incoming.failed_searches
            incoming.next_search_s = now + min(wait, max(c.search_backoff_max_s, c.replan_every_s))
        incoming.decision_ms.append(1000.0 * (time.perf_counter() - t0))

    def command(self, now: float, reference: _StrokePlayback, violations: dict[str, int]) -> None:
        """Read the arm, count any joint past its position or velocity limit (every
        call: every physics step), and, every ``control_period_s``, command the
        torques that follow ``reference`` (the arm holds them in between)."""
        lim = self.robot.limits
        o = self.arm.observe()
        violations["position"] += bool(((o.q < lim.lower) | (o.q > lim.upper)).any())
        violations["velocity"] += bool((np.abs(o.qd) > lim.velocity).any())
        last = self._last_command_s
        if last <= now < last + self.config.control_period_s - 1e-9:
            return
        self._last_command_s = now
        self.arm.command(self.control.torque(o.q, o.qd, reference.at(now)))

    def _predict(
        self,
        tracker: BallTracker,
        predictions: dict[float, list[tuple[float, FloatArray]]],
        now: float,
        plane_x_m: float | None,
        bounced: bool = False,
    ) -> list[tuple[float, Crossing, bool]]:
        """The predicted crossings of the hitting planes (``plane_x_m`` only, or all
        of them), best first, each with whether the ball is predicted to bounce
        on the robot's court first (only then is it played; before, the
        carriage just moves across). The best is the legal one whose ball is
        nearest the preferred height. ``bounced``: the ball was seen bounce on
        the robot's court (whether or not the track went through it)."""
        c = self.config
        planes = c.hitting_planes_x_m if plane_x_m is None else (plane_x_m,)
        ranked: list[tuple[float, float, Crossing, bool]] = []
        for x in planes:
            crossing = tracker.predict_crossing(x)
            if crossing is None:
                continue
            miss = abs(float(crossing.position_world_m[2]) - c.hitting_height_m)
            # Legal: one bounce on the robot's court (x < 0) before the plane, seen
            # or predicted, and none predicted on the far court (a serve's first
            # bounce there is behind the ball by then).
            seen = 1 if bounced or any(b < 0.0 for b in tracker.bounce_x_m) else 0
            ahead_own = sum(1 for b in crossing.bounce_x_m if b < 0.0)
            legal = ahead_own + seen == 1 and ahead_own == crossing.bounces
            if legal:
                predictions[x].append((now, crossing.position_world_m))
            ranked.append((miss + (0.0 if legal else 10.0), x, crossing, legal))
        ranked.sort(key=lambda r: r[0])
        return [(x, crossing, legal) for _, x, crossing, legal in ranked]

    def _decide(
        self, now: float, current: JointState, crossing: Crossing, stroke: Stroke | None
    ) -> Stroke | None:
        """Plan (or re-plan) the stroke for the predicted crossing; None keeps the old one."""
        hit, v_in, t_hit = crossing.position_world_m, crossing.velocity_world_mps, crossing.time_s
        w_in = crossing.spin_world_radps
        striker = self.striker
        if stroke is not None:  # keep the return chosen first, from where the arm is now
            again = striker.plan_stroke(
                current, now, t_hit, hit, v_in, [stroke.target], stroke, ball_spin_radps=w_in
            )
            if again is None:  # too late to move the gantry: let the wrist turn the blade
                again = striker.correct_stroke(stroke, current, now, hit, v_in, w_in)
            if again is not None or np.linalg.norm(hit - stroke.hit_point_m) < self.config.moved_m:
                return again
            # The ball is far from where the stroke meets it: another return may still fit.
        found: list[Stroke] = []

        def feasible(candidate: Actions) -> bool:
            target = StrokeTarget(candidate.target_xy_m[0].copy(), float(candidate.speed_mps[0]))
            s = striker.plan_stroke(current, now, t_hit, hit, v_in, [target], ball_spin_radps=w_in)
            if s is not None:
                found.append(s)
            return s is not None

        if self.view is not None:
            state = self.view(current, hit)
        else:
            state = robot_state(float(current.position[0]), self.config.opponent_xy_m, hit)
        chosen = select_action(
            state,
            self.weights,
            hit,
            feasible=feasible,
            grid=self.config.grid,
            noise=self.config.noise,
            max_checks=self.config.max_checks,
            rng=self.rng,
        )
        return found[-1] if chosen is not None else None

    @staticmethod
    def _decided(events: tuple[ContactEvent, ...], ball_m: FloatArray) -> bool:
        """Whether the ball's fate is known: its contact after the blade, or it is gone."""
        racket = [i for i, e in enumerate(events) if e.surface is Surface.ROBOT_RACKET]
        if racket and len(events) > racket[0] + 1:
            return True
        if any(e.surface is Surface.FLOOR for e in events):
            return True
        return bool(ball_m[0] < -2.6 or ball_m[2] < -0.3)

    def _score(
        self,
        out: BallOutcome,
        events: list[ContactEvent],
        incoming: Incoming,
        crossed: dict[float, tuple[float, FloatArray]],
    ) -> None:
        stroke, plane, predictions = incoming.stroke, incoming.plane, incoming.predictions
        racket = next((i for i, e in enumerate(events) if e.surface is Surface.ROBOT_RACKET), None)
        before = events if racket is None else events[:racket]
        out.legal_incoming = bool(before) and before[0].surface is Surface.ROBOT_COURT
        if racket is not None and racket + 1 < len(events):
            landing = events[racket + 1]
            if landing.surface is Surface.OPPONENT_COURT:
                out.returned = True
                out.landing_xy_m = np.asarray(landing.position_world_m[:2], dtype=float)
                if stroke is not None:
                    out.landing_error_m = float(
                        np.linalg.norm(out.landing_xy_m - stroke.target.target_xy_m)
                    )
        if stroke is None:
            return
        if racket is not None and plane not in crossed:  # met before the plane: the impact
            crossed[plane] = (events[racket].time_s, np.asarray(events[racket].position_world_m))
        if plane not in crossed:
            return
        t_true, p_true = crossed[plane]
        for horizon, key in ((0.1, "100ms"), (0.3, "300ms")):
            early = [p for t, p in predictions[plane] if t <= t_true - horizon]
            if early:
                out.tracker_error_m[key] = float(np.linalg.norm(early[-1] - p_true))


def drill_balls(n: int, rng: np.random.Generator) -> BallState:
    """``n`` real post-hit ball states, turned to travel towards the robot (a batch)."""
    return load_real_ball_states().mirrored_towards_robot().sample(n, rng).states


def run_drill(
    balls: BallState,
    weights: RewardWeights,
    seed: int,
    config: DrillConfig = DrillConfig(),
    progress: Callable[[int, BallOutcome], None] | None = None,
    on_step: Callable[[TableWorld], None] | None = None,
) -> list[BallOutcome]:
    """Play every ball of ``balls`` (a batch) in one world; one outcome per ball.

    Ball ``i``'s camera draws from its own generator, seeded ``[seed, i]``, so a
    ball's trial does not depend on how many balls came before it.
    """
    world, arm = robot_world()
    player = DrillRobot(RobotModel(), arm, weights, config)
    outcomes = []
    step_hook = None if on_step is None else (lambda: on_step(world))
    for i in range(balls.batch_size or 1):
        rng = np.random.default_rng([seed, i])  # each ball's camera on its own stream
        outcome = player.play(world, balls[i], rng, step_hook)
        outcomes.append(outcome)
        if progress is not None:
            progress(i, outcome)
    return outcomes


def _rms(values: list[float]) -> float | None:
    v = np.array([x for x in values if np.isfinite(x)])
    return None if v.size == 0 else round(float(np.sqrt(np.mean(v**2))), 4)


def _percentiles(values: list[float], qs: tuple[int, ...]) -> dict[str, float | None]:
    v = np.array([x for x in values if np.isfinite(x)])
    return {f"p{q}": (None if v.size == 0 else round(float(np.percentile(v, q)), 4)) for q in qs}


def summarize(outcomes: list[BallOutcome]) -> dict[str, object]:
    """The drill's figures (the keys of ``robot-tt drill --json``).

    ``return_rate`` is the share of the legal incoming balls (first contact on
    the robot's court) that the robot returned onto the opponent's court.
    Distances are in m, times in ms. ``heat_map`` counts where those returns
    bounced on the opponent's court, per cell of the reward features (rows from
    the net, columns from the opponent's backhand side).
    """
    legal = [o for o in outcomes if o.legal_incoming]
    returned = sum(o.returned for o in legal)
    decisions = [d for o in outcomes for d in o.decision_ms]
    first = [o.decision_ms[0] for o in outcomes if o.decision_ms]
    landing = _percentiles([o.landing_error_m for o in outcomes if o.returned], (50, 90))
    violations = {
        k: sum(o.limit_violations[k] for o in outcomes) for k in ("position", "velocity", "torque")
    }
    rejected: dict[str, int] = {}
    for o in outcomes:
        for k, v in o.rejected.items():
            rejected[k] = rejected.get(k, 0) + v
    return {
        "balls": len(outcomes),
        "legal_incoming": len(legal),
        "returned": returned,
        "return_rate": round(returned / len(legal), 4) if legal else None,
        "racket_hits": sum(o.racket_hit for o in outcomes),
        "let_go": sum(o.target_xy_m is None for o in legal),
        "landing_error_m": {"median": landing["p50"], "p90": landing["p90"]},
        "limit_violations": {**violations, "total": sum(violations.values())},
        "robot_table_contacts": sum(o.table_contacts for o in outcomes),
        "robot_body_hits": sum(o.body_hits for o in outcomes),
        "tracker_error_m": {
            "100ms": _rms([o.tracker_error_m["100ms"] for o in outcomes]),
            "300ms": _rms([o.tracker_error_m["300ms"] for o in outcomes]),
        },
        "decision_ms": {
            **_percentiles(decisions, (50, 99)),
            "first_p50": _percentiles(first, (50,))["p50"],
            "first_p99": _percentiles(first, (99,))["p99"],
            "count": len(decisions),
        },
        "rejected_candidates": dict(sorted(rejected.items())),
        "heat_map": {
            "rows": list(CELL_ROWS),
            "columns": list(CELL_COLUMNS),
            "counts": ITTF_TABLE.heat_map(
                [o.landing_xy_m for o in legal if o.returned and o.landing_xy_m is not None]
            ).tolist(),
        },
    }
