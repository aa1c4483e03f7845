"""Ray as the backend of evaluate: the same bytes as local processes, a killed worker
retried without changing a result, and one-line errors without Ray or a cluster."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.sim

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_ray() -> Any:
    """One local Ray instance with 2 CPUs for the module's tests, stopped after them."""
    from sim.cluster import RayBackend

    with RayBackend(cpus=2) as backend:
        assert ray.is_initialized()
        yield backend
    assert not ray.is_initialized()


def evaluate_json(run_cli: Any, *args: str) -> str:
    out = run_cli("evaluate", "--weights", "mms", "--weights", "centre", *args, "--json")
    assert out.status == 0, out.err
    return out.out


def test_ray_and_local_processes_print_the_same_bytes(run_cli: Any, local_ray: Any) -> None:
    local = evaluate_json(run_cli, "--points", "3", "--jobs", "2")
    on_ray = evaluate_json(run_cli, "--points", "3", "--backend", "ray", "--jobs", "2")
    assert on_ray == local
    assert ray.is_initialized()  # a command's map does not stop an instance it did not start
    doc = json.loads(on_ray)
    assert [d["weights"] for d in doc] == ["mms", "centre"] and doc[0]["points"] == 3


def dies_once_at(marker: Path) -> Any:
    """Evaluate's task, but point 1's first worker dies before it plays (``marker`` says
    it did). A closure: Ray ships it by value, so its workers need not import tests/."""

    def task(args: Any) -> Any:
        import sim.evaluate

        if args[3] == 1 and not marker.exists():
            marker.touch()
            os._exit(1)  # the worker process dies, as a lost node's would
        return sim.evaluate.play_point(*args)

    return task


def test_a_worker_killed_mid_run_is_retried_and_the_result_is_the_same(
    local_ray: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sim.evaluate
    from sim.evaluate import evaluate

    expected = evaluate(["mms"], "nice", 3, 5, jobs=1)
    marker = tmp_path / "died"
    monkeypatch.setattr(sim.evaluate, "_task", dies_once_at(marker))
    again = evaluate(["mms"], "nice", 3, 5, backend=local_ray)
    assert marker.exists()  # a worker did die
    assert [r.to_dict() for r in again] == [r.to_dict() for r in expected]


def test_an_error_in_a_task_is_raised_as_itself(local_ray: Any) -> None:
    from sim import SimError

    def fails(_: Any) -> None:  # a closure, shipped by value
        from sim import SimError

        raise SimError("play at least one point, got 0")

    with pytest.raises(SimError, match="play at least one point"):
        local_ray.map(fails, [0])


def test_the_backend_options_are_checked_before_anything_loads(
    run_cli: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    wrong = run_cli("evaluate", "--address", "10.0.0.1:6379")
    assert wrong.status == 2 and wrong.err.strip().endswith("--address needs --backend ray")
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "ray" else find_spec(name, *a)
    )
    missing = run_cli("evaluate", "--backend", "ray")
    assert missing.status == 2
    assert missing.err.strip().endswith('--backend ray needs Ray: pip install -e ".[cluster]"')


def test_no_cluster_at_the_address_is_a_one_line_error_not_a_wait() -> None:
    # Its own process: this one is connected to the module's local instance already.
    cmd = [sys.executable, "-m", "robot_tt", "evaluate", "--points", "1", "--backend", "ray"]
    out = subprocess.run(
        [*cmd, "--address", "127.0.0.1:1"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 1 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert "no Ray cluster answers at 127.0.0.1:1" in out.stderr


@pytest.mark.slow
def test_forty_points_on_ray_are_the_bytes_of_forty_local_ones(
    run_cli: Any, local_ray: Any
) -> None:
    local = evaluate_json(run_cli, "--points", "40", "--jobs", "2")
    assert evaluate_json(run_cli, "--points", "40", "--backend", "ray") == local
