"""``robot-tt balls``: real rally ball states rolled out in the MuJoCo world."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from robot_tt.app.options import Subcommands, UsageError, add_json, add_seed, int_at_least
from robot_tt.app.output import emit

if TYPE_CHECKING:
    from sim.landing import LandingReport

LABELS = {
    "landed_far_half": "the half it travels towards",
    "own_half": "its own half",
    "net": "the net",
    "long": "beyond the far end line",
    "wide": "beside the table / elsewhere",
    "no_contact": "nothing within 3 s",
}
"""The text name of each first-contact category (``sim.landing.CATEGORIES``)."""


@dataclass(frozen=True)
class BallsReport:
    """Where the drawn balls first touched something.

    Attributes:
        seed: Seed of the draw.
        landings: The roll-outs' report.
        timestep_s: The world's step, s.
    """

    seed: int
    landings: LandingReport
    timestep_s: float

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt balls --json`` object."""
        return {"seed": self.seed, **self.landings.to_dict()}

    def lines(self) -> Iterator[str]:
        from sim.landing import CATEGORIES

        r = self.landings
        yield f"{r.n} real ball states (seed {self.seed}) rolled out in MuJoCo; first contact:"
        for c in CATEGORIES:
            yield f"  {LABELS[c]:<30} {r.fractions[c]:7.1%}"
        err = r.model_landing_error_m
        yield (
            f"shared model alone: same outcome for {r.model_agreement:.1%}, first contact "
            f"{1000 * err['median']:.1f} mm apart (median), {1000 * err['p90']:.1f} mm (p90)"
        )
        yield (
            f"{r.steps:,} steps of {1000 * self.timestep_s:g} ms in {r.wall_time_s:.1f} s: "
            f"{r.steps_per_second:,.0f} steps/s"
        )


def run_balls(args: argparse.Namespace) -> int:
    import numpy as np

    from robot_tt.core.ball_data import load_real_ball_states
    from sim.landing import roll_out_landings
    from sim.world import TableWorld, WorldConfig

    data = load_real_ball_states()
    if args.n > len(data):
        raise UsageError(f"--n: the shipped data hold {len(data)} ball states, got {args.n}")
    sample = data.sample(args.n, np.random.default_rng(args.seed))
    world = TableWorld(WorldConfig(mocap_rackets=()))
    report = BallsReport(args.seed, roll_out_landings(world, sample.states), world.timestep_s)
    return emit(report, args.json)


def add_parsers(sub: Subcommands) -> None:
    """Register ``balls``."""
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
        "--n", type=int_at_least(1), default=1000, help="number of balls (default 1000)"
    )
    add_seed(balls, "seed of the draw (default 0)")
    add_json(balls)
    balls.set_defaults(func=run_balls)
