"""Measurements: ``evaluate`` (win rates of weight files over many points), ``sweep``
(many weight sets, resumable) and ``bench`` (speed figures beside their baselines, the
IRL methods' seconds among them)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from robot_tt.app.options import (
    SHIPPED_HELP,
    Interrupted,
    Parser,
    Subcommands,
    UsageError,
    add_backend,
    add_jobs,
    add_json,
    add_opponent,
    add_seed,
    add_weights,
    check_backend,
    check_output_file,
    check_output_folder,
    int_at_least,
    weights_arg,
)
from robot_tt.app.output import emit, heat_map_lines, plain
from robot_tt.app.progress import Progress, add_progress

if TYPE_CHECKING:
    from sim.bench import BenchReport
    from sim.evaluate import WeightsEvaluation
    from sim.parallel import Backend

# --- evaluate -----------------------------------------------------------------------------


@dataclass(frozen=True)
class EvaluationReport:
    """Every weight file's points against the opponent.

    Attributes:
        seed, opponent, points, jobs: How they were played.
        results: One per weight file, in the order given.
        wall_s: Wall time, s.
    """

    seed: int
    opponent: str
    points: int
    jobs: int
    results: tuple[WeightsEvaluation, ...]
    wall_s: float

    def to_list(self) -> list[dict[str, object]]:
        """The ``robot-tt evaluate --json`` list: one object per weight file, each with the
        inputs it was played with (opponent, seed; its points and weights are its own)."""
        return [{**r.to_dict(), "opponent": self.opponent, "seed": self.seed} for r in self.results]

    def lines(self) -> Iterator[str]:
        yield (
            f"evaluate (seed {self.seed}): {self.points} points per weight file against a "
            f"{self.opponent} opponent, the same points for every file; {self.wall_s:.0f} s on "
            f"{self.jobs} process{'es' if self.jobs > 1 else ''}"
        )
        for r in self.results:
            lo, hi = r.ci95
            rate = "n/a" if not r.to_return else f"{100 * r.return_rate:.1f} %"
            yield (
                f"  {r.weights}: won {r.won} of {r.points} points, {100 * r.win_rate:.1f} % "
                f"(95 % interval {100 * lo:.1f} to {100 * hi:.1f} %); returned {r.returned} of "
                f"{r.to_return} balls ({rate})"
            )
            if r.paired is not None:
                d, (dlo, dhi) = r.paired, r.paired.ci95
                yield (
                    f"    against {r.against}, point by point: {100 * d.difference:+.1f} % "
                    f"(95 % interval {100 * dlo:+.1f} to {100 * dhi:+.1f} %); it alone won "
                    f"{d.only_this} points, {r.against} alone {d.only_other} "
                    f"(McNemar p = {d.mcnemar_p:.2g})"
                )
            yield from heat_map_lines(r.heat_map, "    ")


def run_evaluate(args: argparse.Namespace) -> int:
    import time

    from strategy.weights import DEFAULT

    specs = args.weights or [DEFAULT]
    labels = [weights_arg(w, DEFAULT).name for w in specs]  # every file is checked before any point
    check_output_folder(args.plot, "--plot")
    check_backend(args)

    from robot_tt.app.plots import plot_evaluation
    from sim.evaluate import evaluate

    total = len(specs) * args.points
    start = time.perf_counter()
    with Progress(total, "point", args) as bar:
        try:
            results = evaluate(
                labels,
                args.opponent,
                args.points,
                args.seed,
                progress=bar.advance_to,
                backend=backend_of(args),
            )
        except KeyboardInterrupt:
            raise Interrupted(f"after {bar.done} of {total} points; nothing written") from None
    wall = time.perf_counter() - start
    report = EvaluationReport(
        seed=args.seed,
        opponent=args.opponent,
        points=args.points,
        jobs=args.jobs,
        results=tuple(results),
        wall_s=wall,
    )
    if args.json:
        print(json.dumps(report.to_list()), flush=True)
    else:
        for line in report.lines():
            print(plain(line))
        sys.stdout.flush()
    # The results are out before the plots are drawn: a failed plot loses no point.
    for path in (
        plot_evaluation(
            results, args.plot, f"{args.opponent} opponent, {args.points} points per file"
        )
        if args.plot
        else []
    ):
        if not args.json:
            print(f"  wrote {plain(path)}")
    return 0


# --- sweep --------------------------------------------------------------------------------


def sweep_lines(
    lines: list[dict[str, Any]], resumed: int, args: argparse.Namespace
) -> Iterator[str]:
    """``robot-tt sweep``'s text: a line per entry, best win rate first."""
    yield (
        f"sweep (seed {args.seed}): {len(lines)} weight sets, {args.points} points each against "
        f"a {args.opponent} opponent, the same points for every set; {resumed} read back from "
        f"{args.out}, {len(lines) - resumed} played now"
    )
    for doc in sorted(lines, key=lambda d: -d["win_rate"]):
        lo, hi = doc["ci95"]
        paired = doc["paired_vs_first"]
        against = (
            ""
            if paired is None
            else f"; against {paired['against']} {100 * paired['difference']:+.1f} % "
            f"(95 % {100 * paired['ci95'][0]:+.1f} to {100 * paired['ci95'][1]:+.1f} %)"
        )
        yield (
            f"  {doc['label']}: won {doc['won']} of {doc['points']} "
            f"({100 * doc['win_rate']:.1f} %, 95 % {100 * lo:.1f} to {100 * hi:.1f} %){against}"
        )


def run_sweep(args: argparse.Namespace) -> int:
    from sim import SimError
    from sim.sweep import SweepEntry, parse_scales, perturbations

    if bool(args.weights) == bool(args.grid):
        raise UsageError("give the weight sets: --weights (one or more) or --grid, not both")
    check_output_file(args.out, "--out")
    check_output_file(args.plot, "--plot")
    check_backend(args)
    skipped = 0
    if args.grid:
        spec, sep, scales_text = args.grid.rpartition(":")
        if not sep or not spec:
            raise UsageError(f"--grid {args.grid}: expected WEIGHTS:SCALES, as mms:-1,0,2")
        base = weights_arg(spec)
        try:
            scales = parse_scales(scales_text)
            entries, skipped = perturbations(base.name, base.weights, scales)
        except SimError as exc:
            raise UsageError(f"--grid {args.grid}: {exc}") from None
    else:
        chosen = [weights_arg(w) for w in args.weights]
        entries = [SweepEntry(c.name, c.weights) for c in chosen]
        if len({e.label for e in entries}) != len(entries):
            raise UsageError("--weights: each weight set once")

    from robot_tt.app.plots import plot_sweep
    from sim.sweep import check_resumable, read_record, sweep_settings
    from sim.sweep import run_sweep as sweep

    try:  # a record of another sweep is refused before any point is played
        record = read_record(args.out, sweep_settings(args.opponent, args.seed, args.points))
        kept = check_resumable(record, entries)
    except SimError as exc:
        raise UsageError(str(exc)) from None

    with Progress(None, "point", args) as bar:
        try:
            lines, record = sweep(
                entries,
                args.opponent,
                args.points,
                args.seed,
                args.out,
                backend=backend_of(args),
                progress=bar.advance_to,
                record=record,
            )
        except KeyboardInterrupt:
            raise Interrupted(
                f"after {bar.done} points; every weight set finished is in {args.out}: "
                "the same command resumes from there"
            ) from None
    if args.json:
        print(json.dumps(lines), flush=True)
    else:
        if skipped:
            print(f"({skipped} perturbations left the weights as they were: not played)")
        if record.cut:
            print(f"(the last line of {args.out} was cut off: its weight set was played again)")
        for line in sweep_lines(lines, kept, args):
            print(plain(line))
        sys.stdout.flush()
    if args.plot:
        path = plot_sweep(lines, args.plot, f"{args.opponent} opponent, {args.points} points each")
        if not args.json:
            print(f"  wrote {plain(str(path))}")
    return 0


def backend_of(args: argparse.Namespace) -> Backend:
    """The backend ``--backend``, ``--address`` and ``--jobs`` ask for."""
    if args.backend == "ray":
        from sim.cluster import RayBackend

        return RayBackend(args.address, cpus=None if args.address else args.jobs)
    from sim.parallel import LocalBackend

    return LocalBackend(args.jobs)


# --- bench --------------------------------------------------------------------------------


def bench_lines(report: BenchReport) -> Iterator[str]:
    """``robot-tt bench``'s text: each figure beside its baseline."""
    rtf, dec = report.real_time_factor, report.decision_ms
    trk, irl = report.tracker_update_us, report.irl_s
    yield "robot-tt bench (run by hand; compare each figure with its baseline)"
    yield (
        f"  real-time factor with the robot in the loop: {rtf.robot_in_the_loop} "
        f"({rtf.points} points, {rtf.simulated_s} s simulated in {rtf.wall_s} s), "
        f"{100 * rtf.share_of_bare_step:.0f} % of the bare MuJoCo step of the scene "
        f"({rtf.bare_mujoco_step}); the world without the robot's control: "
        f"{rtf.world_in_sync_periods} in sync periods, {rtf.world_one_step_at_a_time} "
        "one step at a time"
    )

    def within(ok: bool) -> str:
        return "within" if ok else "OVER"

    yield (
        f"  decision wall time per tick of the agent: p50 {dec.tick_p50} ms, p99 "
        f"{dec.tick_p99} ms, max {dec.tick_max} ms over {dec.ticks} ticks; p99 "
        f"{within(dec.tick_p99_within_latency)} the base latency of "
        f"{dec.modelled_latency_ms} ms, {within(dec.tick_p99_within_period)} the tick "
        f"period of {dec.tick_period_ms} ms"
    )
    yield (
        f"  whole decisions (a search goes on over ticks): p50 {dec.p50} ms, p99 {dec.p99} "
        f"ms, max {dec.max} ms over {dec.count}; p99 {within(dec.p99_within_latency)} the "
        f"base latency; first searches p99 {dec.first_search_p99} ms (re-planning period "
        f"{dec.replan_period_ms} ms)"
    )
    yield (
        f"  modelled latency: {dec.modelled_latency_ms} ms, plus {dec.search_cost_ms} ms for a "
        f"search and {dec.check_cost_ms} ms per further check ({dec.approach_check_cost_ms} "
        f"ms if it ends before the follow-through, {dec.shot_check_cost_ms} ms at the "
        f"shot), p99 {dec.modelled_p99} ms; wall time over its "
        f"decision's modelled latency in {100 * dec.over_model_share:.2f} % of the decisions"
    )
    if report.match is not None:
        m = report.match
        yield (
            f"  a best-of-{m.best_of} match to {m.points_to_win}: {m.wall_s} s for "
            f"{m.points} points ({m.simulated_s} s simulated)"
        )
    if report.evaluate is not None:
        e = report.evaluate
        yield (
            f"  evaluate: {e.points_per_s_per_process} points per second per process "
            f"({e.points} points in {e.wall_s} s)"
        )
    yield (
        f"  tracker update: {trk.per_detection} us per detection (camera frame period "
        f"{trk.camera_period_us} us)"
    )
    methods = ", ".join(f"{m.upper()} {v} s" for m, v in irl.method_s.items())
    yield (
        f"  IRL on {irl.strokes} strokes: {methods} (computing their features once: "
        f"{irl.features_once_s} s)"
    )


@dataclass(frozen=True)
class _BenchText:
    """``robot-tt bench``'s report with its text."""

    report: BenchReport

    def to_dict(self) -> dict[str, object]:
        return self.report.to_dict()

    def lines(self) -> Iterator[str]:
        return bench_lines(self.report)


def run_bench(args: argparse.Namespace) -> int:
    from sim.bench import run_bench

    report = run_bench(
        points=args.points,
        seed=args.seed,
        match_games=args.match_games,
        match_points_to_win=args.match_points_to_win,
        evaluate_points=args.evaluate_points,
        irl_strokes=args.irl_strokes,
        irl_repeat=args.irl_repeat,
    )
    return emit(_BenchText(report), args.json)


# --- the parsers --------------------------------------------------------------------------


def _add_point_options(parser: Parser, per: str) -> None:
    """What ``evaluate`` and ``sweep`` share: how many points against whom, where they are
    played, and how the results are printed."""
    add_opponent(parser, default="competitive")
    parser.add_argument(
        "--points", type=int_at_least(1), default=100, help=f"points per {per} (default 100)"
    )
    add_seed(parser)
    add_jobs(parser)
    add_backend(parser)
    add_json(parser, "list")
    add_progress(parser)


def add_parsers(sub: Subcommands) -> None:
    """Register ``evaluate``, ``sweep`` and ``bench``."""
    evaluate = sub.add_parser(
        "evaluate",
        help="win rates of weight files: the robot plays N points against the opponent",
        description="For each weight file the robot plays the same N points (point k is "
        "seeded [seed, k]; the robot serves the even ones) against the scripted opponent, "
        "over J processes. Prints the point win rate with its 95 % Wilson interval, the "
        "return rate and where the returns bounced.",
    )
    add_weights(evaluate, f"{SHIPPED_HELP}; repeat to compare (default: mms)", repeat=True)
    _add_point_options(evaluate, "file")
    evaluate.add_argument("--plot", metavar="DIR", help="write heat maps and a win-rate chart")
    evaluate.set_defaults(func=run_evaluate)

    sweep = sub.add_parser(
        "sweep",
        help="win rates of many weight sets, resumable: one JSON line per set as it finishes",
        description="Evaluates many weight files (--weights, repeated), or a grid around one "
        "(--grid mms:-1,0,2: each feature's weight in turn scaled by each factor), on the same "
        "points as evaluate plays them. Each weight set's line goes to --out as soon as its "
        "points are in; the same command started again skips the sets already there.",
    )
    add_weights(sweep, f"{SHIPPED_HELP}; repeat for each weight set", repeat=True)
    sweep.add_argument(
        "--grid",
        metavar="WEIGHTS:SCALES",
        help="a grid around one weight file or shipped name: each feature's weight scaled by "
        "each of the comma-separated factors (for example mms:-1,0,2)",
    )
    sweep.add_argument(
        "--out", required=True, metavar="SWEEP.jsonl", help="the record (JSON lines), resumed"
    )
    _add_point_options(sweep, "weight set")
    sweep.add_argument("--plot", metavar="PNG", help="draw the win rates with their intervals")
    sweep.set_defaults(func=run_sweep)

    bench_all = sub.add_parser(
        "bench",
        help="speed figures with their baselines, run by hand",
        description="Real-time factor with the robot in the loop beside the bare MuJoCo step "
        "rate of the same scene, decision wall time beside the modelled decision latency, "
        "a best-of-five match's wall time, evaluate's points per second, tracker update "
        "cost beside the camera period, and each IRL method's time on 10,000 strokes "
        "(--irl-strokes) beside computing their features once; all measured in the same run.",
    )
    bench_all.add_argument(
        "--points", type=int_at_least(1), default=6, help="points played (default 6)"
    )
    bench_all.add_argument(
        "--match-games",
        type=int_at_least(0),
        default=5,
        help="the timed match is the best of N games (default 5; 0: no match)",
    )
    bench_all.add_argument(
        "--match-points-to-win",
        type=int_at_least(1),
        default=11,
        help="points to win a game of the timed match (default 11)",
    )
    bench_all.add_argument(
        "--evaluate-points",
        type=int_at_least(0),
        default=20,
        help="points of the timed evaluation (default 20; 0: none)",
    )
    bench_all.add_argument(
        "--irl-strokes",
        type=int_at_least(21),
        default=10000,
        help="synthetic strokes the IRL methods are timed on",
    )
    bench_all.add_argument(
        "--irl-repeat",
        type=int_at_least(1),
        default=1,
        help="each IRL method's time is the best of this many runs",
    )
    add_seed(bench_all)
    add_json(bench_all)
    bench_all.set_defaults(func=run_bench)
