"""The ``robot-tt`` command: the composition root that wires the packages together.

The root parser is built here; each family of sub-commands registers its own
(:mod:`robot_tt.app.physics`, :mod:`robot_tt.app.learning`,
:mod:`robot_tt.app.play`, :mod:`robot_tt.app.experiments`), with the options
they share from :mod:`robot_tt.app.options`.

Every sub-command validates its arguments up front: a bad value gets a
one-line error on stderr and exit status 2; a failure of the project's own
packages gets a one-line error and exit status 1. No traceback reaches the
user for either.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from robot_tt import RobotTTError, __version__
from robot_tt.app import experiments, learning, physics, play
from robot_tt.app.options import EXIT_FAILURE, EXIT_USAGE, Parser, UsageError
from robot_tt.app.output import plain
from sim import SimError
from strategy import StrategyError

PROJECT_ERRORS = (RobotTTError, SimError, StrategyError)

EXIT_INTERRUPTED = 130

FAMILIES = (physics, learning, play, experiments)
"""The command families, in the order their commands are listed."""

__all__ = ["EXIT_FAILURE", "EXIT_USAGE", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``robot-tt``."""
    parser = Parser(
        prog="robot-tt",
        description="A simulated table tennis robot with a strategy learned by inverse RL.",
    )
    parser.add_argument("--version", action="version", version=f"robot-tt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for family in FAMILIES:
        family.add_parsers(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``robot-tt`` console script; returns the exit status."""
    for stream in (sys.stdout, sys.stderr):  # any text a file holds can be printed
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            reconfigure(errors="backslashreplace")
    name = "robot-tt"
    previous = _stop_on_first_interrupt()
    interrupted = False
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        name = f"robot-tt {args.command}"
        return int(args.func(args))
    except UsageError as exc:
        print(f"{name}: error: {plain(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except PROJECT_ERRORS as exc:
        print(f"{name}: error: {plain(exc)}", file=sys.stderr)
        return EXIT_FAILURE
    except BrokenPipeError:  # output piped into a program that stopped reading (head)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:
        # Further Ctrl-C are ignored from the first on (see _stop_on_first_interrupt): the
        # command is over, and nothing may turn its exit into a traceback.
        interrupted = True
        how_far = f" {plain(exc)}" if str(exc) else ""
        print(f"{name}: interrupted{how_far}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None and not interrupted:
            signal.signal(signal.SIGINT, previous)


def _stop_on_first_interrupt() -> Any:
    """Make the first Ctrl-C raise KeyboardInterrupt and ignore every later one, so the
    clean-up on the way out (stopping workers, removing temporary files, the last line)
    is never cut short; the handler it replaced (None off the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def first(signum: int, frame: object) -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    return signal.signal(signal.SIGINT, first)


if __name__ == "__main__":
    sys.exit(main())
