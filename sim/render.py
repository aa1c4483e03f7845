"""Off-screen pictures of the world (no display needed: set ``MUJOCO_GL=egl`` or ``osmesa``).

Besides the world's own bodies a frame can show what makes a rally watchable
(:class:`Snapshotter`): the scripted opponent as a figure holding its racket (drawn
only, never touched by the ball), a short trail behind the ball, and caption lines
(the score, the point's events) in a box at the top left.
"""

from __future__ import annotations

import contextlib
import functools
from collections import deque
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.files import FileError, PendingFile
from robot_tt.core.geometry import DEFAULT_RACKET, ITTF_BALL, ITTF_TABLE
from sim import SimError
from sim.world import TableWorld

FloatArray = NDArray[np.float64]

CAMERAS = ("broadcast", "robot", "side")
"""The fixed cameras of the world: ``broadcast`` (raised, beside the table, framing
the table and both players), ``robot`` (behind the robot) and ``side`` (level with the
table, from its side)."""

TRAIL_S = 0.2
"""How far back the ball's trail reaches, s."""

_FLOOR_Z_M = ITTF_TABLE.floor_z_m
_SKIN = np.array([0.86, 0.68, 0.55, 1.0], dtype=np.float32)
_SHIRT = np.array([0.15, 0.35, 0.75, 1.0], dtype=np.float32)
_TROUSERS = np.array([0.12, 0.12, 0.16, 1.0], dtype=np.float32)
_TRAIL = np.array([1.0, 0.55, 0.1, 0.55], dtype=np.float32)


def figure_segments(
    body_xy_m: ArrayLike, hand_world_m: ArrayLike, side_sign: float
) -> list[tuple[FloatArray, FloatArray, float, str]]:
    """A standing player's figure as capsules (from, to, radius m, part), its racket hand
    at ``hand_world_m``: legs, torso, head, and an arm of two 0.31 m segments from the
    shoulder on its forehand side (``side_sign``: +1 at the far end, -1 at the robot's).
    The body stands at least 0.25 m behind the hand (away from the table); for a hand
    beyond the arm's reach it crouches (a hand far below the shoulder) and steps
    towards it, as a player does."""
    x, y = (float(v) for v in np.asarray(body_xy_m, dtype=float).reshape(2))
    hand = np.asarray(hand_world_m, dtype=float).reshape(3)
    # The body stands behind its racket hand, seen from the table (a swing's back end
    # carries the racket past the body's centre; the body turns and follows it).
    x = side_sign * max(side_sign * x, side_sign * float(hand[0]) + 0.25)
    floor = _FLOOR_Z_M
    upper, fore = 0.31, 0.31
    reach_m = 0.97 * (upper + fore)
    shoulder = np.array([x, y + 0.2 * side_sign, floor + 1.38])
    # A hand far below the shoulder: the body crouches (a low ball), down to where the hand
    # is within 0.9 of the reach in height; then it steps across to bring it in reach.
    crouch = max(0.0, (shoulder[2] - float(hand[2])) - 0.9 * reach_m)
    shoulder[2] -= crouch
    flat = hand[:2] - shoulder[:2]
    across_m = float(np.linalg.norm(flat))
    room = float(np.sqrt(max(reach_m**2 - (float(hand[2]) - shoulder[2]) ** 2, 0.0)))
    if across_m > room:  # step towards the ball: the hand stays in reach
        step = flat * (1.0 - room / across_m)
        x, y = x + float(step[0]), y + float(step[1])
        shoulder[:2] += step
    reach = hand - shoulder
    distance = float(np.linalg.norm(reach))
    u = reach / max(distance, 1e-9)
    along = (upper**2 - fore**2 + distance**2) / (2.0 * max(distance, 1e-9))
    across = float(np.sqrt(max(upper**2 - along**2, 0.0)))
    down = np.array([0.0, 0.0, -1.0]) - u * float(-u[2])
    n = down / max(float(np.linalg.norm(down)), 1e-9)
    elbow = shoulder + along * u + across * n
    hip, neck = floor + 0.92 - crouch, floor + 1.42 - crouch

    def at(dy: float, z: float) -> FloatArray:
        return np.array([x, y + dy, z])

    return [
        (at(-0.11, floor + 0.08), at(-0.08, hip), 0.065, "trousers"),
        (at(0.11, floor + 0.08), at(0.08, hip), 0.065, "trousers"),
        (at(0.0, hip), at(0.0, neck), 0.16, "shirt"),
        (at(0.0, neck + 0.14), at(0.0, neck + 0.15), 0.11, "skin"),
        (shoulder, elbow, 0.05, "shirt"),
        (elbow, hand, 0.042, "skin"),
    ]


def event_words(event: ContactEvent) -> str:
    """What a contact was, in plain words."""
    return {
        Surface.ROBOT_COURT: "bounce on the robot's side",
        Surface.OPPONENT_COURT: "bounce on the opponent's side",
        Surface.TABLE_SIDE: "off the table's edge",
        Surface.NET: "the net",
        Surface.FLOOR: "the floor",
        Surface.ROBOT_RACKET: "the robot hits",
        Surface.OPPONENT_RACKET: "the opponent hits",
        Surface.ROBOT_BODY: "hit the robot's arm",
    }[event.surface]


class Snapshotter:
    """Renders RGB frames of a world from one of its cameras.

    Args:
        world: The world to draw.
        width_px, height_px: Frame size, at most 1280 x 720.
        camera: One of :data:`CAMERAS`.
        opponent_body_xy_m: Where the opponent's body stands on the floor plan (world
            frame, m), asked at every frame: its figure is drawn holding the world's
            opponent racket (None: no figure).
        caption: Lines of text for the frame's top left, asked at every frame.
    """

    def __init__(
        self,
        world: TableWorld,
        width_px: int = 960,
        height_px: int = 540,
        camera: str = "side",
        opponent_body_xy_m: Callable[[], ArrayLike] | None = None,
        caption: Callable[[], Sequence[str]] | None = None,
    ) -> None:
        if camera not in CAMERAS:
            raise SimError(f"unknown camera {camera!r}; choose one of {', '.join(CAMERAS)}")
        self.world = world
        self.camera = camera
        self._body_xy = opponent_body_xy_m
        self._caption = caption
        self._trail: deque[tuple[float, FloatArray]] = deque()
        self._racket_mocap = -1
        if opponent_body_xy_m is not None:
            body = world.model.body(Surface.OPPONENT_RACKET.value)
            self._racket_mocap = int(body.mocapid[0])
            if self._racket_mocap < 0:
                raise SimError("the opponent's figure needs the world's opponent racket")
        try:
            self._renderer = mujoco.Renderer(world.model, height_px, width_px)
        except Exception as exc:  # GL set-up failures come as several exception types
            raise SimError(
                f"cannot render off-screen ({exc.__class__.__name__}: {exc}); "
                "set MUJOCO_GL=egl, or MUJOCO_GL=osmesa after installing libosmesa6"
            ) from exc

    def note_ball(self) -> None:
        """Remember where the ball is now, for its trail (call it as the world steps)."""
        t = self.world.time_s
        self._trail.append((t, self.world.ball_position_m().copy()))
        while self._trail and self._trail[0][0] < t - TRAIL_S:
            self._trail.popleft()

    def frame(self) -> NDArray[np.uint8]:
        """The current scene as an (height, width, 3) RGB array."""
        self._renderer.update_scene(self.world.data, camera=self.camera)
        scene = self._renderer.scene
        if self._body_xy is not None:
            for start, end, radius, part in figure_segments(
                self._body_xy(), self._hand_world_m(), 1.0
            ):
                colour = {"skin": _SKIN, "shirt": _SHIRT, "trousers": _TROUSERS}[part]
                _capsule(scene, start, end, radius, colour)
        now = self.world.time_s
        for t, p in list(self._trail)[:-1]:
            fade = float(np.clip(1.0 - (now - t) / TRAIL_S, 0.0, 1.0))
            colour = _TRAIL * np.array([1.0, 1.0, 1.0, fade], dtype=np.float32)
            _sphere(scene, p, ITTF_BALL.radius_m * (0.6 + 0.9 * fade), colour)
        image = self._renderer.render()
        lines = list(self._caption()) if self._caption is not None else []
        return _with_caption(image, lines) if lines else image

    def _hand_world_m(self) -> FloatArray:
        """Where the opponent holds its racket: the end of the handle, m."""
        d = self.world.data
        pos = d.mocap_pos[self._racket_mocap]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, d.mocap_quat[self._racket_mocap])
        r = DEFAULT_RACKET
        return pos + rot.reshape(3, 3) @ np.array([-(r.blade_radius_m + r.handle_length_m), 0, 0])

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


def _add_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None  # a full scene draws what it has
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def _capsule(
    scene: mujoco.MjvScene, start: FloatArray, end: FloatArray, radius: float, rgba: NDArray
) -> None:
    geom = _add_geom(scene)
    if geom is None:
        return
    mujoco.mjv_initGeom(
        geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
    )
    mujoco.mjv_connector(
        geom, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(start), np.asarray(end)
    )


def _sphere(scene: mujoco.MjvScene, at: FloatArray, radius: float, rgba: NDArray) -> None:
    geom = _add_geom(scene)
    if geom is None:
        return
    mujoco.mjv_initGeom(
        geom,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius, 0.0, 0.0]),
        np.asarray(at, dtype=float),
        np.eye(3).ravel(),
        rgba,
    )


@functools.cache
def _font(size: int) -> Any:
    """Pillow's own font at ``size`` pixels (loaded once per size)."""
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # an old Pillow: its small bitmap font
        return ImageFont.load_default()


def _with_caption(image: NDArray[np.uint8], lines: Sequence[str]) -> NDArray[np.uint8]:
    """The frame with ``lines`` in white on a dark box at its top left."""
    from PIL import Image, ImageDraw

    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture, "RGBA")
    size = max(12, image.shape[0] // 30)
    font = _font(size)
    gap = size // 3
    boxes = [draw.textbbox((0, 0), line, font=font) for line in lines]
    width = max(b[2] - b[0] for b in boxes) + 2 * gap
    height = sum(b[3] - b[1] + gap for b in boxes) + gap
    draw.rectangle((gap, gap, gap + width, gap + height), fill=(0, 0, 0, 160))
    y = 2 * gap
    for line, box in zip(lines, boxes, strict=True):
        draw.text((2 * gap, y - box[1]), line, fill=(255, 255, 255, 255), font=font)
        y += box[3] - box[1] + gap
    return np.asarray(picture)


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
        opponent_body_xy_m, caption: As for :class:`Snapshotter`.
    """

    def __init__(
        self,
        world: TableWorld,
        path: Path | str,
        fps: int = 30,
        width_px: int = 960,
        height_px: int = 540,
        camera: str = "side",
        opponent_body_xy_m: Callable[[], ArrayLike] | None = None,
        caption: Callable[[], Sequence[str]] | None = None,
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
            self._snap = Snapshotter(
                world, width_px, height_px, camera, opponent_body_xy_m, caption
            )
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
        """Note the ball for its trail, and render a frame if one is due."""
        self._snap.note_ball()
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

    It needs a display; without one (on Linux: no ``DISPLAY`` or ``WAYLAND_DISPLAY``)
    it raises at once, saying so, rather than failing inside GL.

    Raises:
        SimError: if there is no display or the viewer cannot open.
    """

    def __init__(self, world: TableWorld) -> None:
        import os
        import sys

        # As robot_tt.app.options.check_viewer judges it (the command checks it first):
        # on Linux a display is named by DISPLAY or WAYLAND_DISPLAY; elsewhere by nothing.
        if sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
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
