"""How the ``robot-tt`` commands print: a record as one JSON value or as text lines, the
shared text pieces (percentages, the heat map)."""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


class Report(Protocol):
    """A command's result: one JSON object for ``--json``, text lines otherwise."""

    def to_dict(self) -> dict[str, object]: ...

    def lines(self) -> Iterable[str]: ...


def plain(text: object) -> str:
    """``text`` safe to print: control characters (terminal escape sequences among them),
    lone surrogates and other unprintable characters are shown as escapes (``\\x1b``),
    so what a file holds can always be printed and never drives the terminal."""
    s = str(text)
    if s.isprintable():
        return s
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in s)


def emit(report: Report, as_json: bool) -> int:
    """Print ``report`` (as JSON or as text); the command's exit status (0)."""
    if as_json:
        print(json.dumps(report.to_dict()))
    else:
        for line in report.lines():  # one line each: what the user gave is escaped
            print(plain(line))
    return 0


def percent(rate: float | None) -> str:
    """``12.3 %``, or ``n/a`` for no rate."""
    return "n/a" if rate is None else f"{100 * rate:.1f} %"


def heat_map_lines(counts: ArrayLike, indent: str) -> list[str]:
    """Where returns bounced on the opponent's court, as the robot sees it from behind its
    end line (long row on top, the opponent's forehand on the left)."""
    from robot_tt.core.geometry import CELL_COLUMNS, CELL_ROWS, seen_from_the_robot

    lines = [
        f"{indent}where the returns bounced, seen from the robot (net at the bottom):",
        f"{indent}  {'':>5}  " + "  ".join(f"{c:>8}" for c in CELL_COLUMNS[::-1]),
    ]
    seen = seen_from_the_robot(counts)
    for row, cells in zip(CELL_ROWS[::-1], seen, strict=True):
        lines.append(f"{indent}  {row:>5}  " + "  ".join(f"{int(c):8d}" for c in cells))
    return lines
