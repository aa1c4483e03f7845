"""Off-screen pictures of the world (no display needed: set ``MUJOCO_GL=egl`` or ``osmesa``)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from sim import SimError
from sim.world import TableWorld

CAMERAS = ("side", "behind_robot")
"""The fixed cameras of the world."""


class Snapshotter:
    """Renders RGB frames of a world from one of its cameras.

    Args:
        world: The world to draw.
        width_px, height_px: Frame size, at most 1280 x 720.
        camera: One of :data:`CAMERAS`.
    """

    def __init__(
        self, world: TableWorld, width_px: int = 960, height_px: int = 540, camera: str = "side"
    ) -> None:
        if camera not in CAMERAS:
            raise SimError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERAS)}")
        self.world = world
        self.camera = camera
        try:
            self._renderer = mujoco.Renderer(world.model, height_px, width_px)
        except Exception as exc:  # GL set-up failures come as several exception types
            raise SimError(
                f"cannot render off-screen ({exc.__class__.__name__}: {exc}); "
                "set MUJOCO_GL=egl, or MUJOCO_GL=osmesa after installing libosmesa6"
            ) from exc

    def frame(self) -> NDArray[np.uint8]:
        """The current scene as an (height, width, 3) RGB array."""
        self._renderer.update_scene(self.world.data, camera=self.camera)
        return self._renderer.render()

    def save_png(self, path: Path | str) -> Path:
        """Write the current scene to a PNG file and return its path."""
        from PIL import Image

        out = Path(path)
        try:
            Image.fromarray(self.frame()).save(out, format="PNG")
        except OSError as exc:
            raise SimError(f"cannot write {out}: {exc}") from exc
        return out

    def close(self) -> None:
        """Release the GL context."""
        self._renderer.close()
