"""A rerun of the same collection adds no identical version: it reuses the latest one and says so."""

from collect import provenance
from collect.cli import main as collect_main
from collect.collector import CollectRequest, collect

TINY = ["--env", "memory-s7", "--start", "left_room", "--episodes", "4", "--quiet"]


def run(capsys, *extra: str) -> tuple[int, list[str], str]:
    code = collect_main([*TINY, *extra])
    out, err = capsys.readouterr()
    return code, out.strip().splitlines(), err


def test_the_same_request_reuses_the_latest_version(capsys, store):
    code, lines, err = run(capsys, "--seed", "0")
    assert code == 0 and lines[-1] == "memory-s7-dp-left_room@r1" and "reusing" not in err
    first = store.manifest("memory-s7-dp-left_room@r1")
    code, again, err = run(capsys, "--seed", "0", "--workers", "2")  # workers do not change the bytes
    assert code == 0 and again == lines
    assert "memory-s7-dp-left_room@r1 already holds exactly this content; reusing it" in err
    assert store.versions("memory-s7-dp-left_room") == ["r1"]
    assert store.manifest("memory-s7-dp-left_room@r1") == first  # untouched: versions are immutable
    assert store.verify("memory-s7-dp-left_room@r1") == []


def test_other_content_is_a_new_version(capsys, store):
    run(capsys, "--seed", "0")
    code, lines, err = run(capsys, "--seed", "1")
    assert code == 0 and lines[-1] == "memory-s7-dp-left_room@r2" and "reusing" not in err
    # Only the latest version is compared: seed 0 again after seed 1 is a third version.
    assert run(capsys, "--seed", "0")[1][-1] == "memory-s7-dp-left_room@r3"
    assert not any((store.root / ".staging").iterdir())


def test_the_same_bytes_from_another_request_or_code_are_a_new_version(capsys, store, monkeypatch):
    request = CollectRequest(env="memory-s7", start="left_room", episodes=4, seed=0)
    first = collect(request, store, progress=False)
    monkeypatch.setattr(provenance, "git_commit_of_code", lambda: "1" * 40)  # other code, the same bytes
    other = collect(request, store, progress=False)
    assert (first.version, other.version) == ("r1", "r2") and other.content_hash == first.content_hash
    parented = collect(CollectRequest(**{**vars(request), "parent": other.ref}), store, progress=False)
    assert parented.version == "r3" and parented.parent == other.ref  # another lineage, another version
    assert "reusing" not in capsys.readouterr().err
