"""The robot in the MuJoCo world: same kinematics, torque control within limits, ball contact."""

from __future__ import annotations

import numpy as np
import pytest

from robot_tt.core.ball import BallState
from robot_tt.core.contact import Surface
from robot_tt.robot.controller import TorqueController
from robot_tt.robot.kinematics import RobotModel
from robot_tt.robot.planner import JointPlanner, JointState, Plan
from sim import SimError
from sim.robot import robot_world

pytestmark = pytest.mark.sim


def test_the_composed_world_puts_the_racket_where_pinocchio_does(
    robot: RobotModel, rng: np.random.Generator
) -> None:
    _, arm = robot_world()
    lo, hi = robot.limits.lower, robot.limits.upper
    for _ in range(20):
        q = rng.uniform(lo, hi)
        arm.set_configuration(q)
        p_sim, r_sim = arm.racket_pose()
        p, r = robot.racket_pose(q)
        assert np.allclose(p_sim, p, atol=1e-9) and np.allclose(r_sim, r, atol=1e-9)
        assert np.allclose(arm.observe().q, q)


def test_computed_torque_follows_a_fast_plan_within_every_limit(robot: RobotModel) -> None:
    world, arm = robot_world()
    control, planner = TorqueController(robot), JointPlanner(robot.limits)
    q0 = robot.neutral()
    arm.set_configuration(q0)
    target = q0 + np.array([0.5, 0.05, 0.6, 0.4, 0.5, 0.5, 0.6, 0.4, 0.5])
    plan = planner.plan(JointState.at_rest(q0), target, start_time_s=world.time_s)
    assert isinstance(plan, Plan)
    worst = 0.0
    while world.time_s < plan.end_time_s + 0.2:
        o = arm.observe()
        desired = plan.at(o.time_s)
        worst = max(worst, float(np.max(np.abs(desired.position - o.q))))
        tau = control.torque(o.q, o.qd, desired)
        assert np.all(np.abs(tau) <= robot.limits.effort)
        assert np.all(o.q >= robot.limits.lower) and np.all(o.q <= robot.limits.upper)
        assert np.all(np.abs(o.qd) <= robot.limits.velocity * 1.02)
        arm.command(tau)
        world.step()
    assert worst < 0.01 and control.saturated == 0
    assert arm.table_contacts() == [] and world.warnings() == {}


def test_a_ball_dropped_on_the_blade_bounces_off_the_robots_racket(robot: RobotModel) -> None:
    world, arm = robot_world()
    arm.set_configuration(robot.neutral())
    centre, rot = arm.racket_pose()
    normal = rot[:, 2]
    world.launch_ball(BallState(centre + 0.1 * normal, -2.0 * normal, np.zeros(3)))
    events = []
    for _ in range(200):
        events += world.step()
    hits = [e for e in events if e.surface is Surface.ROBOT_RACKET]
    assert hits and float(np.asarray(hits[0].velocity_out_world_mps) @ normal) > 0.0


def test_bad_torque_commands_are_refused() -> None:
    _, arm = robot_world()
    with pytest.raises(SimError):
        arm.command(np.zeros(3))
    with pytest.raises(SimError):
        arm.command(np.full(9, np.nan))
    arm.command(np.full(9, 1e6))  # clipped, not refused
    assert np.all(np.abs(arm.world.data.ctrl[-9:]) <= arm.effort_limit)
