"""The robot description in urdf/: one file that pinocchio and MuJoCo read alike."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robot_tt.core.geometry import DEFAULT_RACKET

pytestmark = pytest.mark.unit

URDF = Path(__file__).resolve().parents[2] / "urdf" / "robot.urdf"
LIMITS = URDF.with_name("limits.json")
JOINTS = ("gantry_y", "gantry_x", *(f"panda_joint{k}" for k in range(1, 8)))


@pytest.fixture(scope="module")
def models():  # type: ignore[no-untyped-def]
    return pin.buildModelFromUrdf(str(URDF)), mujoco.MjModel.from_xml_path(str(URDF))


def test_both_read_the_same_joints_in_the_same_order(models) -> None:  # type: ignore[no-untyped-def]
    p, m = models
    assert tuple(p.names[1:]) == JOINTS
    assert tuple(m.joint(i).name for i in range(m.njnt)) == JOINTS
    assert p.nq == m.nq == 9
    assert np.allclose(p.lowerPositionLimit, m.jnt_range[:, 0])
    assert np.allclose(p.upperPositionLimit, m.jnt_range[:, 1])
    assert sum(i.mass for i in p.inertias) == pytest.approx(float(m.body_mass.sum()))


def test_racket_pose_is_the_same_in_pinocchio_and_mujoco(models) -> None:  # type: ignore[no-untyped-def]
    p, m = models
    pd, md = p.createData(), mujoco.MjData(m)
    frame, body = p.getFrameId("racket_blade"), m.body("racket_blade").id
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(p.lowerPositionLimit, p.upperPositionLimit)
        pin.framesForwardKinematics(p, pd, q)
        md.qpos[:] = q
        mujoco.mj_kinematics(m, md)
        T_world_racket = pd.oMf[frame]
        assert np.allclose(T_world_racket.translation, md.xpos[body], atol=1e-9)
        assert np.allclose(T_world_racket.rotation, md.xmat[body].reshape(3, 3), atol=1e-9)


def test_every_joint_has_all_its_limits() -> None:
    root = ET.parse(URDF).getroot()
    extra = json.loads(LIMITS.read_text())["joints"]
    for name in JOINTS:
        joint = root.find(f"joint[@name='{name}']")
        assert joint is not None
        limit = joint.find("limit")
        assert limit is not None
        lower, upper = float(limit.get("lower", "nan")), float(limit.get("upper", "nan"))
        assert lower < upper
        assert float(limit.get("velocity", "0")) > 0.0 and float(limit.get("effort", "0")) > 0.0
        assert extra[name]["acceleration"] > 0.0 and extra[name]["jerk"] > 0.0


def test_the_racket_stands_behind_the_robots_end_line(models) -> None:  # type: ignore[no-untyped-def]
    p, _ = models
    pd = p.createData()
    q = pin.neutral(p)
    pin.framesForwardKinematics(p, pd, q)
    base = pd.oMf[p.getFrameId("panda_link0")].translation
    assert base[0] == pytest.approx(-1.87) and base[2] == pytest.approx(0.0)


def test_its_racket_is_the_one_racket(models) -> None:  # type: ignore[no-untyped-def]
    _, m = models
    r = DEFAULT_RACKET  # the striker's and the world's as well
    blade = m.geom("blade").id
    assert np.array_equal(m.geom_size[blade][:2], [r.blade_radius_m, 0.5 * r.blade_thickness_m])
    assert m.body_mass[m.body("racket").id] == pytest.approx(r.mass_kg)


def test_the_committed_urdf_is_what_the_generator_writes() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_urdf", URDF.with_name("make_urdf.py"))
    assert spec is not None and spec.loader is not None
    make_urdf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_urdf)
    tree = ET.ElementTree(make_urdf.build())
    ET.indent(tree, space="  ")
    expected = ET.tostring(tree.getroot(), encoding="unicode")
    assert ET.tostring(ET.parse(URDF).getroot(), encoding="unicode").strip() == expected.strip()
    assert json.loads(LIMITS.read_text()) == make_urdf.limits()
