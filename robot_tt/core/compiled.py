"""The project's one door to numba: how hot loops are compiled, and what they are handed.

Every compiled loop of the project (the flight, the shot solvers, the robot's
kinematics, IK steps, plan checks and tracker) is declared with :data:`kernel`
(or :data:`inline_kernel` for the small helpers the loops inline), compiled on
first use and cached beside its module, so later runs load it.

numba compiles one version of a loop per type of its arguments, and a
read-only array (the frozen :class:`robot_tt.core.ball.BallState` holds its
vectors read-only) is another type than a writable one: a loop handed both
would compile twice, seconds in the middle of a match, and numba's cache of
loops with several versions that call each other has been seen to fail on
reload (``'descr' is NULL``). So the Python side hands every loop its arrays
through :func:`kernel_array`: writable, C-ordered float64, copied only when
they are not already.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

kernel = njit(cache=True)
"""Decorator of a compiled loop (numba ``njit``, cached beside its module)."""

inline_kernel = njit(cache=True, inline="always")
"""Decorator of a small compiled helper inlined into the loops that call it."""


def kernel_array(values: ArrayLike) -> NDArray[np.float64]:
    """``values`` as a writable, C-contiguous float64 array (a copy only if needed), the
    one kind of array the compiled loops are handed."""
    a = np.asarray(values, dtype=np.float64)
    if a.flags.writeable and a.flags.c_contiguous:
        return a
    return np.array(a, dtype=np.float64, order="C")
