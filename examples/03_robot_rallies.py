"""Example 3: the robot plays rallies against the scripted opponent, with two reward weights.

The robot (camera, Kalman tracker, IK and Ruckig strokes, torque control) and
a scripted opponent share one MuJoCo world; the referee decides each rally.
The same points are played with the shipped learned weights and with a file
that rewards only the opponent's long forehand cell: where the robot's
returns bounce shows that the weights drive its play.

    python examples/03_robot_rallies.py [--points 4] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from robot_tt.contact import Surface
from robot_tt.geometry import Side
from robot_tt.kinematics import RobotModel
from sim.player import VirtualPlayer, scripted_policy
from sim.rally import play_rally
from sim.robot import robot_world
from sim.robot_player import RobotPlayer
from strategy.features import FEATURE_NAMES
from strategy.weights import RewardWeights, resolve_weights


def long_forehand_only() -> RewardWeights:
    """Weights that reward nothing but a bounce in the opponent's long forehand cell."""
    v = np.zeros(len(FEATURE_NAMES))
    v[FEATURE_NAMES.index("cell_long_forehand")] = 1.0
    return RewardWeights(v, {"description": "only the long forehand cell"})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    model = RobotModel()  # pinocchio: kinematics, dynamics and limits of urdf/robot.urdf
    for label, weights in (
        ("mms", resolve_weights("mms")[0]),
        ("long forehand", long_forehand_only()),
    ):
        world, arm = robot_world()
        robot = RobotPlayer(model, arm, weights)
        opponent = VirtualPlayer(Side.OPPONENT, scripted_policy("nice"), name="opponent")
        players = {Side.ROBOT: robot, Side.OPPONENT: opponent}
        rng = np.random.default_rng(args.seed)
        landings = []
        for k in range(args.points):
            server = Side.ROBOT if k % 2 == 0 else Side.OPPONENT
            record = play_rally(world, players, server, rng)  # type: ignore[arg-type]
            events = record.events
            for i, e in enumerate(events[:-1]):
                if (
                    e.surface is Surface.ROBOT_RACKET
                    and events[i + 1].surface is Surface.OPPONENT_COURT
                ):
                    landings.append(events[i + 1].position_world_m[:2])
            winner = (
                "nobody (a let)"
                if record.result.winner is None
                else record.result.winner.name.lower()
            )
            print(
                f"{label:>13}: point {k + 1} ({server.name.lower()} serves) to {winner}, "
                f"{record.result.reason} after {record.result.strokes} strokes"
            )
        xy = np.array(landings).reshape(-1, 2)
        mean = "none" if len(xy) == 0 else np.round(xy.mean(axis=0), 2).tolist()
        print(f"{label:>13}: {len(xy)} returns landed, mean bounce point (x, y) {mean} m")


if __name__ == "__main__":
    main()
