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

# (key, layer, title, detail, centre x, centre y, width, height)
BOXES = [
    (
        "adapter",
        "sim",
        "sim adapter: RobotPlayer.observe / DrillRobot.play",
        "every 5 ms sync period: camera.sample + deliver (200 Hz, 10 ms late),\n"
        "arm.observe() -> q, qd, and the contacts of the last sync period",
        5.0,
        10.6,
        7.6,
        1.0,
    ),
    (
        "agent",
        "robot",
        "RobotAgent.step(Sensed, rng, until_s)",
        "contacts: the opponent struck -> a fresh track; the blade struck -> done",
        5.0,
        9.15,
        7.6,
        0.8,
    ),
    (
        "tracker",
        "robot",
        "BallTracker.update / predict_crossings",
        "EKF on position, velocity and spin: one compiled (numba) step per detection;\n"
        "sigma points (filterpy) in one flight past all hitting planes; decide once\n"
        "legal, sharp and <= 0.7 s ahead, re-plan every 20 ms: a decision at t takes\n"
        "effect at t + 20 ms",
        5.0,
        7.7,
        7.6,
        1.2,
    ),
    (
        "select",
        "strategy",
        "strategy.selection.select_action",
        "candidate returns, best expected\nreward first (up to 40); gives up\n"
        "after 5 late / position-limit refusals",
        3.05,
        5.85,
        4.3,
        1.2,
    ),
    (
        "striker",
        "robot",
        "Striker.plan_stroke",
        "shot -> racket_for -> RacketIK (OSQP)\n-> Ruckig -> torque and table checks;\n"
        "search +10 ms, each further check +5 ms\n(no shot: 2 ms), from the arm's state then",
        7.5,
        5.85,
        3.6,
        1.2,
    ),
    (
        "servo",
        "robot",
        "JointServo.setpoints",
        "one row per 1 ms tick up to until_s: position, velocity,\n"
        "feed-forward torque (inverse dynamics), stiffness, damping",
        5.0,
        4.05,
        7.6,
        1.0,
    ),
    (
        "arm",
        "sim",
        "RobotInterface.follow -> TableWorld.schedule_ctrl",
        "ctrl rows of 2 physics steps each; the chosen return goes to the referee",
        5.0,
        2.6,
        7.6,
        0.8,
    ),
    (
        "world",
        "sim",
        "TableWorld.step(sync_steps)",
        "10 steps of 0.5 ms, one chunk in C where no impact is possible, else one by one;\n"
        "MuJoCo's actuators apply the PD law inside mj_step: ctrl - K q - D qd",
        5.0,
        1.2,
        7.6,
        1.0,
    ),
]


def main() -> None:
    fig = Figure(figsize=(10, 9.6))
    ax = fig.subplots()
    ax.set_xlim(0.0, 10.0)
    ax.set_ylim(0.2, 11.3)
    ax.axis("off")
    where = {}
    for key, layer, title, detail, x, y, w, h in BOXES:
        ax.add_patch(
            FancyBboxPatch(
                (x - w / 2, y - h / 2),
                w,
                h,
                boxstyle="round,pad=0.02,rounding_size=0.12",
                facecolor=LAYER_COLOURS[layer],
                edgecolor="#444444",
            )
        )
        ax.text(x, y + h / 2 - 0.19, title, ha="center", va="center", fontsize=10.5, weight="bold")
        ax.text(x, y - 0.11, detail, ha="center", va="center", fontsize=8.5)
        where[key] = (x, y, w, h)

    def arrow(a, b, label="", start=None, end=None, rad=0.0, label_xy=None):
        xa, ya, _, ha = where[a]
        xb, yb, _, hb = where[b]
        p = start or (xa, ya - ha / 2)
        q = end or (xb, yb + hb / 2)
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
    arrow("tracker", "select", "state, hitting point", start=(3.05, 7.1), end=(3.05, 6.45))
    arrow("select", "striker", "", start=(5.2, 6.05), end=(5.7, 6.05))
    arrow("striker", "select", "", start=(5.7, 5.65), end=(5.2, 5.65))
    ax.text(5.45, 6.6, "feasible(candidate)?", ha="center", fontsize=8.5, style="italic")
    ax.text(5.45, 5.05, "Stroke | Refusal", ha="center", fontsize=8.5, style="italic")
    arrow("striker", "servo", "the chosen Stroke", start=(7.5, 5.25), end=(7.5, 4.55))
    arrow("servo", "arm", "Command(setpoints, chosen)")
    arrow("arm", "world")
    # Back to the top: the next sync period.
    ax.plot([1.2, 0.35, 0.35], [1.2, 1.2, 10.6], color="#888888", linestyle="--", linewidth=1.2)
    ax.add_patch(
        FancyArrowPatch(
            (0.35, 10.6), (1.2, 10.6), arrowstyle="-|>", mutation_scale=14, color="#888888"
        )
    )
    ax.text(
        0.15,
        6.0,
        "next sync period (5 ms)",
        rotation=90,
        fontsize=8.5,
        color="#666666",
        va="center",
    )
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
        0.38,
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
