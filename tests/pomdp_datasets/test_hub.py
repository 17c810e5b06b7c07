"""Push, pull and load exact versions through the real huggingface_hub client and a local Hub over HTTP."""

import os
import threading

import pytest
from huggingface_hub.utils import are_progress_bars_disabled
from huggingface_hub.utils import tqdm as hf_tqdm
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main
from pomdp_datasets import hub, hub_pull
from pomdp_datasets.errors import BadInputError, PomdpError
from pomdp_datasets.manifest import IntegrityError
from pomdp_datasets.store import LocalStore
from tests.fixtures.hub import fast_hub_retries, hub_offline

REPO = "pomdp/memory-demo"


def make_version(store: LocalStore, episodes: int, seed: int):
    request = CollectRequest(env="memory-s11", start="left_room", episodes=episodes, seed=seed, name="demo")
    return collect(request, store, progress=False, command=["test"])


@pytest.fixture
def two_versions(store, hub_env):
    first, second = make_version(store, 4, seed=0), make_version(store, 7, seed=1)
    for manifest in (first, second):
        assert hub.push(store, manifest.ref, REPO).status == "pushed"
    return first, second


def test_pull_each_tag_into_an_empty_store_gives_the_same_content(two_versions, tmp_path):
    fresh = LocalStore(tmp_path / "fresh")
    for local in two_versions:
        pulled = hub_pull.pull(fresh, f"hub:{REPO}@{local.version}")
        assert pulled.content_hash == local.content_hash
        assert pulled.ref == f"hub--pomdp--memory-demo@{local.version}"
        assert pulled.extra["hub"]["repo_id"] == REPO
        assert fresh.verify(pulled.ref) == []
    assert [v.version for v in hub.remote_versions(REPO)] == ["r1", "r2"]


def test_lerobot_loads_each_version_by_tag_and_the_newest_by_default(two_versions):
    first, second = two_versions
    assert LeRobotDataset(REPO, revision="r1").num_frames == first.frames
    assert LeRobotDataset(REPO, revision="r2").num_frames == second.frames
    assert first.frames != second.frames
    assert LeRobotDataset(REPO).num_frames == second.frames


def test_card_describes_the_version(two_versions, hub_server):
    card = hub_server.read_file("dataset", REPO, "r2", "README.md").decode()
    assert card.startswith("---\nlicense:")
    for text in (
        "LeRobot",
        "minigrid",
        "pomdp",
        "imitation-learning",
        "data/*/*.parquet",
        "7 |",
        f'LeRobotDataset("{REPO}", revision="r2")',
        "left_room",
        two_versions[1].content_hash,
        f"| layouts | {two_versions[1].layouts} distinct initial states",
    ):
        assert text in card, text


def test_pushing_again_is_a_noop_and_different_content_is_refused(two_versions, tmp_path):
    first, _ = two_versions
    store = LocalStore(os.environ["POMDP_STORE"])
    assert hub.push(store, first.ref, REPO).status == "already there"
    other = LocalStore(tmp_path / "other")
    make_version(other, 5, seed=9)
    with pytest.raises(PomdpError, match="refused.*different content"):
        hub.push(other, "demo@r1", REPO)
    assert hub_pull.pull(LocalStore(tmp_path / "check"), f"hub:{REPO}@r1").content_hash == first.content_hash


def test_offline_a_cached_version_loads_and_an_uncached_one_fails_clearly(two_versions, tmp_path):
    hub_pull.pull(LocalStore(tmp_path / "online"), f"hub:{REPO}@r1")  # now in the Hub cache
    with hub_offline():
        pulled = hub_pull.pull(LocalStore(tmp_path / "offline"), f"hub:{REPO}@r1")
        assert pulled.content_hash == two_versions[0].content_hash
        with pytest.raises(PomdpError, match="offline") as err:
            hub_pull.pull(LocalStore(tmp_path / "offline"), f"hub:{REPO}@r2")
        assert "r2" in str(err.value)
    assert LocalStore(tmp_path / "offline").versions("hub--pomdp--memory-demo") == ["r1"]


def test_a_corrupted_download_is_detected_named_and_not_registered(two_versions, tmp_path, hub_env):
    hub_pull.pull(LocalStore(tmp_path / "first"), f"hub:{REPO}@r1")
    (link,) = hub_env.hub_cache.rglob("snapshots/*/data/chunk-000/file-000.parquet")
    data_blob = link.resolve()
    raw = bytearray(data_blob.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data_blob.write_bytes(bytes(raw))
    target = LocalStore(tmp_path / "second")
    with hub_offline(), pytest.raises(IntegrityError, match="modified: data/chunk-000/file-000.parquet"):
        hub_pull.pull(target, f"hub:{REPO}@r1")
    assert target.names() == []


def test_hub_failures_are_clear_and_leave_the_store_unchanged(store, hub_env, hub_server, tmp_path):
    make_version(store, 3, seed=0)
    before = sorted(p.relative_to(store.root) for p in store.root.rglob("*") if ".staging" not in p.parts)
    hub_server.fail_next(count=None, status=500, path="/commit/")
    with fast_hub_retries(), pytest.raises(PomdpError, match="HTTP 500"):
        hub.push(store, "demo@r1", REPO)
    hub_server.clear_faults()
    assert hub.remote_versions(REPO) == []
    with hub_server.stopped(), fast_hub_retries(), pytest.raises(PomdpError, match="could not be reached"):
        hub_pull.pull(store, f"hub:{REPO}@r1")
    after = sorted(p.relative_to(store.root) for p in store.root.rglob("*") if ".staging" not in p.parts)
    assert before == after


def test_a_slow_hub_times_out_with_a_clear_error(store, hub_env, hub_server, monkeypatch, tmp_path):
    make_version(store, 3, seed=0)
    hub.push(store, "demo@r1", REPO)
    from huggingface_hub import constants

    monkeypatch.setattr(constants, "HF_HUB_ETAG_TIMEOUT", 0.3)
    monkeypatch.setattr(constants, "HF_HUB_DOWNLOAD_TIMEOUT", 0.3)
    hub_server.delay_next(1.0, count=None, path="/resolve/")
    fresh = LocalStore(tmp_path / "fresh")
    with fast_hub_retries(), pytest.raises(PomdpError, match=r"pull hub:.*@r1: the Hub at .* could not be"):
        hub_pull.pull(fresh, f"hub:{REPO}@r1")
    assert fresh.names() == []


@pytest.mark.parametrize(
    "ref", ["hub:nope/missing@r1", f"hub:{REPO}@r9"], ids=["unknown-repo", "unknown-version"]
)
def test_unknown_repo_or_version_is_bad_input(two_versions, tmp_path, ref):
    with pytest.raises(BadInputError) as err:
        hub_pull.pull(LocalStore(tmp_path / "x"), ref)
    assert ref.removeprefix("hub:").split("@")[0] in str(err.value)


def test_cli_push_pull_list_and_diff(store, hub_env, capsys, tmp_path):
    make_version(store, 3, seed=0)
    make_version(store, 5, seed=2)
    for ref in ("demo@r1", "demo@r2"):
        assert pomdp_main(["datasets", "push", ref, "--repo", REPO, "--endpoint", hub_env.endpoint]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"hub:{REPO}@r2"
    assert pomdp_main(["datasets", "push", "demo@r2", "--repo", REPO]) == 0
    assert "nothing to do" in capsys.readouterr().out
    assert pomdp_main(["datasets", "list", "--repo", REPO]) == 0
    listing = capsys.readouterr().out
    assert f"hub:{REPO}@r1" in listing and f"hub:{REPO}@r2" in listing
    fresh = str(tmp_path / "fresh")
    assert pomdp_main(["datasets", "pull", f"hub:{REPO}@r2", "--store", fresh]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "hub--pomdp--memory-demo@r2"
    assert pomdp_main(["datasets", "diff", "demo@r1", "demo@r2"]) == 0
    diff = capsys.readouterr().out
    assert "episodes: 3 -> 5" in diff and "seed: 0 -> 2" in diff and "file changed: data/" in diff


def test_the_token_never_appears_in_output_or_files(store, hub_env, hub_server, capsys):
    secret = "hf_SECRET_token_value_123"
    make_version(store, 3, seed=0)
    assert pomdp_main(["datasets", "push", "demo@r1", "--repo", REPO, "--token", secret]) == 0
    hub_server.fail_next(count=None, status=500, path="/preupload/")
    make_version(store, 4, seed=1)
    with fast_hub_retries():
        assert pomdp_main(["datasets", "push", "demo@r2", "--repo", REPO, "--token", secret]) == 1
    out, err = capsys.readouterr()
    assert secret not in out + err
    card = hub_server.read_file("dataset", REPO, "r1", "README.md").decode()
    manifest = hub_server.read_file("dataset", REPO, "r1", "manifest.json").decode()
    assert secret not in card + manifest


def test_resolve_dataset_takes_local_and_hub_refs(two_versions, store, tmp_path):
    from pomdp_datasets.resolve import resolve_dataset

    manifest, root = resolve_dataset("demo", store)
    assert manifest.version == "r2" and root == store.path("demo@r2")
    fresh = LocalStore(tmp_path / "fresh")
    manifest, root = resolve_dataset(f"hub:{REPO}@r1", fresh)
    assert manifest.content_hash == two_versions[0].content_hash and (root / "meta/info.json").is_file()


def test_two_concurrent_pushes_of_one_version_leave_one_clean_tag(store, hub_env, hub_server):
    import threading

    make_version(store, 4, seed=0)
    results, errors = [], []

    def push_once() -> None:
        try:
            results.append(hub.push(store, "demo@r1", REPO).status)
        except Exception as err:  # noqa: BLE001 - surfaced by the assertion below
            errors.append(err)

    threads = [threading.Thread(target=push_once) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert sorted(results) == ["already there", "pushed"]
    versions = hub.remote_versions(REPO)
    assert [v.version for v in versions] == ["r1"]
    assert versions[0].manifest.content_hash == store.manifest("demo@r1").content_hash
    pulled = hub_pull.pull(LocalStore(store.root.parent / "fresh"), f"hub:{REPO}@r1")
    assert pulled.content_hash == store.manifest("demo@r1").content_hash


def monitor_threads() -> list:
    return [t for t in threading.enumerate() if type(t).__name__ == "TMonitor"]


def hub_bar_settings() -> tuple:
    """huggingface_hub's process-wide bar state (other tests may have changed it before this one)."""
    return are_progress_bars_disabled(), hf_tqdm.monitor_interval, "monitor_interval" in vars(hf_tqdm)


def test_push_and_pull_show_bars_on_stderr_unless_quiet(store, hub_env, capsys, tmp_path):
    make_version(store, 3, seed=0)
    make_version(store, 4, seed=1)
    monitors = monitor_threads()
    settings = hub_bar_settings()
    assert pomdp_main(["datasets", "push", "demo@r1", "--repo", REPO]) == 0
    err = capsys.readouterr().err
    assert "verify demo@r1" in err and "100%" in err
    assert pomdp_main(["datasets", "push", "demo@r2", "--repo", REPO, "--quiet"]) == 0
    assert capsys.readouterr().err == ""

    pull = ["datasets", "pull", f"hub:{REPO}@r1", "--store"]
    assert pomdp_main([*pull, str(tmp_path / "shown")]) == 0
    out, err = capsys.readouterr()
    assert out.strip().endswith("hub--pomdp--memory-demo@r1")
    assert "Fetching" in err and "verify demo@r1" in err and "100%" in err  # download, then hashing
    assert pomdp_main([*pull, str(tmp_path / "quiet"), "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert out.strip().endswith("hub--pomdp--memory-demo@r1") and err == ""

    # huggingface_hub's own settings are as they were, and no bar started tqdm's monitor thread.
    assert (
        are_progress_bars_disabled(),
        hf_tqdm.monitor_interval,
        "monitor_interval" in vars(hf_tqdm),
    ) == settings
    assert monitor_threads() == monitors
