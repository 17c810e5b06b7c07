"""Learning curves: aggregation over seeds on hand-made logs, and ``pomdp plot`` writing PNG + CSV."""

import csv
import json

import pytest

from eval.curves import aggregate, first_reaching, group_runs, load_run
from pomdp_cli import main
from pomdp_datasets.errors import BadInputError


def write_run(folder, encoder: str, seed: int, records: list[dict]):
    """A run folder as ``pomdp train`` leaves it: ``log.jsonl`` and ``final/train_config.json``."""
    (folder / "final").mkdir(parents=True)
    (folder / "log.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    run = {
        "policy_type": f"pomdp_{encoder}",
        "train": {"seed": seed},
        "dataset": {"ref": "d@r1", "content_hash": "sha256:x"},
    }
    (folder / "final" / "train_config.json").write_text(json.dumps(run))
    return folder


def record(epoch: int, loss: float, wall: float, success: float | None = None) -> dict:
    # 100 samples an epoch at 200/s: 0.5 s of training each.
    out = {"epoch": epoch, "loss": loss, "accuracy": 0.5, "wall_time": wall}
    out.update(samples=100 * epoch, samples_per_s=200.0)
    if success is not None:
        out["eval_success_rate"] = success
    return out


@pytest.fixture
def runs(tmp_path):
    """Two lstm seeds (evals at epochs 2 and 3 / 1, 2, 3) and one single seed."""
    a = write_run(
        tmp_path / "lstm-s0",
        "lstm",
        0,
        [record(1, 1.0, 1.0), record(2, 0.5, 2.0, 0.4), record(3, 0.2, 3.0, 1.0)],
    )
    b = write_run(
        tmp_path / "lstm-s1",
        "lstm",
        1,
        [record(1, 3.0, 2.0, 0.0), record(2, 1.5, 4.0, 0.8), record(3, 0.4, 6.0, 0.9)],
    )
    c = write_run(tmp_path / "single-s0", "single", 0, [record(1, 2.0, 1.0, 0.5)])
    return [a, b, c]


def test_aggregate_mean_spread_over_seeds(runs):
    groups = group_runs(load_run(r) for r in runs)
    assert list(groups) == ["lstm", "single"]
    assert [r.seed for r in groups["lstm"]] == [0, 1]
    success = aggregate(groups["lstm"], "eval_success_rate")
    assert success.epochs == [2, 3]  # epoch 1: only one seed evaluated, so no point
    assert success.mean == pytest.approx([0.6, 0.95])
    assert success.std == pytest.approx([0.2, 0.05])
    assert (success.low, success.high) == ([0.4, 0.9], [0.8, 1.0])
    assert success.wall_time == pytest.approx([3.0, 4.5])
    assert success.train_time == pytest.approx([1.0, 1.5])
    loss = aggregate(groups["lstm"], "loss")
    assert loss.epochs == [1, 2, 3] and loss.mean == pytest.approx([2.0, 1.0, 0.3])
    assert first_reaching(groups["lstm"][0], 0.95) == (3, 3.0, 1.5)
    assert first_reaching(groups["lstm"][1], 0.95) is None


def test_aggregate_refuses_mixed_encoders(runs):
    with pytest.raises(BadInputError, match="several encoders"):
        aggregate([load_run(r) for r in runs], "loss")


def test_load_run_needs_a_log(tmp_path):
    with pytest.raises(BadInputError, match="log.jsonl"):
        load_run(tmp_path)


def test_pomdp_plot_writes_pngs_and_csv(runs, tmp_path, capsys):
    out = tmp_path / "plots"
    assert main(["plot", *map(str, runs), "--out", str(out)]) == 0
    for name in (
        "success_vs_epoch",
        "success_vs_wall_time",
        "success_vs_train_time",
        "loss_vs_epoch",
        "curves",
    ):
        assert (out / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader((out / "curves.csv").open()))
    lstm_success = [r for r in rows if r["encoder"] == "lstm" and r["metric"] == "eval_success_rate"]
    assert [(r["epoch"], float(r["mean"]), r["seeds"]) for r in lstm_success] == [
        ("2", 0.6, "2"),
        ("3", 0.95, "2"),
    ]
    assert str(out / "curves.csv") in capsys.readouterr().out
