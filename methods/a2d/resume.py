"""Where an A2D run stands: a new run's folder, or the state a stopped one continues from (``--resume``).

A run's folder keeps what its rounds made durable: ``config.json`` and ``start.json`` (the version the
first round's collection descends from) from the start, one line of ``rounds.jsonl`` per finished round,
``round-K/reward.json`` (the reward round ``K`` collects on) as soon as round ``K - 1`` ends, and
``final.json`` after the final pass. ``--resume`` takes the run up after its last finished round. A
round stopped after its collection published its version is not collected again: the store's newest
version of the run's dataset is that round's when its manifest names the round, the expected parent and
the reward's sha256, and the round goes on from it.
"""

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from collect.experts.learnable_env import LearnedReward
from methods.a2d.config import A2DConfig
from methods.run_settings import check_same_settings as check_settings
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.store import LocalStore

ROUNDS_FILE = "rounds.jsonl"
CONFIG_FILE = "config.json"
START_FILE = "start.json"
FINAL_FILE = "final.json"


@dataclass
class RunState:
    """What the next round starts from.

    Attributes:
        records: The finished rounds' records, in order.
        reward: The reward the next round collects on.
        parent: The version the next round's collection descends from (None: none yet).
        adapted_to: What the next round's expert is adapted to (None before round 1).
    """

    records: list[dict] = field(default_factory=list)
    reward: LearnedReward | None = None
    parent: str | None = None
    adapted_to: dict | None = None

    @property
    def total_steps(self) -> int:
        return self.records[-1]["env_steps"]["total_so_far"] if self.records else 0

    def done(self, config: A2DConfig) -> bool:
        """Whether the rounds are over: all of them run, or the last one reached the target."""
        if not self.records:
            return False
        last = self.records[-1]["eval"].values()
        return len(self.records) >= config.rounds or all(m["success_rate"] >= config.target for m in last)


def open_run(config: A2DConfig, store: LocalStore, initial: LearnedReward, resume: bool) -> RunState:
    """The run's folder, made with its ``config.json`` and ``start.json``; with ``resume`` and a run
    already there, the state after its last finished round.

    Raises:
        BadInputError: A folder that holds a run, without ``resume``; with it, a run of other settings.
    """
    out = Path(config.out)
    saved = out / CONFIG_FILE
    if saved.exists() and not resume:
        raise BadInputError(
            f"{out} already holds an a2d run ({_where(out)}); continue it with --resume, or pick another "
            "--out"
        )
    if saved.exists():
        check_same_settings(config, json.loads(saved.read_text()), out)
        return _saved_state(out, store, initial)
    out.mkdir(parents=True, exist_ok=True)
    versions = store.versions(config.dataset_name) if config.dataset_name in store.names() else []
    parent = f"{config.dataset_name}@{versions[-1]}" if versions else None
    (out / START_FILE).write_text(json.dumps({"parent": parent}) + "\n")
    saved.write_text(json.dumps(asdict(config), indent=2) + "\n")
    return RunState(reward=initial, parent=parent)


def published_round(
    config: A2DConfig, store: LocalStore, k: int, parent: str | None, reward: LearnedReward
) -> Manifest | None:
    """Round ``k``'s version if a stopped run already published it (module docstring), else None."""
    if config.dataset_name not in store.names():
        return None
    newest = store.manifest(f"{config.dataset_name}@{store.versions(config.dataset_name)[-1]}")
    made = (newest.extra or {}).get("a2d") or {}
    same = made.get("round") == k and made.get("reward_sha256") == reward.fingerprint()
    return newest if same and newest.parent == parent else None


def _where(out: Path) -> str:
    rounds = out / ROUNDS_FILE
    finished = len(rounds.read_text().splitlines()) if rounds.exists() else 0
    if (out / FINAL_FILE).exists():
        return f"{finished} rounds and the final pass, finished"
    return f"stopped after {finished} finished round{'s' * (finished != 1)}"


ENGINE = ("ray",)  # where the episodes run: no byte or number depends on it, so a resume may change it


def check_same_settings(config: A2DConfig, saved: dict, out: Path) -> None:
    """Raises BadInputError naming every setting of ``config`` that differs from the run saved in ``out``."""
    check_settings(config, saved, out, may_change=ENGINE)


def _saved_state(out: Path, store: LocalStore, initial: LearnedReward) -> RunState:
    rounds = out / ROUNDS_FILE
    records = [json.loads(line) for line in rounds.read_text().splitlines()] if rounds.exists() else []
    start = out / START_FILE
    if not records:
        parent = json.loads(start.read_text())["parent"] if start.exists() else None
        return RunState(reward=initial, parent=parent)
    last = records[-1]
    reward_file = out / f"round-{len(records)}" / "reward.json"
    if not reward_file.exists():
        raise BadInputError(f"cannot resume {out}: {reward_file} is missing; pick another --out")
    reward = LearnedReward.from_dict(json.loads(reward_file.read_text()))
    adapted_to = {
        "policy": last["policy"],
        "trained_on": last["dataset"],
        "content_hash": store.manifest(last["dataset"]).content_hash,
        "success": {start: m["success_rate"] for start, m in last["eval"].items()},
    }
    return RunState(records, reward, last["dataset"], adapted_to)
