"""Demonstrations and what is learned from them: ``learn``, ``loso``, ``weights show``,
``synth-demos`` (synthetic demonstrations) and ``demos`` (the paper's experiment in
simulation, which writes demonstrations)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from robot_tt.app.options import (
    Interrupted,
    Parser,
    Subcommands,
    UsageError,
    add_demonstration_arguments,
    add_games,
    add_horizon,
    add_jobs,
    add_json,
    add_mms_norm,
    add_points_to_win,
    add_seed,
    check_output_file,
    check_output_folder,
    int_at_least,
    positive_float,
)
from robot_tt.app.output import emit, plain
from robot_tt.app.progress import Progress, add_progress

if TYPE_CHECKING:
    from sim.experiment import ConditionResult
    from strategy.demos import Rally
    from strategy.evaluation import LosoResult

Scores = dict[str, dict[str, tuple[int, int]]]


def _load_rallies(folder: str) -> list[Rally]:
    from strategy.demos import load_demonstrations, rallies_of

    return rallies_of(load_demonstrations(folder))


def run_learn(args: argparse.Namespace) -> int:
    import datetime
    import time
    from types import MappingProxyType

    from robot_tt.core.files import refuse_overwriting
    from strategy.demos import inputs_of
    from strategy.features import FEATURE_NAMES
    from strategy.irl import learn
    from strategy.weights import RewardWeights

    check_output_file(args.out, "--out")
    refuse_overwriting(args.out, inputs_of(args.demos), "--out")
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
    out = RewardWeights(weights.vector, MappingProxyType(metadata)).save(args.out)
    if metadata.get("converged") is False:
        print(
            f"robot-tt learn: warning: RE's solver stopped after {metadata.get('iterations')} "
            "steps short of its tolerance (the weights are written; see metadata 'converged')",
            file=sys.stderr,
        )
    strokes = sum(r.strokes for r in rallies)
    print(
        f"learned {args.method.upper()} weights from {strokes} strokes "
        f"({metadata['expert_rallies']} expert rallies) in {seconds:.3f} s -> {plain(out)}"
    )
    top = sorted(
        zip(FEATURE_NAMES, weights.normalised().vector, strict=True), key=lambda t: -abs(t[1])
    )
    print("largest (unit-norm):", ", ".join(f"{n} {v:+.2f}" for n, v in top[:5]))
    return 0


def _rounded(row: dict[str, float]) -> dict[str, float]:
    return {u: round(v, 4) for u, v in row.items()}


@dataclass(frozen=True)
class LosoReport:
    """The leave-one-subject-out tables, and the subjects' scores when the folder has them.

    Attributes:
        expert: The expert subject's name.
        seed: Seed of the draws of the held-out rallies.
        result: The tables.
        scores: Each subject's match scores per condition (``scores.json``), or None.
    """

    expert: str
    seed: int
    result: LosoResult
    scores: Scores | None

    def to_dict(self) -> dict[str, object]:
        """The ``robot-tt loso --json`` object."""
        r = self.result
        doc: dict[str, object] = {
            "expert": self.expert,
            "seed": self.seed,
            "held_out_expert_rallies": r.held_out_expert_rallies,
            "draws": r.draws,
            "skipped": r.skipped,
            "table1": {m: _rounded(row) for m, row in r.table1.items()},
            "table1_spread": {m: _rounded(row) for m, row in (r.table1_spread or {}).items()},
            "table2": {
                part: {str(h): _rounded(row) for h, row in rows.items()}
                for part, rows in r.table2.items()
            },
        }
        if self.scores is not None:
            from strategy.evaluation import deficit_correlation

            doc["scores"] = {
                s: {c: list(p) for c, p in row.items()} for s, row in self.scores.items()
            }
            doc["spearman_vs_competitive_deficit"] = {
                m: round(v, 4) for m, v in deficit_correlation(r.table1, self.scores).items()
            }
        return doc

    def lines(self) -> Iterator[str]:
        from strategy.evaluation import format_tables

        yield from format_tables(self.result, self.scores).split("\n")  # one line each


def run_loso(args: argparse.Namespace) -> int:
    import numpy as np

    from strategy.evaluation import load_scores, repeated_leave_one_subject_out

    result = repeated_leave_one_subject_out(
        _load_rallies(args.demos),
        args.expert,
        np.random.default_rng(args.seed),
        draws=args.draws,
        horizon=args.horizon,
        mms_norm=args.mms_norm,
    )
    return emit(LosoReport(args.expert, args.seed, result, load_scores(args.demos)), args.json)


def run_weights_show(args: argparse.Namespace) -> int:
    from robot_tt.core.files import refuse_overwriting
    from strategy.weights import SHIPPED, resolve_weights, shipped_path

    check_output_file(args.plot, "--plot")
    weights, name = resolve_weights(args.file)
    if args.plot:
        refuse_overwriting(args.plot, [shipped_path(name) if name in SHIPPED else name], "--plot")
    meta = ", ".join(f"{plain(k)}={plain(v)}" for k, v in weights.metadata.items()) or "none"
    print(f"{plain(name)}  (metadata: {meta})")
    unit = weights.normalised().vector
    for (feature, value), u in zip(weights.as_dict().items(), unit, strict=True):
        bar = "#" * round(abs(u) * 30)
        print(f"  {feature:<22} {value + 0.0:+9.4f}  {'-' if u < 0 else '+'}{bar}")
    if args.plot:
        from robot_tt.app.plots import plot_weights

        print("plot:", plain(plot_weights(weights, args.plot, title=plain(name))))
    return 0


def run_synth_demos(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np

    from robot_tt.core.files import atomic_output
    from strategy.demos import write_demonstrations
    from strategy.synthetic import paper_like_players, synthesise

    check_output_folder(args.out, "--out")
    rng = np.random.default_rng(args.seed)
    players, expert = paper_like_players(rng, expert_cell=args.expert_cell)
    per_game = max(1, round(args.strokes / (len(players) * 3)))
    demos = synthesise(players, expert, per_game, rng)
    file = write_demonstrations(demos, args.out)
    truth = {
        p.name: {"temperature": p.temperature, "weights": p.weights.as_dict()} for p in players
    }
    with atomic_output(Path(args.out) / "truth.json", "w", encoding="utf-8") as handle:
        handle.write(json.dumps(truth, indent=2) + "\n")
    print(
        f"wrote {len(demos)} strokes of {len(players)} synthetic players to {plain(file)} "
        "(+ truth.json)"
    )
    return 0


def run_figures(args: argparse.Namespace) -> int:
    import numpy as np

    from robot_tt.app.plots import plot_feature_differences, plot_method_weights
    from strategy.demos import load_demonstrations, rallies_of
    from strategy.features import features
    from strategy.irl import METHODS, learn

    check_output_folder(args.out, "--out")
    demos = load_demonstrations(args.demos)
    competitive = demos.condition == "competitive"
    naive = competitive & np.char.startswith(demos.subject.astype(str), args.naive)
    expert = competitive & (demos.subject == args.expert)
    if not naive.any():
        raise UsageError(f"--naive {args.naive!r}: no competitive strokes of such a subject")
    if not expert.any():
        raise UsageError(f"--expert {args.expert!r}: no competitive strokes of that subject")
    rallies = rallies_of(demos)
    learned = {m: learn(rallies, args.expert, m) for m in METHODS}
    rows = features(demos.states, demos.actions)
    from pathlib import Path

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out {args.out}: cannot create it ({exc.strerror})") from None
    written = [
        plot_method_weights(learned, out / "fig7_weights.png"),
        plot_feature_differences(
            learned,
            rows[expert].mean(axis=0),
            rows[naive].mean(axis=0),
            f"the {args.naive} subjects",
            out / "fig7c_expert_vs_naive.png",
        ),
    ]
    for path in written:
        print(f"wrote {plain(path)}")
    return 0


def run_demos(args: argparse.Namespace) -> int:
    import time

    from sim.experiment import (
        ExperimentConfig,
        paper_subjects,
        run_experiment,
        run_swaps,
        write_experiment,
    )

    check_output_folder(args.out, "--out")
    config = ExperimentConfig(
        games=args.games, points_per_game=args.points, cooperative_s=args.cooperative_s
    )
    subjects = paper_subjects(args.seed)
    started = time.perf_counter()
    total = len(subjects) * len(config.conditions) + (0 if args.no_swap else len(subjects) - 1)

    with Progress(total, "session", args) as bar:

        def done(r: ConditionResult) -> None:
            bar.note(
                f"{r.subject:<10} {r.condition:<12} {r.points_subject:3d}:"
                f"{r.points_opponent:<3d} in {r.rallies} rallies, {r.strokes} strokes recorded"
            )
            bar.advance()

        try:
            results = run_experiment(subjects, args.seed, config, jobs=args.jobs, progress=done)
            swapped = (
                []
                if args.no_swap
                else run_swaps(subjects, args.seed, config, jobs=args.jobs, progress=done)
            )
        except KeyboardInterrupt:
            raise Interrupted(
                f"after {bar.done} of {total} sessions; nothing written to {args.out}"
            ) from None
    write_experiment(args.out, results, subjects, args.seed, config, swapped)
    elapsed = time.perf_counter() - started
    print(f"{'subject':<36}{'nice':>10}{'competitive':>13}")
    table: dict[str, dict[str, str]] = {}
    for r in [*results, *swapped]:
        table.setdefault(r.subject, {})[r.condition] = f"{r.points_subject}:{r.points_opponent}"
    for name, row in table.items():
        print(f"{name:<36}{row.get('nice', '-'):>10}{row.get('competitive', '-'):>13}")
    print(f"wrote {plain(args.out)}/strokes.csv, scores.json, truth.json in {elapsed:.0f} s")
    return 0


def add_parsers(sub: Subcommands) -> None:
    """Register ``learn``, ``loso``, ``weights show``, ``synth-demos`` and ``demos``."""
    from strategy.features import CELL_NAMES  # numpy only: cheap to import

    learn = sub.add_parser(
        "learn",
        help="learn reward weights from demonstrations (MMG, MMS or RE)",
        description="Learn reward weights from a demonstration folder with one of the three "
        "IRL methods of Muelling et al. (2014) and write them as a JSON weight file.",
    )
    add_demonstration_arguments(learn)
    learn.add_argument(
        "--method",
        required=True,
        choices=("mmg", "mms", "re"),
        help="the IRL method: mmg (maximum margin, game values), mms (maximum margin of "
        "state values) or re (relative entropy), as in Muelling et al. (2014), section 3",
    )
    add_horizon(learn, "MMS horizon (default 3)")
    learn.add_argument("--out", required=True, help="weight file to write")
    add_mms_norm(learn)
    learn.set_defaults(func=run_learn)

    loso = sub.add_parser(
        "loso",
        help="leave-one-subject-out evaluation: the paper's Tables 1 and 2",
        description="Leave each subject out in turn, learn with MMG, MMS and RE, and report "
        "the average reward difference between held-out expert rallies and the subject.",
    )
    add_demonstration_arguments(loso)
    add_horizon(loso, "MMS horizon of Table 1")
    add_seed(loso, "draw of the held-out rallies")
    loso.add_argument(
        "--draws",
        type=int_at_least(1),
        default=10,
        help="average the tables over N draws of the held-out expert rallies (default 10; "
        "the paper: 1)",
    )
    add_json(loso)
    add_mms_norm(loso)
    loso.set_defaults(func=run_loso)

    weights = sub.add_parser("weights", help="inspect a reward weight file")
    wsub = weights.add_subparsers(dest="weights_command", required=True, parser_class=Parser)
    show = wsub.add_parser("show", help="print the weights (and plot them)")
    show.add_argument("file", help="a weight file (JSON) or a shipped name (mms, mmg, re, ...)")
    show.add_argument("--plot", metavar="PNG", help="also draw bar charts and the cell heat map")
    show.set_defaults(func=run_weights_show)

    figures = sub.add_parser(
        "figures",
        help="the paper's figures of the learned weights (Fig. 7) as PNGs",
        description="Learn with MMG, MMS and RE from a demonstration folder and draw each "
        "method's weights side by side with their table-cell maps (fig7_weights.png) and, "
        "feature by feature, how much more reward the expert's strokes earn than the naive "
        "players' under each (fig7c_expert_vs_naive.png).",
    )
    add_demonstration_arguments(figures)
    figures.add_argument(
        "--naive",
        default="Naive",
        help="the naive players: subjects whose name starts with this (default Naive)",
    )
    figures.add_argument("--out", required=True, help="folder to write the PNGs into")
    figures.set_defaults(func=run_figures)

    synth = sub.add_parser(
        "synth-demos",
        help="write synthetic demonstrations of players with known reward weights",
        description="Seven Boltzmann players like the paper's subjects (Naive 1-5, Skilled 1, "
        "Expert), one game per condition; writes strokes.csv and truth.json.",
    )
    synth.add_argument("--out", required=True, help="folder to write")
    synth.add_argument(
        "--strokes", type=int_at_least(21), default=3000, help="about this many (default 3000)"
    )
    synth.add_argument(
        "--expert-cell",
        choices=CELL_NAMES,
        default=None,
        help="the expert rewards this one table cell alone (weight 3; every other feature 0)",
    )
    add_seed(synth)
    synth.set_defaults(func=run_synth_demos)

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
    add_seed(demos)
    add_jobs(demos)
    add_progress(demos)
    add_games(demos, "matches are best of N (default 5)")
    add_points_to_win(demos, "a quick check")
    demos.add_argument(
        "--cooperative-s",
        type=positive_float,
        default=120.0,
        help="simulated seconds of the cooperative session (default 120)",
    )
    demos.add_argument(
        "--no-swap", action="store_true", help="skip the weight-swap games of the Expert"
    )
    demos.set_defaults(func=run_demos)
