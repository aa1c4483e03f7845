"""The one way the project spreads work over local processes: :func:`ordered_map`;
and what a command hands its tasks to, a :class:`Backend`: :class:`LocalBackend` (these
processes) or :class:`sim.cluster.RayBackend` (a Ray cluster).

Every task is seeded by its own arguments, so the results are the same for
any number of processes. What this module adds to ``concurrent.futures`` is
what a user at a terminal needs:

- never more workers than tasks;
- Ctrl-C reaches the parent only (the workers ignore SIGINT, which a terminal
  sends to the whole process group, from their start: they inherit the ignoring),
  and on the first one the parent stops
  its workers at once (SIGTERM, then SIGKILL), ignores any further Ctrl-C
  while it cleans up, and raises :class:`KeyboardInterrupt` within a second or
  two, whatever the workers were doing;
- on Linux a worker is also killed when its parent dies (``PR_SET_PDEATHSIG``),
  so no worker outlives it.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")

_STOP_GRACE_S = 0.5
"""How long a stopped worker gets to exit on SIGTERM before it is killed."""


def _die_with_parent(parent_pid: int) -> None:
    """Ask Linux to send this process SIGTERM when its parent exits (no-op elsewhere);
    if the parent died before the request was made, exit now."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            import ctypes

            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    if os.getppid() != parent_pid:  # orphaned while starting: nobody waits for results
        os._exit(1)


def _worker_start(parent_pid: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what Ctrl-C stops
    _die_with_parent(parent_pid)


def stop_workers() -> None:
    """Stop the live worker processes of this process (the pool's: nothing else here
    starts ``multiprocessing`` children): SIGTERM, then SIGKILL once a shared grace
    period is over, so many workers take no longer than one."""
    children = multiprocessing.active_children()
    for child in children:
        with contextlib.suppress(OSError, ValueError):
            child.terminate()
    deadline = time.monotonic() + _STOP_GRACE_S
    for child in children:
        child.join(max(0.0, deadline - time.monotonic()))
    for child in children:
        if child.is_alive():
            with contextlib.suppress(OSError, ValueError):
                child.kill()
    for child in children:
        child.join(_STOP_GRACE_S)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread receives signals
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def ordered_map(
    fn: Callable[[T], R],
    tasks: Sequence[T],
    jobs: int,
    on_result: Callable[[int, R], None] | None = None,
    start_method: str | None = None,
) -> list[R]:
    """``[fn(t) for t in tasks]`` over up to ``jobs`` processes (never more than tasks),
    in task order; ``on_result(i, result)`` is called in order as results arrive.

    ``start_method`` is a ``multiprocessing`` start method (None: the platform's);
    ``fn`` and the tasks must be picklable for more than one process.
    """
    results: list[R] = []
    workers = min(jobs, len(tasks))
    if workers <= 1:
        for i, task in enumerate(tasks):
            results.append(fn(task))
            if on_result is not None:
                on_result(i, results[-1])
        return results
    context = multiprocessing.get_context(start_method)
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=context,
        initializer=_worker_start,
        initargs=(os.getpid(),),
    )
    try:
        # Every worker starts inside map (it submits all the tasks at once); ignoring
        # SIGINT meanwhile makes them inherit the ignoring from their first instruction,
        # so a Ctrl-C to the process group never finds one half-started.
        with _sigint_ignored():
            results_in_order = pool.map(fn, tasks, chunksize=1)
        for i, result in enumerate(results_in_order):
            results.append(result)
            if on_result is not None:
                on_result(i, result)
    except BaseException:
        # Interrupted (or a task failed): a second Ctrl-C must not break the cleanup.
        with _sigint_ignored():
            pool.shutdown(wait=False, cancel_futures=True)
            stop_workers()
            pool.shutdown(wait=True)
        raise
    pool.shutdown(wait=True)
    return results


class Backend(Protocol):
    """Where a batch of tasks runs. Each task is seeded by its own arguments, so the
    results are the same whatever runs them, and they come back in task order."""

    def map(
        self,
        fn: Callable[[T], R],
        tasks: Sequence[T],
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        """``[fn(t) for t in tasks]``; ``on_result(i, result)`` in task order as they arrive."""
        ...


@dataclass(frozen=True)
class LocalBackend:
    """The tasks over up to ``jobs`` local processes (:func:`ordered_map`)."""

    jobs: int = 1

    def map(
        self,
        fn: Callable[[T], R],
        tasks: Sequence[T],
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        """See :class:`Backend`."""
        return ordered_map(fn, tasks, self.jobs, on_result)
