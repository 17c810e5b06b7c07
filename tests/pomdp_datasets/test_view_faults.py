"""`pomdp datasets view` of a version whose files were truncated: one line naming the file, exit 1, no
picture written (view verifies the version before it decodes anything)."""

import os

import pytest

from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main

DAMAGED = {
    "data-truncated": ("data/chunk-000/file-000.parquet", 2000),
    "data-empty": ("data/chunk-000/file-000.parquet", 0),
    "episodes-meta-truncated": ("meta/episodes/chunk-000/file-000.parquet", 500),
    "info-truncated": ("meta/info.json", 40),
}


@pytest.mark.parametrize("case", DAMAGED, ids=list(DAMAGED))
def test_view_of_a_truncated_file_is_one_line(case, store, tmp_path, monkeypatch, capsys):
    ref = collect(CollectRequest(env="memory-s7", episodes=3, seed=0), store, progress=False).ref
    relative, size = DAMAGED[case]
    path = store.path(ref) / relative
    os.chmod(path, 0o644)
    path.write_bytes(path.read_bytes()[:size])
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    assert pomdp_main(["datasets", "view", ref]) == 1
    captured = capsys.readouterr()
    [line] = captured.err.strip().splitlines()
    assert "does not match its manifest" in line and relative in line and "Traceback" not in captured.err, (
        line
    )
    assert not list(tmp_path.glob("*.gif")), "no picture was written"
