"""A push cut at each of its steps (the server drops the connection) leaves a repo that `list --repo` and
`pull` report, and a re-push repairs it to what a completed push leaves: LeRobot loads the newest."""

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from pomdp_datasets.schema import CODEBASE_VERSION
from tests.fixtures.commands import collected, run

REPO = "pomdp/memory-demo"

# Where the push of r2 is cut: the request the server drops (a regex on its path), and how many of the
# matching requests it answers first. A push of the newest version commits, tags it (POST .../tag/...),
# deletes v3.0 (DELETE .../tag/v3.0) and creates v3.0 again (POST .../tag/...).
CUTS = {
    "before-tagging": ("POST", r"/tag/", 0),
    "before-moving-v3.0": ("DELETE", r"/tag/", 0),
    "between-deleting-and-recreating-v3.0": ("POST", r"/tag/", 1),
}
WARNINGS = {
    "before-tagging": "holds demo@r2 but no r2 tag (a push was cut before tagging it); push demo@r2 again",
    "before-moving-v3.0": f"its {CODEBASE_VERSION} tag is on r1, not on the newest version r2",
    "between-deleting-and-recreating-v3.0": f"no {CODEBASE_VERSION} tag, so LeRobotDataset(repo_id) without",
}


@pytest.mark.parametrize("cut", list(CUTS), ids=list(CUTS))
def test_a_cut_push_is_reported_and_a_re_push_repairs_it(capsys, store, hub_env, tmp_path, cut):
    first, second = collected(capsys, "demo"), collected(capsys, "demo", "--seed", "1", "--episodes", "6")
    frames = {ref: store.manifest(ref).frames for ref in (first, second)}
    assert frames[first] != frames[second]
    push = ("datasets", "push", second, "--repo", REPO, "--quiet")
    assert run(capsys, "datasets", "push", first, "--repo", REPO, "--quiet")[0] == 0

    method, path, skip = CUTS[cut]
    hub_env.server.drop_next(method=method, path=path, skip=skip)
    code, _, err = run(capsys, *push)
    assert code == 1 and "could not be reached" in err and "Traceback" not in err
    code, out, err = run(capsys, "datasets", "list", "--repo", REPO)
    assert code == 0 and f"hub:{REPO}@r1" in out
    assert f"warning: hub:{REPO}: " in err and WARNINGS[cut] in err
    if cut == "before-moving-v3.0":
        assert LeRobotDataset(REPO).num_frames == frames[first]  # the newest is not what LeRobot loads
    if cut == "between-deleting-and-recreating-v3.0":
        with pytest.raises(RuntimeError, match="must be tagged with a codebase version"):
            LeRobotDataset(REPO)  # what the cut left: LeRobot refuses the repo
        code, out, err = run(capsys, "datasets", "pull", f"hub:{REPO}@r1", "--quiet")
        assert code == 0 and "verified" in out and WARNINGS[cut] in err

    code, out, err = run(capsys, *push)
    assert code == 0, err
    if cut == "before-tagging":  # made again and tagged
        assert out.startswith(f"pushed hub:{REPO}@r2") and "repaired" not in out
    else:
        assert "nothing to do" in out and f"repaired hub:{REPO}: {WARNINGS[cut]}" in out
    assert run(capsys, "datasets", "list", "--repo", REPO)[2] == ""
    tags = hub_env.server.repo("dataset", REPO).tags
    assert tags[CODEBASE_VERSION] == tags["r2"] != tags["r1"]
    assert LeRobotDataset(REPO).num_frames == frames[second]
    assert LeRobotDataset(REPO, revision="r1").num_frames == frames[first]


def test_a_re_push_of_a_complete_repo_changes_nothing(capsys, store, hub_env):
    ref = collected(capsys, "demo")
    assert run(capsys, "datasets", "push", ref, "--repo", REPO, "--quiet")[0] == 0
    tags = dict(hub_env.server.repo("dataset", REPO).tags)
    code, out, _ = run(capsys, "datasets", "push", ref, "--repo", REPO, "--quiet")
    assert code == 0 and "nothing to do" in out and "repaired" not in out
    assert hub_env.server.repo("dataset", REPO).tags == tags
