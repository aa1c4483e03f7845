"""Example 6: the robot's strategy as a Gymnasium environment, played by two policies.

``RobotTT-Strategy-v0`` (registered by importing ``sim.gym_env``) hands the robot's
choice of return to a policy: an episode is one point against the scripted
opponent in the MuJoCo world, a step one return (where it should bounce and how
fast), the reward +1 or -1 when the point ends. Here a random policy and the
shipped ``mms`` weights' greedy policy (``sim.gym_env.WeightsPolicy``: what the
robot itself would try first) play the same points: the same seeds, so the same
serves and the same draws until their choices differ.

    python examples/06_gym_policy.py [--points 10] [--opponent competitive] [--seed 0]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import sim.gym_env  # registers RobotTT-Strategy-v0
from sim.evaluate import wilson_interval


def play(env: gym.Env, policy: Callable[[np.ndarray], np.ndarray], points: int, seed: int) -> None:
    won = returns = planned = 0
    for k in range(points):
        observation, _ = env.reset(seed=seed + k)
        done = False
        while not done:
            observation, reward, terminated, truncated, info = env.step(policy(observation))
            returns += 1
            planned += info["planned"] is not None
            done = terminated or truncated
        won += reward > 0
    lo, hi = wilson_interval(won, points)
    print(
        f"won {won} of {points} points (95 % interval {100 * lo:.0f} to {100 * hi:.0f} %); "
        f"{returns} returns asked for, {planned} of them planned"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=10)
    parser.add_argument("--opponent", default="competitive")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    env = gym.make(sim.gym_env.ENV_ID, opponent=args.opponent)
    env.action_space.seed(args.seed)
    print("random returns:   ", end="")
    play(env, lambda _: env.action_space.sample(), args.points, args.seed)
    print("mms weights' pick: ", end="")
    play(env, sim.gym_env.WeightsPolicy("mms"), args.points, args.seed)
    env.close()


if __name__ == "__main__":
    main()
