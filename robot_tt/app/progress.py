"""The long commands' progress bars (tqdm, the only module that imports it).

A bar goes to stderr while stderr is a terminal and the command prints text; it is
silent with ``--json`` or when stderr is not a terminal (a log, a pipe), unless
``--progress`` asks for it. What a command prints on stdout never changes.
"""

from __future__ import annotations

import argparse
import sys
from types import TracebackType

from tqdm import tqdm


def add_progress(parser: argparse.ArgumentParser) -> None:
    """``--progress``: the bar even with ``--json`` or when stderr is not a terminal."""
    parser.add_argument(
        "--progress",
        action="store_true",
        help="show the progress bar on stderr even when stderr is not a terminal (or with "
        "--json, where the command has it; default: only on a terminal, in text mode)",
    )


def wanted(args: argparse.Namespace) -> bool:
    """Whether the command's bar is shown (see the module)."""
    if getattr(args, "progress", False):
        return True
    return not getattr(args, "json", False) and sys.stderr.isatty()


class Progress:
    """One command's bar over ``total`` items (None: unknown) of ``unit``; :attr:`done`
    counts them whether the bar is shown or not (an interrupted command says how far
    it got).

    Args:
        total: How many items the command goes through, or None.
        unit: What an item is (``point``, ``ball``, ``session``).
        args: The command's arguments (``--json``, ``--progress``).
    """

    def __init__(self, total: int | None, unit: str, args: argparse.Namespace) -> None:
        self.done = 0
        self.shown = wanted(args)
        self._bar = tqdm(
            total=total,
            unit=unit,
            file=sys.stderr,
            disable=not self.shown,
            dynamic_ncols=True,
            leave=False,
        )

    def advance(self, items: int = 1) -> None:
        """``items`` more are done."""
        self.done += items
        self._bar.update(items)

    def advance_to(self, done: int, total: int | None = None) -> None:
        """``done`` items are done in all (of ``total``, if it is known only now)."""
        if total is not None and self._bar.total != total:
            self._bar.total = total
            self._bar.refresh()
        self.advance(done - self.done)

    def note(self, text: str) -> None:
        """A line above the bar (nothing when the bar is not shown)."""
        if self.shown:
            self._bar.write(text, file=sys.stderr)

    def close(self) -> None:
        """Take the bar off the terminal."""
        self._bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()
