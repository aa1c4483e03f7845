"""The robot as a player of rallies and matches: it receives and serves, and the
referee scores it like any player.

:class:`RobotPlayer` speaks the rally runner's player protocol (that of
:class:`sim.player.VirtualPlayer`: ``reset``, ``get_ready``, ``serve``,
``observe`` after every world step, ``strokes``), and inside it is the drill's
robot (:class:`sim.drill.DrillRobot`): the camera feeds the Kalman tracker,
the reward weights pick each return among the strokes the planner can play,
and the computed-torque controller moves the arm in MuJoCo.

What the robot knows comes from what a real robot could observe:

- its own joints (the encoders): its position for the strategy is its
  carriage and its racket hand is the blade;
- the ball, only through the camera (a new track starts when the opponent
  strikes: the camera sees the ball turn back);
- the opponent, through a body tracker, read when the strategy decides a
  return (and at a serve): the position of its racket hand, its elbow and its
  body's sideways velocity, each with a few centimetres of noise
  (:attr:`RobotPlayerConfig.opponent_sigma_m`).

A serve: the robot's ball launcher tosses the ball up in front of the blade
(rising 0.4 m, like a player's toss) and the robot strikes it on the way down,
so that it bounces once on its own court and then on the opponent's
(:func:`robot_tt.core.shooting.serve_velocity`). The serve's target is chosen by
the same weights, with the rally state of a serve.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from robot_tt.core.ball import BallState
from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.geometry import Side
from robot_tt.robot.kinematics import RobotModel
from robot_tt.robot.planner import JointState
from robot_tt.robot.striking import StrokeTarget
from sim import SimError
from sim.camera import Camera
from sim.drill import DrillConfig, DrillRobot, Incoming
from sim.player import Return, StrokeRecord, VirtualPlayer
from sim.robot import RobotInterface
from sim.world import TableWorld
from strategy.mdp import RallyState, States
from strategy.selection import candidate_actions, score_candidates
from strategy.weights import RewardWeights

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RobotPlayerConfig:
    """How the robot plays a match.

    Attributes:
        drill: How it tracks, plans and strikes (the drill's settings).
        opponent_sigma_m: Noise of its body tracker on the opponent's hand and
            elbow, m (and on the opponent's speed, m/s, over one frame).
        toss_from_m: Height above the playing surface the serve's toss starts at, m.
        toss_rise_m: How high the toss rises, m (the laws ask at least 0.16 m).
        serve_height_m: Height the serve is struck at, on the way down, m.
        serve_x_m: Where along x the toss goes up, m (in front of the ready blade).
        serve_candidates: At most this many serve targets tried, best first.
    """

    drill: DrillConfig = field(default_factory=DrillConfig)
    opponent_sigma_m: float = 0.03
    toss_from_m: float = 0.10
    toss_rise_m: float = 0.40
    serve_height_m: float = 0.30
    serve_x_m: float = -1.55
    serve_candidates: int = 12


@dataclass(frozen=True)
class _Body:
    """What another player's strategy reads of the robot's 'body': its carriage."""

    y_m: float
    v_mps: float


class RobotPlayer:
    """The robot at the robot's end (x < 0) as a rally player.

    Args:
        robot: Kinematics, dynamics and limits.
        arm: The simulated arm (observations in, torques out).
        weights: The reward that picks its returns and serves.
        config: How it plays.
        name: For records.
    """

    side = Side.ROBOT

    def __init__(
        self,
        robot: RobotModel,
        arm: RobotInterface,
        weights: RewardWeights,
        config: RobotPlayerConfig = RobotPlayerConfig(),
        name: str = "robot",
    ) -> None:
        self.robot, self.arm, self.config, self.name = robot, arm, config, name
        self.brain = DrillRobot(robot, arm, weights, config.drill)
        self.brain.view = self._state_for_return
        self.blade_thickness_m = 0.007
        self.strokes: list[StrokeRecord] = []
        self.decision_ms: list[float] = []
        """Wall time of every decision, ms (all rallies)."""
        self.limit_violations = {"position": 0, "velocity": 0}
        """Control steps with a joint past its position or velocity limit (all rallies)."""
        self._camera: Camera | None = None
        self._incoming: Incoming | None = None
        self._struck = True  # nothing to return until the opponent strikes
        self._opponent_view: tuple[FloatArray, FloatArray, float] | None = None
        self._opponent_seen: tuple[VirtualPlayer, np.random.Generator] | None = None
        self._rally_state = RallyState.NOT_SERVED

    # --- what the other player's strategy reads ----------------------------------------

    @property
    def body(self) -> _Body:
        """The carriage: its y (m) and its speed along y (m/s), from the encoders."""
        o = self.arm.observe()
        return _Body(float(o.q[0]), float(o.qd[0]))

    @property
    def hand_xy_m(self) -> FloatArray:
        """The blade centre on the floor plan, m."""
        p, _ = self.robot.racket_pose(self.arm.observe().q)
        return p[:2].copy()

    @property
    def elbow_xy_m(self) -> FloatArray:
        """Where its forehand and backhand meet: the carriage, at the blade's x, m."""
        return np.array([self.hand_xy_m[0], self.body.y_m])

    # --- the rally runner's protocol ----------------------------------------------------

    def reset(self, y_m: float = 0.0) -> None:
        """Stand at the ready posture with the carriage at ``y_m``, at rest, nothing planned."""
        self.arm.set_configuration(self.brain.striker.ready_posture(y_m))
        self._camera, self._incoming, self._struck = None, None, True
        self._rally_state = RallyState.NOT_SERVED

    def get_ready(self, world: TableWorld) -> None:
        """Hold the ready posture from the world's present time."""
        now = world.time_s
        self._incoming = self.brain.incoming(JointState.at_rest(self.arm.observe().q), now)

    def serve(self, world: TableWorld, opponent: VirtualPlayer, rng: np.random.Generator) -> None:
        """Toss the ball in front of the blade and plan the serve (see the module)."""
        c = self.config
        self.brain.rng = rng
        g = self.brain.striker.model.gravity_mps2
        y = float(self.arm.observe().q[0])
        palm = np.array([c.serve_x_m, y, c.toss_from_m])
        up = float(np.sqrt(2.0 * g * c.toss_rise_m))
        fall = c.toss_from_m + c.toss_rise_m - c.serve_height_m
        t_strike = up / g + float(np.sqrt(2.0 * fall / g))
        world.launch_ball(BallState(palm, np.array([0.0, 0.0, up]), np.zeros(3)))
        now = world.time_s
        self._camera = Camera(c.drill.camera, rng, start_time_s=now)
        self._observe_opponent(opponent, rng)
        hit = palm + np.array([0.0, 0.0, c.serve_height_m - c.toss_from_m])
        v_in = np.array([0.0, 0.0, up - g * t_strike])
        incoming = self._incoming or self.brain.incoming(
            JointState.at_rest(self.arm.observe().q), now
        )
        state = self._state(incoming.reference.at(now), hit, RallyState.PLAYER_SERVE)
        actions = candidate_actions(hit, self.brain.config.grid)
        _, expected, _ = score_candidates(state, actions, self.brain.weights, None)
        order = np.lexsort((rng.random(len(actions)), -expected))
        targets = []
        for i in order:
            xy = actions.target_xy_m[i]
            if all(not np.allclose(xy, t.target_xy_m) for t in targets):
                targets.append(StrokeTarget(xy.copy(), float(actions.speed_mps[i]), serve=True))
        targets.append(StrokeTarget(np.array([0.5, 0.0]), 0.0, serve=True))  # short, middle
        stroke = self.brain.striker.plan_stroke(
            incoming.reference.at(now),
            now,
            now + t_strike,
            hit,
            v_in,
            targets,
            max_candidates=c.serve_candidates,
        )
        self._struck = False
        self._rally_state = RallyState.PLAYER_SERVE
        if stroke is None:
            return  # it cannot serve: the ball drops and the point is lost
        incoming.stroke = stroke
        incoming.reference.set_stroke(stroke)
        incoming.last_plan_s = np.inf  # a served ball is not re-planned
        self._incoming = incoming
        self.strokes.append(
            StrokeRecord(state, Return(stroke.target.target_xy_m, 0.0), now + t_strike, hit)
        )

    def observe(
        self,
        world: TableWorld,
        events: list[ContactEvent],
        opponent: VirtualPlayer,
        rng: np.random.Generator,
    ) -> None:
        """After a world step: see the new contacts, track, plan, command the torques."""
        now = world.time_s
        self.brain.rng = rng
        if self._incoming is None:
            self.get_ready(world)
        incoming = self._incoming
        assert incoming is not None
        for e in events:
            if e.surface is Surface.ROBOT_RACKET:
                self._struck = True
            elif e.surface is Surface.OPPONENT_RACKET:  # a ball comes: track it afresh
                served = len(opponent.strokes) == 1 and not self.strokes
                self._rally_state = RallyState.OPPONENT_SERVE if served else RallyState.NOT_SERVED
                fresh = self.brain.incoming(JointState.at_rest(self.arm.observe().q), now)
                fresh.reference = incoming.reference.released(now)
                self._incoming = incoming = fresh
                self._struck = False
                self._camera = self._camera or Camera(self.config.drill.camera, rng, now)
        if not self._struck:  # the body tracker's view, drawn when the strategy reads it
            self._opponent_seen = (opponent, rng)
        if self._camera is not None:
            self._camera.sample(now, world.ball_position_m())
            detections = self._camera.deliver(now)
        else:
            detections = []
        planned = incoming.stroke
        before = len(incoming.decision_ms)
        if incoming.last_plan_s != np.inf:
            self.brain.react(now, incoming, detections, self._struck)
        self.decision_ms.extend(incoming.decision_ms[before:])
        if incoming.stroke is not None and planned is None:  # a return chosen: record it
            s = incoming.stroke
            state = self._state(incoming.reference.at(now), s.hit_point_m, self._rally_state)
            self.strokes.append(
                StrokeRecord(
                    state,
                    Return(s.target.target_xy_m, s.target.speed_mps),
                    s.impact_time_s,
                    s.hit_point_m,
                )
            )
        self.brain.command(now, incoming.reference, self.limit_violations)

    # --- the strategy's state ----------------------------------------------------------

    def _observe_opponent(self, opponent: VirtualPlayer, rng: np.random.Generator) -> None:
        sigma = self.config.opponent_sigma_m
        self._opponent_view = (
            np.asarray(opponent.hand_xy_m, dtype=float) + rng.normal(0.0, sigma, 2),
            np.asarray(opponent.elbow_xy_m, dtype=float) + rng.normal(0.0, sigma, 2),
            float(opponent.body.v_mps) + float(rng.normal(0.0, sigma)),
        )

    def _state_for_return(self, current: JointState, hit_point_m: FloatArray) -> States:
        if self._opponent_seen is not None:
            self._observe_opponent(*self._opponent_seen)
        return self._state(current, hit_point_m, self._rally_state)

    def _state(self, current: JointState, hit_point_m: FloatArray, rally: RallyState) -> States:
        """The MDP state (the robot's view is the world's: its court is x < 0)."""
        if self._opponent_view is None:
            raise SimError("the robot has not seen its opponent yet")
        hand, elbow, v_y = self._opponent_view
        return States(
            bounce_xy_m=np.full((1, 2), np.nan),
            in_speed_mps=[np.nan],
            in_angle_y_rad=[np.nan],
            in_angle_z_rad=[np.nan],
            self_xy_m=np.array([[float(hit_point_m[0]) - 0.3, float(current.position[0])]]),
            opponent_xy_m=hand[None, :],
            opponent_elbow_xy_m=elbow[None, :],
            opponent_velocity_xy_mps=np.array([[0.0, v_y]]),
            rally_state=[int(rally)],
        )
