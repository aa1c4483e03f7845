"""The robot-tt command as a user meets it: output, exit status, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.cli


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robot_tt", *args], capture_output=True, text=True, timeout=300
    )


def test_balls_json() -> None:
    out = run("balls", "--n", "30", "--seed", "4", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    for key in ("n", "landed_far_half", "own_half", "net", "long", "steps_per_second"):
        assert key in report
    assert report["n"] == 30 and 0.0 <= report["landed_far_half"] <= 1.0
    again = json.loads(run("balls", "--n", "30", "--seed", "4", "--json").stdout)
    timing = ("steps_per_second", "wall_time_s")
    assert {k: v for k, v in report.items() if k not in timing} == {
        k: v for k, v in again.items() if k not in timing
    }


def test_balls_table() -> None:
    out = run("balls", "--n", "5")
    assert out.returncode == 0, out.stderr
    assert "half it travels towards" in out.stdout and "steps/s" in out.stdout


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
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: tuple[str, ...]) -> None:
    out = run(*args)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]
    assert "Traceback" not in out.stderr


@pytest.fixture(scope="module")
def synthetic_demos(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    folder = tmp_path_factory.mktemp("demos")
    out = run("synth-demos", "--out", str(folder), "--strokes", "1500", "--seed", "2")
    assert out.returncode == 0, out.stderr
    assert (folder / "strokes.csv").exists() and (folder / "truth.json").exists()
    return folder


@pytest.mark.parametrize("method", ["mmg", "mms", "re"])
def test_learn_writes_a_weight_file_that_show_reads(synthetic_demos, tmp_path, method) -> None:  # type: ignore[no-untyped-def]
    w = tmp_path / f"{method}.json"
    out = run(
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
    assert out.returncode == 0, out.stderr
    doc = json.loads(w.read_text())
    assert doc["metadata"]["method"] == method and doc["metadata"]["date"]
    png = tmp_path / "w.png"
    shown = run("weights", "show", str(w), "--plot", str(png))
    assert shown.returncode == 0, shown.stderr
    assert "cell_long_backhand" in shown.stdout and png.stat().st_size > 10_000


def test_loso_json_has_both_tables(synthetic_demos) -> None:  # type: ignore[no-untyped-def]
    out = run("loso", "--demos", str(synthetic_demos), "--expert", "Expert", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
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
    text = run("loso", "--demos", str(synthetic_demos), "--expert", "Expert")
    assert "Table 1" in text.stdout and "Table 2" in text.stdout
    whitened = run(
        "loso",
        "--demos",
        str(synthetic_demos),
        "--expert",
        "Expert",
        "--json",
        "--mms-norm",
        "covariance",
    )
    other = json.loads(whitened.stdout)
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
def test_bad_files_are_one_line_errors(args: tuple[str, ...]) -> None:
    out = run(*args)
    assert out.returncode != 0
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr


def test_unknown_expert_and_bad_method(synthetic_demos) -> None:  # type: ignore[no-untyped-def]
    out = run(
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
    assert out.returncode == 1 and "no competitive rallies of expert 'Nobody'" in out.stderr
    bad = run(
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
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_rally_prints_strokes_and_the_decision() -> None:
    out = run("rally", "--opponent", "competitive", "--seed", "1", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["winner"] in ("subject", "opponent", None)
    from sim.referee import REASONS

    assert doc["reason"] in (*REASONS, "let")
    assert doc["strokes"] and doc["events"][0]["surface"] == "robot_racket"
    again = json.loads(run("rally", "--opponent", "competitive", "--seed", "1", "--json").stdout)
    assert again == doc  # the same seed gives the same rally
    text = run("rally", "--seed", "0")
    assert text.returncode == 0 and "point to" in text.stdout
    bad = run("rally", "--opponent", "bogus")
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_drill_json_has_every_figure(drill_keys: tuple[str, ...]) -> None:
    out = run("drill", "--balls", "2", "--seed", "3", "--json")
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    for key in (*drill_keys, "seed", "wall_s"):
        assert key in doc, key
    assert doc["balls"] == 2 and set(doc["decision_ms"]) >= {"p50", "p99"}
    assert set(doc["tracker_error_m"]) == {"100ms", "300ms"}


def test_drill_with_a_bad_weight_file_is_one_line(tmp_path) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "w.json"
    bad.write_text('{"weights": {"speed": NaN}}')
    out = run("drill", "--balls", "1", "--weights", str(bad))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1
