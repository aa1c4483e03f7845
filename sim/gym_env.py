"""A Gymnasium environment of the robot's strategy: a learner chooses the robot's returns.

Importing this module registers ``RobotTT-Strategy-v0`` (Gymnasium is the ``gym``
extra, ``pip install -e ".[gym]"``; the development install has it)::

    import gymnasium as gym
    import sim.gym_env  # registers RobotTT-Strategy-v0

    env = gym.make("RobotTT-Strategy-v0", opponent="competitive")
    observation, info = env.reset(seed=0)

**An episode is one point** of the robot against the scripted opponent, in a fresh
MuJoCo world as ``robot-tt evaluate`` plays them (camera, Kalman tracker, IK and
Ruckig strokes, the referee). **A step is one return**: whenever the robot starts its
search for a return of an incoming ball, the simulation stops and the learner is
asked which return to play; the step's action is that return, and the simulation
runs on until the robot's next search (the next ball) or the end of the point.

- **Action** (:data:`ACTION_FIELDS`, float32): where the return should bounce on
  the opponent's court and how fast, ``[target x (m), target y (m), bounce speed
  (m/s)]`` in the robot's view (the opponent's court is x > 0, y to the robot's
  left), within the bounds of the robot's own candidate grid (:func:`action_bounds`:
  from 0.2 to 0.9 of the court's length past the net, 0.85 of its half width either
  side, 4.1 to 6.0 m/s); an action outside is clipped. The robot tries that return
  first and, if it cannot play it (no shot clears the net, the arm cannot get
  there in time or fast enough), the returns of its grid nearest to it
  (:func:`strategy.selection.rank_near`), as it tries its own ranking. Its search
  costs the same modelled time as with its weights (thinking costs time): a learner
  that asks for what the weights would choose first plays that return, if the robot
  can (if not, its fallbacks are the returns nearest to it, not the weights' next).
- **Observation** (:data:`OBSERVATION_FIELDS`, float32, 25 bounded numbers): the paper's
  MDP state as the robot's strategy sees it (:meth:`strategy.mdp.States.vector`:
  the incoming ball's bounce, zero where the robot's strategy does not use it, its
  own position, the opponent's hand, elbow and velocity, the rally state one-hot),
  then the ball predicted where the robot will meet it: position, velocity, spin.
- **Reward**: ``reward="point"`` (default) +1 when the robot wins the point, -1
  when it loses it, at the end; ``reward="irl"``: each return's reward by the
  weight file (``w^T f(s, a)`` of the return the robot planned, 0 if it planned
  none), and the terminal feature's reward at the end (``+-w_terminal``), as the
  IRL methods count a rally.
- ``terminated`` when the referee decides the point; ``truncated`` when it was
  replayed (a let) :data:`sim.match.MAX_LETS_IN_A_ROW` times.

The episode's ``info`` says, after each step, which return the robot planned for
the action (``planned``: None if none), and at the end who won and why. Points in
which the robot never gets to choose (a serve it faults, a ball that never comes
to it) are played out inside ``reset``; ``info["points_skipped"]`` lists how each
ended.

Seeded through ``reset(seed=...)``: the same seed and the same actions give the
same episode, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt.core.geometry import ITTF_TABLE, Side
from robot_tt.robot.agent import AgentConfig, ChoiceRequest
from sim import SimError
from sim.match import MAX_LETS_IN_A_ROW
from sim.rally import Rally
from sim.robot_player import RobotPlayerConfig
from sim.scenario import RobotMatchSetup, robot_vs_opponent
from strategy.features import terminal_features
from strategy.mdp import States
from strategy.selection import Ranking, rank_candidates, rank_near
from strategy.weights import DEFAULT, RewardWeights, resolve_weights

try:
    import gymnasium as gym
    from gymnasium import spaces
except ImportError as exc:  # the extra is not installed
    raise SimError('the Gymnasium environment needs gymnasium: pip install -e ".[gym]"') from exc

FloatArray = NDArray[np.float64]

ENV_ID = "RobotTT-Strategy-v0"
"""The registered id of :class:`StrategyEnv`."""

ACTION_FIELDS = ("target_x_m", "target_y_m", "bounce_speed_mps")
"""The action's components, in order (the robot's view: the opponent's court is x > 0)."""

_M, _MPS, _RAD, _RADPS = 5.0, 40.0, float(np.pi), 1000.0  # bounds: far beyond any rally's
OBSERVATION_FIELDS: tuple[tuple[str, float], ...] = (
    ("bounce_x_m", _M),
    ("bounce_y_m", _M),
    ("in_speed_mps", _MPS),
    ("in_angle_y_rad", _RAD),
    ("in_angle_z_rad", _RAD),
    ("self_x_m", _M),
    ("self_y_m", _M),
    ("opponent_x_m", _M),
    ("opponent_y_m", _M),
    ("opponent_elbow_x_m", _M),
    ("opponent_elbow_y_m", _M),
    ("opponent_velocity_x_mps", _MPS),
    ("opponent_velocity_y_mps", _MPS),
    ("player_serve", 1.0),
    ("opponent_serve", 1.0),
    ("not_served", 1.0),
    ("ball_x_m", _M),
    ("ball_y_m", _M),
    ("ball_z_m", _M),
    ("ball_velocity_x_mps", _MPS),
    ("ball_velocity_y_mps", _MPS),
    ("ball_velocity_z_mps", _MPS),
    ("ball_spin_x_radps", _RADPS),
    ("ball_spin_y_radps", _RADPS),
    ("ball_spin_z_radps", _RADPS),
)
"""The observation's components, in order, each with its bound (it lies within plus or
minus that; the rally state's one-hot within 0 and 1): the strategy's state
(:meth:`strategy.mdp.States.vector`), then the ball predicted at the hitting point. The
bounds lie far beyond any rally's values; an estimate beyond one (a tracker's spin
gone astray) is clipped to it."""


def observation_bounds() -> tuple[FloatArray, FloatArray]:
    """The observation's lower and upper bounds (:data:`OBSERVATION_FIELDS`)."""
    high = np.array([bound for _, bound in OBSERVATION_FIELDS])
    low = np.where(high == 1.0, 0.0, -high)
    return low, high


SERVERS = ("either", "opponent", "robot")
"""Who serves a point: drawn from the episode's generator (``either``), or always one."""

REWARDS = ("point", "irl")
"""The reward kinds (see the module)."""


def action_bounds(config: AgentConfig | None = None) -> tuple[FloatArray, FloatArray]:
    """The action's lower and upper bounds: the hull of the robot's candidate grid
    (``config``'s; None: the default robot's)."""
    grid, t = (RobotPlayerConfig().agent if config is None else config).grid, ITTF_TABLE
    low = [min(grid.depth_fractions) * t.half_length_m, min(grid.width_fractions) * t.half_width_m]
    high = [max(grid.depth_fractions) * t.half_length_m, max(grid.width_fractions) * t.half_width_m]
    return (
        np.array([*low, min(grid.speeds_mps)]),
        np.array([*high, max(grid.speeds_mps)]),
    )


@dataclass(frozen=True)
class _Asked:
    """A return the learner chose for one ball."""

    target_xy_m: FloatArray
    speed_mps: float


class _LearnerChooser:
    """The robot's return chooser while a learner plays it: the first search for a
    ball waits for the learner's action (the agent asks again at its next tick), a
    later search for the same ball takes the same action."""

    def __init__(self, weights: RewardWeights, config: AgentConfig) -> None:
        self.weights, self.config = weights, config
        self.pending: ChoiceRequest | None = None
        self.answer: _Asked | None = None
        self.asked: dict[int, _Asked] = {}
        self.rankings: dict[int, list[Ranking]] = {}

    def __call__(self, request: ChoiceRequest, rng: np.random.Generator | None) -> Ranking | None:
        asked = self.asked.get(request.ball)
        if asked is None:
            if self.answer is None or self.pending is None or self.pending.ball != request.ball:
                self.pending, self.answer = request, None
                return None  # the environment hands the request to the learner
            asked, self.asked[request.ball] = self.answer, self.answer
            self.pending, self.answer = None, None
        c = self.config
        ranking = rank_near(
            request.state,
            self.weights,
            request.hit_point_m,
            asked.target_xy_m,
            asked.speed_mps,
            c.grid,
            c.noise,
        )
        self.rankings.setdefault(request.ball, []).append(ranking)
        return ranking


class StrategyEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """The robot's returns, chosen by a learner, in real rallies in the MuJoCo world.

    Args:
        opponent: The scripted opponent's style (``nice`` or ``competitive``).
        weights: A shipped name or a weight file: the robot's serve, and the reward
            with ``reward="irl"``.
        reward: ``point`` or ``irl`` (see the module).
        server: Who serves each point (:data:`SERVERS`).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's attribute)

    def __init__(
        self,
        opponent: str = "competitive",
        weights: str = DEFAULT,
        reward: str = "point",
        server: str = "either",
    ) -> None:
        from robot_tt.robot.kinematics import RobotModel
        from sim.player import scripted_policy

        scripted_policy(opponent)  # an unknown style is a SimError here, not at the reset
        if reward not in REWARDS:
            raise SimError(f"unknown reward {reward!r} (one of {', '.join(REWARDS)})")
        if server not in SERVERS:
            raise SimError(f"unknown server {server!r} (one of {', '.join(SERVERS)})")
        self.opponent, self.reward_kind, self.server = opponent, reward, server
        self.weights, _ = resolve_weights(weights)
        self._config = RobotPlayerConfig().agent  # the robot robot_vs_opponent makes
        low, high = action_bounds(self._config)
        self.action_space = spaces.Box(low.astype(np.float32), high.astype(np.float32))
        n = len(OBSERVATION_FIELDS)
        obs_low, obs_high = observation_bounds()
        self.observation_space = spaces.Box(obs_low.astype(np.float32), obs_high.astype(np.float32))
        self._model = RobotModel()
        self._setup: RobotMatchSetup | None = None
        self._chooser: _LearnerChooser | None = None
        self._rally: Rally | None = None
        self._rng: np.random.Generator | None = None
        self._point_server = Side.OPPONENT
        self._lets = 0
        self._last_observation = np.zeros(n, dtype=np.float32)
        self._earlier_strokes: list[Any] = []  # the robot's, in rallies replayed (lets)

    # --- Gymnasium's interface ---------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """A new point, run to the robot's first choice of a return."""
        super().reset(seed=seed)
        self._rng = self.np_random
        skipped: list[dict[str, Any]] = []
        for _ in range(1000):
            self._new_point()
            request, end = self._run()
            if request is not None:
                return self._observe(request), {"points_skipped": skipped}
            skipped.append(end)
        raise SimError("1000 points in a row in which the robot never chose a return")

    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Play ``action`` as the robot's return of the ball it is about to meet, and run
        on to its next choice or the end of the point."""
        chooser = self._chooser
        if chooser is None or chooser.pending is None:
            raise SimError("call reset() first: no return is asked for")
        a = np.clip(np.asarray(action, dtype=float).reshape(3), *action_bounds(self._config))
        ball = chooser.pending.ball
        chooser.answer = _Asked(a[:2].copy(), float(a[2]))
        strokes_before = len(self._robot_strokes())
        request, end = self._run()
        planned = self._planned(ball, strokes_before)
        reward = 0.0
        if self.reward_kind == "irl" and planned is not None:
            reward += planned["reward"]
        info: dict[str, Any] = {"planned": planned}
        if request is not None:
            return self._observe(request), reward, False, False, info
        info.update(end)
        won = end["winner"]
        if won is not None:
            sign = 1.0 if won == "robot" else -1.0
            # With the IRL reward, the terminal state's: its feature row times the weights.
            reward += (
                float(self.weights.reward(terminal_features([won == "robot"]))[0])
                if self.reward_kind == "irl"
                else sign
            )
        return self._last_observation.copy(), reward, won is not None, won is None, info

    def close(self) -> None:
        """Let the world go."""
        self._setup, self._chooser, self._rally = None, None, None

    # --- inside ------------------------------------------------------------------------

    def _new_point(self) -> None:
        """A fresh world and robot for the next point, served as :attr:`server` says."""
        assert self._rng is not None
        self._rally = None
        self._chooser = _LearnerChooser(self.weights, self._config)
        self._setup = robot_vs_opponent(
            self.weights, self.opponent, model=self._model, chooser=self._chooser
        )
        if self.server == "either":
            self._point_server = Side.ROBOT if self._rng.random() < 0.5 else Side.OPPONENT
        else:
            self._point_server = Side.ROBOT if self.server == "robot" else Side.OPPONENT
        self._lets = 0
        self._earlier_strokes = []
        sync_s = self._setup.world.config.sync_period_s
        if self._config.search_cost_s < sync_s:  # the learner answers a look later
            raise SimError(
                f"the robot's search costs {self._config.search_cost_s} s, less than the "
                f"{sync_s} s between two looks: its choice of return cannot wait for one"
            )
        self._start_rally()

    def _start_rally(self) -> None:
        setup = self._setup
        assert setup is not None and self._rng is not None
        if self._rally is not None:  # a replayed rally clears the robot's strokes
            self._earlier_strokes.extend(setup.robot.strokes)
        self._rally = Rally(setup.world, setup.players, self._point_server, self._rng)

    def _run(self) -> tuple[ChoiceRequest | None, dict[str, Any]]:
        """Run the point on until the robot asks for a return (that request) or the
        point ends (None, and how it ended). A let replays the rally."""
        chooser = self._chooser
        assert chooser is not None
        while True:
            rally = self._rally
            assert rally is not None
            while not rally.over:
                rally.advance()
                if not rally.over and chooser.pending is not None and chooser.answer is None:
                    return chooser.pending, {}
            chooser.pending, chooser.answer = None, None
            result = rally.record().result
            if result.winner is not None:
                winner = "robot" if result.winner is Side.ROBOT else "opponent"
                return None, {"winner": winner, "reason": result.reason}
            self._lets += 1
            if self._lets >= MAX_LETS_IN_A_ROW:
                return None, {"winner": None, "reason": result.reason}
            self._start_rally()

    def _observe(self, request: ChoiceRequest) -> NDArray[np.float32]:
        vector = np.concatenate(
            [
                request.state.vector()[0],
                request.hit_point_m,
                request.ball_velocity_world_mps,
                request.ball_spin_world_radps,
            ]
        )
        obs = np.clip(vector, *observation_bounds()).astype(np.float32)
        self._last_observation = obs
        return obs

    def _robot_strokes(self) -> list[Any]:
        """The robot's strokes of this point, in every rally of it (lets included)."""
        assert self._setup is not None
        return [*self._earlier_strokes, *self._setup.robot.strokes]

    def _planned(self, ball: int, strokes_before: int) -> dict[str, Any] | None:
        """The return the robot planned for ``ball`` after the learner's action, with its
        reward by the weights, or None if it planned none."""
        chooser = self._chooser
        assert chooser is not None
        strokes = self._robot_strokes()[strokes_before:]
        if not strokes:
            return None
        intended = strokes[0].intended
        target = np.asarray(intended.target_xy_m, dtype=float)
        asked = chooser.asked[ball]
        for ranking in chooser.rankings.get(ball, []):
            a = ranking.actions
            same = np.flatnonzero(
                np.all(a.target_xy_m == target, axis=1) & (a.speed_mps == intended.speed_mps)
            )
            if same.size:
                i = int(same[0])
                return {
                    "target_xy_m": target.tolist(),
                    "speed_mps": float(intended.speed_mps),
                    "as_asked": bool(
                        np.array_equal(target, asked.target_xy_m)
                        and intended.speed_mps == asked.speed_mps
                    ),
                    "reward": float(ranking.reward[i]),
                }
        raise SimError("the robot planned a return that none of its rankings holds")


def state_of(observation: ArrayLike) -> tuple[States, FloatArray]:
    """The strategy's state and the hitting point (m) an observation holds; the incoming
    ball's bounce entries, which the robot's strategy does not know, are NaN."""
    o = np.asarray(observation, dtype=float).reshape(len(OBSERVATION_FIELDS))
    nan = np.full(1, np.nan)
    state = States(
        bounce_xy_m=np.full((1, 2), np.nan),
        in_speed_mps=nan,
        in_angle_y_rad=nan,
        in_angle_z_rad=nan,
        self_xy_m=o[None, 5:7],
        opponent_xy_m=o[None, 7:9],
        opponent_elbow_xy_m=o[None, 9:11],
        opponent_velocity_xy_mps=o[None, 11:13],
        rally_state=[int(np.argmax(o[13:16]))],
    )
    return state, o[16:19].copy()


class WeightsPolicy:
    """A policy for the environment that plays what reward weights rank first: the
    robot's own choice of return with those weights, as a baseline for a learner.

    Args:
        weights: A shipped name or a weight file.
    """

    def __init__(self, weights: str = DEFAULT) -> None:
        self.weights, self.label = resolve_weights(weights)
        self._config = RobotPlayerConfig().agent

    def __call__(self, observation: ArrayLike) -> NDArray[np.float32]:
        """The best return by expected reward from the observed state (the middle of
        the action's bounds if no candidate clears the net)."""
        state, hit = state_of(observation)
        c = self._config
        ranking = rank_candidates(state, self.weights, hit, c.grid, c.noise)
        low, high = action_bounds(c)
        if len(ranking) == 0:
            return ((low + high) / 2.0).astype(np.float32)
        i = int(ranking.order[0])
        a = ranking.actions
        best = np.array([*a.target_xy_m[i], a.speed_mps[i]])
        return np.clip(best, low, high).astype(np.float32)


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="sim.gym_env:StrategyEnv")
