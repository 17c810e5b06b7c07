"""The batch contract every pomdp policy reads, and the one parser that enforces it.

Both producers, ``lerobot-train`` (``LeRobotDataset`` with ``delta_timestamps`` from the config's
``*_delta_indices``) and ``pomdp train``'s fast loader, hand ``forward`` a dict with these keys (``B``
batch, ``T`` time; other keys are ignored):

- ``observation.grid`` uint8 (any int): ``(B, 7, 7, 3)`` one step, or ``(B, T, 7, 7, 3)``.
- ``observation.direction`` int: ``(B,)``/``(B, 1)`` one step, or ``(B, T)``/``(B, T, 1)``.
- ``observation.grid_is_pad`` bool ``(B, T)``, optional: True = padding (LeRobot's ``{key}_is_pad``);
  absent = no padding.
- ``action`` int: ``(B,)``/``(B, 1)`` = the target of each row's last non-pad step; ``(B, T)``/
  ``(B, T, 1)`` = one target per step.
- ``action_is_pad`` bool ``(B, T)``, optional, with per-step targets.
- ``timestamp`` float ``(B,)``/``(B, 1)``, optional, read by the transformer only: LeRobot's timestamp of
  each row's last non-pad step.
- ``task`` (a str for every row, or a list of B str) or ``observation.language.tokens`` int (B, L): the
  mission of each row, read only by a policy with a mission encoder (``config.mission``,
  policies/common/mission.py); ``pomdp train``'s samplers give the token ids, LeRobot the text.
- ``observation.environment_state`` (any int or float holding integers), optional and privileged: read
  only by ``forward``'s belief loss, never to choose an action. ``(B, T, S)`` one full state per step, or
  ``(B, S)`` the state of each row's last non-pad step (with a single target per row).

Padding. A row's non-pad steps must be contiguous; padding may sit at the start (a lerobot-train window
reaching before the episode start: LeRobot repeats the first frame there and flags it), at the end (whole
episodes of different lengths padded to ``T``), or both. Each row is shifted so that its first non-pad step
sits at ``t = 0`` (:func:`parse_batch`), and that step is taken as the episode's first step: the frame stack
zero-pads before it, the LSTM starts there from zero state, the transformer attends from there on. Padded
steps never reach a real step's output and never count in the loss.

Episode step index. Whole episodes start at step 0. A lerobot-train window that lies inside an episode (no
padding) starts mid-episode: the models then see a truncated history (the LSTM starts from zero state at
the window start). The transformer reads ``timestamp`` (``round(timestamp * fps)`` is the episode step of
the last non-pad step) so its positional encoding still uses the true step index; without it, ``t = 0`` is
episode step 0.

Targets. Per-step targets count where neither the observation nor the action is padding; the loss is the
cross-entropy averaged over all counted steps of the batch. A single target ``(B,)``/``(B, 1)`` belongs to
each row's last non-pad step (lerobot-train's frame stack: ``observation_delta_indices = [-4..0]``,
``action_delta_indices = None``). Note that LeRobot's own batch step unsqueezes a 1-D action to ``(1, B)``:
give ``(B, 1)`` when a batch goes through the preprocessor.
"""

from collections.abc import Callable
from dataclasses import dataclass

import torch
from torch import Tensor

from pomdp_datasets.schema import ACTION, DIRECTION, ENV_STATE, GRID, GRID_CHANNELS, VIEW_SIZE

GRID_IS_PAD = f"{GRID}_is_pad"
ACTION_IS_PAD = f"{ACTION}_is_pad"
TIMESTAMP = "timestamp"
VIEW_SHAPE = (VIEW_SIZE, VIEW_SIZE, GRID_CHANNELS)


@dataclass(frozen=True)
class StepBatch:
    """A parsed batch: every row left-aligned, its non-pad steps at ``t < lengths``."""

    grid: Tensor  # (B, T, 7, 7, 3) long
    direction: Tensor  # (B, T) long
    lengths: Tensor  # (B,) long, >= 1
    first_step: Tensor  # (B,) long: episode step index of t = 0
    shift: Tensor  # (B,) long: leading pad steps removed from each row
    target: Tensor | None  # (B, T) long, or None without actions
    target_mask: Tensor | None  # (B, T) bool: steps that count in the loss
    last_only: bool  # the only target of each row is its last non-pad step
    state: Tensor | None = (
        None  # (B, T, S) long full states, or (B, 1, S): the last step's; None unless asked
    )
    mission: Tensor | None = None  # (B, M) each row's mission vector; None for a mission-blind policy

    def target_state(self) -> Tensor:
        """The full state at each target: (B, T, S) with per-step targets, (B, 1, S) with ``last_only``.

        Raises:
            ValueError: If the batch holds no state, or one state per row for per-step targets.
        """
        if self.state is None:
            raise ValueError(f"the belief loss needs {ENV_STATE} in the batch")
        if self.last_only:
            if self.state.shape[1] == 1:
                return self.state
            return gather_steps(self.state, (self.lengths - 1)[:, None])
        if self.state.shape[1] != self.grid.shape[1]:
            raise ValueError(f"per-step targets need {ENV_STATE} of every step, (B, T, S)")
        return self.state

    @property
    def valid(self) -> Tensor:
        """(B, T) bool: True on non-pad steps."""
        steps = torch.arange(self.grid.shape[1], device=self.grid.device)
        return steps[None, :] < self.lengths[:, None]

    def unalign(self, x: Tensor) -> Tensor:
        """Undo the left shift on a (B, T, ...) tensor, back to the caller's time layout."""
        if not bool(self.shift.any()):
            return x
        return _roll_rows(x, -self.shift)


def _roll_rows(x: Tensor, shift: Tensor) -> Tensor:
    """Row b of the result is row b of x moved ``shift[b]`` steps towards t = 0 (cyclically)."""
    b, t = x.shape[:2]
    index = (torch.arange(t, device=x.device)[None, :] + shift[:, None]) % t  # (B, T)
    index = index.view(b, t, *([1] * (x.dim() - 2))).expand_as(x)
    return x.gather(1, index)


def gather_steps(x: Tensor, index: Tensor) -> Tensor:
    """Pick steps per row: x (B, T, ...) and index (B, S) -> (B, S, ...)."""
    rows = torch.arange(x.shape[0], device=x.device).view(-1, *([1] * (index.dim() - 1)))
    return x[rows, index]


def _time_major(x: Tensor, b: int, t: int, name: str) -> Tensor:
    """(B,), (B, 1), (B, T) or (B, T, 1) -> (B, T)."""
    x = torch.as_tensor(x)
    if x.numel() != b * t or x.shape[0] != b:
        raise ValueError(f"{name} must hold one value per step, shape ({b}, {t}); got {tuple(x.shape)}")
    return x.reshape(b, t)


def parse_batch(batch: dict[str, Tensor], fps: float | None = None, state: bool = False) -> StepBatch:
    """Parse a batch that follows the contract in this module's docstring.

    Args:
        batch: The batch; only the contract's keys are read.
        fps: Frames per second of the dataset, to read ``timestamp`` as an episode step index; None
            ignores ``timestamp`` (every row's first non-pad step is episode step 0).
        state: Also read ``observation.environment_state`` (it must be there).

    Returns:
        The left-aligned :class:`StepBatch`.

    Raises:
        ValueError: On a shape outside the contract, a row with no observation, or padding that is not
            contiguous.
    """
    grid = _parse_grid(batch[GRID])
    b, t = grid.shape[:2]
    device = grid.device
    direction = _time_major(batch[DIRECTION], b, t, DIRECTION)
    pad = batch.get(GRID_IS_PAD)
    pad = _time_major(pad, b, t, GRID_IS_PAD).bool() if pad is not None else None
    shift, lengths = _row_spans(pad, b, t, device)
    align = _aligner(shift)
    grid, direction = align(grid.long()), align(direction.long())
    target, target_mask, last_only = None, None, False
    if ACTION in batch:
        target, target_mask, last_only = _parse_targets(batch, lengths, t, align, device)
    first_step = _first_step(batch, fps, lengths, device)
    full_state = _parse_state(batch, b, t, align) if state else None
    return StepBatch(grid, direction, lengths, first_step, shift, target, target_mask, last_only, full_state)


def _parse_grid(grid: Tensor) -> Tensor:
    """``observation.grid`` as (B, T, 7, 7, 3)."""
    grid = torch.as_tensor(grid)
    if grid.dim() == 4:
        grid = grid.unsqueeze(1)  # (B, 7, 7, 3) -> (B, 1, 7, 7, 3)
    if grid.dim() != 5 or tuple(grid.shape[2:]) != VIEW_SHAPE:
        raise ValueError(f"{GRID} must be (B, 7, 7, 3) or (B, T, 7, 7, 3); got {tuple(grid.shape)}")
    return grid


def _row_spans(pad: Tensor | None, b: int, t: int, device: torch.device) -> tuple[Tensor, Tensor]:
    """Each row's leading pad steps (``shift``) and non-pad steps (``lengths``), both (B,), from ``pad``
    (B, T) bool or None (no padding)."""
    if pad is None:
        shift = torch.zeros(b, dtype=torch.long, device=device)
        return shift, torch.full((b,), t, dtype=torch.long, device=device)
    steps = torch.arange(t, device=device)
    valid = ~pad
    lengths = valid.sum(1)
    if not bool((lengths > 0).all()):
        raise ValueError(f"every row needs at least one non-pad step; got lengths {lengths.tolist()}")
    shift = valid.int().argmax(1)  # first non-pad step
    contiguous = (steps[None, :] >= shift[:, None]) & (steps[None, :] < (shift + lengths)[:, None])
    if not torch.equal(contiguous, valid):
        raise ValueError(f"{GRID_IS_PAD} must pad only before and after a row's steps; got {pad.tolist()}")
    return shift, lengths


def _aligner(shift: Tensor) -> Callable[[Tensor], Tensor]:
    """Left-aligns a (B, T, ...) tensor's rows by ``shift``; the identity when no row is shifted."""
    if not bool(shift.any()):
        return lambda x: x
    return lambda x: _roll_rows(x, shift)


def _parse_targets(
    batch: dict[str, Tensor], lengths: Tensor, t: int, align: Callable[[Tensor], Tensor], device: torch.device
) -> tuple[Tensor, Tensor, bool]:
    """``target`` (B, T), ``target_mask`` (B, T) and ``last_only`` of the batch's ``action``."""
    b = lengths.shape[0]
    action = _action_columns(batch[ACTION], b, t, device)
    steps = torch.arange(t, device=device)
    valid = steps[None, :] < lengths[:, None]
    if action.shape[1] == t and t > 1:
        action_pad = batch.get(ACTION_IS_PAD)
        target_mask = valid
        if action_pad is not None:
            target_mask = valid & ~align(_time_major(action_pad, b, t, ACTION_IS_PAD).bool().to(device))
        return align(action.long()), target_mask, False
    last = (lengths - 1)[:, None]
    target = torch.zeros(b, t, dtype=torch.long, device=device).scatter(1, last, action.long())
    return target, steps[None, :] == last, True


def _action_columns(action: Tensor, b: int, t: int, device: torch.device) -> Tensor:
    """``action`` as (B, 1) (one target per row) or (B, T) (one per step)."""
    action = torch.as_tensor(action).to(device)
    if action.dim() == 3 and action.shape[-1] == 1:
        action = action.squeeze(-1)  # (B, T, 1) -> (B, T)
    if action.dim() == 1:
        action = action.unsqueeze(1)  # (B,) -> (B, 1)
    if action.dim() != 2 or action.shape[0] != b or action.shape[1] not in (1, t):
        raise ValueError(f"{ACTION} must be (B,), (B, 1), (B, T) or (B, T, 1); got {tuple(action.shape)}")
    return action


def _first_step(batch: dict[str, Tensor], fps: float | None, lengths: Tensor, device: torch.device) -> Tensor:
    """(B,) the episode step index of each row's t = 0: from ``timestamp`` when ``fps`` is given, else 0."""
    if fps is None or TIMESTAMP not in batch:
        return torch.zeros(lengths.shape[0], dtype=torch.long, device=device)
    timestamp = torch.as_tensor(batch[TIMESTAMP]).to(device).reshape(lengths.shape[0])
    first_step = torch.round(timestamp.double() * fps).long() - (lengths - 1)
    if not bool((first_step >= 0).all()):
        raise ValueError(
            f"{TIMESTAMP} * fps is earlier than the number of steps before it: {timestamp.tolist()}"
        )
    return first_step


def _parse_state(batch: dict[str, Tensor], b: int, t: int, align) -> Tensor:
    """``observation.environment_state``: (B, T, S) aligned like the grid, or (B, 1, S) for the last step."""
    if ENV_STATE not in batch:
        raise ValueError(f"the belief loss needs {ENV_STATE} in the batch; got {sorted(batch)}")
    state = torch.as_tensor(batch[ENV_STATE])
    if state.is_floating_point():  # LeRobot's processors may hand integers over as floats
        state = state.round()
    state = state.long()
    if state.dim() == 2 and state.shape[0] == b:
        return state.unsqueeze(1)  # (B, S) -> (B, 1, S)
    if state.dim() == 3 and tuple(state.shape[:2]) == (b, t):
        return align(state)
    raise ValueError(f"{ENV_STATE} must be (B, S) or (B, T, S) with B={b}, T={t}; got {tuple(state.shape)}")


def parse_step(batch: dict[str, Tensor]) -> tuple[Tensor, Tensor]:
    """The current observation of a batch of environments, for ``select_action``.

    Returns:
        ``grid`` (B, 7, 7, 3) long and ``direction`` (B,) long.

    Raises:
        ValueError: If the grid is not one (B, 7, 7, 3) step.
    """
    grid = torch.as_tensor(batch[GRID])
    if grid.dim() != 4 or tuple(grid.shape[1:]) != VIEW_SHAPE:
        raise ValueError(f"select_action takes one step, {GRID} (B, 7, 7, 3); got {tuple(grid.shape)}")
    return grid.long(), _time_major(batch[DIRECTION], grid.shape[0], 1, DIRECTION)[:, 0].long()


def env_step_batch(obs: dict, step: int, fps: float, device: torch.device | str) -> dict:
    """The ``select_action`` batch of one step of B vector envs' observations (``image``, ``direction``,
    and where given ``mission``, B strings, which become the batch's ``task`` list).

    ``timestamp`` is ``step / fps`` for every row: the envs run in lockstep from a common reset.
    """
    b = obs["image"].shape[0]
    batch = {
        GRID: torch.from_numpy(obs["image"]).to(device),
        DIRECTION: torch.as_tensor(obs["direction"], dtype=torch.int64).reshape(b, 1).to(device),
        TIMESTAMP: torch.full((b, 1), step / fps, dtype=torch.float32, device=device),
    }
    if "mission" in obs:
        batch["task"] = [str(mission) for mission in obs["mission"]]
    return batch
