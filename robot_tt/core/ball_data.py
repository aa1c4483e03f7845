"""The real post-hit ball states shipped with the project, mapped to the world frame.

The states come from the dataset released with D'Ambrosio et al., "Achieving
Human Level Competitive Robot Table Tennis" (ICRA 2025),
google-deepmind/competitive_robot_table_tennis; CC-BY 4.0, copyright 2025
Google LLC (see ``robot_tt/core/data/dm_ball_states/README.md``).

Their frame has x across the table and y along it; the world frame has x
along and y across. The map ``(x, y, z)_world = (y, -x, z)_data`` is a proper
rotation (a quarter turn about z), applied alike to position, velocity and
angular velocity.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robot_tt import RobotTTError
from robot_tt.core.ball import BallState
from robot_tt.core.files import FileError, read_capped

R_WORLD_DATA = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
"""Rotation taking a vector in the data frame to the world frame."""

MAX_FILE_BYTES = 64 * 1024 * 1024
"""Largest ball-state file read, bytes (the shipped one has 3.7 MB)."""

_FIELDS = ("pos_x", "pos_y", "pos_z", "vel_x", "vel_y", "vel_z", "w_vel_x", "w_vel_y", "w_vel_z")


PLAUSIBLE = (
    ("position, distance from the table's centre", 10.0, "m"),
    ("speed", 40.0, "m/s"),
    ("spin", 1000.0, "rad/s"),
)
"""Bounds of a ball state (the fastest smashes are about 30 m/s, the heaviest spin
about 150 rev/s): a record beyond one is refused, naming it."""


class BallDataError(RobotTTError):
    """The ball-state file is missing or malformed."""


@dataclass(frozen=True)
class RealBallStates:
    """Real post-hit ball states in the world frame.

    Attributes:
        ids: Record identifiers from the source file, shape (N,).
        states: The ball states as one batch (arrays of shape (N, 3)).
    """

    ids: NDArray[np.int64]
    states: BallState

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def sample(self, n: int, rng: np.random.Generator) -> RealBallStates:
        """``n`` distinct states drawn uniformly with ``rng``."""
        if not 1 <= n <= len(self):
            raise BallDataError(f"can draw between 1 and {len(self)} ball states, not {n}")
        pick = np.sort(rng.choice(len(self), size=n, replace=False))
        return RealBallStates(self.ids[pick], self.states[pick])

    def towards(self, side: int) -> RealBallStates:
        """Only the states travelling towards world -x (``side`` -1) or +x (``side`` +1)."""
        keep = np.sign(self.states.velocity_world_mps[:, 0]) == side
        return RealBallStates(self.ids[keep], self.states[keep])

    def mirrored_towards_robot(self) -> RealBallStates:
        """Every state turned to travel towards the robot (world -x).

        A state travelling to +x is rotated half a turn about the vertical axis
        through the table's centre, which keeps its physics (a proper rotation).
        """
        flip = self.states.velocity_world_mps[:, 0] > 0.0
        r = np.diag([-1.0, -1.0, 1.0])
        p, v, w = (
            np.where(flip[:, None], a @ r.T, a)
            for a in (
                self.states.position_world_m,
                self.states.velocity_world_mps,
                self.states.spin_world_radps,
            )
        )
        return RealBallStates(self.ids, BallState(p, v, w))


IN_PLAY_LOWEST_M = np.array([-4.0, -3.0, -0.5])
IN_PLAY_HIGHEST_M = np.array([4.0, 3.0, 3.0])
"""The box a ball in play is in, world frame, m: the room around the table."""
IN_PLAY_FASTEST_MPS = 40.0
"""Largest velocity component of a ball in play, m/s (smashes reach about 30 m/s)."""
IN_PLAY_MOST_SPIN_RADPS = 1000.0
"""Largest spin component of a ball in play, rad/s (the shipped 95th percentile: 104)."""


def check_in_play(states: RealBallStates, source: str) -> None:
    """Refuse ball states no stroke could have given: outside the room around the
    table, faster or spinning harder than any stroke.

    Raises:
        BallDataError: naming ``source`` and the first such record.
    """
    b = states.states
    for name, values, low, high in (
        ("position (m)", b.position_world_m, IN_PLAY_LOWEST_M, IN_PLAY_HIGHEST_M),
        ("velocity (m/s)", b.velocity_world_mps, -IN_PLAY_FASTEST_MPS, IN_PLAY_FASTEST_MPS),
        ("spin (rad/s)", b.spin_world_radps, -IN_PLAY_MOST_SPIN_RADPS, IN_PLAY_MOST_SPIN_RADPS),
    ):
        bad = np.flatnonzero(np.any((values < low) | (values > high), axis=1))
        if bad.size:
            raise BallDataError(
                f"{source}: record id {int(states.ids[bad[0]])} has a {name} of "
                f"{np.round(values[bad[0]], 3).tolist()}, outside {np.asarray(low).tolist()} to "
                f"{np.asarray(high).tolist()}"
            )


def default_path() -> Path:
    """Path of the shipped ``rallies.json``."""
    return Path(str(resources.files("robot_tt.core") / "data" / "dm_ball_states" / "rallies.json"))


def load_real_ball_states(path: Path | str | None = None) -> RealBallStates:
    """Load the real ball states (the shipped copy unless ``path`` is given) in the world frame."""
    file = Path(path) if path is not None else default_path()
    try:
        # Only a regular file of at most MAX_FILE_BYTES is read: a pipe or a device is
        # never waited on, nor read into the memory.
        records = json.loads(read_capped(file, MAX_FILE_BYTES).decode("utf-8"))
    except FileError as exc:
        raise BallDataError(f"cannot read ball states: {exc}") from None
    except OSError as exc:
        raise BallDataError(f"cannot read ball states from {file}: {exc.strerror}") from exc
    except json.JSONDecodeError as exc:
        raise BallDataError(f"{file}: not valid JSON (line {exc.lineno}: {exc.msg})") from exc
    except UnicodeDecodeError as exc:
        raise BallDataError(f"{file}: not UTF-8 text (byte {exc.start})") from exc
    except (RecursionError, ValueError) as exc:
        raise BallDataError(
            f"{file}: not a JSON file of ball states ({type(exc).__name__})"
        ) from exc
    if not isinstance(records, list) or not records:
        raise BallDataError(f"{file}: expected a non-empty JSON list of ball-state records")
    try:
        ids = np.array([int(r["id"]) for r in records], dtype=np.int64)
        raw = np.array([[float(r[f]) for f in _FIELDS] for r in records], dtype=float)
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise BallDataError(
            f"{file}: every record needs an integer 'id' and numbers {', '.join(_FIELDS)} ({exc})"
        ) from exc
    if not np.all(np.isfinite(raw)):
        raise BallDataError(f"{file}: ball states contain non-finite numbers")
    for k, (what, bound, unit) in enumerate(PLAUSIBLE):
        block = raw[:, 3 * k : 3 * k + 3]
        size = np.hypot(np.hypot(block[:, 0], block[:, 1]), block[:, 2])  # no overflow
        bad = np.flatnonzero(size > bound)
        if bad.size:
            i = int(bad[0])
            raise BallDataError(
                f"{file}: record id {ids[i]}: {what} {size[i]:.4g} {unit}, beyond the "
                f"{bound:g} {unit} of a table tennis ball"
            )
    p, v, w = (raw[:, 3 * k : 3 * k + 3] @ R_WORLD_DATA.T for k in range(3))
    return RealBallStates(ids, BallState(p, v, w))
