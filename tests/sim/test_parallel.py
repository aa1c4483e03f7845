"""The one local process pool: results in task order, never more workers than tasks."""

from __future__ import annotations

import os
from multiprocessing import active_children

import pytest

from sim.parallel import ordered_map

pytestmark = pytest.mark.unit


def _pid_and_square(x: int) -> tuple[int, int]:
    return os.getpid(), x * x


def test_results_come_in_task_order_whatever_the_number_of_processes() -> None:
    seen: list[int] = []
    serial = ordered_map(_pid_and_square, list(range(7)), 1)
    parallel = ordered_map(_pid_and_square, list(range(7)), 2, lambda i, r: seen.append(i))
    assert [r for _, r in serial] == [r for _, r in parallel] == [x * x for x in range(7)]
    assert seen == list(range(7))
    assert {pid for pid, _ in serial} == {os.getpid()}
    assert os.getpid() not in {pid for pid, _ in parallel}


def test_never_more_workers_than_tasks() -> None:
    one = ordered_map(_pid_and_square, [3], 12)  # one point: played here, no pool at all
    assert one == [(os.getpid(), 9)]
    workers: list[int] = []
    two = ordered_map(
        _pid_and_square, [1, 2], 12, lambda i, r: workers.append(len(active_children()))
    )
    assert [r for _, r in two] == [1, 4] and max(workers) == 2
