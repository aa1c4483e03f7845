"""Figures for the command line (matplotlib, drawn off-screen)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from robot_tt import RobotTTError
from robot_tt.core.files import PendingFile
from robot_tt.core.geometry import CELL_COLUMNS, CELL_ROWS, seen_from_the_robot
from sim.evaluate import WeightsEvaluation
from strategy.features import FEATURE_NAMES
from strategy.weights import RewardWeights

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.image import AxesImage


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
    bars.set_title("reward weights (blue: table cells; orange: the other features; grey: terminal)")

    image = _cell_map(heat, w)
    heat.set_title(
        "table-cell preference, relative to the cells' mean\n(opponent's court, net at the bottom)"
    )
    fig.colorbar(image, ax=heat, shrink=0.8)
    if title:
        fig.suptitle(title)
    return _save(fig, Path(path))


def plot_evaluation(
    results: Sequence[WeightsEvaluation], folder: str, against: str = "scripted opponent"
) -> list[str]:
    """Write a heat map per weight file and a win-rate chart into ``folder``; the paths.
    ``against`` says whom they played and how long (the chart's title)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(folder)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RobotTTError(f"cannot write into {out}: {exc.strerror}") from None
    written = []
    for r in results:
        fig, ax = plt.subplots(figsize=(4.2, 3.6))
        counts = seen_from_the_robot(r.heat_map)
        shares = counts / max(1, counts.sum())
        top = max(0.01, float(shares.max()))
        ax.imshow(shares, cmap="viridis", vmin=0.0, vmax=top)
        for (i, j), n in np.ndenumerate(counts):  # dark ink on viridis' light (yellow) end
            ink = "black" if shares[i, j] > 0.6 * top else "white"
            ax.text(j, i, f"{n}", ha="center", va="center", color=ink)
        ax.set_xticks(range(3), CELL_COLUMNS[::-1])
        ax.set_yticks(range(3), CELL_ROWS[::-1])
        stem = Path(r.weights).stem
        ax.set_title(
            f"{stem}: where the returns bounced\n(seen from the robot, net at the bottom)",
            fontsize=9,
        )
        fig.tight_layout()
        path = out / f"heat_{stem}.png"
        _save(fig, path)
        written.append(str(path))
    fig, ax = plt.subplots(figsize=(max(4.6, 1.2 + 0.9 * len(results)), 3.6))
    rates = [r.win_rate for r in results]
    lows = [r.win_rate - r.ci95[0] for r in results]
    highs = [r.ci95[1] - r.win_rate for r in results]
    labels = [Path(r.weights).stem for r in results]
    ax.bar(range(len(results)), rates, yerr=[lows, highs], capsize=4, color="tab:blue")
    ax.set_xticks(range(len(results)), labels)
    ax.set_ylim(0.0, 1.0)
    ax.set_ylabel("share of points won (bars: 95 % Wilson)")
    ax.set_title(f"Points won against the\n{against}", fontsize=9)
    fig.tight_layout()
    path = out / "win_rates.png"
    _save(fig, path)
    written.append(str(path))
    return written


def plot_sweep(lines: Sequence[dict[str, Any]], path: Path | str, against: str) -> Path:
    """Each weight set's share of points won with its 95 % Wilson interval, best first, the
    sweep's first set (its base) in orange; ``against`` says whom and how long (title)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not lines:
        raise RobotTTError("a sweep with no weight set finished has nothing to plot")
    first = lines[0]["label"]
    ranked = sorted(lines, key=lambda d: d["win_rate"])
    n = len(ranked)
    fig, ax = plt.subplots(figsize=(7.0, 1.4 + 0.28 * n))
    rates = np.array([d["win_rate"] for d in ranked])
    lo = rates - np.array([d["ci95"][0] for d in ranked])
    hi = np.array([d["ci95"][1] for d in ranked]) - rates
    colours = ["tab:orange" if d["label"] == first else "tab:blue" for d in ranked]
    ax.barh(range(n), rates, xerr=[lo, hi], capsize=3, color=colours)
    ax.set_yticks(range(n), [d["label"] for d in ranked], fontsize=8)
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel("share of points won (bars: 95 % Wilson interval)")
    ax.set_title(f"Weight sweep against the {against}\n(orange: {first}, the first set)")
    fig.tight_layout()
    return _save(fig, Path(path))


def _save(fig: Figure, path: Path) -> Path:
    """Save a figure atomically (a temporary file renamed into place) and close it;
    the path."""
    import matplotlib.pyplot as plt

    try:
        with PendingFile(path) as pending:
            fig.savefig(pending.path, dpi=110, format=path.suffix.lstrip(".") or "png")
    except OSError as exc:
        raise RobotTTError(f"cannot write {path}: {exc.strerror}") from None
    finally:
        plt.close(fig)
    return path


METHOD_COLOURS = {"mmg": "tab:blue", "mms": "tab:green", "re": "gold"}
"""One colour per IRL method in the paper figures (green MMS and yellow RE, as the paper)."""


def _cell_map(ax: Axes, w: NDArray[np.float64]) -> AxesImage:
    """The nine cell weights relative to their mean as a 3 x 3 map of the opponent's
    court seen from the player (numbers in ink that reads on their colour)."""
    cells = w[:9].reshape(3, 3) - w[:9].mean()  # rows short..long, columns backhand..forehand
    view = seen_from_the_robot(cells)
    limit = max(float(np.abs(view).max()), 1e-9)
    image = ax.imshow(view, cmap="RdBu_r", vmin=-limit, vmax=limit)
    ax.set_xticks(range(3), list(CELL_COLUMNS[::-1]))
    ax.set_yticks(range(3), list(CELL_ROWS[::-1]))
    for (r, c), value in np.ndenumerate(view):
        ink = "white" if abs(value) > 0.6 * limit else "black"
        ax.text(c, r, f"{value:+.2f}", ha="center", va="center", fontsize=9, color=ink)
    return image


def _grouped_bars(ax: Axes, values: dict[str, NDArray[np.float64]], names: Sequence[str]) -> None:
    """One group of bars per name, one bar per method, in the methods' colours."""
    width = 0.8 / len(values)
    x = np.arange(len(names))
    for k, (method, heights) in enumerate(values.items()):
        ax.bar(
            x + (k - (len(values) - 1) / 2) * width,
            heights,
            width,
            label=method.upper(),
            color=METHOD_COLOURS.get(method, f"C{k}"),
        )
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xticks(x, list(names), rotation=60, ha="right", fontsize=8)


def plot_method_weights(learned: dict[str, RewardWeights], path: Path | str) -> Path:
    """The paper's Fig. 7 (a, b): each method's unit-norm weights side by side, and each
    method's table-cell preference as a 3 x 3 map (relative to the cells' mean)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(learned)
    fig = plt.figure(figsize=(14, 8.5), layout="constrained")
    grid = fig.add_gridspec(2, len(methods), height_ratios=[1.5, 1])
    bars = fig.add_subplot(grid[0, :])
    _grouped_bars(bars, {m: w.normalised().vector for m, w in learned.items()}, FEATURE_NAMES)
    bars.set_ylabel("weight (each method's vector at unit length)")
    bars.legend(title="method")
    bars.set_title("learned reward weights per feature (cf. Muelling et al. 2014, Fig. 7b)")
    for k, method in enumerate(methods):
        ax = fig.add_subplot(grid[1, k])
        image = _cell_map(ax, learned[method].normalised().vector)
        ax.set_title(
            f"{method.upper()}: table cells, relative to their mean\n"
            "(opponent's court seen from the player, net at the bottom)",
            fontsize=9,
        )
        fig.colorbar(image, ax=ax, shrink=0.8)
    fig.suptitle("What each IRL method learned from the expert (cf. Fig. 7a)")
    return _save(fig, Path(path))


def plot_feature_differences(
    learned: dict[str, RewardWeights],
    expert_mean: NDArray[np.float64],
    naive_mean: NDArray[np.float64],
    naive: str,
    path: Path | str,
) -> Path:
    """The paper's Fig. 7c (the issue's Fig. 8): per feature, the difference of the
    average reward of the expert's strokes and the naive players' strokes under each
    method's unit-norm weights, ``w_i (mean f_i expert - mean f_i naive)``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(13, 5.5), layout="constrained")
    gap = expert_mean - naive_mean
    contributions = {m: (w.normalised().vector * gap)[:-1] for m, w in learned.items()}
    _grouped_bars(ax, contributions, FEATURE_NAMES[:-1])  # the terminal is not a stroke's
    ax.set_ylabel("expert minus naive, average reward per stroke")
    ax.legend(title="reward of")
    ax.set_title(
        f"Expert minus {naive}: average reward per stroke, feature by feature "
        "(cf. Muelling et al. 2014, Fig. 7c)"
    )
    return _save(fig, Path(path))
