"""Draw ``docs/stroke_flow.png``: the data flow of one stroke (see ``docs/architecture.md``).

Run ``.venv/bin/python docs/stroke_flow.py`` after changing the figure.
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Patch

OUT = Path(__file__).with_name("stroke_flow.png")

LAYER_COLOURS = {
    "sim": "#f6d5a8",
    "robot": "#b9d7f0",
    "strategy": "#c9e8c0",
}

# (key, layer, title, detail, centre x, centre y, width)
BOXES = [
    (
        "adapter",
        "sim",
        "sim adapter: RobotPlayer.observe / DrillRobot.play",
        "every 0.5 ms physics step: camera.sample + deliver (200 Hz, 10 ms late),\n"
        "arm.observe() -> q, qd, and the contacts of the last step",
        5.0,
        9.0,
        7.6,
    ),
    (
        "agent",
        "robot",
        "RobotAgent.step(Sensed)",
        "contacts: the opponent struck -> a fresh track; the blade struck -> done",
        5.0,
        7.5,
        7.6,
    ),
    (
        "tracker",
        "robot",
        "BallTracker.update / predict_crossing",
        "EKF on position, velocity and spin; the crossing of each hitting plane\n"
        "decide once legal, sharp and <= 0.7 s ahead; re-plan every 20 ms",
        5.0,
        6.0,
        7.6,
    ),
    (
        "select",
        "strategy",
        "strategy.selection.select_action",
        "candidate returns, best expected\nreward first (up to 40)",
        3.05,
        4.35,
        4.3,
    ),
    (
        "striker",
        "robot",
        "Striker.plan_stroke",
        "shot -> racket_for -> RacketIK (OSQP)\n-> Ruckig -> torque and table checks",
        7.5,
        4.35,
        3.6,
    ),
    (
        "controller",
        "robot",
        "TorqueController.torque",
        "computed torque on the stroke's plan, every 1 ms (1 kHz)",
        5.0,
        2.7,
        7.6,
    ),
    (
        "arm",
        "sim",
        "Command.torque -> RobotInterface.command",
        "the arm's actuators hold it until the next; the chosen return goes to the referee",
        5.0,
        1.2,
        7.6,
    ),
]
HEIGHT = 1.0


def main() -> None:
    fig = Figure(figsize=(10, 8.2))
    ax = fig.subplots()
    ax.set_xlim(0.0, 10.0)
    ax.set_ylim(0.3, 9.9)
    ax.axis("off")
    where = {}
    for key, layer, title, detail, x, y, w in BOXES:
        ax.add_patch(
            FancyBboxPatch(
                (x - w / 2, y - HEIGHT / 2),
                w,
                HEIGHT,
                boxstyle="round,pad=0.02,rounding_size=0.12",
                facecolor=LAYER_COLOURS[layer],
                edgecolor="#444444",
            )
        )
        ax.text(x, y + 0.22, title, ha="center", va="center", fontsize=10.5, weight="bold")
        ax.text(x, y - 0.15, detail, ha="center", va="center", fontsize=8.5)
        where[key] = (x, y, w)

    def arrow(a, b, label="", start=None, end=None, rad=0.0, label_xy=None):
        xa, ya, _ = where[a]
        xb, yb, _ = where[b]
        p = start or (xa, ya - HEIGHT / 2)
        q = end or (xb, yb + HEIGHT / 2)
        ax.add_patch(
            FancyArrowPatch(
                p,
                q,
                arrowstyle="-|>",
                mutation_scale=14,
                color="#333333",
                connectionstyle=f"arc3,rad={rad}",
            )
        )
        if label:
            lx, ly = label_xy or ((p[0] + q[0]) / 2 + 0.12, (p[1] + q[1]) / 2)
            ax.text(lx, ly, label, fontsize=8.5, style="italic", va="center")

    arrow("adapter", "agent", "Sensed(time_s, joints, detections, events)")
    arrow("agent", "tracker")
    arrow("tracker", "select", "state, hitting point", start=(3.05, 5.5), end=(3.05, 4.85))
    arrow("select", "striker", "", start=(5.2, 4.55), end=(5.7, 4.55))
    arrow("striker", "select", "", start=(5.7, 4.15), end=(5.2, 4.15))
    ax.text(5.45, 5.02, "feasible(candidate)?", ha="center", fontsize=8.5, style="italic")
    ax.text(5.45, 3.62, "Stroke | Refusal", ha="center", fontsize=8.5, style="italic")
    arrow("striker", "controller", "the chosen Stroke", start=(7.5, 3.85), end=(7.5, 3.2))
    arrow("controller", "arm", "Command(torque, chosen)")
    # Back to the top: the next physics step.
    ax.plot([1.2, 0.35, 0.35], [1.2, 1.2, 9.0], color="#888888", linestyle="--", linewidth=1.2)
    ax.add_patch(
        FancyArrowPatch(
            (0.35, 9.0), (1.2, 9.0), arrowstyle="-|>", mutation_scale=14, color="#888888"
        )
    )
    ax.text(0.15, 7.0, "next physics step", rotation=90, fontsize=8.5, color="#666666", va="center")
    ax.legend(
        handles=[
            Patch(facecolor=c, edgecolor="#444444", label=f"{name} layer")
            for name, c in LAYER_COLOURS.items()
        ],
        loc="upper center",
        bbox_to_anchor=(0.5, 1.02),
        ncol=3,
        frameon=False,
        fontsize=9,
    )
    ax.text(
        5.0,
        0.45,
        "the shot and the racket inversion come from the core "
        "(robot_tt.core.shooting, robot_tt.core.flight)",
        ha="center",
        fontsize=8.5,
        color="#555555",
    )
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(OUT)


if __name__ == "__main__":
    main()
