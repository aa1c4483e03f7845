"""robot_tt: a simulated table tennis robot with a strategy learned by inverse RL.

The project's packages are layers, and imports run one way (lowest first;
``tests/test_layers.py`` enforces it):

1. :mod:`robot_tt.core`: the numpy facts of the game (the ball and its flight,
   contacts, the table, the laws, shots, the real ball data);
2. :mod:`strategy`: the paper's MDP, reward features and weights, return
   selection and the IRL methods (MMG, MMS, RE);
3. :mod:`robot_tt.robot`: the robot's own computer (kinematics, IK, Ruckig
   plans, strokes, the ball tracker, the controller and the agent that ties
   them together, :class:`robot_tt.robot.agent.RobotAgent`);
4. :mod:`sim`: the MuJoCo world, the players, the referee and the scenarios;
5. :mod:`robot_tt.app`: the ``robot-tt`` command and its plots.

This module holds only the version and the root exception of the robot_tt
package. Frames and units: ``docs/architecture.md`` (SI units everywhere; the
world frame has its origin at the centre of the table surface, x from the
robot's end to the opponent's, y to the robot's left, z up).
"""

from __future__ import annotations

__version__ = "0.1.0"


class RobotTTError(Exception):
    """Root of every error raised by the ``robot_tt`` package."""


__all__ = ["RobotTTError", "__version__"]
