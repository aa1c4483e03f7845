"""The compiled loops are handed one kind of array: no loop compiles twice in a match.

A loop handed a read-only array (a frozen ball state's vector) and, elsewhere, a
writable one would be compiled a second time in the middle of play (seconds of
wall time), and numba's cache of such loops has failed on reload. The match runs
in a fresh interpreter so that no other test's calls count.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from robot_tt.core.compiled import kernel_array

pytestmark = pytest.mark.sim

_PLAY_AND_LIST = """
import json, sys
import numpy as np
from numba.core.registry import CPUDispatcher
from numba.core.types import Array
from robot_tt.core.geometry import Side
from sim.rally import play_rally
from sim.scenario import robot_vs_opponent
from strategy.weights import DEFAULT, resolve_weights

setup = robot_vs_opponent(resolve_weights(DEFAULT)[0], "competitive")
rng = np.random.default_rng(0)
for k in range(2):
    play_rally(setup.world, setup.players, Side.ROBOT if k % 2 == 0 else Side.OPPONENT, rng)
found = {}
for name, module in list(sys.modules.items()):
    if not name.startswith(("robot_tt", "sim", "strategy")):
        continue
    for attr, value in vars(module).items():
        if isinstance(value, CPUDispatcher):
            found[f"{name}.{attr}"] = [
                [str(t) for t in sig] for sig in value.signatures
            ] + [[str(t.copy(readonly=False)) if isinstance(t, Array) else str(t)
                  for t in sig] for sig in value.signatures]
print(json.dumps(found))
"""


def test_no_loop_compiles_for_read_only_and_writable_arrays_alike() -> None:
    out = subprocess.run(
        [sys.executable, "-c", _PLAY_AND_LIST], capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr[-2000:]
    found = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(found) >= 20  # the flight, kinematics, IK, planner and tracker loops
    twice = {}
    for name, sigs in found.items():
        n = len(sigs) // 2
        as_written, writable = sigs[:n], sigs[n:]
        if len({tuple(s) for s in writable}) < n:
            twice[name] = as_written
    assert not twice, f"compiled for read-only and writable arrays alike: {twice}"


def test_kernel_array_copies_only_what_a_loop_cannot_take() -> None:
    writable = np.arange(3.0)
    assert kernel_array(writable) is writable
    frozen = np.arange(3.0)
    frozen.setflags(write=False)
    handed = kernel_array(frozen)
    assert handed.flags.writeable and np.array_equal(handed, frozen)
    strided = np.arange(12.0).reshape(3, 4)[:, 1]
    assert kernel_array(strided).flags.c_contiguous
    assert kernel_array([1, 2, 3]).dtype == np.float64
