"""Example 5: the virtual opponent's serve styles, and the robot receiving them.

Each style of ``sim.player.SERVE_STYLES`` is served a few times by the
competitive virtual opponent (tossed and struck by the laws, with its execution
error); the shared flight model says where each serve bounces if nobody
touches it: a short serve bounces twice on the receiver's court. Then the robot
receives a few serves of one style in the return drill: it reads their spin from
the server's stroke, brings its slide forward for a short one, and meets it over
the table where it can.

    python examples/05_serves.py [--balls 4] [--style short_backspin] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np

from robot_tt.core.ball import DEFAULT_BALL_MODEL
from robot_tt.core.flight import fly
from robot_tt.core.geometry import ITTF_TABLE
from sim.drill import DrillConfig, run_drill, served_balls
from sim.player import SERVE_STYLES
from strategy.synthetic import expert_weights


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--balls", type=int, default=4)
    parser.add_argument("--style", choices=sorted(SERVE_STYLES), default="short_backspin")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    for name, style in SERVE_STYLES.items():
        serves = served_balls(name, 3, rng)
        f = fly(serves, DEFAULT_BALL_MODEL, max_bounces=3, max_time_s=3.0)
        for k in range(3):
            x = f.bounce_position_world_m[k, :, 0]  # NaN: it left the table first
            twice = bool(np.isfinite(x[2]) and -ITTF_TABLE.half_length_m < x[2] < 0.0)
            spin = serves.spin_world_radps[k]
            print(
                f"{name:>15}: bounces at x = {np.round(x, 2).tolist()} m, spin "
                f"{np.round(spin).tolist()} rad/s -> "
                f"{'short (twice on the receiver court)' if twice else 'long'}"
                f"{'' if twice == style.short else ' (the server erred)'}"
            )
    balls = served_balls(args.style, args.balls, rng)
    outcomes = run_drill(balls, expert_weights(), args.seed, DrillConfig(serves=True))
    for k, o in enumerate(outcomes):
        met = "let go" if o.hit_point_m is None else f"met at x = {o.hit_point_m[0]:.2f} m"
        print(f"robot, {args.style} serve {k + 1}: {met}, returned: {o.returned}")
    legal = [o for o in outcomes if o.legal_incoming]
    print(f"returned {sum(o.returned for o in legal)} of {len(legal)} legal serves")


if __name__ == "__main__":
    main()
