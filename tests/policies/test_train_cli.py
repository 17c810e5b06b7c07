"""``pomdp train`` end to end on real DP data: logs, checkpoints, the final card, resume, one-line errors."""

import json

import pytest

import pomdp_cli
from collect.collector import CollectRequest, collect
from policies.common.configuration_belief import DEFAULT_BELIEF_WEIGHT
from pomdp_datasets import schema
from pomdp_datasets.store import LocalStore
from tests.policies.test_train import publish

TINY_ARGS = [
    "--policy-arg",
    "feature_dim=16",
    "--policy-arg",
    "cnn_channels=8",
    "--policy-arg",
    "lstm_hidden_dim=16",
]
LOG_KEYS = {"epoch", "step", "loss", "accuracy", "samples", "samples_per_s", "wall_time"}
EVAL_KEYS = {"eval_success_rate", "eval_mean_reward", "eval_mean_length", "eval_episodes"}


@pytest.fixture
def ref(store: LocalStore) -> str:
    return collect(
        CollectRequest(env="memory-s11", start="left_room", episodes=5, seed=0), store, progress=False
    ).ref


def pomdp(capsys, *argv) -> tuple[int, str, str]:
    code = pomdp_cli.main(["train", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_tiny_run_writes_log_checkpoints_and_card(capsys, tmp_path, store, ref):
    out = tmp_path / "run"
    argv = ["--policy", "lstm", "--dataset", ref, "--epochs", "2", "--batch-size", "2", "--eval-every", "2"]
    argv += ["--eval-episodes", "2", "--save-every", "1", "--out", str(out), "--quiet", *TINY_ARGS]
    code, stdout, stderr = pomdp(capsys, *argv)
    assert code == 0, stderr
    assert stdout.splitlines()[-1] == str(out / "final")
    assert "eval success" in stdout.splitlines()[-2]

    records = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in records] == [1, 2] and all(set(r) >= LOG_KEYS for r in records)
    assert set(records[1]) >= EVAL_KEYS and not EVAL_KEYS & set(records[0])
    assert records[1]["step"] == 2 * 3 and records[1]["samples"] == 2 * 5  # 5 episodes, 2 per batch
    csv_lines = (out / "log.csv").read_text().splitlines()
    assert csv_lines[0].startswith("epoch,step,loss,accuracy") and len(csv_lines) == 3

    for epoch in (1, 2):
        folder = out / "checkpoints" / f"epoch-{epoch:04d}"
        assert {"config.json", "model.safetensors", "training_state.pt"} <= {p.name for p in folder.iterdir()}
    final = {p.name for p in (out / "final").iterdir()}
    assert {"config.json", "model.safetensors", "README.md", "train_config.json"} <= final
    card = (out / "final" / "README.md").read_text()
    assert card.startswith("---\nlibrary_name: lerobot\n") and ref in card
    assert store.manifest(ref).content_hash in card
    # The belief loss is on by default: logged, saved with its targets, and on the card per target; an
    # LSTM asks only for what was seen and acts through the belief.
    config = json.loads((out / "final" / "config.json").read_text())
    belief = config["belief"]
    assert belief["weight"] == DEFAULT_BELIEF_WEIGHT > 0 and belief["objects"] == "types"
    assert belief["seen_only"] is True and belief["head_reads_belief"] is True
    targets = [t["name"] for t in belief["targets"]]
    assert targets[:3] == ["cell(1,4).object", "cell(9,3).object", "cell(9,7).object"]
    assert targets[-3:] == ["object[0].type", "object[1].type", "object[2].type"]
    assert all(set(r) >= {"belief_loss", "belief_accuracy", "belief_target_accuracy"} for r in records)
    assert set(records[-1]["belief_target_accuracy"]) == set(targets)
    assert csv_lines[0].startswith("epoch,step,loss,accuracy,belief_loss,belief_accuracy,")
    assert "| `cell(1,4).object` | 45 | 5, 6 |" in card and "belief loss (last epoch)" in card
    assert "`belief.weight=2`" in card and "objects: `types`" in card and "first in view" in card

    code, stdout, stderr = pomdp(
        capsys,
        *argv[: argv.index("--epochs")],
        "--epochs",
        "3",
        *argv[argv.index("--epochs") + 2 :],
        "--resume",
    )
    assert code == 0, stderr
    records = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in records] == [1, 2, 3]
    assert json.loads((out / "final" / "train_config.json").read_text())["final_metrics"]["epoch"] == 3


def test_belief_weight_zero_is_plain_behaviour_cloning(capsys, tmp_path, ref):
    out = tmp_path / "plain"
    argv = ["--policy", "framestack", "--dataset", ref, "--epochs", "1", "--eval-every", "0"]
    code, _, stderr = pomdp(
        capsys, *argv, "--belief-weight", "0", "--out", str(out), "--quiet", *TINY_ARGS[:4]
    )
    assert code == 0, stderr
    config = json.loads((out / "final" / "config.json").read_text())
    assert config["belief"] == {
        "weight": 0,
        "objects": "types",
        "seen_only": False,
        "head_reads_belief": False,
        "targets": None,
        "grid": None,
    }
    record = json.loads((out / "log.jsonl").read_text().splitlines()[-1])
    assert "belief_loss" not in record
    assert "plain behaviour cloning (`belief.weight=0`)" in (out / "final" / "README.md").read_text()
    code, _, err = pomdp(
        capsys, *argv, "--belief-weight", "1", "--policy-arg", "belief.weight=2", "--out", str(tmp_path / "x")
    )
    assert code == 2 and "belief_weight 1.0 and policy override belief.weight=2 disagree" in one_line_error(
        err
    )
    code, _, err = pomdp(capsys, *argv, "--belief-weight", "-1", "--out", str(tmp_path / "y"))
    assert code == 2 and "bad belief_weight -1.0" in one_line_error(err)
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_a_policy_arg_reaches_the_belief_sub_config(capsys, tmp_path, ref):
    """``--policy-arg belief.weight=0`` (a dotted key) trains a plain policy; ``belief={...}`` sets the
    same fields; an unknown belief field is refused in one line."""
    from policies.loading import load_policy

    argv = ["--policy", "lstm", "--dataset", ref, "--epochs", "1", "--eval-every", "0", "--quiet", *TINY_ARGS]
    out = tmp_path / "dotted"
    code, _, stderr = pomdp(capsys, *argv, "--policy-arg", "belief.weight=0", "--out", str(out))
    assert code == 0, stderr
    policy = load_policy(out / "final")
    assert policy.belief is None and policy.config.belief.weight == 0 and not policy.config.reads_belief
    assert "belief_loss" not in json.loads((out / "log.jsonl").read_text().splitlines()[-1])
    # No --batch-size: a sequence model's default batch, 8 whole episodes.
    assert json.loads((out / "final" / "train_config.json").read_text())["train"]["batch_size"] == 8
    out = tmp_path / "whole"
    whole = '{"weight": 1, "objects": "relations"}'
    code, _, stderr = pomdp(capsys, *argv, "--policy-arg", f"belief={whole}", "--out", str(out))
    assert code == 0, stderr
    belief = json.loads((out / "final" / "config.json").read_text())["belief"]
    assert belief["weight"] == 1 and belief["objects"] == "relations"
    assert "same_type[0,1]" in {t["name"] for t in belief["targets"]}
    cases = [
        (("--belief-weight", "1", "--policy-arg", "belief.weight=2"), "disagree; give one of them"),
        (
            ("--policy-arg", "belief.nothing=1"),
            "bad policy option for pomdp_lstm: "
            + "BeliefConfig.__init__() got an unexpected keyword argument 'nothing'; pomdp train --help "
            + "lists the --policy-arg keys",
        ),
        (
            ("--policy-arg", "belief.objects=cells"),
            "belief.objects must be one of types, relations, got 'cells'",
        ),
        (("--policy-arg", "feature_dim.x=1"), "bad policy field 'feature_dim.x'"),
    ]
    for extra, message in cases:
        code, _, err = pomdp(capsys, *argv, *extra, "--out", str(tmp_path / "x"))
        assert code == 2 and message in one_line_error(err), (extra, err)
    assert not (tmp_path / "x").exists()


def test_an_action_head_that_reads_the_belief_trains_and_needs_the_belief_loss(capsys, tmp_path, ref):
    """A frame stack's action head reads the features unless asked; an LSTM's reads the belief unless
    told not to; reading the belief without the belief loss is refused."""
    argv = ["--dataset", ref, "--epochs", "1", "--eval-every", "0", "--quiet", *TINY_ARGS[:4]]
    runs = {"framestack": ["belief.head_reads_belief=true"], "lstm": ["belief.head_reads_belief=false"]}
    runs["lstm"].append(TINY_ARGS[-1])
    for policy, args in runs.items():
        out = tmp_path / policy
        extra = [word for arg in args for word in ("--policy-arg", arg)]
        code, _, stderr = pomdp(capsys, "--policy", policy, *argv, *extra, "--out", str(out))
        assert code == 0, stderr
        belief = json.loads((out / "final" / "config.json").read_text())["belief"]
        assert belief["head_reads_belief"] is (policy == "framestack")
        assert belief["weight"] == DEFAULT_BELIEF_WEIGHT
    code, _, err = pomdp(
        capsys,
        "--policy",
        "framestack",
        *argv,
        "--policy-arg",
        "belief.head_reads_belief=true",
        "--belief-weight",
        "0",
        "--out",
        str(tmp_path / "x"),
    )
    assert code == 2 and "so belief.head_reads_belief would do nothing" in one_line_error(err)
    assert not (tmp_path / "x").exists()


def test_a_belief_asked_once_seen_trains_a_sequence_model_and_is_refused_for_windows(capsys, tmp_path, ref):
    out = tmp_path / "seen-only"
    argv = ["--dataset", ref, "--epochs", "1", "--eval-every", "0", "--quiet"]
    off = ("--policy-arg", "belief.seen_only=false")
    code, _, stderr = pomdp(capsys, "--policy", "lstm", *argv, *TINY_ARGS, *off, "--out", str(out))
    assert code == 0, stderr
    belief = json.loads((out / "final" / "config.json").read_text())["belief"]
    assert belief["seen_only"] is False and belief["head_reads_belief"] is True  # on by default
    seen_only = ("--policy-arg", "belief.seen_only=true")
    code, _, err = pomdp(capsys, "--policy", "framestack", *argv, *seen_only, "--out", str(tmp_path / "x"))
    assert code == 2 and "belief.seen_only needs whole episodes" in one_line_error(err)
    assert not (tmp_path / "x").exists()


def test_default_out_folder(capsys, tmp_path, monkeypatch, ref):
    monkeypatch.chdir(tmp_path)
    code, stdout, stderr = pomdp(
        capsys, "--policy", "single", "--dataset", ref, "--epochs", "1", "--eval-every", "0", "--quiet"
    )
    assert code == 0, stderr
    name, version = ref.split("@")
    assert (tmp_path / "outputs" / "train" / f"{name}-{version}-single-s0" / "final" / "README.md").is_file()


def one_line_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(("pomdp: error: ", "pomdp train: error: ")), err
    return lines[0]


def test_refuses_a_mismatched_dataset_in_one_line(capsys, tmp_path, store, make_episode):
    features = schema.episode_features(11, 11)
    bad = publish(store, "no-direction", features, [make_episode(4)], edit=lambda f: f.pop(schema.DIRECTION))
    code, _, err = pomdp(capsys, "--policy", "framestack", "--dataset", bad, "--out", str(tmp_path / "run"))
    assert code == 2
    assert "no 'observation.direction' feature" in one_line_error(err) and bad in err
    assert not (tmp_path / "run").exists()


def test_one_line_errors(capsys, tmp_path, ref):
    run = [
        "--policy",
        "single",
        "--dataset",
        ref,
        "--epochs",
        "1",
        "--eval-every",
        "0",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    cases = [
        (["--policy", "single", "--dataset", "nope@r1"], "nope"),
        ([*run, "--resume"], "nothing to resume"),
        ([*run, "--policy-arg", "feature_dims=3"], "bad policy option"),
        ([*run, "--keep-last", "0"], "bad keep_last 0; it must be a whole number >= 1"),
        ([*run, "--policy-arg", "feature_dim"], "expected KEY=VALUE"),
        (["--policy", "gru", "--dataset", ref], "invalid choice: 'gru'"),
    ]
    for argv, message in cases:
        code, _, err = pomdp(capsys, *argv)
        assert code == 2 and message in one_line_error(err), (argv, err)
    assert pomdp(capsys, *run)[0] == 0
    code, _, err = pomdp(capsys, *run)
    assert code == 2 and "already holds a run" in one_line_error(err)
