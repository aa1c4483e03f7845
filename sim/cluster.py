"""Ray as a backend for the seeded tasks of ``evaluate`` and ``sweep`` (the only module
that imports Ray; it is the ``cluster`` extra, ``pip install -e ".[cluster]"``).

:class:`RayBackend` runs each task as a Ray task, on a cluster at ``address`` or on
a local Ray instance it starts (and stops) itself. Every task is seeded by its own
arguments, so the results are those of :class:`sim.parallel.LocalBackend`, in task
order, whichever node ran each. A worker that dies (a node lost, a process killed)
is retried by Ray, up to ``max_retries`` times, and the retry computes the same
result. An error inside a task is raised here as itself, not retried (it would
fail again). On Ctrl-C the tasks still pending are cancelled.

Every node must have the project installed as the driver has it (the same
version, the same Python), as for any Ray job that imports its own code.
"""

from __future__ import annotations

import logging
import socket
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any, TypeVar

from robot_tt import RobotTTError
from sim import SimError
from strategy import StrategyError

try:
    import ray
    from ray.exceptions import RayError, RayTaskError
except ImportError as exc:  # the extra is not installed
    raise SimError('--backend ray needs Ray: pip install -e ".[cluster]"') from exc

T = TypeVar("T")
R = TypeVar("R")


class RayBackend:
    """Tasks on a Ray cluster (see the module).

    Args:
        address: The cluster's address (``ray start --head`` prints it, for
            example ``192.168.1.10:6379``; ``auto``: the one this machine is part
            of); None: a local instance with ``cpus`` CPUs, started for the run.
        cpus: CPUs of a local instance (None: all of this machine's); ignored
            with an ``address`` (the cluster's own count the work out).
        max_retries: How often a task whose worker died is run again.

    Use it as a context manager to connect once for several maps; a map outside
    one connects, and disconnects when it is done. In a process already connected
    to Ray (``ray.init``), the maps use that connection.
    """

    def __init__(
        self, address: str | None = None, cpus: int | None = None, max_retries: int = 3
    ) -> None:
        if cpus is not None and cpus < 1:
            raise SimError(f"a local Ray instance needs at least one CPU, got {cpus}")
        if max_retries < 0:
            raise SimError(f"max_retries must be >= 0, got {max_retries}")
        self.address, self.cpus, self.max_retries = address, cpus, max_retries
        self._started = False

    def __enter__(self) -> RayBackend:
        self._connect()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._disconnect()

    def map(
        self,
        fn: Callable[[T], R],
        tasks: Sequence[T],
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        """``[fn(t) for t in tasks]`` as Ray tasks; ``on_result(i, result)`` in task order
        as they arrive (see :class:`sim.parallel.Backend`).

        Raises:
            SimError: if the cluster cannot be reached, or a task's worker died more
                than ``max_retries`` times.
        """
        if not tasks:
            return []
        connected_here = not ray.is_initialized()
        if connected_here:
            self._connect()
        try:
            return self._run(fn, tasks, on_result)
        finally:
            if connected_here:
                self._disconnect()

    # --- inside ------------------------------------------------------------------------

    def _connect(self) -> None:
        if ray.is_initialized():
            return
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "logging_level": logging.ERROR,
        }
        if self.address is None:
            if self.cpus is not None:
                options["num_cpus"] = self.cpus
        else:
            _check_reachable(self.address)
            options["address"] = self.address
        try:
            ray.init(**options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = "a local Ray instance" if self.address is None else f"Ray at {self.address}"
            raise SimError(f"cannot start or reach {where}: {exc}") from None
        self._started = True

    def _disconnect(self) -> None:
        if self._started:
            ray.shutdown()
            self._started = False

    def _run(
        self,
        fn: Callable[[T], R],
        tasks: Sequence[T],
        on_result: Callable[[int, R], None] | None,
    ) -> list[R]:
        cpus = float(ray.cluster_resources().get("CPU", 0.0))
        if cpus < 1.0:  # every task asks for one: none would ever start
            raise SimError(
                f"the Ray cluster has {cpus:g} CPUs: a task needs one (start a node with "
                "`ray start --address ...` and CPUs to give)"
            )
        remote = ray.remote(max_retries=self.max_retries, retry_exceptions=False)(fn)
        refs = [remote.remote(task) for task in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[Any] = [None] * len(refs)
        arrived = [False] * len(refs)
        pending, reported = list(refs), 0
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    i = index[ref]
                    results[i] = _get(ref, i, self.max_retries)
                    arrived[i] = True
                while reported < len(refs) and arrived[reported]:
                    if on_result is not None:
                        on_result(reported, results[reported])
                    reported += 1
        except BaseException:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
        return results


_REACH_TIMEOUT_S = 5.0
"""How long a cluster's head gets to answer before it counts as unreachable, s."""


def _check_reachable(address: str) -> None:
    """A ``host:port`` (or ``ray://host:port``) address must accept a connection within
    :data:`_REACH_TIMEOUT_S`: Ray itself retries an unreachable head for minutes.
    ``auto`` and other forms are left to Ray."""
    where = address.removeprefix("ray://")
    host, _, port = where.rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        with socket.create_connection((host, int(port)), timeout=_REACH_TIMEOUT_S):
            pass
    except OSError as exc:
        raise SimError(
            f"no Ray cluster answers at {address} ({exc.strerror or exc}); start one with "
            "`ray start --head` there, or leave out --address for a local one"
        ) from None


_PROJECT_ERRORS = (RobotTTError, SimError, StrategyError)


def _get(ref: Any, i: int, max_retries: int) -> Any:
    """The result of task ``i``; the project's own error of a task raised as itself, any
    other failure (a worker or node lost more than ``max_retries`` times, a node without
    the project, memory) as a one-line :class:`SimError`."""
    try:
        return ray.get(ref)
    except RayTaskError as exc:
        cause = exc.cause
        if isinstance(cause, _PROJECT_ERRORS):
            raise cause from None
        what = f"{type(cause).__name__}: {cause}" if cause is not None else str(exc)
        first = what.strip().splitlines()[0] if what.strip() else type(exc).__name__
        raise SimError(f"task {i} failed on Ray ({first})") from None
    except RayError as exc:
        text = str(exc).strip().splitlines()
        raise SimError(
            f"task {i} could not be finished on Ray after {max_retries} retries "
            f"({type(exc).__name__}: {text[0] if text else 'no detail'})"
        ) from None
