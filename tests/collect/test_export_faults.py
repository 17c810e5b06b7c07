"""`pomdp datasets export` on a full disk: one line naming the folder, exit 1, nothing half-written (no
staging folder, no empty namespace folder); with room again the same export succeeds."""

import pytest

from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main
from tests.fixtures.disk import resize

pytest.importorskip("minari")


def test_a_full_disk_during_a_minari_export_is_one_line_and_leaves_nothing(store, small_disk, capsys):
    ref = collect(CollectRequest(env="memory-s7", episodes=300, seed=1), store, progress=False).ref
    disk = small_disk(0.2)  # less than the export takes
    out = disk / "minari"
    argv = ["datasets", "export", ref, "--out", str(out), "--quiet"]
    assert pomdp_main(argv) == 1
    captured = capsys.readouterr()
    [line] = captured.err.strip().splitlines()
    assert "disk full" in line and str(out) in line and "Traceback" not in captured.err, line
    assert list(disk.iterdir()) == [], "no staging or namespace folder is left"

    resize(disk, 64)
    assert pomdp_main(argv) == 0
    assert (out / "pomdp-il" / "memory-s7-dp-default-v1" / "data" / "metadata.json").is_file()
