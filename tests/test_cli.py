"""The robot-tt command as a user meets it: output, exit status, one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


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
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: tuple[str, ...]) -> None:
    out = run(*args)
    assert out.returncode == 2
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0]
    assert "Traceback" not in out.stderr
