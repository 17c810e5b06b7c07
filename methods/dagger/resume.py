"""Where a DAgger run stands: a new run's folder, or the rounds a stopped one goes on after (``--resume``).

A run's folder keeps ``config.json`` from the start and one line of ``rounds.jsonl`` per finished round
(its version and the learner it trained, in ``round-K/``). ``--resume`` takes the run up after its last
finished round: the episodes so far are read back from that round's version (its files verified, its
content hash the one the record names), and that round's learner acts next. A round stopped before its
record was written runs again from scratch, its training folder removed: the same seeds, the same learner
and the same draws give the same episodes, and a version it had already published is reused, not copied
(``collect.reuse.same_request``).
"""

import json
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

from collect.collector import task_features
from methods.dagger.config import DaggerConfig
from methods.run_settings import check_same_settings
from pomdp_datasets.episode import EpisodeBatch
from pomdp_datasets.errors import BadInputError, PomdpError
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_reader import read_episodes

CONFIG_FILE = "config.json"
ROUNDS_FILE = "rounds.jsonl"
FINAL = "final"


@dataclass
class RunState:
    """What the rounds so far made, and what the next one starts from.

    Attributes:
        features: The features every version of the run is written with.
        batches: Every finished round's episodes, in order.
        seeds: Their reset seeds.
        records: The finished rounds' records.
        learner: The learner that acts in the next round (None before round 1).
    """

    features: dict[str, dict]
    batches: list[EpisodeBatch] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)
    records: list[dict] = field(default_factory=list)
    learner: dict | None = None


def open_run(config: DaggerConfig, store: LocalStore, resume: bool) -> RunState:
    """The run's folder, made with its ``config.json``; with ``resume`` and a run already there, the state
    after its last finished round.

    Raises:
        BadInputError: A folder that holds a run, without ``resume``; with it, a run of other settings, or
            one whose last version or learner is no longer what its record names.
    """
    out = Path(config.out)
    saved = out / CONFIG_FILE
    if not resume and (saved.exists() or (out / ROUNDS_FILE).exists()):
        raise BadInputError(
            f"{out} already holds a dagger run ({_where(out)}); continue it with --resume, or pick another "
            "--out"
        )
    if saved.exists():
        check_same_settings(config, json.loads(saved.read_text()), out)
        return _saved_state(config, store, out)
    if (out / ROUNDS_FILE).exists():
        raise BadInputError(f"cannot resume {out}: it has no {CONFIG_FILE} (a run older than --resume)")
    out.mkdir(parents=True, exist_ok=True)
    saved.write_text(json.dumps(asdict(config), indent=2) + "\n")
    return RunState(task_features(config.env, config.start))


def _saved_state(config: DaggerConfig, store: LocalStore, out: Path) -> RunState:
    rounds = out / ROUNDS_FILE
    records = [json.loads(line) for line in rounds.read_text().splitlines()] if rounds.exists() else []
    for unfinished in range(len(records), config.rounds):
        shutil.rmtree(out / f"round-{unfinished}", ignore_errors=True)
    state = RunState(task_features(config.env, config.start), records=records)
    if not records:
        return state
    last = records[-1]
    ref = last["dataset"]
    try:
        manifest, problems = store.manifest(ref), store.verify(ref)
    except PomdpError as err:
        raise BadInputError(f"cannot resume {out}: round {last['round']}'s version: {err}") from None
    if problems or manifest.content_hash != last["content_hash"]:
        why = "; ".join(problems) or f"its content hash is not the {last['content_hash']} the round recorded"
        raise BadInputError(
            f"cannot resume {out}: {ref} is not the version round {last['round']} made ({why})"
        )
    if not (Path(last["policy"]) / "config.json").exists():
        raise BadInputError(f"cannot resume {out}: round {last['round']}'s learner {last['policy']} is gone")
    episodes = read_episodes(store.path(ref), list(manifest.episode_seeds))
    state.batches, state.seeds = [EpisodeBatch.from_episodes(episodes)], list(manifest.episode_seeds)
    state.learner = {"policy": last["policy"], "trained_on": ref, "content_hash": last["content_hash"]}
    return state


def _where(out: Path) -> str:
    rounds = out / ROUNDS_FILE
    finished = len(rounds.read_text().splitlines()) if rounds.exists() else 0
    if (out / FINAL).exists():
        return f"{finished} rounds, finished"
    return f"stopped after {finished} finished round{'s' * (finished != 1)}"
