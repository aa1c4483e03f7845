"""Example 3: the robot plays rallies against the scripted opponent, with two reward weights.

The robot (camera, Kalman tracker, IK and Ruckig strokes, torque control) and
a scripted opponent share one MuJoCo world; the referee decides each rally.
The same points are played with the shipped learned weights and with
``examples/weights/long_forehand.json``, which rewards only the opponent's
long forehand cell: where the robot's returns bounce shows that the weights
drive its play.

    python examples/03_robot_rallies.py [--points 4] [--seed 0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from robot_tt.core.contact import Surface
from robot_tt.core.geometry import CELL_COLUMNS, CELL_ROWS, ITTF_TABLE, Side
from robot_tt.robot.kinematics import RobotModel
from sim.rally import play_rally
from sim.scenario import robot_vs_opponent
from strategy.weights import resolve_weights

LONG_FOREHAND = Path(__file__).resolve().parent / "weights" / "long_forehand.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    model = RobotModel()  # pinocchio: kinematics, dynamics and limits of urdf/robot.urdf
    for label, weights in (
        ("mms", resolve_weights("mms")[0]),
        ("long forehand", resolve_weights(str(LONG_FOREHAND))[0]),
    ):
        setup = robot_vs_opponent(weights, "nice", model=model)  # a fresh world, same points
        rng = np.random.default_rng(args.seed)
        landings = []
        for k in range(args.points):
            server = Side.ROBOT if k % 2 == 0 else Side.OPPONENT
            record = play_rally(setup.world, setup.players, server, rng)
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
        counts = ITTF_TABLE.heat_map(landings)  # rows from the net, columns from backhand
        cells = ", ".join(
            f"{CELL_ROWS[i]} {CELL_COLUMNS[j]} {n}" for (i, j), n in np.ndenumerate(counts) if n
        )
        print(f"{label:>13}: {len(landings)} returns landed ({cells or 'none'})")


if __name__ == "__main__":
    main()
