"""A generic optimal full-state expert for deterministic MiniGrid tasks.

``model`` holds MiniGrid's step over a compact state, ``goals`` each env class's end of episode,
``search`` the A* that finds shortest solutions, ``planner`` the per-episode planner the DP expert uses.
"""

from collect.experts.fullstate.planner import FullStatePlanner
from collect.experts.fullstate.rules import RULES, served_class

__all__ = ["RULES", "FullStatePlanner", "served_class"]
