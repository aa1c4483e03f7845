"""Figures for the command line (matplotlib, drawn off-screen)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_tt import RobotTTError
from robot_tt.geometry import CELL_COLUMNS, CELL_ROWS, seen_from_the_robot
from strategy.features import FEATURE_NAMES
from strategy.weights import RewardWeights


def plot_weights(weights: RewardWeights, path: Path | str, title: str | None = None) -> Path:
    """Bar chart of all 20 weights and a 3 x 3 heat map of the table-cell preferences.

    The heat map shows the opponent's court as the player sees it from its
    end: the long row at the top, the opponent's backhand (-y) on the right
    (for a right-handed opponent facing the player), in the spirit of Fig. 7
    of Muelling et al. (2014). Cell weights are shown relative to their mean,
    since a constant added to all nine changes no decision (they sum to one).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = weights.vector
    fig, (bars, heat) = plt.subplots(
        1, 2, figsize=(13, 5), gridspec_kw={"width_ratios": [2.2, 1]}, layout="constrained"
    )
    colours = ["tab:blue" if i < 9 else "tab:orange" for i in range(len(FEATURE_NAMES))]
    colours[-1] = "tab:gray"
    bars.barh(range(len(w)), w, color=colours)
    bars.set_yticks(range(len(w)), FEATURE_NAMES, fontsize=8)
    bars.invert_yaxis()
    bars.axvline(0.0, color="black", linewidth=0.8)
    bars.set_xlabel("weight")
    bars.set_title("reward weights (blue: table cells)")

    cells = w[:9].reshape(3, 3) - w[:9].mean()  # rows short..long, columns backhand..forehand
    view = seen_from_the_robot(cells)
    limit = max(float(np.abs(view).max()), 1e-9)
    image = heat.imshow(view, cmap="RdBu_r", vmin=-limit, vmax=limit)
    heat.set_xticks(range(3), list(CELL_COLUMNS[::-1]))
    heat.set_yticks(range(3), list(CELL_ROWS[::-1]))
    for (r, c), value in np.ndenumerate(view):
        colour = "white" if abs(value) > 0.6 * limit else "black"
        heat.text(c, r, f"{value:+.2f}", ha="center", va="center", fontsize=9, color=colour)
    heat.set_title("table-cell preference\n(opponent's court, net at the bottom)")
    fig.colorbar(image, ax=heat, shrink=0.8)
    if title:
        fig.suptitle(title)
    out = Path(path)
    try:
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise RobotTTError(f"cannot write {out}: {exc.strerror}") from exc
    finally:
        plt.close(fig)
    return out
