"""DAgger: labelled rollouts (the dp expert's label on every frame a learner's actions lead to), the rounds'
aggregated versions and their lineage, the policy to deploy, and the refusals."""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from collect.collector import run_episode
from collect.envs import make_env
from collect.experts.dp import DPExpert
from collect.minari_export import export_minari
from collect.recorder import EpisodeRecorder
from methods.dagger import loop
from methods.dagger.config import DaggerConfig
from methods.dagger.loop import run_dagger
from methods.dagger.rollouts import labelled_rollouts
from pomdp_cli import main as pomdp_main
from pomdp_datasets.errors import BadInputError, InterruptedByUser
from pomdp_datasets.layouts import layout_split, version_layouts
from pomdp_datasets.loader import read_feature
from pomdp_datasets.schema import ACTION, GRID
from pomdp_datasets.seeds import dagger_eval_seeds, dagger_round_seeds, reserved_eval_seeds
from pomdp_datasets.store import LocalStore

TASK = "babyai-gotoredball"
LEFT = 0


class AlwaysLeft:
    """A learner that only ever turns left: it never reaches anything, so every frame after the first is a
    state the expert would never visit."""

    config = None

    def eval(self):
        return self

    def reset(self) -> None:
        pass

    def select_action_logits(self, batch: dict) -> torch.Tensor:
        logits = torch.zeros(batch[GRID].shape[0], 7)
        logits[:, LEFT] = 1.0
        return logits


def test_every_frame_of_a_learners_rollout_holds_the_experts_label_for_that_state():
    seeds = [3, 11, 42]
    rolled = labelled_rollouts(TASK, "default", seeds, AlwaysLeft(), beta=0.0, cap=3.0)
    env, expert = make_env(TASK), DPExpert(TASK)
    for episode in rolled.episodes.episodes():
        obs, _ = env.reset(seed=episode.seed)
        expert.reset(env)
        shortest = expert.value(env)
        assert len(episode) == math.ceil(3.0 * shortest)  # cut at the cap: turning left never ends it
        assert episode.done[-1] and not episode.success.any()
        for t in range(len(episode)):
            assert np.array_equal(episode.grid[t], obs["image"])  # the views follow the actions taken
            assert episode.action[t] == expert.act(env)  # the action stored is the expert's label
            obs, *_ = env.step(LEFT)
    assert rolled.learner_steps == int(rolled.episodes.lengths.sum()) and rolled.successes == 0
    assert rolled.agreed == int((rolled.episodes.action == LEFT).sum())


def test_where_the_learner_spent_the_steps_the_label_is_a_shortest_solution_past_the_limit():
    rolled = labelled_rollouts(TASK, "default", [3], AlwaysLeft(), beta=0.0, cap=None)
    (episode,) = rolled.episodes.episodes()
    env, expert = make_env(TASK), DPExpert(TASK)
    env.reset(seed=3)
    expert.reset(env)
    limit = env.unwrapped.max_steps
    assert len(episode) == limit and episode.done[-1]  # turning left runs into the step limit
    doomed = 0
    for t in range(len(episode)):
        try:
            label = expert.act(env)
        except RuntimeError:  # no success fits in the steps left
            label, doomed = expert.act(env, past_limit=True), doomed + 1
        assert episode.action[t] == label
        env.step(LEFT)
    assert doomed > 0 and env.unwrapped.max_steps == limit


def test_a_rollout_with_the_expert_alone_is_its_own_demonstrations():
    seeds = [5, 6, 7]
    rolled = labelled_rollouts(TASK, "default", seeds)
    recorder, expert = EpisodeRecorder(make_env(TASK)), DPExpert(TASK)
    for seed in seeds:
        run_episode(recorder, expert, seed)
    demonstrations = recorder.pop_batch()
    for field in ("lengths", "grid", "direction", "env_state", "action", "reward", "done", "success"):
        assert np.array_equal(getattr(rolled.episodes, field), getattr(demonstrations, field)), field
    assert rolled.successes == len(seeds) and rolled.learner_steps == 0
    with pytest.raises(ValueError, match="needs a learner"):
        labelled_rollouts(TASK, "default", seeds, beta=0.5)


def tiny_dagger(tmp_path, **changes) -> DaggerConfig:
    settings = dict(
        env=TASK,
        rounds=2,
        episodes=6,
        epochs=1,
        eval_episodes=3,
        out=str(tmp_path / "out"),
        policy_overrides={"lstm_hidden_dim": 16, "feature_dim": 16, "head_hidden_dim": 16},
    )
    return DaggerConfig(**(settings | changes))


def test_rounds_aggregate_into_versions_with_lineage_and_the_last_learner_is_deployed(tmp_path):
    store = LocalStore(tmp_path / "store")
    records = run_dagger(tiny_dagger(tmp_path), store)
    first, second = (store.manifest(r["dataset"]) for r in records)
    assert (first.ref, second.ref) == (f"{TASK}-dagger@r1", f"{TASK}-dagger@r2")
    assert first.parent is None and second.parent == first.ref
    assert first.extra["dagger"]["acted"] is None and first.extra["dagger"]["beta"] == 1.0
    acted = second.extra["dagger"]["acted"]
    assert acted["trained_on"] == first.ref and acted["content_hash"] == first.content_hash
    assert acted["policy"] == records[0]["policy"] and second.extra["dagger"]["beta"] == 0.0
    # r2 holds r1's episodes, then the round's own on fresh seeds of the train layouts.
    assert second.episode_seeds[:6] == first.episode_seeds and second.episodes == 12
    older, newer = (read_feature(store.path(m.ref), ACTION).reshape(-1) for m in (first, second))
    assert np.array_equal(newer[: older.shape[0]], older)
    assert not set(second.episode_seeds) & reserved_eval_seeds(0)  # the loop never uses pomdp eval's seeds
    assert not set(dagger_eval_seeds(0, 1, 300)) & reserved_eval_seeds(0)
    assert set(second.episode_seeds[6:]) <= set(dagger_round_seeds(0, 1, 200))
    assert {layout_split(layout) for layout in version_layouts(store.path(second.ref))} == {"train"}
    assert second.expert == "dagger" and second.expert_params["labeller"]["task"] == TASK
    assert records[1]["rollouts"]["learner_steps"] == records[1]["rollouts"]["frames"]
    assert [r["eval"]["episodes"] for r in records] == [3, 3]
    # The policy to deploy is the last round's learner, trained on the last version.
    final = tmp_path / "out" / "final"
    assert (final / "config.json").read_bytes() == (
        tmp_path / "out" / "round-1" / "final" / "config.json"
    ).read_bytes()
    trained_on = json.loads((final / "train_config.json").read_text())
    assert trained_on["dataset"]["ref"] == second.ref
    lines = (tmp_path / "out" / "rounds.jsonl").read_text().splitlines()
    assert [json.loads(line)["dataset"] for line in lines] == [first.ref, second.ref]
    with pytest.raises(BadInputError, match="already holds a dagger run"):
        run_dagger(tiny_dagger(tmp_path), store)
    # A labelled version cannot be replayed: the Minari export says why, and writes nothing.
    with pytest.raises(BadInputError, match="labels"):
        export_minari(second, store.path(second.ref), tmp_path / "minari")
    assert not (tmp_path / "minari").exists()


def test_the_same_seed_gives_the_same_data(tmp_path):
    hashes = []
    for copy in ("a", "b"):
        config = tiny_dagger(tmp_path / copy, rounds=2, episodes=4, sample=True)
        records = run_dagger(config, LocalStore(tmp_path / copy / "store"))
        hashes.append([r["content_hash"] for r in records])
    assert hashes[0] == hashes[1]


def test_a_stopped_run_resumes_after_its_last_finished_round_with_the_same_data(tmp_path, monkeypatch):
    whole = run_dagger(tiny_dagger(tmp_path / "whole", rounds=3), LocalStore(tmp_path / "whole" / "store"))
    config, store = tiny_dagger(tmp_path, rounds=3), LocalStore(tmp_path / "store")
    real_train, trained = loop.train, []

    def stop_in_round_two(learner, *args, **kwargs):
        if len(trained) == 2:  # round 2 published its version, then its training is stopped
            Path(learner.out, "log.jsonl").parent.mkdir(parents=True, exist_ok=True)
            Path(learner.out, "log.jsonl").write_text("{}\n")
            raise KeyboardInterrupt
        trained.append(learner.out)
        return real_train(learner, *args, **kwargs)

    monkeypatch.setattr(loop, "train", stop_in_round_two)
    with pytest.raises(InterruptedByUser, match="round 2 .*rounds 0-1 are kept.*--resume"):
        run_dagger(config, store)
    assert len((tmp_path / "out" / "rounds.jsonl").read_text().splitlines()) == 2
    with pytest.raises(BadInputError, match="stopped after 2 finished rounds.*--resume"):
        run_dagger(config, store)
    with pytest.raises(BadInputError, match="other settings: epochs 1 -> 2"):
        run_dagger(dataclasses.replace(config, epochs=2), store, resume=True)
    monkeypatch.setattr(loop, "train", real_train)
    resumed = run_dagger(config, store, resume=True)
    assert [r["content_hash"] for r in resumed] == [r["content_hash"] for r in whole]
    assert store.versions(config.dataset_name) == ["r1", "r2", "r3"]  # round 2's version reused, not copied
    assert (tmp_path / "out" / "final" / "model.safetensors").is_file()
    assert run_dagger(config, store, resume=True) == resumed  # a finished run: nothing left to do


def test_a_resume_refuses_a_run_whose_last_version_changed(tmp_path):
    config, store = tiny_dagger(tmp_path, rounds=1), LocalStore(tmp_path / "store")
    (record,) = run_dagger(config, store)
    data = next(store.path(record["dataset"]).rglob("*.parquet"))
    data.chmod(0o644)
    data.write_bytes(data.read_bytes()[:-8])
    with pytest.raises(BadInputError, match="cannot resume.*round 0"):
        run_dagger(config, store, resume=True)


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"betas": (0.5, 0.0)}, ["round 0", "must be 1"]),
        ({"betas": (1.0, 1.5)}, ["betas", "[0, 1]"]),
        ({"env": "BabyAI-BossLevel-v0"}, ["dp expert does not serve", "BossLevel"]),
        ({"rollout_cap": 0.5}, ["rollout_cap", "0.5"]),
        ({"rounds": 0}, ["rounds"]),
        ({"eval_episodes": -1}, ["eval_episodes", "-1"]),
    ],
)
def test_bad_settings_are_refused_when_the_run_is_built(tmp_path, changes, words):
    with pytest.raises(BadInputError) as refused:
        tiny_dagger(tmp_path, **changes)
    for word in words:
        assert word in str(refused.value)


def test_the_cli_runs_the_rounds_and_names_the_policy_to_deploy(tmp_path, capsys):
    out, store = tmp_path / "out", tmp_path / "store"
    argv = [
        "dagger",
        "--env",
        TASK,
        "--rounds",
        "1",
        "--episodes",
        "3",
        "--epochs",
        "1",
        "--eval-episodes",
        "0",
    ]
    assert pomdp_main([*argv, "--out", str(out), "--store", str(store), "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "round 0:" in printed and f"policy to deploy: {out}/final" in printed
    assert json.loads((out / "rounds.jsonl").read_text())["eval"] is None
    assert (out / "final" / "model.safetensors").is_file()
    assert dataclasses.asdict(tiny_dagger(tmp_path))["betas"] == (1.0, 0.0)
