"""``collect --ray``: the bytes of ``--workers 2`` on a local Ray and on a two-node cluster (simulated on this
machine), after a node is lost mid-run too; Ctrl-C publishes nothing, leaves no Ray process, and the kept
batches resume on the cluster to the same hash. Ray starts slowly (~5-10 s here): one cluster per module.
"""

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import ray
from ray._private.test_utils import get_other_nodes
from ray.cluster_utils import Cluster

from collect.collector import CollectRequest, collect
from pomdp_datasets.ray_session import LOCAL
from pomdp_datasets.store import LocalStore
from pomdp_datasets.write_journal import durable_episodes
from tests.collect.test_interrupts import assert_only_resumable_staging
from tests.collect.test_resume import journal_dir, wait_for_durable
from tests.test_no_orphans import alive, descendants

SMALL = {"env": "memory-s11", "expert": "dp", "start": "left_room", "episodes": 40, "seed": 0}
# Long enough (~45,000 frames) that a node can be removed, or a command stopped, while episodes run.
LONG = {**SMALL, "episodes": 4000, "seed": 5, "name": "long"}


def hashes(request: CollectRequest, store: LocalStore) -> tuple[str, str]:
    manifest = collect(request, store, progress=False, command=["test"])
    return manifest.data_hash, manifest.content_hash


@pytest.fixture(scope="module")
def cluster():
    """Two nodes of one CPU each on this machine (the head and one more), for the whole module."""
    two = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    two.add_node(num_cpus=1)
    two.wait_for_nodes()
    yield two
    two.shutdown()


@pytest.fixture(scope="module")
def local_hashes(tmp_path_factory) -> dict[str, tuple[str, str]]:
    """The data and content hashes of SMALL and LONG from two local worker processes (no Ray)."""
    store = LocalStore(tmp_path_factory.mktemp("local"))
    return {
        key: hashes(CollectRequest(**spec, workers=2), store)
        for key, spec in (("small", SMALL), ("long", LONG))
    }


def test_a_two_node_cluster_gives_the_bytes_of_two_workers(cluster, store, local_hashes):
    assert len([node for node in ray_nodes(cluster.address) if node["Alive"]]) == 2
    assert hashes(CollectRequest(**SMALL, ray=cluster.address), store) == local_hashes["small"]


def ray_nodes(address: str) -> list[dict]:
    ray.init(address=address, include_dashboard=False, configure_logging=False, log_to_driver=False)
    try:
        return ray.nodes()
    finally:
        ray.shutdown()


def start_collect(store: Path, *extra: str) -> subprocess.Popen:
    flags = [f"--{key}={value}" for key, value in LONG.items()]
    command = [sys.executable, "-m", "collect.cli", *flags, "--store", str(store), "--quiet", *extra]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_ctrl_c_publishes_nothing_leaves_no_ray_process_and_resumes_on_the_cluster(
    cluster, tmp_path, local_hashes
):
    process = start_collect(tmp_path, "--ray", "--workers", "2")
    wait_for_durable(process, tmp_path, 1, timeout=180)
    ray_processes = descendants(process.pid)  # its raylet, GCS server and workers
    assert ray_processes, "the local Ray runs in processes of the command's own"
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert "interrupted at episode" in last and "--resume" in last and "Traceback" not in err, err
    assert LocalStore(tmp_path).names() == []
    assert_only_resumable_staging(tmp_path, last)
    deadline = time.monotonic() + 10
    while alive(ray_processes) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert alive(ray_processes) == set(), "a Ray process outlived the command"
    # Resumed by the command, as a user would, on the cluster.
    resumed = start_collect(tmp_path, "--resume", "--ray", cluster.address)
    out, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    manifest = LocalStore(tmp_path).manifest(out.strip().splitlines()[-1])
    assert (manifest.data_hash, manifest.content_hash) == local_hashes["long"]


# Last of the cluster's tests: the cluster has one node after it.
def test_a_node_lost_mid_collection_gives_the_same_bytes(cluster, store, local_hashes):
    removed_while_running = threading.Event()

    def remove_once_running() -> None:
        deadline = time.monotonic() + 180
        while not durable_episodes(journal_dir(store.root)) and time.monotonic() < deadline:
            time.sleep(0.02)
        # The node the collection's driver is not attached to, as a machine dies (SIGKILL, no goodbye).
        (node,) = get_other_nodes(cluster, exclude_head=True)
        cluster.remove_node(node, allow_graceful=False)
        if not store.versions("long"):
            removed_while_running.set()

    remover = threading.Thread(target=remove_once_running)
    remover.start()
    try:
        assert hashes(CollectRequest(**LONG, ray=cluster.address), store) == local_hashes["long"]
    finally:
        remover.join(timeout=200)
    assert removed_while_running.is_set(), "the node was removed after the collection had ended"


# After the cluster's tests: with this test first, the in-process drivers of the Ctrl-C test's resume and
# of the node-lost test got OwnerDiedError for their first result (2 runs in 2; both pass without it).
def test_a_local_ray_gives_the_bytes_of_two_workers_and_leaves_the_process_as_it_was(store, local_hashes):
    before = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    hook = sys.excepthook
    assert hashes(CollectRequest(**SMALL, workers=2, ray=LOCAL), store) == local_hashes["small"]
    assert not ray.is_initialized(), "the command's own Ray is shut down with it"
    assert {signum: signal.getsignal(signum) for signum in before} == before
    assert sys.excepthook is hook
    # Its raylet, GCS and workers are gone: the suite's leftover check (tests/fixtures/leftovers.py) fails
    # the test otherwise, as they were this process's children.
