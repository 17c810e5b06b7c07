"""Progress bars for the commands: tqdm on stderr, off with ``--quiet``, and never a monitor thread.

tqdm's monitor is a thread started with a process's first bar; it outlives the bar, and a process with
more than one thread starts its workers from a fork server instead of forking them
(:mod:`pomdp_datasets.processes`), so every bar here is a :class:`QuietBar`.
"""

import contextlib
import sys
from collections.abc import Iterator

from tqdm import tqdm


class QuietBar(tqdm):
    """A tqdm bar without tqdm's monitor thread, written to stderr unless told otherwise."""

    monitor_interval = 0

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("file", sys.stderr)  # the stream at the bar's start: pytest's capsys sees it
        super().__init__(*args, **kwargs)


def bar(total: float | None, unit: str, desc: str, enabled: bool, **kwargs) -> QuietBar:
    """A :class:`QuietBar` of ``total`` units, or a disabled one (drawing nothing) when not ``enabled``.

    ``unit="B"`` counts bytes with SI prefixes (kB, MB).
    """
    if unit == "B":
        kwargs.update(unit_scale=True, unit_divisor=1000)
    return QuietBar(total=total, unit=unit, desc=desc, disable=not enabled, **kwargs)


@contextlib.contextmanager
def library_bars(enabled: bool) -> Iterator[type[QuietBar]]:
    """A :class:`QuietBar` class for a library's ``tqdm_class`` argument, for the block: its bars draw
    only when ``enabled``, whatever the library passes, and any the library leaves open are closed at the
    end (else they keep their screen lines until garbage collected, and the next bar draws below them)."""
    made: list[QuietBar] = []

    class Bar(QuietBar):
        def __init__(self, *args, **kwargs):
            kwargs["disable"] = not enabled
            super().__init__(*args, **kwargs)
            made.append(self)

    try:
        yield Bar
    finally:
        for made_bar in made:
            made_bar.close()


__all__ = ["QuietBar", "bar", "library_bars"]
