"""sim: the MuJoCo table tennis world and everything that runs inside it.

Only this package imports ``mujoco``. The robot's controller never imports it:
it sees the world through observations and answers with torques. On Linux without a
display, importing the package (before ``mujoco`` itself) makes MuJoCo render
off-screen with EGL (``MUJOCO_GL=egl``) unless ``MUJOCO_GL`` is set.
"""

from __future__ import annotations

import os
import sys

# Off-screen pictures need an OpenGL back end before MuJoCo loads; on a Linux machine
# with no display, EGL (GPU or CPU) is the one that works without one (MuJoCo takes it
# on Linux only). A user's MUJOCO_GL stands.
if sys.platform.startswith("linux") and not (
    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
):
    os.environ.setdefault("MUJOCO_GL", "egl")


class SimError(Exception):
    """Root of every error raised by the ``sim`` package."""


__all__ = ["SimError"]
