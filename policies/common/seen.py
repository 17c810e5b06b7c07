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


def visible_cells(view: Tensor, state: Tensor) -> Tensor:
    """The full-grid cells each view shows: (..., V, V, 3) long, (..., S) long -> (..., side * side) bool.

    Cell ``x * side + y`` is cell ``(x, y)``, the order of the full state's grid entries.

    Raises:
        ValueError: For states that are not a square grid's (:class:`StateLayout`).
    """
    layout = StateLayout.from_size(state.shape[-1])
    if layout.side is None:
        raise ValueError(f"visible cells need a square grid's full state, not one of {layout.size}")
    side, size = layout.side, view.shape[-2]
    pose = state[..., layout.grid_entries : layout.grid_entries + 3].long()
    x, y = pose[..., 0, None, None], pose[..., 1, None, None]
    forward_x, forward_y = DIRECTIONS.to(state.device)[pose[..., 2].clamp(0, 3)].unbind(-1)
    forward_x, forward_y = forward_x[..., None, None], forward_y[..., None, None]
    columns = torch.arange(size, device=state.device)
    ahead = (size - 1 - columns)[None, :]  # view cell (i, j) is size - 1 - j cells ahead of the agent
    right = (columns - size // 2)[:, None]  # and i - size // 2 cells to its right
    cell_x = x + ahead * forward_x - right * forward_y  # the right of (dx, dy) is (-dy, dx)
    cell_y = y + ahead * forward_y + right * forward_x
    inside = (cell_x >= 0) & (cell_x < side) & (cell_y >= 0) & (cell_y < side)
    shown = inside & (view[..., 0] != OBJECT_TO_IDX["unseen"])
    cells = torch.where(shown, cell_x * side + cell_y, side * side).flatten(-2)  # side*side: not a cell
    visible = torch.zeros((*cells.shape[:-1], side * side + 1), dtype=torch.bool, device=state.device)
    return visible.scatter(-1, cells, True)[..., :-1]


def seen_so_far(view: Tensor, state: Tensor) -> Tensor:
    """The cells shown at or before each step of whole episodes:
    (B, T, V, V, 3), (B, T, S) -> (B, T, cells) bool."""
    return visible_cells(view, state).long().cummax(1).values.bool()
