"""The ``robot-tt`` command: the composition root that wires the packages together.

Every sub-command validates its arguments up front: a bad value gets a
one-line error on stderr and exit status 2; a failure of the project's own
packages gets a one-line error and exit status 1. No traceback reaches the
user for either.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

import numpy as np

from robot_tt import RobotTTError, __version__
from sim import SimError
from strategy import StrategyError

PROJECT_ERRORS = (RobotTTError, SimError, StrategyError)

EXIT_FAILURE = 1
EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (no usage block)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _int_at_least(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {value}")
        return value

    return parse


def _cmd_balls(args: argparse.Namespace) -> int:
    from robot_tt.ball_data import load_real_ball_states
    from sim.landing import CATEGORIES, roll_out_landings
    from sim.world import TableWorld, WorldConfig

    data = load_real_ball_states()
    if args.n > len(data):
        raise _UsageError(f"--n: the shipped data hold {len(data)} ball states, got {args.n}")
    sample = data.sample(args.n, np.random.default_rng(args.seed))
    world = TableWorld(WorldConfig(mocap_rackets=()))
    report = roll_out_landings(world, sample.states)
    if args.json:
        print(json.dumps({"seed": args.seed, **report.to_dict()}))
        return 0
    labels = {
        "landed_far_half": "the half it travels towards",
        "own_half": "its own half",
        "net": "the net",
        "long": "beyond the far end line",
        "wide": "beside the table / elsewhere",
        "no_contact": "nothing within 3 s",
    }
    print(f"{report.n} real ball states (seed {args.seed}) rolled out in MuJoCo; first contact:")
    for c in CATEGORIES:
        print(f"  {labels[c]:<30} {report.fractions[c]:7.1%}")
    err = report.model_landing_error_m
    print(
        f"shared model alone: same outcome for {report.model_agreement:.1%}, first contact "
        f"{1000 * err['median']:.1f} mm apart (median), {1000 * err['p90']:.1f} mm (p90)"
    )
    print(
        f"{report.steps:,} steps of {1000 * world.timestep_s:g} ms in {report.wall_time_s:.1f} s: "
        f"{report.steps_per_second:,.0f} steps/s"
    )
    return 0


class _UsageError(Exception):
    """A command-line value that only the command itself can judge."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``robot-tt``."""
    parser = _Parser(
        prog="robot-tt",
        description="A simulated table tennis robot with a strategy learned by inverse RL.",
    )
    parser.add_argument("--version", action="version", version=f"robot-tt {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    balls = sub.add_parser(
        "balls",
        help="roll real rally ball states out in MuJoCo and report where they land",
        description=(
            "Draw N real post-hit ball states (D'Ambrosio et al. 2025, CC-BY 4.0) with the "
            "seed, launch each in the MuJoCo world and report where it first touches the "
            "table, the net or the floor."
        ),
    )
    balls.add_argument(
        "--n", type=_int_at_least(1), default=1000, help="number of balls (default 1000)"
    )
    balls.add_argument(
        "--seed", type=_int_at_least(0), default=0, help="seed of the draw (default 0)"
    )
    balls.add_argument("--json", action="store_true", help="print one JSON object")
    balls.set_defaults(func=_cmd_balls)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``robot-tt`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except _UsageError as exc:
        print(f"robot-tt {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except PROJECT_ERRORS as exc:
        print(f"robot-tt {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(f"robot-tt {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
