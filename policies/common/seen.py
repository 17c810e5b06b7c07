"""Which full-grid cells a step's view shows, and which its episode has shown so far.

A step's view (``observation.grid``: MiniGrid's egocentric ``agent_view_size`` square, the agent at the
middle of its last row, facing up) shows the cells MiniGrid found visible; the rest are encoded
``unseen``. With the agent's pose from the full state, each shown view cell is a cell of the full grid.
The belief loss uses this to ask for an entry only once the agent could have seen it
(``belief.seen_only``, policies/common/configuration_belief.py).
"""

import torch
from minigrid.core.constants import DIR_TO_VEC, OBJECT_TO_IDX
from torch import Tensor

from pomdp_datasets.env_state import StateLayout

DIRECTIONS = torch.tensor([[int(v) for v in vec] for vec in DIR_TO_VEC])  # direction -> (dx, dy)


def visible_cells(view: Tensor, state: Tensor, grid: tuple[int, int] | None = None) -> Tensor:
    """The full-grid cells each view shows: (..., V, V, 3) long, (..., S) long -> (..., W * H) bool.

    Cell ``x * H + y`` is cell ``(x, y)``, the order of the full state's grid entries. ``grid`` is the
    grid's ``(W, H)`` (``BeliefConfig.grid``); None: a square grid recovered from the state's length.

    Raises:
        ValueError: For states of no known layout (:class:`StateLayout`).
    """
    layout = StateLayout.of(state.shape[-1], grid)
    if not layout.known:
        raise ValueError(f"visible cells need a full state of known layout, not one of {layout.size}")
    width, height, size = layout.width, layout.height, view.shape[-2]
    pose = state[..., layout.grid_entries : layout.grid_entries + 3].long()
    x, y = pose[..., 0, None, None], pose[..., 1, None, None]
    forward_x, forward_y = DIRECTIONS.to(state.device)[pose[..., 2].clamp(0, 3)].unbind(-1)
    forward_x, forward_y = forward_x[..., None, None], forward_y[..., None, None]
    columns = torch.arange(size, device=state.device)
    ahead = (size - 1 - columns)[None, :]  # view cell (i, j) is size - 1 - j cells ahead of the agent
    right = (columns - size // 2)[:, None]  # and i - size // 2 cells to its right
    cell_x = x + ahead * forward_x - right * forward_y  # the right of (dx, dy) is (-dy, dx)
    cell_y = y + ahead * forward_y + right * forward_x
    inside = (cell_x >= 0) & (cell_x < width) & (cell_y >= 0) & (cell_y < height)
    shown = inside & (view[..., 0] != OBJECT_TO_IDX["unseen"])
    cells = torch.where(shown, cell_x * height + cell_y, layout.cells).flatten(-2)  # W*H: not a cell
    visible = torch.zeros((*cells.shape[:-1], layout.cells + 1), dtype=torch.bool, device=state.device)
    return visible.scatter(-1, cells, True)[..., :-1]


def seen_so_far(view: Tensor, state: Tensor, grid: tuple[int, int] | None = None) -> Tensor:
    """The cells shown at or before each step of whole episodes:
    (B, T, V, V, 3), (B, T, S) -> (B, T, cells) bool (``grid`` as :func:`visible_cells` takes it)."""
    return visible_cells(view, state, grid).long().cummax(1).values.bool()
