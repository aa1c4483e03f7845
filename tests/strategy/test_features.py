"""Reward features: bounds, the cells' softmax, hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from strategy import StrategyError
from strategy.features import (
    FEATURE_BOUNDS,
    FEATURE_NAMES,
    N_FEATURES,
    TERMINAL,
    cell_centres,
    features,
    terminal_features,
)
from strategy.mdp import Actions, RallyState, States

pytestmark = pytest.mark.unit


def one_state(**overrides: object) -> States:
    values: dict[str, object] = {
        "bounce_xy_m": [[-0.6, 0.1]],
        "in_speed_mps": [5.0],
        "in_angle_y_rad": [0.1],
        "in_angle_z_rad": [0.3],
        "self_xy_m": [[-1.8, 0.0]],
        "opponent_xy_m": [[2.0, 0.4]],
        "opponent_elbow_xy_m": [[1.9, 0.15]],
        "opponent_velocity_xy_mps": [[0.0, 1.0]],
        "rally_state": [int(RallyState.NOT_SERVED)],
    }
    values.update(overrides)
    return States(**values)  # type: ignore[arg-type]


def one_action(x: float, y: float, speed: float = 8.0, ay: float = 0.0, az: float = 0.2) -> Actions:
    return Actions([[x, y]], [speed], [ay], [az])


def test_names_are_stable() -> None:
    assert N_FEATURES == 20 and len(set(FEATURE_NAMES)) == 20
    assert FEATURE_NAMES[0] == "cell_short_backhand" and FEATURE_NAMES[TERMINAL] == "terminal"
    assert FEATURE_NAMES[9:19] == (
        "bounce_angle_y",
        "bounce_angle_z",
        "edge_x",
        "edge_y",
        "speed",
        "smash",
        "opponent_distance_x",
        "opponent_distance_y",
        "elbow",
        "opponent_movement",
    )


def test_hand_computed_values() -> None:
    f = features(one_state(), one_action(1.0, -0.5, speed=12.0, ay=-0.3, az=0.2))[0]
    named = dict(zip(FEATURE_NAMES, f, strict=True))
    # Cells: softmax of minus the distance to each centre.
    d = np.linalg.norm(cell_centres() - [1.0, -0.5], axis=1)
    assert np.allclose(f[:9], np.exp(-d) / np.exp(-d).sum())
    assert named["bounce_angle_y"] == pytest.approx(-0.3 / (np.pi / 4))
    assert named["bounce_angle_z"] == pytest.approx(0.2 / (np.pi / 4))
    assert named["edge_x"] == pytest.approx(np.exp(-1.5 * 0.37))
    assert named["edge_y"] == pytest.approx(np.exp(-1.5 * (0.7625 - 0.5)))
    assert named["speed"] == pytest.approx(12.0 / 15.0)
    assert named["smash"] == 1.0
    assert named["opponent_distance_x"] == pytest.approx(1.0 / 3.0)
    assert named["opponent_distance_y"] == pytest.approx(0.9 / 2.0)
    # Elbow: the ball's line reaches the elbow's x at y = -0.5 + tan(-0.3) * 0.9.
    assert named["elbow"] == pytest.approx(np.exp(-abs(0.15 - (-0.5 + np.tan(-0.3) * 0.9))))
    assert named["opponent_movement"] == pytest.approx((0.4 + 0.5) * 1.0 / 6.0)
    assert named["terminal"] == 0.0


def test_cell_of_a_bounce_on_its_centre_is_the_largest() -> None:
    for i, c in enumerate(cell_centres()):
        f = features(one_state(), one_action(*c))[0]
        assert int(np.argmax(f[:9])) == i


def test_features_stay_in_bounds_for_any_finite_input(rng: np.random.Generator) -> None:
    n = 5000
    big = lambda *shape: rng.normal(0.0, 1.0, shape) * 10.0 ** rng.uniform(-3, 300, shape)  # noqa: E731
    states = States(
        big(n, 2),
        big(n),
        big(n),
        big(n),
        big(n, 2),
        big(n, 2),
        big(n, 2),
        big(n, 2),
        rng.integers(0, 3, n),
    )
    actions = Actions(big(n, 2), big(n), big(n), big(n))
    f = features(states, actions)
    assert np.all(np.isfinite(f))
    for j, name in enumerate(FEATURE_NAMES):
        lo, hi = FEATURE_BOUNDS[name]
        assert f[:, j].min() >= lo and f[:, j].max() <= hi, name
    assert np.allclose(f[:, :9].sum(axis=1), 1.0)


def test_terminal_rows() -> None:
    t = terminal_features([True, False])
    assert t[:, TERMINAL].tolist() == [1.0, -1.0]
    assert np.count_nonzero(t) == 2


def test_bad_batches_are_rejected() -> None:
    with pytest.raises(StrategyError, match="shape"):
        Actions([[0.5]], [5.0], [0.0], [0.1])
    with pytest.raises(StrategyError, match="finite"):
        Actions([[0.5, np.nan]], [5.0], [0.0], [0.1])
    with pytest.raises(StrategyError, match="1 states but 2 actions"):
        features(one_state(), Actions([[0.5, 0], [0.6, 0]], [5.0, 5.0], [0.0, 0.0], [0.1, 0.1]))
    with pytest.raises(StrategyError, match="rows"):
        Actions([[0.5, 0], [0.6, 0]], [5.0], [0.0, 0.0], [0.1, 0.1])
