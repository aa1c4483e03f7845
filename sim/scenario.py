"""Scenarios as objects: the set-ups that put players into a world, built in one place.

:func:`robot_vs_opponent` is the robot (camera, Kalman tracker, IK and Ruckig
strokes under torque control) against the scripted opponent in the robot's
MuJoCo world, as ``robot-tt match``, ``robot-tt evaluate`` (one point per
fresh set-up), ``robot-tt bench`` and example 3 play it. The construction
order is fixed (the world, the robot, the opponent), so a set-up built here
plays bit for bit the same points as one wired by hand in that order.
What the robot did (decisions, refusals, limit violations) is its agent's
record, ``setup.robot.stats`` (:class:`robot_tt.robot.agent.AgentStats`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from robot_tt.core.geometry import Side
from robot_tt.robot.agent import ReturnChooser
from robot_tt.robot.kinematics import RobotModel
from sim.player import VirtualPlayer, scripted_opponent
from sim.robot import robot_world
from sim.robot_player import RobotPlayer, RobotPlayerConfig
from sim.world import TableWorld
from strategy.weights import RewardWeights

if TYPE_CHECKING:
    from sim.player import Player


@dataclass(frozen=True)
class RobotMatchSetup:
    """The robot against the scripted opponent in one world.

    Attributes:
        world: The robot's MuJoCo world (the table scene with the robot in it).
        robot: The robot player, at the robot's end.
        opponent: The scripted opponent, at the other end.
        opponent_style: The opponent's style.
        players: Who plays each end, as the rally runner takes them.
    """

    world: TableWorld
    robot: RobotPlayer
    opponent: VirtualPlayer
    opponent_style: str
    players: dict[Side, Player] = field(repr=False)


def robot_vs_opponent(
    weights: RewardWeights,
    opponent_style: str = "nice",
    *,
    model: RobotModel | None = None,
    config: RobotPlayerConfig | None = None,
    chooser: ReturnChooser | None = None,
) -> RobotMatchSetup:
    """A fresh robot world with the robot playing ``weights`` against an ``opponent_style``
    scripted opponent.

    ``model`` is the robot's kinematics and dynamics (loading the description takes a
    while: pass one to share it between set-ups); a new one by default. ``chooser``
    ranks the robot's candidate returns instead of ``weights`` (the serve stays the
    weights'; see :class:`robot_tt.robot.agent.ReturnChooser`).
    """
    world, arm = robot_world()
    model = RobotModel() if model is None else model
    robot = RobotPlayer(
        model, arm, weights, RobotPlayerConfig() if config is None else config, chooser=chooser
    )
    opponent = scripted_opponent(opponent_style)
    players: dict[Side, Player] = {Side.ROBOT: robot, Side.OPPONENT: opponent}
    return RobotMatchSetup(world, robot, opponent, opponent_style, players)
