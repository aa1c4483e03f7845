"""Example 4: compare two reward weight files on the same points, with honest intervals.

``sim.evaluate.evaluate`` plays N points per file in fresh worlds seeded
``[seed, k]``, so both files meet the same points (the robot serves the even
ones) and the comparison is paired. Each file gets its point win rate with a
95 % Wilson interval; the second is also compared with the first point by
point (only the points one file won and the other lost carry the
difference), with McNemar's exact p-value. Here the shipped ``mms`` weights
meet ``examples/weights/short_backhand.json``, a file that rewards only the
opponent's short backhand cell (any path works, as do the shipped names).

    python examples/04_compare_weights.py [--points 8] [--jobs 2] [--opponent nice]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from sim.evaluate import evaluate

SHORT_BACKHAND = Path(__file__).resolve().parent / "weights" / "short_backhand.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=8)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--opponent", default="nice")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    # A weight file is data (JSON), never code: it is parsed, not executed.
    files = ["mms", str(SHORT_BACKHAND)]
    results = evaluate(files, args.opponent, args.points, args.seed, args.jobs)
    for r in results:
        lo, hi = r.ci95
        print(
            f"{Path(r.weights).stem:>12}: won {r.won} of {r.points} points "
            f"({100 * r.win_rate:.0f} %, 95 % interval {100 * lo:.0f} to {100 * hi:.0f} %), "
            f"returned {r.returned} of {r.to_return} balls"
        )
        if r.paired is not None:
            d = r.paired
            print(
                f"{'':>12}  against {r.against}: {100 * d.difference:+.0f} % point by point "
                f"(95 % interval {100 * d.ci95[0]:+.0f} to {100 * d.ci95[1]:+.0f} %, "
                f"McNemar p = {d.mcnemar_p:.2g})"
            )
        print(f"{'':>12}  returns per cell (rows short, mid, long): {r.heat_map.tolist()}")
    print(
        "(the point-by-point interval is the normal approximation on the points only one "
        "file won;\n McNemar's test is exact: with few such points the two can disagree, "
        "and McNemar's p is the one to trust)"
    )


if __name__ == "__main__":
    main()
