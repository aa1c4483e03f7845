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
from sim.referee import COURT, RACKET, UNFINISHED, PointResult, decide_rally
from sim.world import TableWorld, WorldConfig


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


class Rally:
    """One rally, advanced a look of the players at a time, so that a caller can stop
    between two looks (the Gymnasium environment, :mod:`sim.gym_env`, hands the
    robot's choice of return to a learner there); :func:`play_rally` plays one
    through.

    Making it resets the players and serves. The ball is dead once it touches the
    floor, or nothing has touched it for ``settle_s`` seconds. A rally still going
    after ``max_time_s``, or whose ball has made ``max_contacts`` contacts (a ball
    trapped between the net and the table, bouncing on for ever), has no winner:
    its reason is :data:`UNFINISHED` (a match replays it).
    """

    def __init__(
        self,
        world: TableWorld,
        players: dict[Side, Player],
        server: Side,
        rng: np.random.Generator,
        max_time_s: float = 60.0,
        settle_s: float = 1.5,
        max_contacts: int = 1000,
    ) -> None:
        self.world, self.players, self.server, self.rng = world, players, server, rng
        self._max_time_s, self._settle_s, self._max_contacts = max_time_s, settle_s, max_contacts
        for player in players.values():
            player.reset(0.0)
            player.strokes.clear()
            player.get_ready(world)
        players[server].serve(world, players[server.other], rng)
        self._start_s = world.time_s
        self._last_event_s = self._start_s
        self._contacts = 0
        self._dead = False

    @property
    def over(self) -> bool:
        """Whether the ball is dead or the rally out of time or contacts."""
        return (
            self._dead
            or self.world.time_s - self._start_s >= self._max_time_s
            or self._contacts >= self._max_contacts
        )

    def advance(self) -> list[ContactEvent]:
        """One sync period of the world, then each player's look at it; the new contacts.

        Raises:
            SimError: if the rally is over.
        """
        if self.over:
            raise SimError("the rally is over: nothing to advance")
        world = self.world
        new = world.step(world.sync_steps)
        self._contacts += len(new)
        for side, player in self.players.items():
            player.observe(world, new, self.players[side.other], self.rng)
        if new:
            self._last_event_s = world.time_s
        if (
            any(e.surface is Surface.FLOOR for e in new)
            or world.time_s - self._last_event_s > self._settle_s
        ):
            self._dead = True
        return new

    def record(self) -> RallyRecord:
        """How it ended, decided by the referee (:data:`UNFINISHED` if the ball is not
        dead).

        Raises:
            SimError: if it is not over yet, or MuJoCo warned while it was played.
        """
        if not self.over:
            raise SimError("the rally is still going: no record yet")
        world = self.world
        _check_warnings(world)
        events = world.events
        _fill_realised(self.players, events)
        duration = world.time_s - self._start_s
        if not self._dead:
            strokes = decide_rally(events, self.server).strokes
            result = PointResult(None, UNFINISHED, strokes, float("nan"))
        else:
            result = decide_rally(events, self.server)
        return RallyRecord(result, events, _strokes(self.players), duration)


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
    """Play one rally (:class:`Rally`) from the serve until the ball is dead; the referee
    decides it. The players see the world every ``world.config.sync_period_s``;
    ``on_step`` is called after each of those looks (to film the rally).
    """
    rally = Rally(world, players, server, rng, max_time_s, settle_s, max_contacts)
    while not rally.over:
        rally.advance()
        if on_step is not None:
            on_step()
    return rally.record()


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
