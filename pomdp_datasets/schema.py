"""The episode schema: every feature of a pomdp-il dataset, described once.

A dataset row is one environment step, in LeRobot v3 terms a frame. The learner's input is the
egocentric 7x7 view and the agent's direction; the expert's input, the full state, is stored too under
LeRobot's key for privileged state, ``observation.environment_state``.
"""

from collections.abc import Sequence

VIEW_SIZE = 7
GRID_CHANNELS = 3  # MiniGrid's (object, color, state) encoding
AGENT_STATE_SIZE = 6  # agent x, agent y, agent direction, carried (object, color, state)
NUM_ACTIONS = 7  # MiniGrid's Actions enum: left, right, forward, pickup, drop, toggle, done
FPS = 10  # MiniGrid has no clock; timestamps count steps at this nominal rate.
CODEBASE_VERSION = "v3.0"

GRID = "observation.grid"
DIRECTION = "observation.direction"
ENV_STATE = "observation.environment_state"
ACTION = "action"
REWARD = "next.reward"
DONE = "next.done"
SUCCESS = "next.success"
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def env_state_size(grid_width: int, grid_height: int, hidden: int = 0) -> int:
    """Length of the flat full-state vector for a grid of this size with ``hidden`` hidden entries."""
    return grid_width * grid_height * GRID_CHANNELS + AGENT_STATE_SIZE + hidden


def episode_features(grid_width: int, grid_height: int, hidden: Sequence[str] = ()) -> dict[str, dict]:
    """LeRobot ``features`` for a task whose full grid is ``grid_width`` x ``grid_height``.

    ``observation.grid`` is a plain uint8 array, not an image: LeRobot treats image dtypes and
    ``observation.image*`` keys as cameras and would decode them per item. ``observation.environment_state``
    records its layout in ``names`` (:meth:`pomdp_datasets.env_state.StateLayout.feature_names`): every
    entry's name, or null for a square grid with nothing hidden, as before layouts were recorded.

    Args:
        grid_width: The full grid's width.
        grid_height: Its height.
        hidden: The names of the task's hidden entries (:mod:`collect.full_state`), after the agent's.

    Returns:
        The ``features`` mapping of ``meta/info.json``, in column order.
    """
    from pomdp_datasets.env_state import StateLayout  # it reads this module's sizes

    layout = StateLayout.for_grid(grid_width, grid_height, hidden)
    scalar = {"shape": [1], "names": None}
    return {
        GRID: {
            "dtype": "uint8",
            "shape": [VIEW_SIZE, VIEW_SIZE, GRID_CHANNELS],
            "names": ["x", "y", "channel"],
        },
        DIRECTION: {"dtype": "int64", **scalar},
        ENV_STATE: {
            "dtype": "uint8",
            "shape": [layout.size],
            "names": layout.feature_names(),
        },
        ACTION: {"dtype": "int64", **scalar},
        REWARD: {"dtype": "float32", **scalar},
        DONE: {"dtype": "bool", **scalar},
        SUCCESS: {"dtype": "bool", **scalar},
        "timestamp": {"dtype": "float32", **scalar},
        "frame_index": {"dtype": "int64", **scalar},
        "episode_index": {"dtype": "int64", **scalar},
        "index": {"dtype": "int64", **scalar},
        "task_index": {"dtype": "int64", **scalar},
    }
