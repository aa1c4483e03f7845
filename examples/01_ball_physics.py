"""Example 1: the same ball in the shared model and in MuJoCo, with and without spin.

Launches a topspin, a flat and a backspin ball from the robot's end towards the
opponent's court, prints where each one bounces in MuJoCo and in the model
alone, and its speed along the table before and after the bounce. Topspin
keeps more of it. At this shallow incidence the flat and the backspin ball
slide through the whole impact, so Coulomb friction takes the same speed from
both; at steeper incidence (see tests/core/test_ball_model.py) the flat ball reaches
rolling and the backspin ball leaves slower. With ``--png PATH`` it also saves a
picture of the world at the end of the last flight.

    MUJOCO_GL=egl python examples/01_ball_physics.py --png /tmp/world.png
"""

from __future__ import annotations

import argparse

from robot_tt.core.ball import BallState, propagate
from sim.world import TableWorld


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--png", help="save a picture of the world here")
    args = parser.parse_args()

    world = TableWorld()
    for name, spin_y in (("topspin", 100.0), ("flat", 0.0), ("backspin", -100.0)):
        state = BallState([-1.3, 0.0, 0.3], [5.0, 0.0, 1.8], [0.0, spin_y, 0.0])
        world.launch_ball(state)
        start = world.time_s
        world.run_until(0.8)
        model = propagate(state, 0.8)
        print(f"{name:>8}: spin {spin_y:+.0f} rad/s about y")
        for sim_event, model_event in zip(world.events, model.events, strict=False):
            x_sim, x_model = sim_event.position_world_m[0], model_event.position_world_m[0]
            print(
                f"          {sim_event.surface.value:<15} t = {sim_event.time_s - start:.3f} s  "
                f"x = {x_sim:+.3f} m (model {x_model:+.3f} m)  "
                f"vx {sim_event.velocity_in_world_mps[0]:+.2f} -> "
                f"{sim_event.velocity_out_world_mps[0]:+.2f} m/s"
            )
    if args.png:
        from sim.render import Snapshotter

        print("saved", Snapshotter(world).save_png(args.png))


if __name__ == "__main__":
    main()
