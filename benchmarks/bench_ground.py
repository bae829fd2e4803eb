"""Grounding speed on a full 200 x 200 grid (1 m cells) of the default region: the expert
rules and the learned grounders, first call for a landmark (features / backbone) and cached
calls (another relation on the same landmark); the learned grounders with each number of
dihedral views given (``--views``; the default grounder averages 4). Prints figures; asserts nothing.

    .venv/bin/python benchmarks/bench_ground.py [--repeat 5] [--views 1 4]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from chatsearch.errors import ChatsearchError
from chatsearch.ground.base import get_grounder
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.regions import DEFAULT_MAP, load_region
from chatsearch.world.types import Grid


def measure(g, repeat: int) -> tuple[float, float, float]:
    """(first-call median, cached median, cached p95) in ms over landmarks and relations."""
    firsts, cached = [], []
    for k in range(repeat):
        load_region.cache_clear()
        m = load_region(DEFAULT_MAP)  # fresh map object: empty caches
        grid = Grid.for_map(m, 1.0)
        lm = m.buildings[k % len(m.buildings)].id
        t = time.perf_counter()
        g.likelihood(Observation("bag", "near", lm), m, grid)
        firsts.append((time.perf_counter() - t) * 1e3)
        for rel in RELATIONS:
            t = time.perf_counter()
            g.likelihood(Observation("bag", rel, lm), m, grid)
            cached.append((time.perf_counter() - t) * 1e3)
    cached.sort()
    return statistics.median(firsts), statistics.median(cached), cached[int(0.95 * (len(cached) - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--views", type=int, nargs="+", default=[1, 4], choices=[1, 2, 4, 8])
    args = ap.parse_args()
    print(f"torch threads: {torch.get_num_threads()}; grid 200 x 200 cells of 1 m on {DEFAULT_MAP}")
    results = {}
    runs = [("expert", {})] + [(n, {"views": v}) for n in ("fplgn", "clgn") for v in args.views]
    for name, kw in runs:
        label = name + (f" ({kw['views']} view{'s' * (kw['views'] > 1)})" if kw else "")
        try:
            g = get_grounder(name, **kw)
        except ChatsearchError as e:
            print(f"{label:18s} unavailable: {e}")
            continue
        results[label] = measure(g, args.repeat)
        f, c, p95 = results[label]
        print(f"{label:18s} first call (new landmark) median {f:7.1f} ms; cached (new relation) median {c:6.1f} ms, "
              f"p95 {p95:6.1f} ms")
    if "expert" in results:
        for label, (f, c, _) in results.items():
            if label != "expert":
                print(f"{label}/expert ratio: first call {f / results['expert'][0]:.1f}x, "
                      f"cached {c / results['expert'][1]:.1f}x")


if __name__ == "__main__":
    main()
