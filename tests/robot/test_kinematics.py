"""Kinematics, dynamics and IK of the robot against finite differences, limits and physics."""

from __future__ import annotations

import numpy as np
import pytest

from robot_tt.robot.ik import RacketIK
from robot_tt.robot.kinematics import KinematicsError, RobotModel
from robot_tt.robot.refusal import Reason, Refusal

pytestmark = pytest.mark.unit


def random_q(robot: RobotModel, rng: np.random.Generator, inner: float = 0.1) -> np.ndarray:
    lo, hi = robot.limits.lower, robot.limits.upper
    return lo + (hi - lo) * rng.uniform(inner, 1.0 - inner, robot.nq)


def test_jacobian_matches_finite_differences(robot: RobotModel, rng: np.random.Generator) -> None:
    h = 1e-6
    for _ in range(10):
        q = random_q(robot, rng)
        jac = robot.racket_jacobian(q)
        _, r0 = robot.racket_pose(q)
        for j in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[j] = h
            p1, r1 = robot.racket_pose(q + dq)
            pm, rm = robot.racket_pose(q - dq)
            assert np.allclose((p1 - pm) / (2 * h), jac[:3, j], atol=1e-6)
            # Angular velocity from dR R^T (skew-symmetric).
            w = ((r1 - rm) / (2 * h)) @ r0.T
            assert np.allclose([w[2, 1], w[0, 2], w[1, 0]], jac[3:, j], atol=1e-6)


def test_limits_are_realistic(robot: RobotModel) -> None:
    lim = robot.limits
    assert robot.joint_names[:2] == ("gantry_y", "gantry_x")
    assert np.all(lim.lower < lim.upper)
    assert np.allclose(lim.velocity[2:], [2.175] * 4 + [2.61] * 3)  # Franka's datasheet
    assert np.allclose(lim.effort[2:], [87.0] * 4 + [12.0] * 3)
    assert np.all(lim.acceleration > 0.0) and np.all(lim.jerk > lim.acceleration)


def test_gravity_torque_is_the_weight_on_the_gantry(robot: RobotModel) -> None:
    q = robot.neutral()
    tau = robot.inverse_dynamics(q, np.zeros(9), np.zeros(9))
    assert np.all(np.abs(tau[:2]) < 1e-9)  # the axes are horizontal: gravity does not load them
    # Accelerating an axis needs the mass it carries: all but the rail for the
    # carriage (y), all but the rail and the carriage for the slide (x).
    total, rail, carriage = 48.872, 20.0, 8.0
    push_y = robot.inverse_dynamics(q, np.zeros(9), np.eye(9)[0]) - tau
    push_x = robot.inverse_dynamics(q, np.zeros(9), np.eye(9)[1]) - tau
    assert push_y[0] == pytest.approx(total - rail, rel=1e-4)
    assert push_x[1] == pytest.approx(total - rail - carriage, rel=1e-4)


def test_ik_reaches_reachable_targets_within_limits(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    ik = RacketIK(robot)
    start = robot.neutral()
    solved = 0
    for _ in range(40):
        p, r = robot.racket_pose(random_q(robot, rng))
        result = ik.solve(p, r[:, 2], start)
        if isinstance(result, Refusal):
            assert result.reason is Reason.UNREACHABLE and "from the target" in result.detail
        else:
            assert np.all(result.q >= robot.limits.lower) and np.all(result.q <= robot.limits.upper)
            solved += 1
            got_p, got_r = robot.racket_pose(result.q)
            assert np.linalg.norm(got_p - p) < 1e-4 and got_r[:, 2] @ r[:, 2] > np.cos(1e-3)
    assert solved >= 36


def test_out_of_reach_is_a_refusal_not_an_error(robot: RobotModel) -> None:
    result = RacketIK(robot).solve([2.0, 0.0, 0.3], [-1.0, 0.0, 0.0], robot.neutral())
    assert isinstance(result, Refusal) and result.reason is Reason.UNREACHABLE
    stays_m = float(result.detail.split(" m from")[0].split()[-1])
    assert stays_m > 1.0  # the target is 2 m down the table


def test_bad_configurations_and_descriptions_are_refused(robot: RobotModel, tmp_path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(KinematicsError):
        robot.racket_pose(np.zeros(3))
    with pytest.raises(KinematicsError):
        robot.racket_pose(np.full(9, np.nan))
    with pytest.raises(KinematicsError, match="cannot load"):
        RobotModel(tmp_path / "missing.urdf")


def test_batched_kinematics_and_dynamics_equal_one_at_a_time(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    """The compiled loops over the chain (Newton-Euler, forward kinematics) against
    pinocchio's own, one state at a time, at speeds up to the limits (Coriolis and
    centrifugal terms) and accelerations beyond them."""
    q = np.array([random_q(robot, rng) for _ in range(40)])
    v = robot.limits.velocity * rng.uniform(-1.0, 1.0, q.shape)
    a = robot.limits.acceleration * rng.uniform(-2.0, 2.0, q.shape)
    centres, rotations = robot.racket_poses(q)
    tau = robot.inverse_dynamics_many(q, v, a)
    for i in range(len(q)):
        p, rot = robot.racket_pose(q[i])
        p2, rot2, jac = robot.racket_pose_and_jacobian(q[i])
        assert np.allclose(centres[i], p, rtol=0, atol=1e-12)
        assert np.allclose(rotations[i], rot, rtol=0, atol=1e-12)
        assert np.allclose(p2, p) and np.allclose(rot2, rot)
        assert np.allclose(jac, robot.racket_jacobian(q[i]))
        assert np.allclose(tau[i], robot.inverse_dynamics(q[i], v[i], a[i]), rtol=0, atol=1e-10)
    assert np.abs(tau).max() > 10.0  # loaded: the comparison means something
    with pytest.raises(KinematicsError):
        robot.inverse_dynamics_many(q, v[:3], a)
    with pytest.raises(KinematicsError):
        robot.racket_poses(np.full((2, robot.nq), np.nan))


def test_a_chain_the_compiled_loops_cannot_follow_is_refused(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A continuous (unbounded) joint is not one of the chain's one-axis joints: the
    description is refused by name, not computed wrongly."""
    (tmp_path / "robot.urdf").write_text(
        """<robot name="odd">
  <link name="base"/><link name="arm"/><link name="racket_blade"/>
  <joint name="spin" type="continuous"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit effort="1" velocity="1"/></joint>
  <joint name="blade" type="fixed"><parent link="arm"/><child link="racket_blade"/></joint>
</robot>""",
        encoding="utf-8",
    )
    (tmp_path / "limits.json").write_text(
        '{"joints": {"spin": {"acceleration": 1.0, "jerk": 10.0}}}', encoding="utf-8"
    )
    with pytest.raises(KinematicsError, match="not a one-axis joint"):
        RobotModel(tmp_path / "robot.urdf")


def test_compiled_pose_and_jacobian_equal_pinocchio(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    """The IK's compiled kinematics against pinocchio's frame placement and Jacobian."""
    from robot_tt.robot.kinematics import racket_pose_jacobian_kernel

    c = robot.chain
    for _ in range(30):
        q = random_q(robot, rng)
        p, rot, jac = robot.racket_pose_and_jacobian(q)
        p2, rot2, jac2 = racket_pose_jacobian_kernel(
            q, c.kind, c.axis, c.rotation, c.translation, c.frame_rotation, c.frame_translation
        )
        assert np.allclose(p2, p, rtol=0, atol=1e-12) and np.allclose(rot2, rot, rtol=0, atol=1e-12)
        assert np.allclose(jac2, jac, rtol=0, atol=1e-12)
