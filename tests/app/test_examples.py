"""The numbered examples run as documented, and the world renders off-screen."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.sim
def test_example_1_runs_and_draws_the_table(tmp_path: Path) -> None:
    from PIL import Image

    png = tmp_path / "world.png"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "01_ball_physics.py"), "--png", str(png)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("opponent_court") == 3
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    assert rgb.shape == (540, 960, 3)
    # The table top is blue and fills a good part of the side view.
    blue = (rgb[..., 2] > 100) & (rgb[..., 2] > 1.5 * rgb[..., 0])
    assert blue.mean() > 0.05


@pytest.mark.unit
def test_example_2_learns_and_chooses() -> None:
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "02_learn_and_choose.py")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    for method in ("MMG", "MMS", "RE"):
        line = next(x for x in out.stdout.splitlines() if x.startswith(method + ":"))
        assert float(line.split()[-1]) > 0.5  # every learned reward points the truth's way
    assert out.stdout.count("lands in") == 3


@pytest.mark.sim
def test_example_3_plays_robot_rallies_with_two_weights() -> None:
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "03_robot_rallies.py"), "--points", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.count(": point ") == 4 and out.stdout.count("returns landed") == 2


@pytest.mark.sim
def test_example_4_compares_two_weight_files_point_by_point() -> None:
    cmd = [sys.executable, str(ROOT / "examples" / "04_compare_weights.py"), "--points", "1"]
    out = subprocess.run([*cmd, "--jobs", "1"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("won ") == 2 and out.stdout.count("against mms") == 1
    assert "McNemar p" in out.stdout and "returns per cell" in out.stdout


@pytest.mark.sim
def test_example_5_serves_every_style_and_the_robot_receives_them() -> None:
    cmd = [sys.executable, str(ROOT / "examples" / "05_serves.py"), "--balls", "1"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("bounces at x") == 12 and out.stdout.count("robot, ") == 1
    assert "short (twice on the receiver court)" in out.stdout and "-> long" in out.stdout
    assert "legal serves" in out.stdout


@pytest.mark.sim
def test_example_6_plays_the_gymnasium_environment_with_two_policies() -> None:
    cmd = [sys.executable, str(ROOT / "examples" / "06_gym_policy.py"), "--points", "2"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("won ") == 2 and out.stdout.count("returns asked for") == 2
