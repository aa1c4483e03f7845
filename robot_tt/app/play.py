"""Play in the MuJoCo world: ``rally`` (a virtual subject against the scripted opponent),
``drill`` (the robot returns real incoming balls) and ``match`` (the robot against the
scripted opponent)."""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from robot_tt.app.options import (
    SHIPPED_HELP,
    Interrupted,
    Subcommands,
    UsageError,
    add_games,
    add_json,
    add_opponent,
    add_points_to_win,
    add_seed,
    add_video,
    add_weights,
    check_video,
    check_viewer,
    int_at_least,
    weights_arg,
)
from robot_tt.app.output import emit, heat_map_lines, percent
from robot_tt.app.progress import Progress, add_progress

if TYPE_CHECKING:
    from sim.drill import DrillSummary
    from sim.match import MatchSummary
    from sim.player import Player
    from sim.referee import MatchScore
    from sim.render import LiveViewer, VideoWriter
    from sim.world import TableWorld


@dataclass(frozen=True)
class VideoFile:
    """A film written off-screen."""

    path: str
    frames: int

    @classmethod
    def of(cls, video: VideoWriter) -> VideoFile:
        return cls(str(video.path), video.frames)

    def to_dict(self) -> dict[str, object]:
        return {"path": self.path, "frames": self.frames}


# --- rally --------------------------------------------------------------------------------


@dataclass(frozen=True)
class RallyStroke:
    """One stroke of a rally, in its player's own view (rounded as printed).

    Attributes:
        time_s: When it was struck, s.
        player: ``subject`` or ``opponent``.
        target_xy_m: Where it aimed, m.
        speed_mps: At what speed, m/s.
        landed_xy_m: Where it bounced on the other court, m (None if it did not).
    """

    time_s: float
    player: str
    target_xy_m: tuple[float, ...]
    speed_mps: float
    landed_xy_m: tuple[float, ...] | None

    def to_dict(self) -> dict[str, object]:
        return {
            "time_s": self.time_s,
            "player": self.player,
            "target_xy_m": list(self.target_xy_m),
            "speed_mps": self.speed_mps,
            "landed_xy_m": None if self.landed_xy_m is None else list(self.landed_xy_m),
        }


@dataclass(frozen=True)
class RallyReport:
    """One rally and the referee's decision.

    Attributes:
        seed, opponent, server: How it was played.
        winner: ``subject``, ``opponent`` or None (a let or an unfinished rally).
        reason: The referee's reason.
        point_strokes: Strokes of the point (the referee's count).
        strokes: Both players' strokes in time order.
        events: (time s, surface) of every contact, in order.
        duration_s: Simulated length of the rally, s.
    """

    seed: int
    opponent: str
    server: str
    winner: str | None
    reason: str
    point_strokes: int
    strokes: tuple[RallyStroke, ...]
    events: tuple[tuple[float, str], ...]
    duration_s: float

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt rally --json`` object."""
        return {
            "seed": self.seed,
            "opponent": self.opponent,
            "server": self.server,
            "winner": self.winner,
            "reason": self.reason,
            "strokes": [s.to_dict() for s in self.strokes],
            "events": [{"time_s": t, "surface": surface} for t, surface in self.events],
            "duration_s": round(self.duration_s, 3),
        }

    def lines(self) -> Iterator[str]:
        yield (
            f"rally (seed {self.seed}): subject vs a {self.opponent} opponent, {self.server} serves"
        )
        for st in self.strokes:
            landed = "did not land on the court" if not st.landed_xy_m else list(st.landed_xy_m)
            yield (
                f"  {st.time_s:7.3f} s  {st.player:<8} aims at {list(st.target_xy_m)} "
                f"({st.speed_mps} m/s), landed {landed}  (own view)"
            )
        from sim.referee import REASON_WORDS

        words = REASON_WORDS.get(self.reason, self.reason)
        if self.winner is None:
            yield f"no point ({words}), {self.duration_s:.2f} s"
        else:
            loser = "opponent" if self.winner == "subject" else "subject"
            yield (
                f"point to the {self.winner}: the {loser} {words}, after "
                f"{self.point_strokes} strokes, {self.duration_s:.2f} s"
            )


def run_rally(args: argparse.Namespace) -> int:
    weights = weights_arg(args.weights).weights  # checked before the simulator loads

    import numpy as np

    from robot_tt.core.geometry import Side
    from sim.player import VirtualPlayer, scripted_opponent, strategy_policy
    from sim.rally import play_rally, rally_world

    players: dict[Side, Player] = {
        Side.ROBOT: VirtualPlayer(Side.ROBOT, strategy_policy(weights), name="subject"),
        Side.OPPONENT: scripted_opponent(args.opponent),
    }
    server = Side.ROBOT if args.server == "subject" else Side.OPPONENT
    record = play_rally(rally_world(), players, server, np.random.default_rng(args.seed))
    names = {Side.ROBOT: "subject", Side.OPPONENT: "opponent"}
    strokes = [
        RallyStroke(
            time_s=round(s.time_s, 4),
            player=names[side],
            target_xy_m=tuple(round(float(c), 3) for c in s.intended.target_xy_m),
            speed_mps=round(s.intended.speed_mps, 2),
            landed_xy_m=None
            if s.realised_xy_m is None
            else tuple(round(float(c), 3) for c in s.realised_xy_m),
        )
        for side in (Side.ROBOT, Side.OPPONENT)
        for s in record.strokes[side]
    ]
    strokes.sort(key=lambda s: s.time_s)
    result = record.result
    report = RallyReport(
        seed=args.seed,
        opponent=args.opponent,
        server=args.server,
        winner=None if result.winner is None else names[result.winner],
        reason=result.reason,
        point_strokes=result.strokes,
        strokes=tuple(strokes),
        events=tuple((round(e.time_s, 4), e.surface.value) for e in record.events),
        duration_s=record.duration_s,
    )
    return emit(report, args.json)


# --- drill --------------------------------------------------------------------------------


@dataclass(frozen=True)
class DrillReport:
    """What ``robot-tt drill`` prints.

    Attributes:
        seed: Seed of the balls' draw and of each ball's camera.
        weights: The weights' label.
        summary: The drill's figures (:class:`sim.drill.DrillSummary`).
        wall_s: Wall time, s.
        video: The film, if one was made.
        balls_file: The file the balls came from (None: the shipped real balls).
        serves: Whether they were scored as the opponent's serves.
        serve_style: The virtual opponent's serve style they were (None: not its serves).
    """

    seed: int
    weights: str
    summary: DrillSummary
    wall_s: float
    video: VideoFile | None = None
    balls_file: str | None = None
    serves: bool = False
    serve_style: str | None = None

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt drill --json`` object."""
        doc: dict[str, object] = {
            "seed": self.seed,
            "weights": self.weights,
            "balls_file": self.balls_file,
            "serves": self.serves,
            "serve_style": self.serve_style,
            **self.summary.to_dict(),
            "wall_s": self.wall_s,
        }
        if self.video is not None:
            doc["video"] = self.video.to_dict()
        return doc

    def lines(self) -> Iterator[str]:
        source = (
            f"{self.serve_style} serves of the virtual opponent"
            if self.serve_style is not None
            else "real balls"
            if self.balls_file is None
            else f"balls of {self.balls_file}"
        )
        legal = (
            "were legal serves (the opponent's court, then the robot's)"
            if self.serves
            else "bounced on the robot's court"
        )
        yield (
            f"return drill (seed {self.seed}, weights: {self.weights}): {self.summary.balls} "
            f"{source}, {self.summary.legal_incoming} {legal}"
        )
        yield (
            f"  returned onto the opponent's court: {self.summary.returned} "
            f"({percent(self.summary.return_rate)}); the racket met {self.summary.racket_hits}; "
            f"{self.summary.let_go} legal balls got no stroke planned"
        )
        s = self.summary
        land, track, dec = s.landing_error_m, s.tracker_error_m, s.decision_ms
        yield (
            f"  where the returns landed, from their targets: median {land['median']} m, "
            f"90 % within {land['p90']} m"
        )
        yield (
            f"  the tracker's error at the impact point (RMS), predicted 100 ms ahead: "
            f"{track['100ms']} m; 300 ms ahead: {track['300ms']} m"
        )
        yield (
            f"  decision time: p50 {dec['p50']} ms, p99 {dec['p99']} ms over {dec['count']} "
            f"decisions; a ball's first search p50 {dec['first_p50']} ms, p99 "
            f"{dec['first_p99']} ms; per tick of the agent p99 {dec['tick_p99']} ms"
        )
        joints = ", ".join(f"{k} {v}" for k, v in s.limit_violations.items())
        yield f"  control steps with a joint past its limits: {joints}"
        yield f"  robot-table contacts: {s.robot_table_contacts}"
        from robot_tt.robot.refusal import Reason

        refused = "; ".join(
            f"{Reason(k).words} ({k}): {v}" for k, v in self.summary.rejected_candidates.items()
        )
        yield f"  candidate strokes refused, and why: {refused or 'none'}"
        yield from heat_map_lines(self.summary.heat_map["counts"], "  ")
        if self.video is not None:
            yield f"  video: {self.video.path} ({self.video.frames} frames)"
        yield f"  wall time {self.wall_s} s"


def run_drill(args: argparse.Namespace) -> int:
    import time

    check_video(args.video)  # every argument is checked before the simulator loads
    chosen = weights_arg(args.weights)
    if args.serves and args.balls_file is None and args.serve_style is None:
        raise UsageError(
            "--serves scores the serves of a --balls-file or a --serve-style "
            "(the shipped balls are rallies)"
        )
    if args.serve_style is not None and args.balls_file is not None:
        raise UsageError("--serve-style and --balls-file are two sources of balls: pick one")

    import numpy as np

    from robot_tt.core.ball_data import BallDataError
    from sim import SimError
    from sim.drill import (
        DrillConfig,
        drill_balls,
        drill_summary,
        file_balls,
        run_drill,
        served_balls,
    )

    rng = np.random.default_rng(args.seed)
    serves = args.serves or args.serve_style is not None
    some = 20 if args.balls is None else args.balls  # a file's balls default to all of them
    if args.serve_style is not None:
        try:
            balls = served_balls(args.serve_style, some, rng)
        except SimError as exc:
            raise UsageError(str(exc)) from exc
    elif args.balls_file is None:
        balls = drill_balls(some, rng)
    else:
        try:
            balls = file_balls(args.balls_file, args.balls, rng)
        except BallDataError as exc:
            raise UsageError(str(exc)) from exc
    count = balls.batch_size or 1
    filmed: list[VideoWriter] = []
    on_step = None
    if args.video:
        from sim.render import VideoWriter, event_words

        def caption() -> list[str]:
            events = filmed[0].world.events if filmed else ()
            return [
                f"return drill: ball {min(bar.done + 1, count)} of {count}",
                " / ".join(event_words(e) for e in events[-3:]) or "the ball comes",
            ]

        def on_step(world: TableWorld) -> None:
            if not filmed:
                filmed.append(VideoWriter(world, args.video, camera=args.camera, caption=caption))
            filmed[0].maybe_capture()

    start = time.perf_counter()
    with Progress(count, "ball", args) as bar:
        try:
            outcomes = run_drill(
                balls,
                chosen.weights,
                args.seed,
                DrillConfig(serves=serves),
                progress=lambda i, outcome: bar.advance(),
                on_step=on_step,
            )
        except BaseException as exc:  # an interrupted or failed drill leaves no partial video
            for video in filmed:
                video.abort()
            if isinstance(exc, KeyboardInterrupt):
                raise Interrupted(f"after {bar.done} of {count} balls") from None
            raise
    for video in filmed:
        video.close()
    report = DrillReport(
        args.seed,
        chosen.name,
        drill_summary(outcomes),
        round(time.perf_counter() - start, 1),
        VideoFile.of(filmed[0]) if filmed else None,
        args.balls_file,
        serves,
        args.serve_style,
    )
    return emit(report, args.json)


# --- match --------------------------------------------------------------------------------


@dataclass(frozen=True)
class MatchReport:
    """A match of the robot against the scripted opponent.

    Attributes:
        seed, weights, opponent, best_of: How it was played.
        summary: The score and the figures from the robot's seat.
        limit_violations: Control steps past a position, velocity or torque limit.
        decision_ms: p50 and p99 of the wall times of the robot's whole decisions (None
            without decisions; a long search goes on over several control ticks).
        tick_ms: p50 and p99 of what each tick of the agent that decided spent on it.
        wall_s: Wall time, s.
        real_time_factor: Simulated seconds per wall second (None for no wall time).
        video: The film, if one was made.
    """

    seed: int
    weights: str
    opponent: str
    best_of: int
    summary: MatchSummary
    limit_violations: dict[str, int]
    decision_ms: dict[str, float | None]
    tick_ms: dict[str, float | None]
    wall_s: float
    real_time_factor: float | None
    video: VideoFile | None = None

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt match --json`` object."""
        doc: dict[str, object] = {
            "seed": self.seed,
            "weights": self.weights,
            "opponent": self.opponent,
            **self.summary.to_dict(),
            "limit_violations": dict(self.limit_violations),
            "decision_ms": dict(self.decision_ms),
            "tick_ms": dict(self.tick_ms),
            "wall_s": self.wall_s,
            "real_time_factor": self.real_time_factor,
        }
        if self.video is not None:
            doc["video"] = self.video.to_dict()
        return doc

    def lines(self) -> Iterator[str]:
        s = self.summary
        yield (
            f"match (seed {self.seed}): the robot with weights {self.weights} against a "
            f"{self.opponent} opponent, best of {self.best_of}"
        )
        for k, (a, b) in enumerate(s.games, start=1):
            yield f"  game {k}: robot {a} : {b} opponent"
        robot_games = sum(1 for a, b in s.games if a > b)
        other_games = len(s.games) - robot_games
        winner = "the robot" if robot_games > other_games else "the opponent"
        most, least = max(robot_games, other_games), min(robot_games, other_games)
        yield f"  {winner} wins, {most} game{'s' if most != 1 else ''} to {least}"
        yield (
            f"  points: robot {s.points_robot}, opponent {s.points_opponent} "
            f"(the robot won {percent(s.win_rate)})"
        )
        yield (
            f"  robot's returns: {s.returned} of {s.balls_to_return} balls "
            f"({percent(s.return_rate)})"
        )
        from sim.referee import REASON_WORDS

        for side in ("robot", "opponent"):
            text = (
                "; ".join(f"{REASON_WORDS.get(k, k)}: {v}" for k, v in s.end_reasons[side].items())
                or "none"
            )
            yield f"  points the {side} lost: {text}"
        joints = ", ".join(f"{k} {v}" for k, v in self.limit_violations.items())
        yield f"  control steps with a joint past its limits: {joints}"
        yield (
            f"  decision time per tick of the agent: p50 {self.tick_ms['p50']} ms, p99 "
            f"{self.tick_ms['p99']} ms; whole decisions (a search goes on over ticks): p50 "
            f"{self.decision_ms['p50']} ms, p99 {self.decision_ms['p99']} ms"
        )
        if self.video is not None:
            yield f"  video: {self.video.path} ({self.video.frames} frames)"
        yield (
            f"  {s.play_time_s} s of play in {self.wall_s} s "
            f"(real-time factor {self.real_time_factor})"
        )


def run_match(args: argparse.Namespace) -> int:
    import time
    from collections.abc import Callable
    from dataclasses import replace

    from strategy.weights import DEFAULT

    check_video(args.video)  # every argument is checked before the simulator loads
    check_viewer(args.viewer)
    chosen = weights_arg(args.weights, DEFAULT)

    import numpy as np

    from robot_tt.core.rules import ITTF_RULES
    from sim.drill import percentiles
    from sim.match import match_summary, play_match
    from sim.scenario import robot_vs_opponent

    setup = robot_vs_opponent(chosen.weights, args.opponent)
    scores: list[MatchScore] = []  # the score as it stands (the video's caption)
    hooks: list[Callable[[], None]] = []
    video: VideoWriter | None = None
    viewer: LiveViewer | None = None
    if args.viewer:
        from sim.render import LiveViewer

        viewer = LiveViewer(setup.world)
        hooks.append(viewer.sync)
    if args.video:
        from robot_tt.core.geometry import Side
        from sim.render import VideoWriter, event_words

        def caption() -> list[str]:
            s = scores[-1] if scores else None
            lines = [f"robot vs a {args.opponent} opponent ({chosen.name} weights)"]
            if s is not None:
                serves = "the robot serves" if s.server is Side.ROBOT else "the opponent serves"
                lines.append(
                    f"games {s.games[0]} : {s.games[1]}   points {s.points[0]} : {s.points[1]}"
                    f"   ({serves})"
                )
            lines.append(" / ".join(event_words(e) for e in setup.world.events[-3:]) or " ")
            return lines

        video = VideoWriter(
            setup.world,
            args.video,
            camera=args.camera,
            opponent_body_xy_m=lambda: setup.opponent.body_xy_m,
            caption=caption,
        )
        hooks.append(video.maybe_capture)

    def on_step() -> None:
        for hook in hooks:
            hook()

    rules = replace(ITTF_RULES, points_to_win_game=args.points)
    start = time.perf_counter()
    with Progress(None, "point", args) as bar:  # a match's length is not known ahead
        try:
            record = play_match(
                setup.world,
                setup.players,
                np.random.default_rng(args.seed),
                games=args.games,
                rules=rules,
                progress=lambda record: bar.advance(),
                on_step=on_step if hooks else None,
                on_score=scores.append,
            )
        except BaseException as exc:  # an interrupted or failed match leaves no partial video
            if video is not None:
                video.abort()
            if isinstance(exc, KeyboardInterrupt):
                raise Interrupted(f"after {bar.done} points") from None
            raise
        else:
            if video is not None:
                video.close()
        finally:
            if viewer is not None:
                viewer.close()
    wall = time.perf_counter() - start
    figures = setup.robot.stats
    report = MatchReport(
        seed=args.seed,
        weights=chosen.name,
        opponent=args.opponent,
        best_of=args.games,
        summary=match_summary(record),
        limit_violations=dict(figures.limit_violations),
        decision_ms=percentiles(figures.decision_ms, (50, 99), digits=3),
        tick_ms=percentiles(figures.tick_ms, (50, 99), digits=3),
        wall_s=round(wall, 1),
        real_time_factor=round(record.play_time_s / wall, 3) if wall > 0 else None,
        video=None if video is None else VideoFile.of(video),
    )
    return emit(report, args.json)


# --- the parsers --------------------------------------------------------------------------


def add_parsers(sub: Subcommands) -> None:
    """Register ``rally``, ``drill`` and ``match``."""
    rally = sub.add_parser(
        "rally",
        help="play one rally between a subject and a scripted opponent in MuJoCo",
        description="A virtual subject (choosing returns with reward weights) plays one rally "
        "against the fixed opponent in the MuJoCo world; the referee decides it.",
    )
    add_opponent(rally)
    add_seed(rally)
    rally.add_argument(
        "--server", choices=("subject", "opponent"), default="subject", help="who serves"
    )
    add_weights(rally, "the subject's reward weights (default: the synthetic expert's)")
    add_json(rally)
    rally.set_defaults(func=run_rally)

    drill = sub.add_parser(
        "drill",
        help="the robot returns real incoming balls in MuJoCo",
        description="Real post-hit ball states (D'Ambrosio et al. 2025, CC-BY 4.0), turned to "
        "travel towards the robot, are launched in MuJoCo; the robot sees each through a noisy "
        "camera, tracks it with a Kalman filter, picks a return with the reward weights, plans "
        "it with IK and Ruckig and strikes under torque control (--balls-file: your own ball "
        "states in the same format; --serves: scored as serves; --serve-style: the virtual "
        "opponent's serves). Prints the return rate, "
        "landing and tracker errors, decision times, limit checks and where the returns bounced.",
    )
    drill.add_argument(
        "--balls",
        type=int_at_least(1),
        default=None,
        help="balls (default 20 of the shipped ones, or all of a --balls-file)",
    )
    drill.add_argument(
        "--balls-file",
        metavar="F.json",
        help="ball states in the shipped data's format (fields and frame of rallies.json)",
    )
    drill.add_argument(
        "--serves",
        action="store_true",
        help="score the balls as the opponent's serves (first bounce on its court)",
    )
    drill.add_argument(
        "--serve-style",
        metavar="STYLE",
        default=None,
        help="the balls are the competitive virtual opponent's serves of this style "
        "(short_backspin, short_sidespin, long_topspin, long_backspin, or competitive: its mix), "
        "scored as serves",
    )
    add_seed(drill)
    add_weights(drill, f"{SHIPPED_HELP} (default: the synthetic expert's weights)")
    add_json(drill)
    add_progress(drill)
    add_video(drill, "drill", camera="robot")
    drill.set_defaults(func=run_drill)

    match = sub.add_parser(
        "match",
        help="a simulated match: the robot against the scripted opponent",
        description="The robot (camera, Kalman tracker, IK and Ruckig strokes under torque "
        "control) plays a match against the scripted opponent in MuJoCo, serving and "
        "receiving; its reward weights choose every return and serve, and the referee "
        "scores it by the ITTF rules. Prints the score game by game, the points, the "
        "robot's return rate and how the points ended.",
    )
    add_weights(match, f"reward weights: {SHIPPED_HELP} (default: mms)")
    add_opponent(match)
    add_games(match, "best of N games (default 5)")
    add_points_to_win(match, "a quick match")
    add_seed(match)
    add_json(match)
    add_progress(match)
    add_video(match, "match")
    match.add_argument(
        "--viewer", action="store_true", help="watch it in MuJoCo's viewer (needs a display)"
    )
    match.set_defaults(func=run_match)
