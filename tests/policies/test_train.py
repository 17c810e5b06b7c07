"""``policies.train``: overfitting real DP data, reproducibility, bit-exact resume, refusals, the export."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class

from collect.collector import CollectRequest, collect
from eval.agents import PolicyAgent
from eval.rollout import evaluate
from eval.training import RolloutEvaluator
from policies.train import TrainConfig, train
from policies.train.checkpoint import STATE_FILE, latest_checkpoint
from policies.train.data import load_training_data
from policies.train.loop import check_resumable
from pomdp_datasets import schema
from pomdp_datasets.episode import Episode
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.store import LocalStore
from tests.fixtures.policies import TINY, TINY_EXTRA
from tests.fixtures.publish import publish_episodes

ENCODERS = ("single", "framestack", "lstm", "transformer")


def tiny(encoder: str, **extra) -> dict:
    return {**TINY, **TINY_EXTRA.get(f"pomdp_{encoder}", {}), **extra}


def quiet(**kwargs) -> TrainConfig:
    """A run that neither evaluates nor checkpoints before its end unless asked."""
    return TrainConfig(**{"eval_every": 0, "save_every": 0, **kwargs})


@pytest.fixture(scope="module")
def data_store(tmp_path_factory) -> LocalStore:
    """Real DP demonstrations: Memory S11 from the start room (30 episodes) and DoorKey 8x8 (30)."""
    store = LocalStore(tmp_path_factory.mktemp("train-store"))
    for env, start in (("memory-s11", "left_room"), ("doorkey-8x8", "default")):
        collect(CollectRequest(env=env, start=start, episodes=30, seed=0), store, progress=False)
    collect(
        CollectRequest(env="memory-s11", start="left_room", episodes=6, seed=1, name="small"),
        store,
        progress=False,
    )
    return store


MEMORY, DOORKEY, SMALL = "memory-s11-dp-left_room@r1", "doorkey-8x8-dp-default@r1", "small@r1"

# Memory from the start room needs memory: at the split both choice objects are in view and the cue has
# been out of view for 8+ steps, identically in every episode, so a policy without history (single) or
# with 5 frames (framestack) is at chance there (~60% success on these seeds, measured). They overfit
# DoorKey instead, where the view (carried key included) nearly always tells the expert's action: by plain
# behaviour cloning here. Trained by plain BC, the sequence models first sit on a plateau at loss
# ~ln(2)/11.6 (the choice step alone is wrong) for ~150-400 epochs before they use the cue (the tiny LSTM
# left it at epoch 275-390 on seeds 1, 3, 5, not within 400 on seeds 0, 2, 4); with the belief loss
# (weight 2) the tiny models fit every episode within 100 epochs (seeds 0 and 1 of both, measured). On
# another machine's CPU the tiny LSTM was at 98.6% of the frames at epoch 100 (seed 0): it gets 120.
# With the belief defaults of the sequence models (seen_only, head_reads_belief) the tiny LSTM is right
# on every frame from epoch 68-69 (seeds 0, 1) and succeeds on every episode at 120; the tiny transformer
# from epoch 62-81 (seeds 0-2), but at 100 epochs seed 0 still failed 3 of 30 episodes, at 150 none of
# seeds 0-2 failed one (measured): it gets 150.
OVERFIT = {
    "single": (DOORKEY, dict(epochs=120, batch_size=64, seed=0, belief_weight=0.0)),
    "framestack": (DOORKEY, dict(epochs=120, batch_size=64, seed=0, belief_weight=0.0)),
    "lstm": (MEMORY, dict(epochs=120, batch_size=8, seed=0, belief_weight=2.0)),
    "transformer": (MEMORY, dict(epochs=150, batch_size=8, seed=0, belief_weight=2.0)),
}


@pytest.mark.parametrize("encoder", ENCODERS)
def test_overfits_dp_demonstrations(data_store, tmp_path, encoder):
    ref, settings = OVERFIT[encoder]
    config = quiet(
        policy=encoder, dataset=ref, lr=3e-3, out=str(tmp_path), policy_overrides=tiny(encoder), **settings
    )
    result = train(config, data_store, progress=False)
    losses = [record["loss"] for record in result.history]
    assert len(losses) == settings["epochs"] and all(np.isfinite(losses))
    assert losses[-1] < 0.02 * losses[0], losses[::20]
    assert result.metrics["accuracy"] > 0.99
    manifest = data_store.manifest(ref)
    fit = evaluate(
        PolicyAgent(result.policy), manifest.env, start=manifest.start, seeds=manifest.episode_seeds
    )
    assert fit.success_rate == 1.0, [r.seed for r in fit.records if not r.success]
    assert fit.mean_length == pytest.approx(manifest.mean_length)  # the expert's own (optimal) paths


def weights(policy) -> dict[str, torch.Tensor]:
    return {key: value.detach().clone() for key, value in policy.state_dict().items()}


def assert_same_weights(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=0, atol=0, msg=key)


def curve(history: list[dict]) -> list[tuple]:
    return [(r["epoch"], r["step"], r["samples"], r["frames"], r["loss"], r["accuracy"]) for r in history]


# Dropout > 0 draws from torch's global RNG every step: resuming must restore it too.
RESUMED = {
    "framestack": dict(batch_size=16),
    "transformer": dict(batch_size=2, policy_overrides=tiny("transformer", dropout=0.1)),
}


@pytest.mark.parametrize("encoder", list(RESUMED))
def test_resume_continues_the_same_run_bit_for_bit(data_store, tmp_path, encoder):
    settings = {"policy_overrides": tiny(encoder), **RESUMED[encoder]}
    base = dict(policy=encoder, dataset=SMALL, seed=3, save_every=2, **settings)
    straight = train(quiet(**base, epochs=4, out=str(tmp_path / "straight")), data_store, progress=False)

    split_out = str(tmp_path / "split")
    first = train(quiet(**base, epochs=2, out=split_out), data_store, progress=False)
    assert latest_checkpoint(split_out).name == "epoch-0002"
    resumed = train(quiet(**base, epochs=4, out=split_out), data_store, resume=True, progress=False)

    assert curve(resumed.history) == curve(straight.history)
    assert curve(resumed.history)[:2] == curve(first.history)
    assert_same_weights(weights(resumed.policy), weights(straight.policy))
    saved = torch.load(tmp_path / "split" / "checkpoints" / "epoch-0004" / STATE_FILE, weights_only=True)
    assert saved["progress"]["epoch"] == 4 and saved["progress"]["step"] == straight.metrics["step"]

    again = train(quiet(**base, epochs=4, out=str(tmp_path / "again")), data_store, progress=False)
    assert_same_weights(weights(again.policy), weights(straight.policy))
    other = train(
        quiet(**{**base, "seed": 4}, epochs=1, out=str(tmp_path / "other")), data_store, progress=False
    )
    assert not torch.equal(other.policy.head.net[0].weight, again.policy.head.net[0].weight)


def checkpoint_names(out: Path) -> list[str]:
    """Everything in the run's checkpoints folder, hidden leftovers included."""
    return sorted(p.name for p in (out / "checkpoints").iterdir())


def test_keep_last_keeps_the_newest_checkpoints_and_resume_still_continues_bit_for_bit(data_store, tmp_path):
    settings = dict(policy="framestack", dataset=SMALL, seed=3, batch_size=16, save_every=1, keep_last=2)
    base = {**settings, "policy_overrides": tiny("framestack")}
    straight = train(quiet(**base, epochs=5, out=str(tmp_path / "straight")), data_store, progress=False)
    assert checkpoint_names(tmp_path / "straight") == ["epoch-0004", "epoch-0005"]
    assert (tmp_path / "straight" / "final" / "model.safetensors").is_file()

    split = tmp_path / "split"
    train(quiet(**base, epochs=3, out=str(split)), data_store, progress=False)
    assert checkpoint_names(split) == ["epoch-0002", "epoch-0003"]
    # keep_last may change on resume (it decides nothing about the weights); 1 keeps only the newest.
    resumed = train(
        quiet(**{**base, "keep_last": 1}, epochs=5, out=str(split)), data_store, resume=True, progress=False
    )
    assert checkpoint_names(split) == ["epoch-0005"]
    assert curve(resumed.history) == curve(straight.history)
    assert_same_weights(weights(resumed.policy), weights(straight.policy))


@pytest.mark.parametrize("value", [0, -1, 1.5, True], ids=["zero", "negative", "fraction", "bool"])
def test_keep_last_must_be_a_whole_number_of_at_least_one(value):
    assert TrainConfig(policy="single", dataset=SMALL).keep_last == 3
    with pytest.raises(BadInputError, match=f"bad keep_last {value!r}; it must be a whole number >= 1"):
        TrainConfig(policy="single", dataset=SMALL, keep_last=value)


def test_resume_refuses_other_settings_or_data(data_store, tmp_path):
    base = dict(
        policy="single", dataset=SMALL, batch_size=32, policy_overrides=tiny("single"), out=str(tmp_path)
    )
    train(quiet(**base, epochs=1), data_store, progress=False)
    with pytest.raises(BadInputError, match="already holds a run"):
        train(quiet(**base, epochs=2), data_store, progress=False)
    with pytest.raises(BadInputError, match=r"lr 0\.001 -> 0\.01"):
        train(quiet(**base, epochs=2, lr=1e-2), data_store, resume=True, progress=False)
    with pytest.raises(BadInputError, match=r"belief_weight 2\.0 -> 0\.0"):
        train(quiet(**base, epochs=2, belief_weight=0.0), data_store, resume=True, progress=False)
    with pytest.raises(BadInputError, match="policy_overrides"):  # before any weight fails to load
        other = {**base, "policy_overrides": tiny("single", feature_dim=8)}
        train(quiet(**other, epochs=2), data_store, resume=True, progress=False)
    with pytest.raises(BadInputError, match=f"trained on {SMALL}.*not on {DOORKEY}"):
        train(quiet(**{**base, "dataset": DOORKEY}, epochs=2), data_store, resume=True, progress=False)
    with pytest.raises(BadInputError, match="nothing to resume"):
        train(
            quiet(**{**base, "out": str(tmp_path / "empty")}, epochs=2),
            data_store,
            resume=True,
            progress=False,
        )


def test_a_run_saved_before_the_belief_loss_resumes_as_plain_bc():
    saved = {"dataset": {"content_hash": "h", "ref": "d@r1"}, "train": {"policy": "lstm", "epochs": 2}}
    run = {"dataset": {"content_hash": "h", "ref": "d@r1"}, "train": {"policy": "lstm", "epochs": 4}}
    check_resumable(saved, {**run, "train": {**run["train"], "belief_weight": 0.0}}, Path("c"))
    with pytest.raises(BadInputError, match=r"belief_weight 0\.0 -> 1\.0"):
        check_resumable(saved, {**run, "train": {**run["train"], "belief_weight": 1.0}}, Path("c"))


def test_final_folder_loads_and_names_its_dataset(data_store, tmp_path):
    config = TrainConfig(
        policy="lstm",
        dataset=SMALL,
        epochs=2,
        batch_size=3,
        eval_every=2,
        eval_episodes=2,
        eval_train_seeds=True,
        policy_overrides=tiny("lstm"),
        out=str(tmp_path),
    )
    with pytest.raises(BadInputError, match="eval_every=2 needs an evaluator"):
        train(config, data_store, progress=False)
    assert not (tmp_path / "log.jsonl").exists()
    result = train(config, data_store, progress=False, evaluator=RolloutEvaluator())
    manifest = data_store.manifest(SMALL)
    loaded = get_policy_class("pomdp_lstm").from_pretrained(result.final)
    assert_same_weights(weights(loaded), weights(result.policy))
    assert loaded.config.lstm_hidden_dim == TINY_EXTRA["pomdp_lstm"]["lstm_hidden_dim"]

    run = json.loads((result.final / "train_config.json").read_text())
    assert run["dataset"]["ref"] == SMALL and run["dataset"]["content_hash"] == manifest.content_hash
    assert run["train"]["batch_size"] == 3 and run["train"]["lr"] == loaded.config.optimizer_lr
    assert run["final_metrics"] == result.metrics == result.history[-1]
    assert {"eval_success_rate", "eval_mean_reward", "eval_mean_length"} <= set(result.metrics)
    assert result.metrics["train_seeds_episodes"] == 2

    card = (result.final / "README.md").read_text()
    front = card.split("---\n")[1]
    assert "library_name: lerobot" in front and "datasets:" not in front  # a local ref names no Hub repo
    for tag in ("LeRobot", "minigrid", "pomdp", "imitation-learning"):
        assert f"- {tag}\n" in front
    for text in (
        SMALL,
        manifest.content_hash,
        '"lstm_hidden_dim": 32',
        '"batch_size": 3',
        "LstmPolicy.from_pretrained",
    ):
        assert text in card, text
    assert "$" not in card.replace("$ ", "")  # every placeholder filled


def test_card_names_the_hub_dataset_repo(data_store):
    from dataclasses import replace

    from policies.train.card import render_model_card

    data = replace(load_training_data(SMALL, data_store), hub_repo="org/small")
    run = {"train": {"policy": "single"}, "command": ["pomdp", "train"]}
    card = render_model_card(
        data=data,
        policy_class="SinglePolicy",
        policy_config={"type": "pomdp_single"},
        run=run,
        metrics={"epoch": 1, "loss": 0.5},
        load_path="out/final",
        eval_seed_root=1,
    )
    assert "datasets:\n- org/small\n---" in card and "`hub:org/small@r1`" in card


def publish(store: LocalStore, name: str, features: dict, episodes: list[Episode], edit=None) -> str:
    """A hand-made version: ``features`` written by ``V3Writer``, then ``edit(features)`` on its info.json."""
    return publish_episodes(
        store, episodes, name, features=features, start="left_room", edit_features=edit
    ).ref


def view_episodes(make_episode, view: int) -> list[Episode]:
    episodes = [make_episode(5, seed=i) for i in range(3)]
    if view == 7:
        return episodes
    return [Episode(**{**ep.__dict__, "grid": ep.grid[:, :view, :view].copy()}) for ep in episodes]


def features_with(**changes) -> dict:
    features = schema.episode_features(11, 11)
    for key, change in changes.items():
        features[key.replace("__", ".")] = {**features[key.replace("__", ".")], **change}
    return features


MISMATCHES = {
    "no-direction": (7, {}, lambda f: f.pop(schema.DIRECTION), r"no 'observation.direction' feature"),
    "grid-5x5": (5, {"observation__grid": {"shape": [5, 5, 3]}}, None, r"shape \(5, 5, 3\).*\(7, 7, 3\)"),
    "float-action": (7, {}, lambda f: f[schema.ACTION].update(dtype="float32"), "discrete"),
}


@pytest.mark.parametrize("case", list(MISMATCHES))
def test_refuses_a_dataset_the_policies_cannot_read(store, make_episode, tmp_path, case):
    view, changes, edit, message = MISMATCHES[case]
    ref = publish(store, case, features_with(**changes), view_episodes(make_episode, view), edit)
    with pytest.raises(BadInputError, match=f"dataset {ref} .*{message}"):
        train(quiet(policy="framestack", dataset=ref, out=str(tmp_path)), store, progress=False)
    assert not (tmp_path / "log.jsonl").exists()


def test_refuses_bad_policy_options(data_store, tmp_path):
    with pytest.raises(BadInputError, match="bad policy option"):
        train(quiet(policy="single", dataset=SMALL, policy_overrides={"no_such_field": 1}), data_store)
    with pytest.raises(BadInputError, match="n_obs_steps must be 1"):
        train(quiet(policy="single", dataset=SMALL, policy_overrides={"n_obs_steps": 2}), data_store)
    with pytest.raises(BadInputError, match="max_len=4"):
        train(
            quiet(policy="transformer", dataset=SMALL, policy_overrides={"max_len": 4, "n_obs_steps": 4}),
            data_store,
        )
    with pytest.raises(BadInputError, match="unknown policy"):
        TrainConfig(policy="gru", dataset=SMALL)
