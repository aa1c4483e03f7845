"""Inverse kinematics of the racket as a sequence of QPs on OSQP: the one module that imports osqp.

The task is 5-D: the blade centre's position and the blade normal (the spin
about the normal is free). Each iteration solves, for a joint step ``dq``::

    min  w_p |J_p dq - e_p|^2 + w_n |(I - n n^T) J_w dq - e_n|^2 + lambda |dq|^2
    s.t. lower + margin - q <= dq <= upper - margin - q,   |dq| <= max_step

where ``e_p`` is the position error (m), ``e_n`` the rotation (rad) that
turns the current normal ``n`` onto the wanted one, ``J_p`` and ``J_w`` the
linear and angular rows of the racket Jacobian, and the bounds keep every
joint inside its limits (with a margin) at every iterate. Damping only, no
posture term (one was tried: a posture term in the objective ruined
convergence). The objective is strictly convex, so where its unconstrained
minimiser (one 9 x 9 solve) keeps within the bounds it is the QP's solution
and OSQP is not asked; otherwise OSQP solves the QP, warm-started from its
last solution. The iterations that need no QP run compiled (numba, on the
kinematics' compiled chain), handing back to OSQP when a step would cross a
bound (or always, with joints held).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sparse
from numpy.typing import ArrayLike, NDArray

from robot_tt.core.compiled import kernel, kernel_array
from robot_tt.robot.kinematics import RobotModel, racket_pose_jacobian_kernel
from robot_tt.robot.refusal import Reason, Refusal

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class IKConfig:
    """Weights, damping and stopping rules.

    Attributes:
        position_weight, normal_weight: Task weights (per m^2 and per rad^2).
        damping: lambda, per rad^2 (or m^2 for the gantry).
        max_step: Largest change of any joint in one iteration (rad or m).
        limit_margin: Distance kept from every position limit (rad or m).
        position_tolerance_m, normal_tolerance_rad: Success when both errors are below.
        max_iterations: Give up after this many QPs.
    """

    position_weight: float = 1.0
    normal_weight: float = 0.1
    damping: float = 1e-4
    max_step: float = 0.3
    limit_margin: float = 0.02
    position_tolerance_m: float = 1e-4
    normal_tolerance_rad: float = 1e-3
    max_iterations: int = 60


@dataclass(frozen=True)
class IKResult:
    """The IK's answer when it reached the target (both errors within tolerance).

    Attributes:
        q: The joint positions (inside the limits less the margin).
        iterations: QPs solved.
        position_error_m: Distance of the blade centre from the target.
        normal_error_rad: Angle between the blade normal and the wanted one.
    """

    q: FloatArray
    iterations: int
    position_error_m: float
    normal_error_rad: float


def rotation_onto(n: ArrayLike, target: ArrayLike) -> FloatArray:
    """The rotation vector (axis times angle, rad) that turns unit vector ``n`` onto ``target``."""
    return _rotation_onto(kernel_array(n), kernel_array(target))


class RacketIK:
    """Solves for joint positions that put the racket's blade at a position and normal.

    Args:
        robot: The robot model.
        config: Weights and tolerances.
    """

    def __init__(self, robot: RobotModel, config: IKConfig = IKConfig()) -> None:
        self.robot = robot
        self.config = config
        n = robot.nq
        self._triu = np.triu_indices(n)
        pattern = sparse.csc_matrix(np.triu(np.ones((n, n))))
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=pattern,
            q=np.zeros(n),
            A=sparse.identity(n, format="csc"),
            l=-np.ones(n),
            u=np.ones(n),
            verbose=False,
            eps_abs=1e-7,
            eps_rel=1e-7,
            polishing=False,
            warm_starting=True,
        )
        # The CSC data order of an upper triangle: column by column, rows ascending.
        cols = [(i, j) for j in range(n) for i in range(j + 1)]
        self._order = np.array([i * n + j for i, j in cols])

    def solve(
        self,
        position_m: ArrayLike,
        normal: ArrayLike,
        q_start: ArrayLike,
        hold: tuple[int, ...] = (),
    ) -> IKResult | Refusal:
        """Iterate from ``q_start`` towards the blade centre ``position_m`` with ``normal``.

        Joints whose indices are in ``hold`` keep their start positions (for
        example a gantry axis that must stay where it has room to move). A
        target not reached within ``max_iterations`` QPs, or a QP that OSQP
        cannot solve, is refused as ``unreachable`` (the detail says which).
        """
        c, robot = self.config, self.robot
        start = robot.checked(q_start)  # KinematicsError for a malformed configuration
        target_p = kernel_array(position_m)
        target_n = np.asarray(normal, dtype=float)
        if not (np.isfinite(target_p).all() and np.isfinite(target_n).all()):
            return Refusal(Reason.UNREACHABLE, "the target is not finite")
        target_n = target_n / np.linalg.norm(target_n)
        lo = robot.limits.lower + c.limit_margin
        hi = robot.limits.upper - c.limit_margin
        q = np.clip(start, lo, hi)
        held = np.zeros(robot.nq, dtype=np.bool_)
        held[list(hold)] = True
        chain = robot.chain
        task = np.array(
            [
                c.position_weight,
                c.normal_weight,
                c.damping,
                c.max_step,
                c.position_tolerance_m,
                c.normal_tolerance_rad,
            ]
        )
        it = 0
        while True:
            q, it, status, hessian, gradient, lower, upper = _iterate(
                q,
                it,
                c.max_iterations,
                target_p,
                target_n,
                lo,
                hi,
                held,
                task,
                chain.kind,
                chain.axis,
                chain.rotation,
                chain.translation,
                chain.frame_rotation,
                chain.frame_translation,
            )
            if status != _NEEDS_QP:
                break
            self._solver.update(Px=hessian.reshape(-1)[self._order], q=gradient, l=lower, u=upper)
            result = self._solver.solve(raise_error=False)
            status_text = str(result.info.status)
            if result.x is None or not np.all(np.isfinite(result.x)) or "solved" not in status_text:
                return Refusal(Reason.UNREACHABLE, f"OSQP did not solve an IK step ({status_text})")
            q = np.clip(q + np.asarray(result.x, dtype=float), lo, hi)
        p, rot = robot.racket_pose(q)
        pos_err = float(np.linalg.norm(target_p - p))
        n_err = float(np.arccos(np.clip(rot[:, 2] @ target_n, -1.0, 1.0)))
        if pos_err < c.position_tolerance_m and n_err < c.normal_tolerance_rad:
            return IKResult(q, it, pos_err, n_err)
        return Refusal(
            Reason.UNREACHABLE,
            f"the blade centre stays {pos_err:.4f} m from the target and its normal "
            f"{n_err:.4f} rad off after {it} QPs",
        )


_CONVERGED, _NEEDS_QP, _OUT_OF_ITERATIONS = 0, 1, 2


@kernel
def _rotation_onto(n, target):
    """:func:`rotation_onto` (compiled: the IK's iterations call it)."""
    axis = np.array(
        [
            n[1] * target[2] - n[2] * target[1],
            n[2] * target[0] - n[0] * target[2],
            n[0] * target[1] - n[1] * target[0],
        ]
    )
    s = np.sqrt(axis @ axis)
    c = n @ target
    if s < 1e-12:
        if c > 0.0:
            return np.zeros(3)
        helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        axis = np.array(
            [
                n[1] * helper[2] - n[2] * helper[1],
                n[2] * helper[0] - n[0] * helper[2],
                n[0] * helper[1] - n[1] * helper[0],
            ]
        )
        return np.pi * axis / np.sqrt(axis @ axis)
    return axis / s * np.arctan2(s, c)


@kernel
def _iterate(
    q,
    it,
    max_iterations,
    target_p,
    target_n,
    lo,
    hi,
    held,
    task,
    kind,
    axis,
    rotation,
    translation,
    frame_rotation,
    frame_translation,
):
    """IK iterations from ``q`` (``it`` QPs solved so far) while each step's QP is its
    unconstrained minimiser: until converged, out of iterations, or a QP needs OSQP
    (then its Hessian, gradient and bounds are handed back, ``it`` counting it)."""
    w_p, w_n, damping, max_step, tol_p, tol_n = task
    dofs = q.shape[0]
    eye = np.eye(dofs)
    empty = np.empty(0)
    while True:
        p, rot, jac = racket_pose_jacobian_kernel(
            q, kind, axis, rotation, translation, frame_rotation, frame_translation
        )
        n = rot[:, 2].copy()
        e_p = target_p - p
        e_n = _rotation_onto(n, target_n)
        if np.sqrt(e_p @ e_p) < tol_p and np.sqrt(e_n @ e_n) < tol_n:
            return q, it, _CONVERGED, np.empty((0, 0)), empty, empty, empty
        if it >= max_iterations:
            return q, it, _OUT_OF_ITERATIONS, np.empty((0, 0)), empty, empty, empty
        it += 1
        j_p = jac[:3].copy()
        j_n = (np.eye(3) - np.outer(n, n)) @ jac[3:]
        hessian = 2.0 * (w_p * j_p.T @ j_p + w_n * j_n.T @ j_n + damping * eye)
        gradient = -2.0 * (w_p * j_p.T @ e_p + w_n * j_n.T @ e_n)
        lower = np.maximum(lo - q, -max_step)
        upper = np.minimum(hi - q, max_step)
        if held.any():
            for k in range(dofs):
                if held[k]:
                    lower[k] = upper[k] = 0.0
            return q, it, _NEEDS_QP, hessian, gradient, lower, upper
        # The QP's objective is strictly convex: where its unconstrained minimiser keeps
        # within the bounds, that is the QP's solution, without OSQP.
        free = np.linalg.solve(hessian, -gradient)
        if not (np.all(free >= lower) and np.all(free <= upper)):
            return q, it, _NEEDS_QP, hessian, gradient, lower, upper
        q = np.minimum(np.maximum(q + free, lo), hi)
