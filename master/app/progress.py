"""Progress bars of the command line: one library (tqdm) for every long job.

Shown on stderr only when it is a terminal (a log file or a pipe gets no progress lines),
refreshed at most twice a second, and only once a job has run for a moment.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")


def _enabled(quiet: bool) -> bool:
    return not quiet and sys.stderr.isatty()


def run_progress(label: str, quiet: bool = False) -> Callable[[float, float], None] | None:
    """A ``progress(t, stop)`` callback for :func:`master.engine.cosim.simulate`: a bar of
    the simulated time; None when nothing would be shown."""
    if not _enabled(quiet):
        return None
    from tqdm import tqdm

    bar = None

    def report(t: float, stop: float) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=stop, desc=label, unit="s sim", unit_scale=False, leave=False,
                       delay=1.0, mininterval=0.5, file=sys.stderr,
                       bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:g} s "
                                  "simulated [{elapsed}<{remaining}]")
        bar.update(t - bar.n)
        if t >= stop:
            bar.close()

    return report


def steps(items: Iterable[T], label: str, total: int | None = None,
          quiet: bool = False) -> Iterator[T]:
    """``items`` with a bar of how many are done (e.g. the runs of a study)."""
    if not _enabled(quiet):
        yield from items
        return
    from tqdm import tqdm

    yield from tqdm(items, desc=label, total=total, leave=False, delay=1.0, mininterval=0.5,
                    file=sys.stderr)
