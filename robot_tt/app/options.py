"""What the ``robot-tt`` commands share: the parser class, argument types, option builders
and the one resolver of ``--weights``.

A bad value is a usage error: a one-line message and exit status 2, raised
either by argparse (through :class:`Parser`) or, for what only the command can
judge (a weight file, a video name), as :class:`UsageError`.
"""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NoReturn, TypeAlias

if TYPE_CHECKING:
    from strategy.weights import RewardWeights

EXIT_FAILURE = 1
EXIT_USAGE = 2

OPPONENT_STYLES = ("cooperative", "nice", "competitive")
"""The scripted opponent's styles (``sim.player.scripted_policy``)."""

SHIPPED_HELP = "a shipped name (mms, mmg, re, centre, random) or a weight file"

SYNTHETIC_EXPERT = "synthetic expert (default)"
"""The label of the synthetic expert's weights, the default of ``rally`` and ``drill``."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block), and whose every
    option with a default says it in ``--help``."""

    def add_argument(self, *args: Any, **kwargs: Any) -> argparse.Action:
        action = super().add_argument(*args, **kwargs)
        default = action.default
        shown = action.option_strings and action.help is not argparse.SUPPRESS
        if shown and not (default is None or default is False or default == argparse.SUPPRESS):
            text = action.help or ""
            if "default" not in text:
                action.help = f"{text} (default {default})" if text else f"default {default}"
        return action

    def error(self, message: str) -> NoReturn:
        from robot_tt.app.output import plain

        self.exit(EXIT_USAGE, f"{self.prog}: error: {plain(message)}\n")


Subcommands: TypeAlias = "argparse._SubParsersAction[Parser]"  # what add_subparsers returns
"""The root parser's sub-command registry, handed to each family's ``add_parsers``."""


class UsageError(Exception):
    """A command-line value that only the command itself can judge."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a long command; its text says how far the command got."""


# --- argument types -----------------------------------------------------------------------


def int_at_least(minimum: int) -> Callable[[str], int]:
    """An argument type: an integer of at least ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    return parse


def odd_at_least_one(text: str) -> int:
    """An argument type: an odd positive integer (best of N)."""
    value = int_at_least(1)(text)
    if value % 2 == 0:
        raise argparse.ArgumentTypeError(f"must be odd (a match is best of N), got {value}")
    return value


def positive_float(text: str) -> float:
    """An argument type: a finite positive number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


# --- option builders ----------------------------------------------------------------------


def add_seed(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """``--seed N`` (N >= 0, default 0)."""
    parser.add_argument(
        "--seed",
        type=int_at_least(0),
        default=0,
        help=help or "the random seed: the same seed gives the same result",
    )


def add_json(parser: argparse.ArgumentParser, what: str = "object") -> None:
    """``--json``: print one JSON ``what`` (object or list) instead of text."""
    parser.add_argument("--json", action="store_true", help=f"print one JSON {what}")


def add_opponent(parser: argparse.ArgumentParser, default: str = "nice") -> None:
    """``--opponent STYLE``, one of :data:`OPPONENT_STYLES`."""
    parser.add_argument(
        "--opponent",
        choices=OPPONENT_STYLES,
        default=default,
        help="the scripted opponent's style: cooperative (slow, to the other player, "
        "middle depth), nice (towards the other player where it can), competitive (deep "
        "and away from the other player, fast)",
    )


def add_weights(parser: argparse.ArgumentParser, help: str, repeat: bool = False) -> None:
    """``--weights``: a shipped name or a weight file (read by :func:`weights_arg`);
    ``repeat`` collects every one given into a list."""
    if repeat:
        parser.add_argument("--weights", action="append", help=help)
    else:
        parser.add_argument("--weights", help=help)


VIDEO_CAMERAS = ("broadcast", "robot", "side")
"""The world's cameras a video can be filmed from (``sim.render.CAMERAS``)."""


def add_video(parser: argparse.ArgumentParser, what: str, camera: str = "broadcast") -> None:
    """``--video MP4``: also film ``what`` off-screen (checked by :func:`check_video`),
    and ``--camera`` (default ``camera``)."""
    parser.add_argument("--video", metavar="MP4", help=f"also film the {what} off-screen")
    parser.add_argument(
        "--camera",
        choices=VIDEO_CAMERAS,
        default=camera,
        help="the video's camera: broadcast (raised beside the table: the table and both "
        "players), robot (behind the robot) or side (level with the table) "
        f"(default {camera})",
    )


def add_jobs(parser: argparse.ArgumentParser) -> None:
    """``--jobs N``: processes to use (default 1)."""
    parser.add_argument("--jobs", type=int_at_least(1), default=1, help="processes to use")


BACKENDS = ("local", "ray")
"""Where ``evaluate`` and ``sweep`` play their points (``sim.parallel``, ``sim.cluster``)."""


def add_backend(parser: argparse.ArgumentParser) -> None:
    """``--backend local|ray`` and ``--address ADDR`` (checked by :func:`check_backend`)."""
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: --jobs processes on this machine (default); ray: tasks on a Ray cluster "
        '(the cluster extra: pip install -e ".[cluster]"), a local Ray instance with --jobs '
        "CPUs unless --address is given; the results are the same",
    )
    parser.add_argument(
        "--address",
        metavar="ADDR",
        help="the Ray cluster's address (host:port, as `ray start --head` prints it, or "
        "auto); only with --backend ray",
    )


def check_backend(args: argparse.Namespace) -> None:
    """A Ray address only with the Ray backend, and Ray installed for it: checked before
    anything loads (a one-line error)."""
    if args.address is not None and args.backend != "ray":
        raise UsageError("--address needs --backend ray")
    if args.backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise UsageError('--backend ray needs Ray: pip install -e ".[cluster]"')


def check_viewer(wanted: bool) -> None:
    """``--viewer`` needs a display: refused before anything loads (a one-line error)."""
    import os
    import sys

    on_linux = sys.platform.startswith("linux")  # elsewhere a display needs no variable
    if wanted and on_linux and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise UsageError(
            "--viewer needs a display, and this machine has none (DISPLAY is not set); "
            "film the match off-screen with --video match.mp4 instead"
        )


def add_games(parser: argparse.ArgumentParser, help: str) -> None:
    """``--games N``: a match is best of N (odd, default 5)."""
    parser.add_argument("--games", type=odd_at_least_one, default=5, help=help)


def add_points_to_win(parser: argparse.ArgumentParser, fewer_for: str) -> None:
    """``--points N``: a game is won at N points, two clear (default 11)."""
    parser.add_argument(
        "--points",
        type=int_at_least(1),
        default=11,
        help=f"a game is won at N points, two clear (default 11; fewer for {fewer_for})",
    )


def add_demonstration_arguments(parser: argparse.ArgumentParser) -> None:
    """``--demos FOLDER --expert NAME``: the demonstrations to learn from."""
    parser.add_argument("--demos", required=True, help="demonstration folder (holding strokes.csv)")
    parser.add_argument("--expert", required=True, help="the expert subject's name")


def add_horizon(parser: argparse.ArgumentParser, help: str) -> None:
    """``--horizon N``: the MMS horizon (default 3)."""
    parser.add_argument("--horizon", type=int_at_least(1), default=3, help=help)


def add_mms_norm(parser: argparse.ArgumentParser) -> None:
    """``--mms-norm {l2,covariance}``: the MMS margin norm."""
    parser.add_argument(
        "--mms-norm",
        choices=("l2", "covariance"),
        default="l2",
        help="MMS margin norm: l2 (the paper's) or covariance (undoes the features' unequal "
        "spreads; see strategy.irl.mms)",
    )


# --- what the commands read from the options ------------------------------------------------


@dataclass(frozen=True)
class ChosenWeights:
    """Reward weights picked on the command line, and their label for the records."""

    weights: RewardWeights
    name: str


def weights_arg(text: str | None, default: str | None = None) -> ChosenWeights:
    """The one reader of ``--weights``: a shipped name (mms, mmg, re, centre, random) or a
    weight file by path; a bad name or file is a usage error (exit 2).

    Without ``text`` it is ``default``: a shipped name or a file, or, when ``default``
    is None, the synthetic expert's weights (labelled :data:`SYNTHETIC_EXPERT`).
    """
    from strategy.weights import WeightsError, resolve_weights

    spec = text or default
    if spec is None:
        from strategy.synthetic import expert_weights

        return ChosenWeights(expert_weights(), SYNTHETIC_EXPERT)
    try:
        weights, name = resolve_weights(spec)
    except WeightsError as exc:
        raise UsageError(str(exc)) from exc
    return ChosenWeights(weights, name)


def check_output_file(path: str | None, option: str) -> None:
    """An output file's folder must exist, and the path must not name a folder or a
    special file (checked before anything is computed)."""
    if not path:
        return
    import os
    from pathlib import Path

    out = Path(path)
    try:
        folder_ok, exists, regular = out.parent.is_dir(), out.exists(), out.is_file()
    except OSError as exc:  # a folder on the way one may not enter
        raise UsageError(f"{option} {path}: cannot reach it ({exc.strerror})") from None
    if not folder_ok:
        raise UsageError(f"{option} {path}: no folder {str(out.parent)!r} to write it in")
    if exists and not regular:
        raise UsageError(f"{option} {path}: not a regular file")
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {path}: cannot write into {str(out.parent)!r}")
    import tempfile

    try:  # the folder takes a new file (the output is written beside it, then renamed)
        with tempfile.TemporaryFile(dir=out.parent):
            pass
    except OSError as exc:
        raise UsageError(
            f"{option} {path}: cannot write into {str(out.parent)!r} ({exc.strerror})"
        ) from None


def check_output_folder(path: str | None, option: str) -> None:
    """An output folder must be a folder one can write into, or one that can be created,
    checked before anything is computed. Permissions alone do not say it (a file system
    such as /proc refuses what they allow, and root passes every access check): a
    folder that exists gets a probe file; for one that does not, a probe folder is made
    and removed in the nearest folder that exists. Nothing is left behind, and no name
    of the path itself is touched."""
    if not path:
        return
    import tempfile
    from pathlib import Path

    out = Path(path).absolute()
    try:
        if out.exists():
            if not out.is_dir():
                raise UsageError(f"{option} {path}: not a folder")
            with tempfile.TemporaryFile(dir=out):
                pass
            return
        parent = next(p for p in out.parents if p.exists())
        if not parent.is_dir():
            raise UsageError(f"{option} {path}: {str(parent)!r} is not a folder")
        # Whether the missing folders can be made: a folder of a name of its own, made and
        # removed in the nearest one that exists (the path's own names are left alone, so
        # commands started together do not trip over each other's probes).
        probe = Path(tempfile.mkdtemp(prefix=".robot-tt-probe-", dir=parent))
        try:
            with tempfile.TemporaryFile(dir=probe):
                pass
        finally:
            with contextlib.suppress(OSError):
                probe.rmdir()
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot create it ({exc.strerror})") from None


def check_video(path: str | None) -> None:
    """A ``--video`` name must end in .mp4, in a folder that exists, and not name a folder
    or a special file (checked before anything is played)."""
    if path and not path.lower().endswith(".mp4"):
        raise UsageError(f"--video writes an MP4 file: give a name ending in .mp4, not {path!r}")
    check_output_file(path, "--video")
