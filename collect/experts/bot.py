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
from pomdp_datasets.errors import BadInputError

# Levels the bot does not solve, measured by benchmarks/bot_check.py (MiniGrid 3.2.0): the reason and the
# bot's success on 1,000 seeds. Naming one with --expert bot is refused in one line.
BOT_REFUSED: dict[str, str] = {}


class BotExpert:
    """MiniGrid's ``BabyAIBot`` on a BabyAI level.

    Args:
        task: A BabyAI level (our name or its gymnasium id).

    Raises:
        BadInputError: An unknown task, a MiniGrid task (the bot reads a BabyAI instruction), or a level
            the bot is measured to fail on (:data:`BOT_REFUSED`).
    """

    name = "bot"

    def __init__(self, task: str):
        spec = get_task(task)
        if spec.suite != "babyai":
            raise BadInputError(
                f"the bot expert serves BabyAI levels only; {spec.env_id} has no BabyAI instruction: "
                "use --expert dp"
            )
        if spec.env_id in BOT_REFUSED:
            raise BadInputError(f"the bot expert does not serve {spec.env_id}: {BOT_REFUSED[spec.env_id]}")
        self.task = spec.name
        self._bot = None
        self._grid = None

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
