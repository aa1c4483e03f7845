"""strategy: the table tennis strategy model of Muelling et al. (2014).

The paper's MDP (states, return actions), its reward features, reward weights
and the inverse reinforcement learning methods that learn them from
demonstrations. Pure numpy on top of the ``robot_tt`` core: no simulator, no
robot libraries.
"""

from __future__ import annotations


class StrategyError(Exception):
    """Root of every error raised by the ``strategy`` package."""


__all__ = ["StrategyError"]
