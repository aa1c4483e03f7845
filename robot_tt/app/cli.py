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


def _odd_at_least_one(text: str) -> int:
    value = _int_at_least(1)(text)
    if value % 2 == 0:
        raise argparse.ArgumentTypeError(f"must be odd (a match is best of N), got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def _cmd_balls(args: argparse.Namespace) -> int:
    from robot_tt.core.ball_data import load_real_ball_states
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


def _load_rallies(folder: str):  # type: ignore[no-untyped-def]
    from strategy.demos import load_demonstrations, rallies_of

    return rallies_of(load_demonstrations(folder))


def _cmd_learn(args: argparse.Namespace) -> int:
    import datetime
    import time

    from strategy.features import FEATURE_NAMES
    from strategy.irl import learn

    rallies = _load_rallies(args.demos)
    start = time.perf_counter()
    weights = learn(rallies, args.expert, args.method, horizon=args.horizon, mms_norm=args.mms_norm)
    seconds = time.perf_counter() - start
    metadata = {
        **dict(weights.metadata),
        "data": str(args.demos),
        "date": datetime.date.today().isoformat(),
        "seconds": round(seconds, 4),
    }
    from strategy.weights import RewardWeights

    out = RewardWeights(weights.vector, metadata).save(args.out)
    if metadata.get("converged") is False:
        print(
            f"robot-tt learn: warning: RE did not converge in {metadata.get('iterations')} steps"
            + (
                f"; unbounded along {metadata['unbounded_features']}"
                if metadata.get("unbounded_features")
                else ""
            )
            + " (the expert's feature counts lie outside the non-experts'; raise l1 or add data)",
            file=sys.stderr,
        )
    strokes = sum(r.strokes for r in rallies)
    print(
        f"learned {args.method.upper()} weights from {strokes} strokes "
        f"({metadata['expert_rallies']} expert rallies) in {seconds:.3f} s -> {out}"
    )
    top = sorted(
        zip(FEATURE_NAMES, weights.normalised().vector, strict=True), key=lambda t: -abs(t[1])
    )
    print("largest (unit-norm):", ", ".join(f"{n} {v:+.2f}" for n, v in top[:5]))
    return 0


def _cmd_loso(args: argparse.Namespace) -> int:
    from strategy.evaluation import (
        deficit_correlation,
        format_tables,
        load_scores,
        repeated_leave_one_subject_out,
    )

    result = repeated_leave_one_subject_out(
        _load_rallies(args.demos),
        args.expert,
        np.random.default_rng(args.seed),
        draws=args.draws,
        horizon=args.horizon,
        mms_norm=args.mms_norm,
    )
    scores = load_scores(args.demos)
    if args.json:
        doc: dict[str, object] = {
            "expert": args.expert,
            "seed": args.seed,
            "held_out_expert_rallies": result.held_out_expert_rallies,
            "draws": result.draws,
            "skipped": result.skipped,
            "table1": {
                m: {u: round(v, 4) for u, v in row.items()} for m, row in result.table1.items()
            },
            "table1_spread": {
                m: {u: round(v, 4) for u, v in row.items()}
                for m, row in (result.table1_spread or {}).items()
            },
            "table2": {
                part: {str(h): {u: round(v, 4) for u, v in row.items()} for h, row in rows.items()}
                for part, rows in result.table2.items()
            },
        }
        if scores is not None:
            doc["scores"] = {s: {c: list(p) for c, p in row.items()} for s, row in scores.items()}
            doc["spearman_vs_competitive_deficit"] = {
                m: round(v, 4) for m, v in deficit_correlation(result.table1, scores).items()
            }
        print(json.dumps(doc))
    else:
        print(format_tables(result, scores))
    return 0


def _cmd_weights_show(args: argparse.Namespace) -> int:
    from strategy.weights import load_weights

    weights = load_weights(args.file)
    meta = ", ".join(f"{k}={v}" for k, v in weights.metadata.items()) or "none"
    print(f"{args.file}  (metadata: {meta})")
    unit = weights.normalised().vector
    for (name, value), u in zip(weights.as_dict().items(), unit, strict=True):
        bar = "#" * round(abs(u) * 30)
        print(f"  {name:<22} {value + 0.0:+9.4f}  {'-' if u < 0 else '+'}{bar}")
    if args.plot:
        from robot_tt.app.plots import plot_weights

        print("plot:", plot_weights(weights, args.plot, title=str(args.file)))
    return 0


def _cmd_synth_demos(args: argparse.Namespace) -> int:
    from strategy.demos import write_demonstrations
    from strategy.synthetic import paper_like_players, synthesise

    rng = np.random.default_rng(args.seed)
    players, expert = paper_like_players(rng)
    per_game = max(1, round(args.strokes / (len(players) * 3)))
    demos = synthesise(players, expert, per_game, rng)
    file = write_demonstrations(demos, args.out)
    truth = {
        p.name: {"temperature": p.temperature, "weights": p.weights.as_dict()} for p in players
    }
    from pathlib import Path

    (Path(args.out) / "truth.json").write_text(json.dumps(truth, indent=2) + "\n")
    print(
        f"wrote {len(demos)} strokes of {len(players)} synthetic players to {file} (+ truth.json)"
    )
    return 0


def _cmd_demos(args: argparse.Namespace) -> int:
    import time

    from sim.experiment import (
        ExperimentConfig,
        paper_subjects,
        run_experiment,
        run_swaps,
        write_experiment,
    )

    config = ExperimentConfig(
        games=args.games, points_per_game=args.points, cooperative_s=args.cooperative_s
    )
    subjects = paper_subjects(args.seed)
    started = time.perf_counter()

    def progress(r) -> None:  # type: ignore[no-untyped-def]
        elapsed = time.perf_counter() - started
        print(
            f"[{elapsed:6.0f} s] {r.subject:<10} {r.condition:<12} {r.points_subject:3d}:"
            f"{r.points_opponent:<3d} in {r.rallies} rallies, {r.strokes} strokes recorded",
            file=sys.stderr,
            flush=True,
        )

    results = run_experiment(subjects, args.seed, config, jobs=args.jobs, progress=progress)
    swapped = (
        []
        if args.no_swap
        else run_swaps(subjects, args.seed, config, jobs=args.jobs, progress=progress)
    )
    write_experiment(args.out, results, subjects, args.seed, config, swapped)
    elapsed = time.perf_counter() - started
    print(f"{'subject':<36}{'nice':>10}{'competitive':>13}")
    table = {}
    for r in [*results, *swapped]:
        table.setdefault(r.subject, {})[r.condition] = f"{r.points_subject}:{r.points_opponent}"
    for name, row in table.items():
        print(f"{name:<36}{row.get('nice', '-'):>10}{row.get('competitive', '-'):>13}")
    print(f"wrote {args.out}/strokes.csv, scores.json, truth.json in {elapsed:.0f} s")
    return 0


def _cmd_rally(args: argparse.Namespace) -> int:
    from robot_tt.core.geometry import Side
    from sim.player import VirtualPlayer, scripted_policy, strategy_policy
    from sim.rally import play_rally, rally_world
    from strategy.synthetic import expert_weights

    if args.weights:
        from strategy.weights import load_weights

        weights = load_weights(args.weights)
    else:
        weights = expert_weights()
    players = {
        Side.ROBOT: VirtualPlayer(Side.ROBOT, strategy_policy(weights), name="subject"),
        Side.OPPONENT: VirtualPlayer(
            Side.OPPONENT, scripted_policy(args.opponent), name="opponent"
        ),
    }
    server = Side.ROBOT if args.server == "subject" else Side.OPPONENT
    record = play_rally(rally_world(), players, server, np.random.default_rng(args.seed))
    names = {Side.ROBOT: "subject", Side.OPPONENT: "opponent"}
    strokes = []
    for side in (Side.ROBOT, Side.OPPONENT):
        for s in record.strokes[side]:
            strokes.append(
                {
                    "time_s": round(s.time_s, 4),
                    "player": names[side],
                    "target_xy_m": [round(float(c), 3) for c in s.intended.target_xy_m],
                    "speed_mps": round(s.intended.speed_mps, 2),
                    "landed_xy_m": None
                    if s.realised_xy_m is None
                    else [round(float(c), 3) for c in s.realised_xy_m],
                }
            )
    strokes.sort(key=lambda d: d["time_s"])  # type: ignore[arg-type, return-value]
    result = record.result
    doc = {
        "seed": args.seed,
        "opponent": args.opponent,
        "server": args.server,
        "winner": None if result.winner is None else names[result.winner],
        "reason": result.reason,
        "strokes": strokes,
        "events": [
            {"time_s": round(e.time_s, 4), "surface": e.surface.value} for e in record.events
        ],
        "duration_s": round(record.duration_s, 3),
    }
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"rally (seed {args.seed}): subject vs a {args.opponent} opponent, {args.server} serves")
    for st in strokes:
        landed = st["landed_xy_m"] or "did not land on the court"
        print(
            f"  {st['time_s']:7.3f} s  {st['player']:<8} aims at {st['target_xy_m']} "
            f"({st['speed_mps']} m/s), landed {landed}  (own view)"
        )
    winner = doc["winner"] or f"nobody ({result.reason})"
    print(
        f"point to {winner}: {result.reason} after {result.strokes} strokes, "
        f"{record.duration_s:.2f} s"
    )
    return 0


def _print_heat_map(counts: np.ndarray, indent: str) -> None:
    """Where returns bounced on the opponent's court, as the robot sees it from behind its
    end line (long row on top, the opponent's forehand on the left)."""
    from robot_tt.core.geometry import CELL_COLUMNS, CELL_ROWS, seen_from_the_robot

    print(f"{indent}where the returns bounced, seen from the robot (net at the bottom):")
    print(f"{indent}  {'':>5}  " + "  ".join(f"{c:>8}" for c in CELL_COLUMNS[::-1]))
    for row, cells in zip(CELL_ROWS[::-1], seen_from_the_robot(counts), strict=True):
        print(f"{indent}  {row:>5}  " + "  ".join(f"{int(c):8d}" for c in cells))


def _cmd_drill(args: argparse.Namespace) -> int:
    import time

    from sim.drill import drill_balls, run_drill, summarize
    from strategy.synthetic import expert_weights

    if args.video and not args.video.lower().endswith(".mp4"):
        raise _UsageError(
            f"--video writes an MP4 file: give a name ending in .mp4, not {args.video!r}"
        )
    if args.weights:
        weights, weights_name = _weights_arg(args.weights)
    else:
        weights, weights_name = expert_weights(), "synthetic expert (default)"
    balls = drill_balls(args.balls, np.random.default_rng(args.seed))
    video = None
    on_step = None
    if args.video:
        from sim.render import VideoWriter

        holder: dict[str, VideoWriter] = {}

        def on_step(world):  # type: ignore[no-untyped-def]
            if "video" not in holder:
                holder["video"] = VideoWriter(world, args.video, camera="behind_robot")
            holder["video"].maybe_capture()

    def progress(i: int, outcome: object) -> None:
        if not args.json and sys.stderr.isatty():
            print(f"\rball {i + 1}/{args.balls}", end="", file=sys.stderr, flush=True)

    start = time.perf_counter()
    try:
        outcomes = run_drill(balls, weights, args.seed, progress=progress, on_step=on_step)
    finally:
        if args.video and "video" in holder:
            video = holder["video"]
            video.close()
    if not args.json and sys.stderr.isatty():
        print(file=sys.stderr)
    doc = {
        "seed": args.seed,
        "weights": weights_name,
        **summarize(outcomes),
        "wall_s": round(time.perf_counter() - start, 1),
    }
    if video is not None:
        doc["video"] = {"path": str(video.path), "frames": video.frames}
    if args.json:
        print(json.dumps(doc))
        return 0
    rate = doc["return_rate"]
    print(
        f"return drill (seed {args.seed}, weights: {weights_name}): {doc['balls']} real balls, "
        f"{doc['legal_incoming']} bounced on the robot's court"
    )
    print(
        f"  returned onto the opponent's court: {doc['returned']} "
        f"({'n/a' if rate is None else f'{100 * rate:.1f} %'}); racket hits {doc['racket_hits']}, "
        f"let go {doc['let_go']}"
    )
    for key, label in (
        ("landing_error_m", "landing error from the target (m)"),
        ("tracker_error_m", "tracker error of the impact point, RMS (m)"),
        ("decision_ms", "decision time (ms)"),
        ("limit_violations", "limit violations (control steps)"),
    ):
        print(f"  {label}: {doc[key]}")
    print(f"  robot-table contacts: {doc['robot_table_contacts']}")
    print(f"  refused candidate strokes: {doc['rejected_candidates']}")
    _print_heat_map(np.array(doc["heat_map"]["counts"]), "  ")
    if video is not None:
        print(f"  video: {video.path} ({video.frames} frames)")
    print(f"  wall time {doc['wall_s']} s")
    return 0


def _weights_arg(text: str | None) -> tuple[object, str]:
    """Shipped weights by name or a weight file by path (default: the shipped default);
    a bad file is a usage error (exit 2)."""
    from strategy.weights import DEFAULT, WeightsError, resolve_weights

    try:
        return resolve_weights(text or DEFAULT)
    except WeightsError as exc:
        raise _UsageError(str(exc)) from exc


def _cmd_match(args: argparse.Namespace) -> int:
    import itertools
    import time
    from dataclasses import replace

    from robot_tt.core.geometry import Side
    from robot_tt.core.rules import ITTF_RULES
    from robot_tt.robot.kinematics import RobotModel
    from sim.match import play_match, summarize_match
    from sim.player import VirtualPlayer, scripted_policy
    from sim.robot import robot_world
    from sim.robot_player import RobotPlayer

    if args.video and not args.video.lower().endswith(".mp4"):
        raise _UsageError(
            f"--video writes an MP4 file: give a name ending in .mp4, not {args.video!r}"
        )
    weights, weights_name = _weights_arg(args.weights)
    world, arm = robot_world()
    robot = RobotPlayer(RobotModel(), arm, weights)  # type: ignore[arg-type]
    opponent = VirtualPlayer(Side.OPPONENT, scripted_policy(args.opponent), name="opponent")
    hooks = []
    video = viewer = None
    if args.viewer:
        from sim.render import LiveViewer

        viewer = LiveViewer(world)
        hooks.append(viewer.sync)
    if args.video:
        from sim.render import VideoWriter

        video = VideoWriter(world, args.video, camera="side")
        hooks.append(video.maybe_capture)

    def on_step() -> None:
        for hook in hooks:
            hook()

    played = itertools.count(1)

    def progress(record: object) -> None:
        if not args.json and sys.stderr.isatty():
            print(f"\rpoints played: {next(played)}", end="", file=sys.stderr, flush=True)

    rules = replace(ITTF_RULES, points_to_win_game=args.points)
    start = time.perf_counter()
    try:
        record = play_match(
            world,
            {Side.ROBOT: robot, Side.OPPONENT: opponent},  # type: ignore[dict-item]
            np.random.default_rng(args.seed),
            games=args.games,
            rules=rules,
            progress=progress,
            on_step=on_step if hooks else None,
        )
    finally:
        if video is not None:
            video.close()
        if viewer is not None:
            viewer.close()
    if not args.json and sys.stderr.isatty():
        print(file=sys.stderr)
    wall = time.perf_counter() - start
    summary = summarize_match(record)
    doc = {
        "seed": args.seed,
        "weights": weights_name,
        "opponent": args.opponent,
        **summary,
        "limit_violations": {
            **robot.limit_violations,
            "torque": robot.brain.control.saturated,
        },
        "decision_ms": {
            f"p{q}": (
                round(float(np.percentile(robot.decision_ms, q)), 3) if robot.decision_ms else None
            )
            for q in (50, 99)
        },
        "wall_s": round(wall, 1),
        "real_time_factor": round(record.play_time_s / wall, 3) if wall > 0 else None,
    }
    if video is not None:
        doc["video"] = {"path": str(video.path), "frames": video.frames}
    if args.json:
        print(json.dumps(doc))
        return 0
    games: list[list[int]] = summary["games"]  # type: ignore[assignment]
    robot_games = sum(1 for a, b in games if a > b)
    print(
        f"match (seed {args.seed}): the robot with weights {weights_name} against a "
        f"{args.opponent} opponent, best of {args.games}"
    )
    for k, (a, b) in enumerate(games, start=1):
        print(f"  game {k}: robot {a} : {b} opponent")
    other_games = len(games) - robot_games
    winner = "the robot" if robot_games > other_games else "the opponent"
    most, least = max(robot_games, other_games), min(robot_games, other_games)
    print(f"  {winner} wins, {most} game{'s' if most != 1 else ''} to {least}")
    rate, share = summary["return_rate"], summary["win_rate"]
    print(
        f"  points: robot {summary['points_robot']}, opponent {summary['points_opponent']} "
        f"(the robot won {'n/a' if share is None else f'{100 * share:.1f} %'})"  # type: ignore[operator]
    )
    print(
        f"  robot's returns: {summary['returned']} of {summary['balls_to_return']} balls "
        f"({'n/a' if rate is None else f'{100 * rate:.1f} %'})"  # type: ignore[operator]
    )
    for side in ("robot", "opponent"):
        lost: dict[str, int] = summary["end_reasons"][side]  # type: ignore[index]
        text = ", ".join(f"{k} {v}" for k, v in lost.items()) or "none"
        print(f"  points the {side} lost: {text}")
    print(
        f"  limit violations: {doc['limit_violations']}; decision time p50 "
        f"{doc['decision_ms']['p50']} ms, p99 {doc['decision_ms']['p99']} ms"  # type: ignore[index]
    )
    if video is not None:
        print(f"  video: {video.path} ({video.frames} frames)")
    print(
        f"  {doc['play_time_s']} s of play in {doc['wall_s']} s "
        f"(real-time factor {doc['real_time_factor']})"
    )
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    import time

    from robot_tt.app.plots import plot_evaluation
    from sim.evaluate import evaluate

    specs = args.weights or ["mms"]
    labels = [_weights_arg(w)[1] for w in specs]  # every file is checked before any point
    tty = sys.stderr.isatty()
    total = len(specs) * args.points
    step = max(1, total // 10)

    def progress(done: int, n: int) -> None:
        spent = time.perf_counter() - start
        left = f", about {spent * (n - done) / done / 60.0:.0f} min left" if done < n else ""
        if tty:
            bar = "#" * (30 * done // n)
            line = f"\r[{bar:<30}] {done}/{n} points{left}   "
            print(line, end="", file=sys.stderr, flush=True)
        elif done % step == 0 or done == n:
            print(f"{done}/{n} points{left}", file=sys.stderr, flush=True)

    start = time.perf_counter()
    results = evaluate(labels, args.opponent, args.points, args.seed, args.jobs, progress)
    if tty:
        print(file=sys.stderr)
    wall = time.perf_counter() - start
    written = plot_evaluation(results, args.plot) if args.plot else []
    if args.json:
        print(json.dumps([r.to_dict() for r in results]))
        return 0
    print(
        f"evaluate (seed {args.seed}): {args.points} points per weight file against a "
        f"{args.opponent} opponent, the same points for every file; {wall:.0f} s on "
        f"{args.jobs} process{'es' if args.jobs > 1 else ''}"
    )
    for r in results:
        lo, hi = r.ci95
        rate = "n/a" if not r.to_return else f"{100 * r.return_rate:.1f} %"
        print(
            f"  {r.weights}: won {r.won} of {r.points} points, {100 * r.win_rate:.1f} % "
            f"(95 % interval {100 * lo:.1f} to {100 * hi:.1f} %); returned {r.returned} of "
            f"{r.to_return} balls ({rate})"
        )
        if r.paired is not None:
            d, (dlo, dhi) = r.paired, r.paired.ci95
            print(
                f"    against {r.against}, point by point: {100 * d.difference:+.1f} % "
                f"(95 % interval {100 * dlo:+.1f} to {100 * dhi:+.1f} %); it alone won "
                f"{d.only_this} points, {r.against} alone {d.only_other} "
                f"(McNemar p = {d.mcnemar_p:.2g})"
            )
        _print_heat_map(r.heat_map, "    ")
    for path in written:
        print(f"  wrote {path}")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from sim.bench import run_bench

    doc = run_bench(points=args.points, seed=args.seed)
    if args.json:
        print(json.dumps(doc))
        return 0
    rtf, dec = doc["real_time_factor"], doc["decision_ms"]
    trk, irl = doc["tracker_update_us"], doc["irl_s_on_10000_strokes"]
    print("robot-tt bench (run by hand; compare each figure with its baseline)")
    print(
        f"  real-time factor with the robot in the loop: {rtf['robot_in_the_loop']} "  # type: ignore[index]
        f"({rtf['points']} points, {rtf['simulated_s']} s simulated in {rtf['wall_s']} s); "  # type: ignore[index]
        f"bare MuJoCo step of the scene: {rtf['bare_mujoco_step']}, world step without "  # type: ignore[index]
        f"the robot's control: {rtf['world_step_without_robot_control']}"  # type: ignore[index]
    )
    print(
        f"  decision latency: p50 {dec['p50']} ms, p99 {dec['p99']} ms over {dec['count']} "  # type: ignore[index]
        f"decisions (re-planning period {dec['replan_period_ms']} ms)"  # type: ignore[index]
    )
    print(
        f"  tracker update: {trk['per_detection']} us per detection (camera frame period "  # type: ignore[index]
        f"{trk['camera_period_us']} us)"  # type: ignore[index]
    )
    methods = ", ".join(
        f"{k[:-2].upper()} {v} s"
        for k, v in irl.items()
        if k.endswith("_s") and k != "features_once_s"  # type: ignore[union-attr]
    )
    print(
        f"  IRL on {int(irl['strokes'])} strokes: {methods} (computing their features once: "  # type: ignore[index]
        f"{irl['features_once_s']} s)"  # type: ignore[index]
    )
    return 0


def _cmd_benchmark_irl(args: argparse.Namespace) -> int:
    import time

    from strategy.demos import rallies_of
    from strategy.irl import METHODS, learn
    from strategy.synthetic import paper_like_players, synthesise

    rng = np.random.default_rng(args.seed)
    players, expert = paper_like_players(rng)
    demos = synthesise(players, expert, max(1, round(args.strokes / (len(players) * 3))), rng)
    rallies = rallies_of(demos)
    report: dict[str, object] = {"strokes": len(demos), "rallies": len(rallies)}
    for method in METHODS:
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            learn(rallies, expert.name, method)
            times.append(time.perf_counter() - start)
        report[f"{method}_s"] = round(min(times), 4)
    print(json.dumps(report))
    return 0


MMS_NORM_ARGS = ("--mms-norm",)
MMS_NORM_OPTIONS: dict[str, object] = {
    "choices": ("l2", "covariance"),
    "default": "l2",
    "help": "MMS margin norm: l2 (the paper's) or covariance (undoes the features' unequal "
    "spreads; see strategy.irl.mms)",
}


def _add_demonstration_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--demos", required=True, help="demonstration folder (holding strokes.csv)")
    parser.add_argument("--expert", required=True, help="the expert subject's name")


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

    learn = sub.add_parser(
        "learn",
        help="learn reward weights from demonstrations (MMG, MMS or RE)",
        description="Learn reward weights from a demonstration folder with one of the three "
        "IRL methods of Muelling et al. (2014) and write them as a JSON weight file.",
    )
    _add_demonstration_arguments(learn)
    learn.add_argument("--method", required=True, choices=("mmg", "mms", "re"))
    learn.add_argument(
        "--horizon", type=_int_at_least(1), default=3, help="MMS horizon (default 3)"
    )
    learn.add_argument("--out", required=True, help="weight file to write")
    learn.add_argument(*MMS_NORM_ARGS, **MMS_NORM_OPTIONS)
    learn.set_defaults(func=_cmd_learn)

    loso = sub.add_parser(
        "loso",
        help="leave-one-subject-out evaluation: the paper's Tables 1 and 2",
        description="Leave each subject out in turn, learn with MMG, MMS and RE, and report "
        "the average reward difference between held-out expert rallies and the subject.",
    )
    _add_demonstration_arguments(loso)
    loso.add_argument("--horizon", type=_int_at_least(1), default=3, help="MMS horizon of Table 1")
    loso.add_argument(
        "--seed", type=_int_at_least(0), default=0, help="draw of the held-out rallies"
    )
    loso.add_argument(
        "--draws",
        type=_int_at_least(1),
        default=10,
        help="average the tables over N draws of the held-out expert rallies (default 10; "
        "the paper: 1)",
    )
    loso.add_argument("--json", action="store_true", help="print one JSON object")
    loso.add_argument(*MMS_NORM_ARGS, **MMS_NORM_OPTIONS)
    loso.set_defaults(func=_cmd_loso)

    weights = sub.add_parser("weights", help="inspect a reward weight file")
    wsub = weights.add_subparsers(dest="weights_command", required=True, parser_class=_Parser)
    show = wsub.add_parser("show", help="print the weights (and plot them)")
    show.add_argument("file", help="a weight file (JSON)")
    show.add_argument("--plot", metavar="PNG", help="also draw bar charts and the cell heat map")
    show.set_defaults(func=_cmd_weights_show)

    synth = sub.add_parser(
        "synth-demos",
        help="write synthetic demonstrations of players with known reward weights",
        description="Seven Boltzmann players like the paper's subjects (Naive 1-5, Skilled 1, "
        "Expert), one game per condition; writes strokes.csv and truth.json.",
    )
    synth.add_argument("--out", required=True, help="folder to write")
    synth.add_argument("--strokes", type=_int_at_least(21), default=3000, help="about this many")
    synth.add_argument("--seed", type=_int_at_least(0), default=0)
    synth.set_defaults(func=_cmd_synth_demos)

    demos = sub.add_parser(
        "demos",
        help="play the paper's experiment in simulation and write its demonstrations",
        description="Seven virtual subjects (Naive 1-5, Skilled 1, Expert) play the fixed "
        "opponent in MuJoCo: a cooperative session, then a best-of-five match with the "
        "opponent playing nicely and one with both competitive. Writes strokes.csv, "
        "scores.json and truth.json; then the Expert's body plays with each other subject's "
        "weights (competitive), to show that its strategy wins.",
    )
    demos.add_argument("--out", required=True, help="folder to write")
    demos.add_argument("--seed", type=_int_at_least(0), default=0)
    demos.add_argument("--jobs", type=_int_at_least(1), default=1, help="processes to use")
    demos.add_argument(
        "--games", type=_odd_at_least_one, default=5, help="matches are best of N (default 5)"
    )
    demos.add_argument(
        "--points",
        type=_int_at_least(1),
        default=11,
        help="a game is won at N points, two clear (default 11; fewer for a quick check)",
    )
    demos.add_argument(
        "--cooperative-s",
        type=_positive_float,
        default=120.0,
        help="simulated seconds of the cooperative session (default 120)",
    )
    demos.add_argument(
        "--no-swap", action="store_true", help="skip the weight-swap games of the Expert"
    )
    demos.set_defaults(func=_cmd_demos)

    rally = sub.add_parser(
        "rally",
        help="play one rally between a subject and a scripted opponent in MuJoCo",
        description="A virtual subject (choosing returns with reward weights) plays one rally "
        "against the fixed opponent in the MuJoCo world; the referee decides it.",
    )
    rally.add_argument("--opponent", choices=("cooperative", "nice", "competitive"), default="nice")
    rally.add_argument("--seed", type=_int_at_least(0), default=0)
    rally.add_argument("--server", choices=("subject", "opponent"), default="subject")
    rally.add_argument(
        "--weights", help="the subject's reward weights (default: the synthetic expert's)"
    )
    rally.add_argument("--json", action="store_true", help="print one JSON object")
    rally.set_defaults(func=_cmd_rally)

    drill = sub.add_parser(
        "drill",
        help="the robot returns real incoming balls in MuJoCo",
        description="Real post-hit ball states (D'Ambrosio et al. 2025, CC-BY 4.0), turned to "
        "travel towards the robot, are launched in MuJoCo; the robot sees each through a noisy "
        "camera, tracks it with a Kalman filter, picks a return with the reward weights, plans "
        "it with IK and Ruckig and strikes under torque control. Prints the return rate, "
        "landing and tracker errors, decision times, limit checks and where the returns bounced.",
    )
    drill.add_argument("--balls", type=_int_at_least(1), default=20, help="balls (default 20)")
    drill.add_argument("--seed", type=_int_at_least(0), default=0)
    drill.add_argument(
        "--weights",
        help="a shipped name (mms, mmg, re, centre, random) or a weight file "
        "(default: the synthetic expert's weights)",
    )
    drill.add_argument("--json", action="store_true", help="print one JSON object")
    drill.add_argument("--video", metavar="MP4", help="also film the drill off-screen")
    drill.set_defaults(func=_cmd_drill)

    match = sub.add_parser(
        "match",
        help="a simulated match: the robot against the scripted opponent",
        description="The robot (camera, Kalman tracker, IK and Ruckig strokes under torque "
        "control) plays a match against the scripted opponent in MuJoCo, serving and "
        "receiving; its reward weights choose every return and serve, and the referee "
        "scores it by the ITTF rules. Prints the score game by game, the points, the "
        "robot's return rate and how the points ended.",
    )
    match.add_argument(
        "--weights",
        help="reward weights: a shipped name (mms, mmg, re, centre, random) or a weight "
        "file (default: mms)",
    )
    match.add_argument("--opponent", choices=("cooperative", "nice", "competitive"), default="nice")
    match.add_argument(
        "--games", type=_odd_at_least_one, default=5, help="best of N games (default 5)"
    )
    match.add_argument(
        "--points",
        type=_int_at_least(1),
        default=11,
        help="a game is won at N points, two clear (default 11; fewer for a quick match)",
    )
    match.add_argument("--seed", type=_int_at_least(0), default=0)
    match.add_argument("--json", action="store_true", help="print one JSON object")
    match.add_argument("--video", metavar="MP4", help="also film the match off-screen")
    match.add_argument(
        "--viewer", action="store_true", help="watch it in MuJoCo's viewer (needs a display)"
    )
    match.set_defaults(func=_cmd_match)

    evaluate = sub.add_parser(
        "evaluate",
        help="win rates of weight files: the robot plays N points against the opponent",
        description="For each weight file the robot plays the same N points (point k is "
        "seeded [seed, k]; the robot serves the even ones) against the scripted opponent, "
        "over J processes. Prints the point win rate with its 95 % Wilson interval, the "
        "return rate and where the returns bounced.",
    )
    evaluate.add_argument(
        "--weights",
        action="append",
        help="a shipped name (mms, mmg, re, centre, random) or a weight file; repeat to "
        "compare (default: mms)",
    )
    evaluate.add_argument(
        "--opponent", choices=("cooperative", "nice", "competitive"), default="competitive"
    )
    evaluate.add_argument(
        "--points", type=_int_at_least(1), default=100, help="points per file (default 100)"
    )
    evaluate.add_argument("--seed", type=_int_at_least(0), default=0)
    evaluate.add_argument("--jobs", type=_int_at_least(1), default=1, help="processes to use")
    evaluate.add_argument("--json", action="store_true", help="print one JSON list")
    evaluate.add_argument("--plot", metavar="DIR", help="write heat maps and a win-rate chart")
    evaluate.set_defaults(func=_cmd_evaluate)

    bench_all = sub.add_parser(
        "bench",
        help="speed figures with their baselines, run by hand",
        description="Real-time factor with the robot in the loop beside the bare MuJoCo step "
        "rate of the same scene, decision latency beside the re-planning period, tracker "
        "update cost beside the camera period, and each IRL method's time on 10,000 strokes "
        "beside computing their features once; all measured in the same run.",
    )
    bench_all.add_argument(
        "--points", type=_int_at_least(1), default=6, help="points played (default 6)"
    )
    bench_all.add_argument("--seed", type=_int_at_least(0), default=0)
    bench_all.add_argument("--json", action="store_true", help="print one JSON object")
    bench_all.set_defaults(func=_cmd_bench)

    bench = sub.add_parser("benchmark", help="speed benchmarks, run by hand")
    bsub = bench.add_subparsers(dest="benchmark_command", required=True, parser_class=_Parser)
    irl = bsub.add_parser("irl", help="seconds per IRL method on synthetic strokes")
    irl.add_argument("--strokes", type=_int_at_least(21), default=10000)
    irl.add_argument("--repeat", type=_int_at_least(1), default=3, help="best of this many runs")
    irl.add_argument("--seed", type=_int_at_least(0), default=0)
    irl.set_defaults(func=_cmd_benchmark_irl)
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
    except BrokenPipeError:  # output piped into a program that stopped reading (head)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print(f"robot-tt {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
