"""A generic optimal full-state expert for deterministic MiniGrid tasks.

``model`` holds MiniGrid's step over a compact state, ``goals`` each env class's end of episode,
``instructions`` a BabyAI level's single go to / pick up / open instruction, ``clauses`` and ``sequences``
put next and ``and`` / ``then`` / ``after`` (a search over the state and the instruction's progress),
``search`` the A* that finds shortest solutions, ``planner`` the per-episode planner the DP expert uses.
"""

from collect.experts.fullstate.planner import FullStatePlanner
from collect.experts.fullstate.rules import RULES, served_class

__all__ = ["RULES", "FullStatePlanner", "served_class"]
