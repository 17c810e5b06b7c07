"""A command refused right after it loaded a dataset exits with its own code, never an abort at exit.

Before ``cliutil.exit_process``, ``pomdp train`` with a bad ``--policy-arg`` printed its one line and then
aborted in a third to a half of the runs ("terminate called without an active exception", exit 134):
Arrow's I/O threads, still releasing the Parquet read's Python objects, were ended mid-destructor by the
interpreter's finalization. Repeated here, one run at a time (runs side by side on a busy machine hid
it), so that the old behaviour fails: 10 runs, each aborting with probability >= 1/3, all pass with
probability (2/3)^10 < 2% (it failed on the first try here).
"""

import subprocess
import sys

import pytest

from collect.collector import CollectRequest, collect

# (the bad arguments, runs)
BAD_ARGS = {
    "unknown-belief-entries": (["--policy-arg", "belief_entries=nonsense"], 8),
    "belief-head-without-belief-loss": (["--policy-arg", "head_input=belief", "--belief-weight", "0"], 2),
}


@pytest.mark.parametrize("case", BAD_ARGS, ids=list(BAD_ARGS))
def test_train_refused_on_a_bad_policy_arg_exits_2_every_time(case, store, tmp_path):
    ref = collect(CollectRequest(env="memory-s7", episodes=3, seed=0), store, progress=False).ref
    arguments, runs = BAD_ARGS[case]
    command = [sys.executable, "-m", "pomdp_cli", "train", "--policy", "lstm", "--dataset", ref]
    command += ["--store", str(store.root), "--out", str(tmp_path / "run"), *arguments]
    for _ in range(runs):
        result = subprocess.run(command, capture_output=True, text=True, timeout=300)
        assert result.returncode == 2, result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "run").exists(), "nothing was written"
