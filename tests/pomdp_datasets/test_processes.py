import subprocess
import sys

PROBE = """
import threading, time
from pomdp_datasets.processes import thread_count, worker_context
print(thread_count(), worker_context().get_start_method())
stop = threading.Event()
thread = threading.Thread(target=stop.wait)
thread.start()
print(thread_count(), worker_context().get_start_method())
stop.set()
"""


def test_workers_fork_only_while_the_process_is_single_threaded():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, check=True).stdout
    assert out.split("\n")[:2] == ["1 fork", "2 forkserver"]


NATIVE = """
import threading, torch
from pomdp_datasets.processes import thread_count, worker_context
torch.set_num_threads(2)
torch.ones(256, 256) @ torch.ones(256, 256)  # starts torch's intra-op pool (native threads)
print(threading.active_count(), thread_count() > 1, worker_context().get_start_method())
"""


def test_torchs_native_threads_count_too():
    out = subprocess.run([sys.executable, "-c", NATIVE], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["1", "True", "forkserver"]
