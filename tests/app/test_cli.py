"""The robot-tt command as a user meets it: output, exit status, one-line errors.

The commands run in this process through :func:`robot_tt.app.cli.main` (the
``run_cli`` fixture of tests/conftest.py); each command also runs once as its
own process (:func:`test_every_command_runs_as_a_process`), the way a user
starts it, on the cheapest arguments that reach its code.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from robot_tt.app.cli import main

pytestmark = pytest.mark.cli


def run(*args: str, command: tuple[str, ...] = (sys.executable, "-m", "robot_tt")):  # type: ignore[no-untyped-def]
    return subprocess.run([*command, *args], capture_output=True, text=True, timeout=300)


def one_line_error(err: str) -> bool:
    lines = err.strip().splitlines()
    return len(lines) == 1 and "error" in lines[0] and "Traceback" not in err


@pytest.fixture(scope="module")
def synthetic_demos(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("demos")
    assert main(["synth-demos", "--out", str(folder), "--strokes", "1500", "--seed", "2"]) == 0
    assert (folder / "strokes.csv").exists() and (folder / "truth.json").exists()
    return folder


def console_script() -> tuple[str, ...]:
    """The installed ``robot-tt`` script (``[project.scripts]``), beside this Python."""
    script = shutil.which("robot-tt", path=str(Path(sys.executable).parent))
    assert script is not None, "robot-tt is not installed next to this Python"
    return (script,)


# One process per command: the cheapest arguments that reach the command's code (a short
# run where one is cheap, else a refused value, which still parses, exits and reports).
PROCESSES = {
    "balls": (("balls", "--n", "3", "--json"), 0),
    "identify": (("identify", "--n", "20", "--check", "20", "--json"), 0),
    "learn": (
        (
            "learn",
            "--demos",
            "{demos}",
            "--expert",
            "Expert",
            "--method",
            "mmg",
            "--out",
            "{tmp}/w.json",
        ),
        0,
    ),
    "loso": (("loso", "--demos", "{tmp}/nothing", "--expert", "Expert"), 1),
    "figures": (("figures", "--demos", "{tmp}/nothing", "--expert", "E", "--out", "{tmp}/f"), 1),
    "weights": (("weights", "show", "{shipped}"), 0),
    "synth-demos": (("synth-demos", "--out", "{tmp}/synth", "--strokes", "300"), 0),
    "demos": (("demos", "--out", "{tmp}/demos", "--games", "2"), 2),
    "rally": (("rally", "--seed", "0", "--json"), 0),
    "drill": (("drill", "--balls", "1", "--json"), 0),
    "match": (("match", "--weights", "nosuch"), 2),
    "evaluate": (("evaluate", "--weights", "mms", "--weights", "nosuch.json"), 2),
    "sweep": (("sweep", "--grid", "mms:1e9", "--out", "{tmp}/s.jsonl"), 2),
    "bench": (("bench", "--points", "0"), 2),
}


def test_every_command_has_a_process_test() -> None:
    from robot_tt.app.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert set(sub.choices) == set(PROCESSES)  # type: ignore[arg-type]


@pytest.mark.parametrize("command", sorted(PROCESSES))
def test_every_command_runs_as_a_process(command: str, synthetic_demos: Path, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from strategy.weights import shipped_path

    args, status = PROCESSES[command]
    values = {
        "demos": synthetic_demos,
        "tmp": tmp_path,
        "shipped": shipped_path("mms"),
    }
    argv = [a.format(**values) for a in args]
    # The installed script for one of them, `python -m robot_tt` for the others.
    out = run(*argv, command=console_script()) if command == "balls" else run(*argv)
    assert out.returncode == status, out.stderr
    if status:
        assert out.stdout == "" and one_line_error(out.stderr), out.stderr
        return
    assert out.stdout.strip() and "Traceback" not in out.stderr
    if "--json" in argv:
        json.loads(out.stdout)
    if command == "learn":
        assert json.loads((tmp_path / "w.json").read_text())["weights"]


def test_balls_json(run_cli) -> None:  # type: ignore[no-untyped-def]
    out = run_cli("balls", "--n", "30", "--seed", "4", "--json")
    assert out.status == 0, out.err
    report = json.loads(out.out)
    for key in ("n", "landed_far_half", "own_half", "net", "long", "steps_per_second"):
        assert key in report
    assert report["n"] == 30 and 0.0 <= report["landed_far_half"] <= 1.0
    again = json.loads(run_cli("balls", "--n", "30", "--seed", "4", "--json").out)
    timing = ("steps_per_second", "wall_time_s")
    assert {k: v for k, v in report.items() if k not in timing} == {
        k: v for k, v in again.items() if k not in timing
    }


def test_balls_serves_of_a_file(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from robot_tt.core.ball_data import R_WORLD_DATA
    from sim.drill import served_balls

    serves = served_balls("long_backspin", 4, __import__("numpy").random.default_rng(1))
    records = []
    for i in range(4):
        p, v, w = (
            x[i] @ R_WORLD_DATA
            for x in (serves.position_world_m, serves.velocity_world_mps, serves.spin_world_radps)
        )
        names = (
            "pos_x",
            "pos_y",
            "pos_z",
            "vel_x",
            "vel_y",
            "vel_z",
            "w_vel_x",
            "w_vel_y",
            "w_vel_z",
        )
        records.append({"id": i, **dict(zip(names, map(float, [*p, *v, *w]), strict=True))})
    f = tmp_path / "serves.json"
    f.write_text(json.dumps(records))
    out = run_cli("balls", "--file", str(f), "--serves", "--json")
    assert out.status == 0, out.err
    doc = json.loads(out.out)
    assert doc["n"] == 4 and sum(doc["counts"].values()) == 4 and doc["legal_serves"] >= 0.75
    from sim.landing import SERVE_CATEGORIES

    assert set(doc["counts"]) == set(SERVE_CATEGORIES) and "let" in doc["counts"]
    too_many = run_cli("balls", "--file", str(f), "--n", "5")
    assert too_many.status == 2 and "holds 4 ball states" in too_many.err


def test_balls_table(run_cli) -> None:  # type: ignore[no-untyped-def]
    out = run_cli("balls", "--n", "5")
    assert out.status == 0, out.err
    assert "half it travels towards" in out.out and "steps/s" in out.out


@pytest.mark.parametrize(
    "args",
    [
        ("balls", "--n", "-3"),
        ("balls", "--n", "abc"),
        ("balls", "--n", "2.5"),
        ("balls", "--n", "0"),
        ("balls", "--n", "999999"),
        ("balls", "--seed", "x"),
        ("balls", "--bogus"),
        ("nonsense",),
        ("drill", "--balls", "0"),
        ("drill", "--seed", "-1"),
        ("drill", "--video", "drill.avi"),
        ("identify", "--n", "9"),
        ("balls", "--serves"),
        ("balls", "--file", "/nonexistent.json"),
        ("identify", "--n", "13000", "--check", "1000"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(run_cli, args: tuple[str, ...]) -> None:  # type: ignore[no-untyped-def]
    out = run_cli(*args)
    assert out.status == 2
    assert out.out == ""
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]
    assert "Traceback" not in out.err


@pytest.mark.parametrize("method", ["mmg", "mms", "re"])
def test_learn_writes_a_weight_file_that_show_reads(
    run_cli, synthetic_demos, tmp_path, method
) -> None:  # type: ignore[no-untyped-def]
    w = tmp_path / f"{method}.json"
    out = run_cli(
        "learn",
        "--demos",
        str(synthetic_demos),
        "--expert",
        "Expert",
        "--method",
        method,
        "--out",
        str(w),
    )
    assert out.status == 0, out.err
    doc = json.loads(w.read_text())
    assert doc["metadata"]["method"] == method and doc["metadata"]["date"]
    png = tmp_path / "w.png"
    shown = run_cli("weights", "show", str(w), "--plot", str(png))
    assert shown.status == 0, shown.err
    assert "cell_long_backhand" in shown.out and png.stat().st_size > 10_000


def test_figures_draws_the_paper_figures(run_cli, synthetic_demos, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "figures"
    ran = run_cli(
        "figures", "--demos", str(synthetic_demos), "--expert", "Expert", "--out", str(out)
    )
    assert ran.status == 0, ran.err
    for name in ("fig7_weights.png", "fig7c_expert_vs_naive.png"):
        assert (out / name).stat().st_size > 20_000 and f"wrote {out / name}" in ran.out
    bad = run_cli(
        *"figures --expert Expert --naive Nobody --out".split(),
        str(out),
        "--demos",
        str(synthetic_demos),
    )
    assert bad.status == 2 and "no competitive strokes" in bad.err


def test_loso_json_has_both_tables(run_cli, synthetic_demos) -> None:  # type: ignore[no-untyped-def]
    # One or two draws of the held-out rallies (the default is ten): the same tables, sooner.
    demos = ("--demos", str(synthetic_demos), "--expert", "Expert", "--draws", "1")
    out = run_cli("loso", *demos, "--json")
    assert out.status == 0, out.err
    doc = json.loads(out.out)
    assert set(doc["table1"]) == {"mmg", "mms", "re"}
    assert set(doc["table1"]["re"]) == {
        "Naive 1",
        "Naive 2",
        "Naive 3",
        "Naive 4",
        "Naive 5",
        "Skilled 1",
        "cooperative",
    }
    assert set(doc["table2"]["horizon"]) == {"1", "2", "3"}
    text = run_cli("loso", "--demos", str(synthetic_demos), "--expert", "Expert", "--draws", "2")
    assert "Table 1" in text.out and "Table 2" in text.out
    assert "\\n" not in text.out and len(text.out.splitlines()) > 10  # real lines, escaped nothing
    whitened = run_cli("loso", *demos, "--json", "--mms-norm", "covariance")
    other = json.loads(whitened.out)
    assert other["table1"]["re"] == doc["table1"]["re"]
    assert other["table1"]["mms"] != doc["table1"]["mms"]


@pytest.mark.parametrize(
    "args",
    [
        ("learn", "--demos", "/nonexistent", "--expert", "E", "--method", "re", "--out", "w.json"),
        ("weights", "show", "/nonexistent.json"),
        ("loso", "--demos", "/nonexistent", "--expert", "E"),
    ],
)
def test_bad_files_are_one_line_errors(run_cli, args: tuple[str, ...]) -> None:  # type: ignore[no-untyped-def]
    out = run_cli(*args)
    assert out.status != 0
    assert len(out.err.strip().splitlines()) == 1 and "Traceback" not in out.err


def test_unknown_expert_and_bad_method(run_cli, synthetic_demos) -> None:  # type: ignore[no-untyped-def]
    out = run_cli(
        "learn",
        "--demos",
        str(synthetic_demos),
        "--expert",
        "Nobody",
        "--method",
        "re",
        "--out",
        "w.json",
    )
    assert out.status == 1 and "no competitive rallies of expert 'Nobody'" in out.err
    bad = run_cli(
        "learn",
        "--demos",
        str(synthetic_demos),
        "--expert",
        "Expert",
        "--method",
        "svm",
        "--out",
        "w.json",
    )
    assert bad.status == 2 and len(bad.err.strip().splitlines()) == 1


def test_rally_prints_strokes_and_the_decision(run_cli) -> None:  # type: ignore[no-untyped-def]
    out = run_cli("rally", "--opponent", "competitive", "--seed", "1", "--json")
    assert out.status == 0, out.err
    doc = json.loads(out.out)
    assert doc["winner"] in ("subject", "opponent", None)
    from sim.referee import REASONS

    assert doc["reason"] in (*REASONS, "let")
    assert doc["strokes"] and doc["events"][0]["surface"] == "robot_racket"
    again = json.loads(run_cli("rally", "--opponent", "competitive", "--seed", "1", "--json").out)
    assert again == doc  # the same seed gives the same rally
    text = run_cli("rally", "--seed", "0")
    assert text.status == 0 and "point to" in text.out
    bad = run_cli("rally", "--opponent", "bogus")
    assert bad.status == 2 and len(bad.err.strip().splitlines()) == 1


def test_drill_json_has_every_figure(run_cli, drill_keys: tuple[str, ...]) -> None:  # type: ignore[no-untyped-def]
    out = run_cli("drill", "--balls", "2", "--seed", "3", "--json")
    assert out.status == 0, out.err
    doc = json.loads(out.out)
    for key in (*drill_keys, "seed", "wall_s"):
        assert key in doc, key
    assert doc["balls"] == 2 and set(doc["decision_ms"]) >= {"p50", "p99"}
    assert set(doc["tracker_error_m"]) == {"100ms", "300ms"}


def test_drill_with_a_bad_weight_file_is_one_line(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "w.json"
    bad.write_text('{"weights": {"speed": NaN}}')
    out = run_cli("drill", "--balls", "1", "--weights", str(bad))
    assert out.status == 2 and "Traceback" not in out.err
    assert len(out.err.strip().splitlines()) == 1


def test_drill_reads_a_balls_file_and_refuses_a_bad_one(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    fields = ("pos_x", "pos_y", "pos_z", "vel_x", "vel_y", "vel_z", "w_vel_x", "w_vel_y", "w_vel_z")
    # A ball coming to the robot (the data frame: along the table is y), twice.
    ball = dict(zip(fields, (0.1, 1.2, 0.2, 0.3, -5.5, 0.8, 10.0, 30.0, 0.0), strict=True))
    good = tmp_path / "balls.json"
    good.write_text(json.dumps([{"id": 1, **ball}, {"id": 2, **ball}]))
    out = run_cli("drill", "--balls-file", str(good), "--json")
    assert out.status == 0, out.err
    doc = json.loads(out.out)
    assert doc["balls"] == 2 and doc["balls_file"] == str(good) and doc["serves"] is False
    served = json.loads(run_cli("drill", "--balls-file", str(good), "--serves", "--json").out)
    assert served["serves"] is True and served["legal_incoming"] == 0  # rally balls: no serves
    files = {
        "broken.json": '[{"id": 1, "pos_x": 0.1}]',
        "latin1.json": b'[{"id": 1, "pos_x": "\xe9"}]',
        "deep.json": "[" * 100_000,
        "huge_id.json": json.dumps([{"id": 10**30, **ball}]),
        "far.json": json.dumps([{"id": 1, **ball, "pos_z": 1e300}]),
        "fast.json": json.dumps([{"id": 1, **ball, "vel_y": -500.0}]),
    }
    for name, text in files.items():
        path = tmp_path / name
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
    for args in (
        *(("--balls-file", str(tmp_path / name)) for name in files),
        ("--balls-file", str(tmp_path / "missing.json")),
        ("--balls-file", str(tmp_path)),  # a directory
        ("--balls-file", str(good), "--balls", "3"),
    ):
        bad = run_cli("drill", *args)
        assert bad.status == 2 and "Traceback" not in bad.err, (args, bad.err)
        assert len(bad.err.strip().splitlines()) == 1 and args[1] in bad.err, bad.err
    alone = run_cli("drill", "--serves")
    assert alone.status == 2 and "--balls-file" in alone.err


def test_drill_plays_the_virtual_opponents_serves_of_a_style(run_cli, tmp_path) -> None:  # type: ignore[no-untyped-def]
    out = run_cli("drill", "--serve-style", "short_backspin", "--balls", "2", "--json")
    assert out.status == 0, out.err
    doc = json.loads(out.out)
    assert doc["serve_style"] == "short_backspin" and doc["serves"] is True
    assert doc["balls"] == 2 and doc["legal_incoming"] >= 1
    both = run_cli("drill", "--serve-style", "long_topspin", "--serves", "--balls", "1")
    assert both.status == 0, both.err  # --serves says again what --serve-style implies
    for args in (
        ("--serve-style", "bogus"),
        ("--serve-style", "short_backspin", "--balls-file", str(tmp_path / "b.json")),
    ):
        bad = run_cli("drill", *args)
        assert bad.status == 2 and "Traceback" not in bad.err, (args, bad.err)
        assert len(bad.err.strip().splitlines()) == 1, bad.err


def test_a_long_command_shows_its_progress_bar_only_when_asked_off_a_terminal(run_cli) -> None:  # type: ignore[no-untyped-def]
    quiet = run_cli("drill", "--balls", "2", "--seed", "3")
    assert quiet.status == 0 and quiet.err == ""  # stderr is not a terminal here
    shown = run_cli("drill", "--balls", "2", "--seed", "3", "--json", "--progress")
    assert shown.status == 0, shown.err
    assert "2/2" in shown.err and "ball" in shown.err  # tqdm's bar, on stderr
    assert json.loads(shown.out)["balls"] == 2  # stdout is still one JSON object
    for command in ("evaluate", "match", "demos"):
        assert "--progress" in run_cli(command, "--help").out


def test_weights_show_titles_its_plot_with_the_weights_name(run_cli, tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import robot_tt.app.plots

    titles: list[str | None] = []

    def record(weights: object, path: object, title: str | None = None) -> str:
        titles.append(title)
        return str(path)

    monkeypatch.setattr(robot_tt.app.plots, "plot_weights", record)
    out = run_cli("weights", "show", "mms", "--plot", str(tmp_path / "w.png"))
    assert out.status == 0, out.err
    assert titles == ["mms"]  # the file's name, not the last feature listed
