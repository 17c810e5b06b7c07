"""The mission encoder's settings: one sub-config of every pomdp policy config (``config.mission``), and the
words of a mission.

Plain dataclasses and ``re``, no torch: the commands' flags are generated from them before anything heavy
loads. The encoder itself is :mod:`policies.common.mission`.
"""

import hashlib
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass

SPECIAL_TOKENS = ("<pad>", "<unk>")  # ids 0 and 1; the vocabulary's words follow from id 2
_WORD = re.compile(r"[a-z0-9]+")


def mission_words(mission: str) -> list[str]:
    """A mission's words: lower-cased, split on everything that is not an ASCII letter or digit.

    ``"Go to the red door, then pick up the key."`` -> ``["go", "to", "the", "red", "door", "then", "pick",
    "up", "the", "key"]``.
    """
    return _WORD.findall(mission.lower())


def build_vocabulary(missions: Iterable[str]) -> list[str]:
    """The sorted distinct words of ``missions`` (:func:`mission_words`)."""
    return sorted({word for mission in missions for word in mission_words(mission)})


def vocabulary_fingerprint(vocabulary: list[str] | None) -> str | None:
    """A sha256 of the vocabulary (its words, in order); None without one. ``train_config.json`` keeps the
    trained policy's, so an edit of ``config.json``'s vocabulary that keeps its size (and so the weights'
    shapes) is found (``policies.loading``)."""
    if vocabulary is None:
        return None
    return hashlib.sha256(json.dumps(list(vocabulary)).encode()).hexdigest()


@dataclass
class MissionConfig:
    """Mission conditioning: MiniGrid's mission string (LeRobot's ``task``) is read as words, embedded and
    run through a GRU into one mission vector, which scales and shifts the maps of each of the view CNN's
    two convolutions (FiLM, BabyAI's choice; policies/common/mission.py). With a single distinct mission in
    the training data it is off: no parameters, the same forward as a mission-blind policy.

    FiLM was chosen by measurement: appending the mission vector to each step's features instead reached
    55% against FiLM's 95% on GoToDoor-5x5 and 53.5% against 64.5% on Fetch-5x5-N2 (LSTM, 1,000
    shortest-path episodes, 20 epochs, no belief loss), so it is not offered; FiLM on both convolutions
    rather than the second alone took Fetch from 64.5% to 78.5% (results in the README).

    Args:
        enabled: Whether the policy reads the mission. None (the default): on when the training data
            holds two or more distinct missions, off with one (Memory, DoorKey). False: never (a
            mission-blind learner, e.g. as a baseline). True: on even with a single mission.
        word_dim: Width of the learned word embeddings.
        hidden_dim: Width of the GRU's state, the mission vector.
        vocabulary: The training missions' words (:func:`mission_words`), sorted; found from the training
            data's tasks when training starts (``pomdp train``, or lerobot-train from its dataset) and
            saved here, so ``from_pretrained`` restores the same token ids. Token 0 pads, 1 is ``<unk>``
            (any word not in the vocabulary), the words follow from 2. None: the encoder is off. Not set
            by hand.
    """

    enabled: bool | None = None
    word_dim: int = 32
    hidden_dim: int = 128
    vocabulary: list[str] | None = None

    def __post_init__(self) -> None:
        if self.enabled is not None and not isinstance(self.enabled, bool):
            raise ValueError(f"mission.enabled must be true, false or null, got {self.enabled!r}")
        for name in ("word_dim", "hidden_dim"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"mission.{name} must be an integer >= 1, got {value!r}")
        if self.vocabulary is not None:
            self._check_vocabulary()

    def _check_vocabulary(self) -> None:
        words = list(self.vocabulary)
        bad = [word for word in words if not isinstance(word, str) or _WORD.fullmatch(word) is None]
        if bad or words != sorted(set(words)):
            raise ValueError(
                "mission.vocabulary must be distinct sorted words of lower-case letters and digits, "
                f"got {words!r}"
            )
        if self.enabled is False:
            raise ValueError("mission.enabled=false reads no mission, so mission.vocabulary would do nothing")
        self.vocabulary = words

    @property
    def active(self) -> bool:
        """Whether the policy has a mission encoder (it has a vocabulary)."""
        return self.vocabulary is not None

    def resolve(self, missions: Iterable[str]) -> None:
        """Set the vocabulary from the training data's distinct missions, where :attr:`enabled` asks for
        it and none is set yet (:attr:`enabled` None: two or more missions)."""
        missions = sorted(set(missions))
        if self.vocabulary is not None or self.enabled is False or not missions:
            return
        if self.enabled or len(missions) > 1:
            self.vocabulary = build_vocabulary(missions)
