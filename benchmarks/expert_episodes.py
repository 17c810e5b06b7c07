"""What ``dp_check.py`` and ``babyai_check.py`` share: an expert's episode through the collection loop's
expert interface, its replay in a fresh env, and a deadline that stops a budgeted run mid-seed."""

import contextlib
import signal
import time


def episode(env, expert, seed: int) -> tuple[float, list[int], float]:
    """Reset, let the expert plan and act to the end: ``(planning seconds, actions, loop seconds)``."""
    start = time.perf_counter()
    env.reset(seed=seed)
    t = time.perf_counter()
    expert.reset(env)
    planning = time.perf_counter() - t
    actions = []
    while True:
        actions.append(expert.act(env))
        _, _, terminated, truncated, _ = env.step(actions[-1])
        if terminated or truncated:
            return planning, actions, time.perf_counter() - start


def replay(env, seed: int, actions: list[int]) -> tuple[bool, float]:
    """The same actions in a fresh env: ``(success, seconds)``."""
    start = time.perf_counter()
    env.reset(seed=seed)
    for i, action in enumerate(actions):
        _, reward, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return i == len(actions) - 1 and terminated and reward > 0, time.perf_counter() - start
    return False, time.perf_counter() - start


class BudgetSpent(Exception):
    """A budget ran out in the middle of a seed."""


def _alarm(signum, frame):
    raise BudgetSpent


@contextlib.contextmanager
def deadline(seconds: float):
    """Raise :class:`BudgetSpent` inside the block once ``seconds`` have passed."""
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
