"""sim: the MuJoCo table tennis world and everything that runs inside it.

Only this package imports ``mujoco``. The robot's controller never imports it:
it sees the world through observations and answers with torques. Without a display,
importing the package makes MuJoCo render off-screen with EGL (``MUJOCO_GL=egl``)
unless ``MUJOCO_GL`` is set.
"""

from __future__ import annotations

import os

# Off-screen pictures need an OpenGL back end before MuJoCo loads; on a machine with no
# display, EGL (GPU or CPU) is the one that works without one. A user's MUJOCO_GL stands.
if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")


class SimError(Exception):
    """Root of every error raised by the ``sim`` package."""


__all__ = ["SimError"]
