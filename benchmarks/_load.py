"""Background load for the benchmarks: ``busy(n)`` keeps ``n`` processes spinning on the CPU for
the length of a ``with`` block, so a benchmark measures how a figure degrades on a busy machine."""

from __future__ import annotations

import multiprocessing as mp
from contextlib import contextmanager


def _burn(stop) -> None:  # one busy core
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x = (x * 1103515245 + 12345) & 0xFFFFFFFF


@contextmanager
def busy(n: int):
    stop = mp.Event()
    procs = [mp.Process(target=_burn, args=(stop,), daemon=True) for _ in range(n)]
    for p in procs:
        p.start()
    try:
        yield
    finally:
        stop.set()
        for p in procs:
            p.join()
