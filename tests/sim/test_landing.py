"""Real rally states rolled out land where real balls do."""

from __future__ import annotations

import numpy as np
import pytest

from robot_tt.core.ball import DEFAULT_BALL_MODEL, fly_to_first_contact
from robot_tt.core.ball_data import load_real_ball_states
from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.geometry import ITTF_TABLE
from sim.landing import CATEGORIES, classify_first_contact, roll_out_landings
from sim.world import TableWorld, WorldConfig


def event(surface: Surface, x: float, y: float = 0.0, z: float = 0.02) -> ContactEvent:
    v = np.zeros(3)
    return ContactEvent(0.0, surface, np.array([x, y, z]), np.array([0, 0, 1.0]), v, v, v, v)


@pytest.mark.unit
def test_classification() -> None:
    t = ITTF_TABLE
    assert classify_first_contact(event(Surface.ROBOT_COURT, -0.5), -1.0, t) == "landed_far_half"
    assert classify_first_contact(event(Surface.OPPONENT_COURT, 0.5), -1.0, t) == "own_half"
    assert classify_first_contact(event(Surface.NET, 0.0), 1.0, t) == "net"
    assert classify_first_contact(event(Surface.FLOOR, 2.0, z=-0.74), 1.0, t) == "long"
    assert classify_first_contact(event(Surface.FLOOR, 0.5, y=1.2, z=-0.74), 1.0, t) == "wide"
    assert classify_first_contact(None, 1.0, t) == "no_contact"


@pytest.mark.unit
def test_model_alone_lands_all_real_states_on_the_far_half() -> None:
    data = load_real_ball_states()
    r = fly_to_first_contact(data.states, DEFAULT_BALL_MODEL, dt_s=2e-3)
    direction = np.sign(data.states.velocity_world_mps[:, 0])
    cats = [
        classify_first_contact(ev[0] if ev else None, d, ITTF_TABLE)
        for ev, d in zip(r.events, direction, strict=True)
    ]
    assert np.mean([c == "landed_far_half" for c in cats]) >= 0.97


def check_report(n: int, seed: int) -> None:
    sample = load_real_ball_states().sample(n, np.random.default_rng(seed))
    report = roll_out_landings(TableWorld(WorldConfig(mocap_rackets=())), sample.states)
    assert report.n == n
    assert sum(report.fractions[c] for c in CATEGORIES) == pytest.approx(1.0)
    assert report.fractions["landed_far_half"] >= 0.97
    assert report.model_agreement >= 0.97
    assert report.model_landing_error_m["median"] < 0.005
    assert report.steps > 0 and report.steps_per_second > 0


@pytest.mark.sim
def test_200_real_states_land_on_the_far_half_in_mujoco() -> None:
    check_report(200, seed=0)


@pytest.mark.sim
@pytest.mark.slow
def test_1000_real_states_land_on_the_far_half_in_mujoco() -> None:
    check_report(1000, seed=0)


@pytest.mark.sim
@pytest.mark.slow
def test_all_real_states_land_on_the_far_half_in_mujoco() -> None:
    check_report(13088, seed=0)


@pytest.mark.unit
def test_serve_classification_by_the_rules() -> None:
    from sim.landing import classify_serve

    t, opp, rob = ITTF_TABLE, Surface.OPPONENT_COURT, Surface.ROBOT_COURT
    server = 1.0  # the opponent serves from x > 0
    net, floor = Surface.NET, Surface.FLOOR
    legal = [event(opp, 0.8), event(rob, -0.5), event(floor, -2.0, z=-0.74)]
    assert classify_serve(legal, server, t) == "legal_serves"
    assert classify_serve([event(opp, 0.8), event(net, 0.0), event(rob, -0.3)], server, t) == "let"
    assert classify_serve([event(opp, 0.8), event(net, 0.0), event(opp, 0.2)], server, t) == "net"
    assert classify_serve([event(opp, 0.8), event(net, 0.0)], server, t) == "net"
    assert classify_serve([event(opp, 0.8), event(opp, 0.3)], server, t) == "double_bounce"
    assert classify_serve([event(opp, 0.8), event(floor, -2.0, z=-0.74)], server, t) == "long"
    wide = [event(opp, 0.8), event(floor, -0.5, y=1.1, z=-0.74)]
    assert classify_serve(wide, server, t) == "out"
    back = [event(opp, 0.8), event(floor, 2.0, z=-0.74)]  # back over the server's end
    assert classify_serve(back, server, t) == "out"
    assert classify_serve([event(rob, -0.5)], server, t) == "first_bounce_fault"
    assert classify_serve([event(net, 0.0)], server, t) == "first_bounce_fault"
    assert classify_serve([event(opp, 0.8)], server, t) == "no_second_contact"
    assert classify_serve([event(rob, -0.8), event(opp, 0.5)], -1.0, t) == "legal_serves"


@pytest.mark.sim
def test_the_virtual_opponents_serves_roll_out_as_serves() -> None:
    from sim.drill import served_balls
    from sim.landing import roll_out_serves

    world = TableWorld(WorldConfig(mocap_rackets=()))
    serves = served_balls("short_backspin", 6, np.random.default_rng(2))
    report = roll_out_serves(world, serves)
    assert report.n == 6 and sum(report.counts.values()) == 6
    assert report.counts["legal_serves"] >= 5  # they are planned to be legal
    # The same balls as rally balls: their first bounce is their own half, a fault.
    rally = roll_out_landings(world, serves)
    assert rally.fractions["own_half"] == 1.0
