"""The shipped real ball states and their mapping to the world frame."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from robot_tt.core.ball_data import R_WORLD_DATA, BallDataError, default_path, load_real_ball_states

pytestmark = pytest.mark.unit


def test_rotation_is_proper() -> None:
    assert np.allclose(R_WORLD_DATA @ R_WORLD_DATA.T, np.eye(3))
    assert np.linalg.det(R_WORLD_DATA) == pytest.approx(1.0)


def test_shipped_states_map_to_the_world_frame() -> None:
    data = load_real_ball_states()
    assert len(data) == 13088
    raw = json.loads(default_path().read_text())[0]
    s = data.states[0]
    assert np.allclose(s.position_world_m, [raw["pos_y"], -raw["pos_x"], raw["pos_z"]])
    assert np.allclose(s.velocity_world_mps, [raw["vel_y"], -raw["vel_x"], raw["vel_z"]])
    assert np.allclose(s.spin_world_radps, [raw["w_vel_y"], -raw["w_vel_x"], raw["w_vel_z"]])
    # About 92% of the records travel towards negative data-y, which is the robot (world -x).
    towards_robot = np.mean(data.states.velocity_world_mps[:, 0] < 0.0)
    assert 0.88 < towards_robot < 0.96
    speed = np.linalg.norm(data.states.velocity_world_mps, axis=1)
    assert np.percentile(speed, 50) == pytest.approx(5.5, abs=0.1)


def test_attribution_ships_next_to_the_data() -> None:
    text = (default_path().parent / "README.md").read_text()
    for needed in ("CC-BY 4.0", "Google LLC", "D'Ambrosio", "competitive_robot_table_tennis"):
        assert needed in text


def test_sampling_is_seeded_and_distinct() -> None:
    data = load_real_ball_states()
    a = data.sample(50, np.random.default_rng(3))
    b = data.sample(50, np.random.default_rng(3))
    assert np.array_equal(a.ids, b.ids) and len(set(a.ids.tolist())) == 50
    with pytest.raises(BallDataError, match="between 1 and"):
        data.sample(0, np.random.default_rng(0))


def test_mirroring_turns_every_ball_towards_the_robot() -> None:
    data = load_real_ball_states()
    turned = data.mirrored_towards_robot()
    assert np.all(turned.states.velocity_world_mps[:, 0] <= 0.0)
    # Speed and spin magnitude are unchanged by a proper rotation.
    assert np.allclose(
        np.linalg.norm(turned.states.spin_world_radps, axis=1),
        np.linalg.norm(data.states.spin_world_radps, axis=1),
    )
    assert len(data.towards(-1)) + len(data.towards(1)) == len(data)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("not json", "not valid JSON"),
        ("{}", "non-empty JSON list"),
        ('[{"id": 1, "pos_x": 0.0}]', "every record needs"),
        (
            '[{"id": 1, "pos_x": "x", "pos_y": 0, "pos_z": 0, "vel_x": 0, "vel_y": 0, '
            '"vel_z": 0, "w_vel_x": 0, "w_vel_y": 0, "w_vel_z": 0}]',
            "every record needs",
        ),
    ],
)
def test_malformed_files_are_rejected(tmp_path: Path, content: str, message: str) -> None:
    f = tmp_path / "balls.json"
    f.write_text(content)
    with pytest.raises(BallDataError, match=message) as info:
        load_real_ball_states(f)
    assert "\n" not in str(info.value)


def test_missing_file_is_reported(tmp_path: Path) -> None:
    with pytest.raises(BallDataError, match="cannot read"):
        load_real_ball_states(tmp_path / "nope.json")
