"""Example 2: learn a reward from demonstrations, then choose returns with it.

Synthesises demonstrations of seven players whose true reward is known (the
Expert plays the strategy the paper found), learns reward weights with the
three IRL methods, prints how well each learned reward agrees with the
Expert's true one, and picks the Expert-like return for a few states with
and without execution noise.

    python examples/02_learn_and_choose.py
"""

from __future__ import annotations

import numpy as np

from strategy.demos import rallies_of
from strategy.features import NON_TERMINAL, features
from strategy.irl import learn
from strategy.selection import ExecutionNoise, select_action
from strategy.synthetic import (
    hitting_points,
    paper_like_players,
    random_candidates,
    random_states,
    synthesise,
)


def main() -> None:
    rng = np.random.default_rng(0)
    players, expert = paper_like_players(rng)
    demos = synthesise(players, expert, 150, rng)
    rallies = rallies_of(demos)
    print(f"{len(demos)} strokes in {len(rallies)} rallies of {len(players)} players")

    states = random_states(2000, rng)
    f = features(states, random_candidates(hitting_points(states), 1, rng))[:, NON_TERMINAL]
    truth = f @ expert.weights.vector[NON_TERMINAL]
    learned = {}
    for method in ("mmg", "mms", "re"):
        w = learn(rallies, expert.name, method)
        learned[method] = w
        r = np.corrcoef(f @ w.vector[NON_TERMINAL], truth)[0, 1]
        print(f"{method.upper()}: correlation with the Expert's true reward {r:+.2f}")

    print("\nreturns chosen with the RE reward (target x, y in m; speed in m/s):")
    noise = ExecutionNoise(target_sigma_m=(0.15, 0.15), speed_sigma_mps=0.5)
    for i in range(3):
        s = states.take([i])
        hit = hitting_points(s)[0]
        exact = select_action(s, learned["re"], hit)
        careful = select_action(s, learned["re"], hit, noise=noise)
        if exact is None or careful is None:
            print("  no feasible return")
            continue
        ox, oy = s.opponent_xy_m[0]
        print(
            f"  opponent at ({ox:+.2f}, {oy:+.2f}): aim {exact.action.target_xy_m[0].round(2)} "
            f"at {exact.action.speed_mps[0]:.0f}; with 15 cm scatter "
            f"{careful.action.target_xy_m[0].round(2)} (lands in {careful.p_in:.0%})"
        )


if __name__ == "__main__":
    main()
