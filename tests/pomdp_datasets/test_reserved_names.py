"""Names of the pulled form `hub--ORG--REPO` belong to pulls, and a pull answered from the store checks
that the stored version records coming from that repo and commit before it says "verified"."""

import json
import shutil

import pytest

from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import MANIFEST_FILE, fields_hash
from tests.fixtures.commands import collected, run
from tests.fixtures.hub import hub_offline
from tests.fixtures.publish import publish_episodes

REPO = "pomdp/memory-demo"
PULLED = "hub--pomdp--memory-demo"


@pytest.mark.parametrize(
    "argv",
    [
        ["collect", "--env", "memory-s11", "--episodes", "2", "--name", PULLED, "--quiet"],
        ["datasets", "merge", "demo.shard-0-of-2@r1", "demo.shard-1-of-2@r1", "--name", PULLED, "--quiet"],
        ["a2d", "--name", PULLED, "--rounds", "1", "--episodes", "2", "--quiet"],
    ],
    ids=["collect", "merge", "a2d"],
)
def test_a_name_of_the_pulled_form_is_refused_in_one_line(capsys, store, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert err.strip().splitlines() == [
        f"pomdp: error: dataset name {PULLED!r} is reserved: names starting with hub-- belong to the "
        "versions pomdp datasets pull hub:ORG/REPO@rN registers; choose another name"
    ]
    assert store.names() == []


def test_the_store_publishes_no_pulled_name_without_its_origin(store, make_episode):
    with pytest.raises(BadInputError, match="is reserved"):
        publish_episodes(store, [make_episode(3)], name=PULLED)
    assert store.names() == []


def relabel(folder, drop_hash: bool = False, **fields) -> None:
    """Rewrite a stored manifest's fields, pinned again as a publish would (or unpinned: older code)."""
    path = folder / MANIFEST_FILE
    data = json.loads(path.read_text())
    data.update(fields)
    data["manifest_hash"] = "" if drop_hash else fields_hash(data)
    path.chmod(0o644)
    path.write_text(json.dumps(data))


def test_a_local_version_under_the_pulled_name_is_not_reported_as_pulled(capsys, store, hub_env):
    """What `collect --name hub--pomdp--memory-demo` made before names were reserved."""
    collected(capsys, "demo")
    shutil.copytree(store.root / "demo", store.root / PULLED)
    relabel(store.root / PULLED / "r1", drop_hash=True, name=PULLED)
    for offline in (True, False):
        with hub_offline() if offline else hub_env.server.stopped():
            code, out, err = run(capsys, "datasets", "pull", f"hub:{REPO}@r1", "--quiet")
        assert code == 1 and "verified" not in out
        assert f"{PULLED}@r1 in the store was not pulled from hub:{REPO}@r1 (it records no Hub origin)" in err
        assert err.count("\n") == 1


def test_a_pulled_version_is_reused_only_from_the_commit_it_came_from(capsys, store, hub_env):
    ref = collected(capsys, "demo")
    assert run(capsys, "datasets", "push", ref, "--repo", REPO, "--quiet")[0] == 0
    code, out, _ = run(capsys, "datasets", "pull", f"hub:{REPO}@r1", "--quiet")
    assert code == 0 and "verified" in out
    commit = json.loads((store.root / PULLED / "r1" / MANIFEST_FILE).read_text())["extra"]["hub"]["commit"]
    assert commit == hub_env.server.repo("dataset", REPO).tags["r1"]
    with hub_offline():
        code, out, _ = run(capsys, "datasets", "pull", f"hub:{REPO}@r1", "--quiet")
    assert code == 0 and "verified" in out

    origin = {"repo_id": REPO, "commit": "f" * 40, "name": "demo"}
    relabel(store.root / PULLED / "r1", extra={"hub": origin})
    with hub_offline():
        code, out, err = run(capsys, "datasets", "pull", f"hub:{REPO}@r1", "--quiet")
    assert code == 1 and "verified" not in out
    assert f"was pulled from commit ffffffffffff, but the Hub cache has hub:{REPO}@r1 at {commit[:12]}" in err
