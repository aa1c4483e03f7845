"""Rallies between two virtual players in the MuJoCo world, decided by the referee.

Seeded and deterministic: the same world configuration, players and seed give
the same events and the same point, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robot_tt.core.contact import ContactEvent, Surface
from robot_tt.core.geometry import Side
from sim import SimError
from sim.player import Player, StrokeRecord
from sim.referee import COURT, RACKET, PointResult, decide_rally
from sim.world import TableWorld, WorldConfig

UNFINISHED = "unfinished"
"""The reason of a rally stopped by its time limit while the ball was in play."""


@dataclass(frozen=True)
class RallyRecord:
    """One rally: how it ended, its events and each player's strokes."""

    result: PointResult
    events: tuple[ContactEvent, ...]
    strokes: dict[Side, tuple[StrokeRecord, ...]]
    duration_s: float


def rally_world() -> TableWorld:
    """A world with a kinematic racket at each end."""
    return TableWorld(WorldConfig(mocap_rackets=(Surface.ROBOT_RACKET, Surface.OPPONENT_RACKET)))


def play_rally(
    world: TableWorld,
    players: dict[Side, Player],
    server: Side,
    rng: np.random.Generator,
    max_time_s: float = 60.0,
    settle_s: float = 1.5,
    on_step: Callable[[], None] | None = None,
    max_contacts: int = 1000,
) -> RallyRecord:
    """Play one rally from the serve until the ball is dead; the referee decides it.

    The ball is dead once it touches the floor, or nothing has touched it for
    ``settle_s`` seconds. A rally still going after ``max_time_s``, or whose ball
    has made ``max_contacts`` contacts (a ball trapped between the net and the
    table, bouncing on for ever), has no winner: its reason is :data:`UNFINISHED`
    (a match replays it).
    The players see the world every ``world.config.sync_period_s``; ``on_step``
    is called after each of those looks (to film the rally).
    """
    for player in players.values():
        player.reset(0.0)
        player.strokes.clear()
        player.get_ready(world)
    players[server].serve(world, players[server.other], rng)
    start = world.time_s
    last_event = start
    contacts = 0
    while world.time_s - start < max_time_s and contacts < max_contacts:
        new = world.step(world.sync_steps)
        contacts += len(new)
        for side, player in players.items():
            player.observe(world, new, players[side.other], rng)
        if on_step is not None:
            on_step()
        if new:
            last_event = world.time_s
        if any(e.surface is Surface.FLOOR for e in new) or world.time_s - last_event > settle_s:
            break
    else:
        _check_warnings(world)
        events = world.events
        _fill_realised(players, events)
        strokes = decide_rally(events, server).strokes
        result = PointResult(None, UNFINISHED, strokes, float("nan"))
        return RallyRecord(result, events, _strokes(players), world.time_s - start)
    _check_warnings(world)
    events = world.events
    _fill_realised(players, events)
    return RallyRecord(
        result=decide_rally(events, server),
        events=events,
        strokes=_strokes(players),
        duration_s=world.time_s - start,
    )


def _check_warnings(world: TableWorld) -> None:
    warned = world.warnings()
    if warned:
        raise SimError(f"MuJoCo warned during the rally: {warned}; the simulation is not sound")


def _strokes(players: dict[Side, Player]) -> dict[Side, tuple[StrokeRecord, ...]]:
    return {side: tuple(p.strokes) for side, p in players.items()}


def _fill_realised(players: dict[Side, Player], events: tuple[ContactEvent, ...]) -> None:
    """Give each stroke the bounce its ball really made on the other court."""
    racket = {surface: side for side, surface in RACKET.items()}
    court = {side: COURT[side.other] for side in Side}
    counters = {Side.ROBOT: 0, Side.OPPONENT: 0}
    for i, e in enumerate(events):
        side = racket.get(e.surface)
        if side is None:
            continue
        k = counters[side]
        counters[side] += 1
        strokes = players[side].strokes
        if k >= len(strokes):
            continue
        strokes[k].struck = True
        for later in events[i + 1 :]:
            if later.surface in racket:
                break
            if later.surface is court[side]:
                v = np.asarray(later.velocity_in_world_mps)
                mirror = -1.0 if side is Side.OPPONENT else 1.0
                vx, vy = mirror * v[0], mirror * v[1]
                strokes[k].realised_xy_m = mirror * np.asarray(later.position_world_m[:2])
                strokes[k].realised_speed_mps = float(np.linalg.norm(v))
                strokes[k].realised_angles_rad = (
                    float(np.arctan2(vy, vx)),
                    float(np.arctan2(-v[2], np.hypot(vx, vy))),
                )
                break
