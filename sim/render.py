"""Off-screen pictures of the world (no display needed: set ``MUJOCO_GL=egl`` or ``osmesa``)."""

from __future__ import annotations

import contextlib
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray

from robot_tt.core.files import FileError, PendingFile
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


class VideoWriter:
    """Writes frames of a world to an H.264 MP4 file as the simulation runs.

    Call :meth:`maybe_capture` after every physics step; it renders a frame
    whenever another ``1 / fps`` of simulated time has passed, so the video
    plays in real time. The encoder is the ffmpeg binary that ships with the
    ``imageio-ffmpeg`` package.

    Args:
        world: The world to film.
        path: The MP4 file to write.
        fps: Frames per second of video (and of simulated time).
        width_px, height_px: Frame size (even numbers, at most 1280 x 720).
        camera: One of :data:`CAMERAS`.
    """

    def __init__(
        self,
        world: TableWorld,
        path: Path | str,
        fps: int = 30,
        width_px: int = 960,
        height_px: int = 540,
        camera: str = "side",
    ) -> None:
        import imageio_ffmpeg

        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise SimError(f"a video is written as .mp4, not {self.path.name!r}")
        self.world = world
        try:
            self._pending = PendingFile(self.path)  # renamed into place by close()
        except FileError as exc:
            raise SimError(str(exc)) from None
        try:
            self._snap = Snapshotter(world, width_px, height_px, camera)
        except BaseException:  # no OpenGL, or interrupted: no temporary file left
            self._pending.discard()
            raise
        self._period = 1.0 / fps
        self._next = world.time_s
        self.frames = 0
        try:
            self._writer = imageio_ffmpeg.write_frames(
                str(self._pending.path),
                (width_px, height_px),
                fps=fps,
                macro_block_size=1,
                quality=7,
                output_params=["-f", "mp4"],
            )
            self._writer.send(None)  # start ffmpeg
        except BaseException as exc:
            self._snap.close()
            self._pending.discard()
            if isinstance(exc, OSError | RuntimeError):
                raise SimError(f"cannot write the video {self.path}: {exc}") from exc
            raise

    def maybe_capture(self) -> None:
        """Render a frame if one is due."""
        if self.world.time_s + 1e-12 < self._next:
            return
        self._next += self._period
        if self._next < self.world.time_s:  # fell behind (the world was stepped unfilmed)
            self._next = self.world.time_s + self._period
        try:
            self._writer.send(np.ascontiguousarray(self._snap.frame()))
        except OSError as exc:
            raise SimError(f"ffmpeg stopped writing {self.path}: {exc}") from exc
        self.frames += 1

    def close(self) -> None:
        """Finish the file, rename it into place and release the renderer."""
        try:
            self._writer.close()
            self._pending.commit()
        except OSError as exc:
            raise SimError(f"ffmpeg could not finish {self.path}: {exc}") from exc
        except FileError as exc:
            raise SimError(str(exc)) from None
        finally:
            self._pending.discard()  # nothing left behind if it failed
            self._snap.close()

    def abort(self) -> None:
        """Stop without a file (an interrupted or failed run): the target is untouched."""
        try:
            with contextlib.suppress(Exception):
                self._writer.close()
        finally:
            self._pending.discard()
            self._snap.close()


class LiveViewer:
    """MuJoCo's interactive viewer on the world, kept in step with the simulation.

    It needs a display; without one (no ``DISPLAY`` or ``WAYLAND_DISPLAY``) it
    raises at once, saying so, rather than failing inside GL.

    Raises:
        SimError: if there is no display or the viewer cannot open.
    """

    def __init__(self, world: TableWorld) -> None:
        import os

        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise SimError(
                "--viewer needs a display, and this machine has none (DISPLAY is not set); "
                "film the match off-screen with --video match.mp4 instead"
            )
        try:
            import mujoco.viewer

            self._handle = mujoco.viewer.launch_passive(world.model, world.data)
        except Exception as exc:  # GL and windowing failures come as several types
            raise SimError(
                f"cannot open MuJoCo's viewer ({exc.__class__.__name__}: {exc})"
            ) from exc
        self.world = world
        self._next_s = world.time_s

    def sync(self) -> None:
        """Show the world (about 60 times per simulated second)."""
        if self.world.time_s + 1e-12 < self._next_s:
            return
        self._next_s = max(self._next_s + 1.0 / 60.0, self.world.time_s)
        if self._handle.is_running():
            self._handle.sync()

    def close(self) -> None:
        """Close the window."""
        self._handle.close()
