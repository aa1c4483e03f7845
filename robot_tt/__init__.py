"""robot_tt: a simulated table tennis robot with a strategy learned by inverse RL.

The core of the package (``robot_tt.core.geometry``, ``robot_tt.core.rules``,
``robot_tt.core.ball`` and ``robot_tt.core.ball_data``) is pure numpy and shared by the
simulator, the strategy and the robot's own predictors.

World frame (see DESIGN.md section 3): origin at the centre of the table
surface, x along the table from the robot's end (x < 0) to the opponent's end
(x > 0), y across the table to the robot's left, z up. SI units everywhere.
"""

from __future__ import annotations

__version__ = "0.1.0"


class RobotTTError(Exception):
    """Root of every error raised by the ``robot_tt`` package."""


__all__ = ["RobotTTError", "__version__"]
