"""Robot kinematics and dynamics from ``urdf/robot.urdf``: the one module that imports pinocchio.

The checks of a planned move evaluate the same quantities at many states (the
inverse dynamics of every sample of a stroke, the racket's pose along it): for
those, :meth:`RobotModel.inverse_dynamics_many` and
:meth:`RobotModel.racket_poses` run the recursive Newton-Euler algorithm and the
forward kinematics in compiled loops (numba) over the chain pinocchio built
from the description (its joint placements, axes and link inertias), instead
of one pinocchio call per state from Python; the tests hold them to pinocchio's
own ``rnea`` and frame placements. The chain must be serial, with one-axis
prismatic and revolute joints (the gantry's two axes and the Panda's seven).

Configuration ``q`` (9,): the gantry carriage's position along y (m), the
slide's along x (m), then the Panda's seven joint angles (rad); velocities and
accelerations alike. Frames follow the
world frame (``docs/architecture.md``); ``T_world_racket`` is the blade centre's pose
with its z axis along the blade normal (the forehand face).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from robot_tt import RobotTTError
from robot_tt.core.compiled import inline_kernel, kernel, kernel_array
from robot_tt.robot.description import URDF_PATH

FloatArray = NDArray[np.float64]

RACKET_FRAME = "racket_blade"


class KinematicsError(RobotTTError):
    """The robot description cannot be loaded, or a configuration is malformed."""


@dataclass(frozen=True)
class JointLimits:
    """Limits per joint (arrays of 9, the gantry's two axes first; SI units: m or rad per second^k).

    Attributes:
        lower, upper: Position limits.
        velocity, acceleration, jerk: Symmetric limits of the derivatives.
        effort: Force (gantry, N) or torque (arm, N m) limit.
    """

    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray
    effort: FloatArray


class RobotModel:
    """Forward kinematics, Jacobians and inverse dynamics of the robot.

    Args:
        urdf_path: The description; ``limits.json`` must lie beside it.
    """

    def __init__(self, urdf_path: Path | str = URDF_PATH) -> None:
        path = Path(urdf_path)
        try:
            self._model = pin.buildModelFromUrdf(str(path))
            extra = json.loads(path.with_name("limits.json").read_text(encoding="utf-8"))["joints"]
        except (OSError, ValueError, KeyError, RuntimeError) as exc:
            raise KinematicsError(
                f"cannot load the robot description {path} ({exc}); run from a source "
                "checkout installed with `pip install -e .`, or regenerate it with "
                "`python urdf/make_urdf.py`"
            ) from exc
        self._data = self._model.createData()
        self._nq = int(self._model.nq)
        self.joint_names: tuple[str, ...] = tuple(self._model.names[1:])
        self._frame = self._model.getFrameId(RACKET_FRAME)
        if self._frame >= self._model.nframes:
            raise KinematicsError(f"{path} has no frame {RACKET_FRAME!r}")
        m = self._model
        self._chain = _chain_of(m, self._frame, path)
        self.limits = JointLimits(
            lower=np.array(m.lowerPositionLimit, dtype=float),
            upper=np.array(m.upperPositionLimit, dtype=float),
            velocity=np.array(m.velocityLimit, dtype=float),
            acceleration=np.array([extra[j]["acceleration"] for j in self.joint_names]),
            jerk=np.array([extra[j]["jerk"] for j in self.joint_names]),
            effort=np.array(m.effortLimit, dtype=float),
        )

    @property
    def chain(self) -> Chain:
        """The chain as arrays, for compiled code (:func:`racket_pose_jacobian_kernel`)."""
        return self._chain

    @property
    def nq(self) -> int:
        """Number of joints (9)."""
        return int(self._model.nq)

    def checked(self, q: ArrayLike) -> FloatArray:
        """``q`` as a (9,) array of floats; KinematicsError if it is not 9 finite values."""
        return self._q(q)

    def _q(self, q: ArrayLike) -> FloatArray:
        a = np.asarray(q, dtype=float).reshape(-1)
        if a.shape != (self._nq,) or not np.isfinite(a).all():
            raise KinematicsError(f"a configuration has {self.nq} finite values, got {a.shape}")
        return a

    def racket_pose(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(position of the blade centre (3,), rotation R_world_racket (3, 3)) at ``q``."""
        pin.framesForwardKinematics(self._model, self._data, self._q(q))
        T = self._data.oMf[self._frame]
        return T.translation.copy(), T.rotation.copy()

    def racket_poses(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """:meth:`racket_pose` at every row of ``q`` (N, 9): the blade centres (N, 3)
        and rotations (N, 3, 3)."""
        c = self._chain
        return _racket_poses_kernel(
            self._rows(q),
            c.kind,
            c.axis,
            c.rotation,
            c.translation,
            c.frame_rotation,
            c.frame_translation,
        )

    def racket_jacobian(self, q: ArrayLike) -> FloatArray:
        """(6, 9) Jacobian of the blade centre: linear velocity (m/s) then angular (rad/s),
        both in world axes."""
        qq = self._q(q)
        pin.computeJointJacobians(self._model, self._data, qq)
        pin.updateFramePlacements(self._model, self._data)
        return pin.getFrameJacobian(
            self._model, self._data, self._frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        ).copy()

    def racket_pose_and_jacobian(self, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`racket_pose` and :meth:`racket_jacobian` at ``q`` from one pass of the
        kinematics: (blade centre (3,), rotation (3, 3), Jacobian (6, 9))."""
        qq = self._q(q)
        pin.computeJointJacobians(self._model, self._data, qq)
        T = pin.updateFramePlacement(self._model, self._data, self._frame)
        jac = pin.getFrameJacobian(
            self._model, self._data, self._frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        return T.translation.copy(), T.rotation.copy(), jac.copy()

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """Joint forces and torques (N, N m) for acceleration ``a`` at (q, v) (RNEA)."""
        return np.array(
            pin.rnea(self._model, self._data, self._q(q), self._q(v), self._q(a)), dtype=float
        )

    def inverse_dynamics_many(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> FloatArray:
        """:meth:`inverse_dynamics` at every row of ``q``, ``v`` and ``a`` (each (N, 9)):
        the forces and torques (N, 9)."""
        qs, vs, accs = self._rows(q), self._rows(v), self._rows(a)
        if not qs.shape == vs.shape == accs.shape:
            raise KinematicsError(
                f"positions, velocities and accelerations of as many states, got "
                f"{qs.shape}, {vs.shape} and {accs.shape}"
            )
        c = self._chain
        return _rnea_kernel(
            qs,
            vs,
            accs,
            c.kind,
            c.axis,
            c.rotation,
            c.translation,
            c.mass,
            c.com,
            c.inertia,
            c.gravity,
        )

    def _rows(self, q: ArrayLike) -> FloatArray:
        a = kernel_array(q)
        if a.ndim != 2 or a.shape[1] != self._nq or not np.isfinite(a).all():
            raise KinematicsError(
                f"configurations are rows of {self.nq} finite values, got {a.shape}"
            )
        return a

    def neutral(self) -> FloatArray:
        """The middle of every joint's range."""
        return 0.5 * (self.limits.lower + self.limits.upper)


@dataclass(frozen=True, eq=False)
class Chain:
    """The serial chain as arrays for the compiled loops (joint k moves link k), built
    from pinocchio's model of the description.

    Attributes:
        kind: (n,) 0 for a prismatic joint, 1 for a revolute one.
        axis: (n,) its axis in its own frame: 0, 1 or 2 (x, y, z).
        rotation, translation: (n, 3, 3), (n, 3) its placement in its parent's frame.
        mass, com, inertia: (n,), (n, 3), (n, 3, 3) its link's mass, centre of mass
            and rotational inertia about that centre, in its frame.
        gravity: (3,) the gravity vector, m/s^2.
        frame_rotation, frame_translation: the racket frame in the last joint's frame.
    """

    kind: NDArray[np.int64]
    axis: NDArray[np.int64]
    rotation: FloatArray
    translation: FloatArray
    mass: FloatArray
    com: FloatArray
    inertia: FloatArray
    gravity: FloatArray
    frame_rotation: FloatArray
    frame_translation: FloatArray


_JOINT_KINDS = {"P": 0, "R": 1}


def _chain_of(model: pin.Model, frame_id: int, path: Path) -> Chain:
    """The arrays of a serial chain of one-axis joints ending at the racket frame."""
    n = int(model.njoints) - 1
    kinds, axes = [], []
    for k in range(1, n + 1):
        name = model.joints[k].shortname()  # e.g. JointModelRZ, JointModelPY
        kind, axis = name[-2:-1], name[-1:]
        if (
            not name.startswith("JointModel")
            or kind not in _JOINT_KINDS
            or axis not in "XYZ"
            or model.parents[k] != k - 1
        ):
            raise KinematicsError(
                f"{path}: joint {model.names[k]} ({name}) is not a one-axis joint of a serial chain"
            )
        kinds.append(_JOINT_KINDS[kind])
        axes.append("XYZ".index(axis))
    if np.any(np.asarray(model.armature) != 0.0):
        raise KinematicsError(f"{path}: joint armature is not modelled by the compiled loops")
    frame = model.frames[frame_id]
    if int(frame.parentJoint) != n:
        raise KinematicsError(f"{path}: the frame {RACKET_FRAME!r} is not on the last joint")
    placements = [model.jointPlacements[k] for k in range(1, n + 1)]
    inertias = [model.inertias[k] for k in range(1, n + 1)]
    chain = Chain(
        kind=np.array(kinds, dtype=np.int64),
        axis=np.array(axes, dtype=np.int64),
        rotation=np.array([p.rotation for p in placements]),
        translation=np.array([p.translation for p in placements]),
        mass=np.array([i.mass for i in inertias]),
        com=np.array([i.lever for i in inertias]),
        inertia=np.array([i.inertia for i in inertias]),
        gravity=np.array(model.gravity.linear, dtype=float),
        frame_rotation=np.array(frame.placement.rotation),
        frame_translation=np.array(frame.placement.translation),
    )
    for array in vars(chain).values():  # shared by every caller: read only
        array.flags.writeable = False
    return chain


@inline_kernel
def _cross3(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@inline_kernel
def _mul(R, x):
    """R x for a (3, 3) array and a 3-tuple."""
    return (
        R[0, 0] * x[0] + R[0, 1] * x[1] + R[0, 2] * x[2],
        R[1, 0] * x[0] + R[1, 1] * x[1] + R[1, 2] * x[2],
        R[2, 0] * x[0] + R[2, 1] * x[1] + R[2, 2] * x[2],
    )


@inline_kernel
def _mul_t(R, x):
    """R^T x for a (3, 3) array and a 3-tuple."""
    return (
        R[0, 0] * x[0] + R[1, 0] * x[1] + R[2, 0] * x[2],
        R[0, 1] * x[0] + R[1, 1] * x[1] + R[2, 1] * x[2],
        R[0, 2] * x[0] + R[1, 2] * x[1] + R[2, 2] * x[2],
    )


@inline_kernel
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@inline_kernel
def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@inline_kernel
def _scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@inline_kernel
def _unit(axis, value):
    """``value`` along one axis (0, 1, 2) as a 3-tuple."""
    return (
        value if axis == 0 else 0.0,
        value if axis == 1 else 0.0,
        value if axis == 2 else 0.0,
    )


@kernel
def _joint_transform(kind, axis, qk, rotation, translation, R, p):
    """Into ``R`` (3, 3) and ``p`` (3,): the pose of a joint's frame in its parent's,
    its placement and then its motion (along or about its axis by ``qk``)."""
    if kind == 0:
        for i in range(3):
            p[i] = translation[i] + qk * rotation[i, axis]
            for j in range(3):
                R[i, j] = rotation[i, j]
        return
    c, s = np.cos(qk), np.sin(qk)
    u, w = (axis + 1) % 3, (axis + 2) % 3
    for i in range(3):
        p[i] = translation[i]
        R[i, axis] = rotation[i, axis]
        R[i, u] = rotation[i, u] * c + rotation[i, w] * s
        R[i, w] = -rotation[i, u] * s + rotation[i, w] * c


@kernel
def _rnea_kernel(q, v, a, kind, axis, rotation, translation, mass, com, inertia, gravity):
    """Recursive Newton-Euler at every row: joint forces and torques (rows, n).

    Spatial motions and forces in each joint's own frame, linear part first
    (pinocchio's convention); the base accelerates up against gravity.
    """
    rows, n = q.shape
    tau = np.empty((rows, n))
    rot = np.empty((n, 3, 3))
    pos = np.empty((n, 3))
    f_lin = np.empty((n, 3))
    f_ang = np.empty((n, 3))
    for r in range(rows):
        v_lin, v_ang = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        a_lin, a_ang = (-gravity[0], -gravity[1], -gravity[2]), (0.0, 0.0, 0.0)
        for k in range(n):
            R, p = rot[k], pos[k]
            _joint_transform(kind[k], axis[k], q[r, k], rotation[k], translation[k], R, p)
            pk = (p[0], p[1], p[2])
            # Into this joint's frame: M^-1 (v, w) = (R^T (v - p x w), R^T w).
            v_lin = _mul_t(R, _sub(v_lin, _cross3(pk, v_ang)))
            v_ang = _mul_t(R, v_ang)
            a_lin = _mul_t(R, _sub(a_lin, _cross3(pk, a_ang)))
            a_ang = _mul_t(R, a_ang)
            prismatic = kind[k] == 0
            # The joint's own motion S qd (and S qdd): along its axis or about it.
            j_lin = _unit(axis[k], v[r, k] if prismatic else 0.0)
            j_ang = _unit(axis[k], 0.0 if prismatic else v[r, k])
            dd_lin = _unit(axis[k], a[r, k] if prismatic else 0.0)
            dd_ang = _unit(axis[k], 0.0 if prismatic else a[r, k])
            v_lin = _add(v_lin, j_lin)
            v_ang = _add(v_ang, j_ang)
            # a = X a_parent + S qdd + v x (S qd), the motion cross product.
            a_lin = _add(_add(a_lin, dd_lin), _add(_cross3(v_ang, j_lin), _cross3(v_lin, j_ang)))
            a_ang = _add(_add(a_ang, dd_ang), _cross3(v_ang, j_ang))
            # f = I a + v x* (I v), the link's spatial inertia about its centre of mass.
            c = (com[k, 0], com[k, 1], com[k, 2])
            m, inert = mass[k], inertia[k]
            h_lin = _scale(m, _sub(v_lin, _cross3(c, v_ang)))
            h_ang = _add(_mul(inert, v_ang), _cross3(c, h_lin))
            i_lin = _scale(m, _sub(a_lin, _cross3(c, a_ang)))
            i_ang = _add(_mul(inert, a_ang), _cross3(c, i_lin))
            fl = _add(i_lin, _cross3(v_ang, h_lin))
            fa = _add(_add(i_ang, _cross3(v_ang, h_ang)), _cross3(v_lin, h_lin))
            for i in range(3):
                f_lin[k, i], f_ang[k, i] = fl[i], fa[i]
        for k in range(n - 1, -1, -1):
            tau[r, k] = f_lin[k, axis[k]] if kind[k] == 0 else f_ang[k, axis[k]]
            if k > 0:  # to the parent's frame: M (f, t) = (R f, R t + p x R f)
                R = rot[k]
                lin = _mul(R, (f_lin[k, 0], f_lin[k, 1], f_lin[k, 2]))
                ang = _add(
                    _mul(R, (f_ang[k, 0], f_ang[k, 1], f_ang[k, 2])),
                    _cross3((pos[k, 0], pos[k, 1], pos[k, 2]), lin),
                )
                for i in range(3):
                    f_lin[k - 1, i] += lin[i]
                    f_ang[k - 1, i] += ang[i]
    return tau


@kernel
def _forward(
    q, kind, axis, rotation, translation, frame_rotation, frame_translation, origins, axes
):
    """Forward kinematics of one configuration ``q`` (n,): the racket frame's position
    (3,) and rotation (3, 3) in the world; each joint's origin and axis in the world
    into ``origins`` and ``axes`` (n, 3) (its motion leaves its own axis be)."""
    R, p = np.empty((3, 3)), np.empty(3)
    R_world, R_next = np.eye(3), np.empty((3, 3))
    p_world = (0.0, 0.0, 0.0)
    for k in range(q.shape[0]):
        _joint_transform(kind[k], axis[k], q[k], rotation[k], translation[k], R, p)
        p_world = _add(p_world, _mul(R_world, (p[0], p[1], p[2])))
        _matmul3(R_world, R, R_next)
        R_world[:, :] = R_next
        for i in range(3):
            origins[k, i] = p_world[i]
            axes[k, i] = R_world[i, axis[k]]
    ft = (frame_translation[0], frame_translation[1], frame_translation[2])
    centre = _add(p_world, _mul(R_world, ft))
    rot = np.empty((3, 3))
    _matmul3(R_world, frame_rotation, rot)
    return centre, rot


@inline_kernel
def _matmul3(A, B, out):
    """``out = A B`` for (3, 3) arrays."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@kernel
def _racket_poses_kernel(q, kind, axis, rotation, translation, frame_rotation, frame_translation):
    """The racket frame's position (rows, 3) and rotation (rows, 3, 3) in the world."""
    rows, n = q.shape
    centres = np.empty((rows, 3))
    rotations = np.empty((rows, 3, 3))
    origins, axes = np.empty((n, 3)), np.empty((n, 3))
    for r in range(rows):
        centre, rot = _forward(
            q[r],
            kind,
            axis,
            rotation,
            translation,
            frame_rotation,
            frame_translation,
            origins,
            axes,
        )
        for i in range(3):
            centres[r, i] = centre[i]
        rotations[r] = rot
    return centres, rotations


@kernel
def racket_pose_jacobian_kernel(
    q: FloatArray,
    kind: NDArray[np.int64],
    axis: NDArray[np.int64],
    rotation: FloatArray,
    translation: FloatArray,
    frame_rotation: FloatArray,
    frame_translation: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """At ``q`` (n,): the blade centre (3,), ``R_world_racket`` (3, 3) and the (6, n)
    Jacobian of the blade centre (linear then angular velocity, world axes), as
    :meth:`RobotModel.racket_pose_and_jacobian` gives them (compiled, for the IK; the
    arrays are those of :attr:`RobotModel.chain`)."""
    n = q.shape[0]
    origins, axes = np.empty((n, 3)), np.empty((n, 3))
    centre, rot = _forward(
        q, kind, axis, rotation, translation, frame_rotation, frame_translation, origins, axes
    )
    jac = np.zeros((6, n))
    for k in range(n):
        z = (axes[k, 0], axes[k, 1], axes[k, 2])
        if kind[k] == 0:
            for i in range(3):
                jac[i, k] = z[i]
        else:
            lever = _cross3(z, _sub(centre, (origins[k, 0], origins[k, 1], origins[k, 2])))
            for i in range(3):
                jac[i, k], jac[3 + i, k] = lever[i], z[i]
    return np.array([centre[0], centre[1], centre[2]]), rot, jac
