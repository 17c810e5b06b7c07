"""BabyAI's bot as an expert: MiniGrid's own ``BabyAIBot``, which plans only on the cells it has seen.

The bot keeps a mask of the cells the agent has seen and a stack of subgoals parsed from the level's
instruction; each step it updates the mask from the agent's view and replans, exploring where what it
needs is not yet in sight. It is the counterpart of ``dp``, which plans on the whole state and never
looks. It reads ``env.instrs``, so it serves BabyAI levels only.

The bot labels its own episodes: each ``act`` tells it that its previous suggestion was taken, so it is not
offered as the expert of a mixture in which a learner acts in between (a2d uses ``dp``).
"""

from minigrid.utils.baby_ai_bot import BabyAIBot

from collect.envs.registry import get_task
from collect.experts.fullstate.sequences import ONLY_THE_WINNABLE
from pomdp_datasets.errors import BadInputError

# Every level on which the bot failed a seed in benchmarks/babyai_check.py (MiniGrid 3.2.0, seeds from 0
# within a 160-240 s budget a level, 1,000 seeds on most): its success there and how it fails. Naming one
# with --expert bot is one line.
_USE_DP = "; use --expert dp"
_NO_EXPERT = "; no expert serves it"
_DEBUG = "which ends a Debug level's episode"
_LOST = "it asserts: 'nothing left to explore'"
BOT_REFUSED: dict[str, str] = {
    "BabyAI-KeyInBox-v0": "it solved 0 of 637 seeds (it asserts: it cannot plan a key in a box)" + _USE_DP,
    "BabyAI-MiniBossLevel-v0": "it solved 998 of 1000 seeds (1 ran out of its 100 steps, on 1 it raised)"
    + _NO_EXPERT,
    "BabyAI-OpenDoorsOrderN2Debug-v0": "it solved 352 of 1000 seeds" + ONLY_THE_WINNABLE,
    "BabyAI-OpenDoorsOrderN4Debug-v0": "it solved 322 of 1000 seeds" + ONLY_THE_WINNABLE,
    "BabyAI-PickupDistDebug-v0": f"it solved 990 of 1000 seeds (it picks up a distractor, {_DEBUG}; 2 of the "
    "10 no agent can win)" + _NO_EXPERT,
    "BabyAI-PutNextS5N2Carrying-v0": f"it solved 0 of 1000 seeds ({_LOST})" + _USE_DP,
    "BabyAI-PutNextS6N3Carrying-v0": f"it solved 0 of 518 seeds ({_LOST})" + _USE_DP,
    "BabyAI-PutNextS7N4Carrying-v0": f"it solved 0 of 237 seeds ({_LOST})" + _USE_DP,
    "BabyAI-SynthS5R2-v0": "it solved 964 of 1000 seeds (on the others it ran out of steps or raised)"
    + _NO_EXPERT,
    "BabyAI-UnlockPickupDist-v0": "it solved 999 of 1000 seeds (1 ran out of its 72 steps)" + _USE_DP,
}


class BotExpert:
    """MiniGrid's ``BabyAIBot`` on a BabyAI level.

    Args:
        task: A BabyAI level (our name or its gymnasium id).

    Raises:
        BadInputError: An unknown task, a MiniGrid task (the bot reads a BabyAI instruction), or a level
            the bot is measured to fail on (:data:`BOT_REFUSED`).
    """

    name = "bot"

    def __init__(self, task: str, _refuse: bool = True):
        spec = get_task(task)
        if spec.suite != "babyai":
            raise BadInputError(
                f"the bot expert serves BabyAI levels only; {spec.env_id} has no BabyAI instruction: "
                "use --expert dp"
            )
        if _refuse and spec.env_id in BOT_REFUSED:
            raise BadInputError(f"the bot expert does not serve {spec.env_id}: {BOT_REFUSED[spec.env_id]}")
        self.task = spec.name
        self._bot = None
        self._grid = None

    @classmethod
    def measuring(cls, task: str) -> "BotExpert":
        """The bot on any BabyAI level, refused ones too: what ``benchmarks/babyai_check.py`` measures."""
        return cls(task, _refuse=False)

    def params(self) -> dict:
        """JSON-able parameters recorded in the dataset manifest."""
        return {"task": self.task, "method": "minigrid.utils.baby_ai_bot.BabyAIBot (plans on the cells seen)"}

    def reset(self, env) -> None:
        """Start the bot on the episode ``env`` was just reset to (it has seen nothing yet)."""
        u = env.unwrapped
        self._bot, self._grid = BabyAIBot(u), u.grid

    def act(self, env) -> int:
        """The bot's next action: it first looks at the agent's view, then replans."""
        if env.unwrapped.grid is not self._grid:  # a reset we were not told about
            self.reset(env)
        return int(self._bot.replan())
