"""Where the robot description lives (no library needed to ask).

The simulator loads it with MuJoCo, the robot's own code with pinocchio
(:mod:`robot_tt.robot.kinematics`); both read the same file.
"""

from __future__ import annotations

from pathlib import Path

URDF_PATH = Path(__file__).resolve().parents[2] / "urdf" / "robot.urdf"
"""The robot description (in the source tree: install the project with ``pip install -e``)."""

LIMITS_PATH = URDF_PATH.with_name("limits.json")
"""Acceleration and jerk limits per joint, beside the URDF."""
