"""sim: the MuJoCo table tennis world and everything that runs inside it.

Only this package imports ``mujoco``. The robot's controller never imports it:
it sees the world through observations and answers with torques.
"""

from __future__ import annotations


class SimError(Exception):
    """Root of every error raised by the ``sim`` package."""


__all__ = ["SimError"]
