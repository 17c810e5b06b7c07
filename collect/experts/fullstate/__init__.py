"""A generic optimal full-state expert for deterministic MiniGrid tasks.

``model`` holds MiniGrid's step over a compact state, ``goals`` each env class's end of episode,
``search`` the A* that finds shortest solutions, ``planner`` the per-episode planner the DP expert uses.
"""

from collect.experts.fullstate.goals import RULES, served_class
from collect.experts.fullstate.planner import FullStatePlanner

__all__ = ["RULES", "FullStatePlanner", "served_class"]
