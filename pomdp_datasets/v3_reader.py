"""Read a version's episodes back into ``Episode`` arrays (for merging shards; training uses the loader)."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from pomdp_datasets import schema
from pomdp_datasets.episode import Episode
from pomdp_datasets.v3_writer import INFO_PATH, TASKS_PATH, column_to_numpy

EPISODE_COLUMNS = {
    "grid": schema.GRID,
    "direction": schema.DIRECTION,
    "env_state": schema.ENV_STATE,
    "action": schema.ACTION,
    "reward": schema.REWARD,
    "done": schema.DONE,
    "success": schema.SUCCESS,
}


def read_episodes(folder: Path, seeds: list[int]) -> list[Episode]:
    """Every episode of a dataset folder, in order, exactly as it was written.

    Args:
        folder: The dataset folder (LeRobot ``root``).
        seeds: The reset seed of each episode, from its manifest.
    """
    folder = Path(folder)
    features = json.loads((folder / INFO_PATH).read_text())["features"]
    files = sorted((folder / "data").rglob("*.parquet"))
    table = pa.concat_tables(pq.read_table(path) for path in files)
    columns = {
        key: column_to_numpy(table.column(key), features[key]["shape"])
        for key in (*EPISODE_COLUMNS.values(), "episode_index", "task_index")
    }
    tasks = pd.read_parquet(folder / TASKS_PATH)
    task_of = dict(zip(tasks["task_index"], tasks.index, strict=True))
    bounds = np.flatnonzero(np.diff(columns["episode_index"])) + 1
    starts = np.r_[0, bounds]
    ends = np.r_[bounds, len(columns["episode_index"])]
    if len(starts) != len(seeds):
        raise ValueError(f"{folder} holds {len(starts)} episodes but {len(seeds)} seeds were given")
    return [
        Episode(
            seed=seed,
            task=str(task_of[int(columns["task_index"][start])]),
            **{name: columns[key][start:end] for name, key in EPISODE_COLUMNS.items()},
        )
        for seed, start, end in zip(seeds, starts, ends, strict=True)
    ]
