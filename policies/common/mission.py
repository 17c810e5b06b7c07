"""The mission encoder: MiniGrid's mission string -> token ids -> word embeddings -> GRU -> mission vector.

Its settings are :class:`~policies.common.configuration_mission.MissionConfig` (``config.mission``). A batch
gives the mission either as token ids, ``observation.language.tokens`` (B, L) (LeRobot's key; what
``pomdp train``'s samplers gather from a per-task table, :func:`token_table`), or as text, ``task``: a str
(every row) or a list of B str, as LeRobot's language policies read it (lerobot-train's items, lerobot-eval's
``task_description``, ``pomdp eval``'s ``obs["mission"]``). Text is tokenized here, each distinct mission
once (a cache), so a rollout pays for it once per mission, not per step.

The vector conditions the view features in :class:`~policies.common.blocks.StepEncoder`: FiLM on the maps
of each of the CNN's two convolutions.
"""

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from .configuration_mission import SPECIAL_TOKENS, MissionConfig, mission_words

TASK = "task"
TASK_TOKENS = "observation.language.tokens"  # lerobot.utils.constants.OBS_LANGUAGE_TOKENS
PAD, UNK = 0, 1


class Tokenizer:
    """Word -> id by the vocabulary: 0 pads, 1 is ``<unk>``, the vocabulary's words from 2."""

    def __init__(self, vocabulary: Sequence[str]):
        self.ids = {word: i for i, word in enumerate(vocabulary, start=len(SPECIAL_TOKENS))}
        self.size = len(SPECIAL_TOKENS) + len(self.ids)
        self._cache: dict[str, list[int]] = {}

    def encode(self, mission: str) -> list[int]:
        """A mission's token ids; a mission with no words is one ``<unk>``, so every mission has a token."""
        ids = self._cache.get(mission)
        if ids is None:
            ids = [self.ids.get(word, UNK) for word in mission_words(mission)] or [UNK]
            self._cache[mission] = ids
        return ids

    def __call__(self, missions: Sequence[str], device: torch.device | str = "cpu") -> Tensor:
        """(B, L) int64 token ids, right-padded with 0 to the longest mission."""
        rows = [self.encode(str(mission)) for mission in missions]
        out = torch.full((len(rows), max(map(len, rows))), PAD, dtype=torch.long)
        for i, ids in enumerate(rows):
            out[i, : len(ids)] = torch.tensor(ids)
        return out.to(device)


def token_table(config: MissionConfig, tasks: Sequence[str]) -> Tensor:
    """The token ids of a dataset's tasks, row ``i`` = task index ``i``: (num_tasks, L) int64."""
    return Tokenizer(config.vocabulary)(tasks)


class MissionEncoder(nn.Module):
    """Token ids (B, L) -> mission vectors (B, ``hidden_dim``): embeddings, a GRU, its state at the last
    word of each mission (padding after it never reaches it)."""

    def __init__(self, config: MissionConfig):
        super().__init__()
        self.tokenizer = Tokenizer(config.vocabulary)
        self.embed = nn.Embedding(self.tokenizer.size, config.word_dim, padding_idx=PAD)
        self.gru = nn.GRU(config.word_dim, config.hidden_dim, batch_first=True)
        self.out_dim = config.hidden_dim
        self._known: dict[str, Tensor] = {}  # mission text -> its vector, out of training
        self._known_for: tuple[int, ...] = ()  # the parameters' versions they were encoded with

    def forward(self, tokens: Tensor) -> Tensor:
        tokens = tokens.long()
        lengths = (tokens != PAD).sum(1).clamp(min=1)  # (B,)
        hidden, _ = self.gru(self.embed(tokens))  # (B, L, H)
        return hidden[torch.arange(tokens.shape[0], device=tokens.device), lengths - 1]

    def batch_tokens(self, batch: dict, rows: int, device: torch.device) -> Tensor:
        """The batch's mission token ids (B, L): its ``observation.language.tokens``, else its ``task``.

        Raises:
            ValueError: If the batch has neither, or a ``task`` list of the wrong length.
        """
        if TASK_TOKENS in batch:
            return torch.as_tensor(batch[TASK_TOKENS]).to(device)
        task = batch.get(TASK)
        if task is None:
            raise ValueError(
                f"this policy reads the mission: give the batch a {TASK!r} (a str, or a list of one str per "
                f"row) or {TASK_TOKENS!r}; got {sorted(batch)}"
            )
        missions = [task] * rows if isinstance(task, str) else list(task)
        if len(missions) != rows:
            raise ValueError(f"{TASK!r} must hold one mission per row ({rows}), got {len(missions)}")
        return self.tokenizer(missions, device)

    def encode_batch(self, batch: dict, rows: int, device: torch.device) -> Tensor:
        """The mission vector of every row of a batch: (B, ``hidden_dim``).

        Out of training and of autograd, missions given as text are encoded once each and kept while the
        weights stay as they are (a rollout asks for the same few every step)."""
        task = batch.get(TASK)
        if self.training or torch.is_grad_enabled() or TASK_TOKENS in batch or task is None:
            return self(self.batch_tokens(batch, rows, device))
        # Every in-place change of a parameter (an optimizer step, load_state_dict) bumps its version.
        weights = tuple(param._version for param in self.parameters())
        if weights != self._known_for:
            self._known, self._known_for = {}, weights
        missions = [task] * rows if isinstance(task, str) else list(task)
        new = [m for m in dict.fromkeys(missions) if m not in self._known]
        if new:
            vectors = self(self.batch_tokens({TASK: new}, len(new), device))
            self._known.update(zip(new, vectors, strict=True))
        if len(missions) != rows:
            raise ValueError(f"{TASK!r} must hold one mission per row ({rows}), got {len(missions)}")
        return torch.stack([self._known[m] for m in missions]).to(device)


class FiLM(nn.Module):
    """A per-channel scale and shift from the mission vector: x (N, C, H, W) * (1 + gamma) + beta.

    ``1 + gamma``: a mission vector of zeros leaves the features as they are.
    """

    def __init__(self, mission_dim: int, channels: int):
        super().__init__()
        self.linear = nn.Linear(mission_dim, 2 * channels)

    def forward(self, x: Tensor, mission: Tensor) -> Tensor:
        """x (N, C, H, W) and mission (N, M) -> (N, C, H, W)."""
        gamma, beta = self.linear(mission)[..., None, None].chunk(2, dim=1)
        return x * (1 + gamma) + beta
