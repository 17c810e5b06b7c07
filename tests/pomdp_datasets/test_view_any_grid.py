"""The viewer draws stored steps of any MiniGrid grid from the layout its dataset records."""

import numpy as np
import pytest

from pomdp_datasets import view
from pomdp_datasets.errors import PomdpError
from tests.fixtures.minigrid_ids import make, random_batch, write

# 7x3 and 12x6 grids, a square one with hidden entries after the agent's (its length is no square's).
ENV_IDS = ("MiniGrid-KeyCorridorS3R1-v0", "MiniGrid-RedBlueDoors-6x6-v0", "MiniGrid-Fetch-5x5-N2-v0")


@pytest.mark.parametrize("env_id", ENV_IDS, ids=lambda i: i.removeprefix("MiniGrid-").removesuffix("-v0"))
def test_every_stored_step_of_any_grid_draws_the_envs_own_pixels(env_id, tmp_path):
    batch = random_batch(env_id, seeds=range(2), steps=15)
    folder = write(tmp_path / "ds", batch, env_id)
    env = make(env_id)
    for index, seed in enumerate(batch.seeds):
        episode = view.read_episode(folder, index)
        assert episode.layout.width == env.unwrapped.width and episode.layout.height == env.unwrapped.height
        env.reset(seed=int(seed))
        for t in range(len(episode)):
            state, grid = episode.env_state[t], episode.grid[t]
            full = view.full_render(state, grid, 8, layout=episode.layout)
            assert np.array_equal(full, env.unwrapped.get_frame(highlight=True, tile_size=8)), (index, t)
            env.step(int(episode.action[t]))
        with pytest.raises(PomdpError, match="has no known grid"):  # the layout is read, not guessed
            view.full_render(episode.env_state[0], episode.grid[0], 8)
    path = view.write_picture(view.read_episode(folder, 1), tmp_path / "episode.gif")
    assert path.read_bytes()[:6] == b"GIF89a"
