"""Grounding speed on a full 200 x 200 grid (1 m cells) of the default region: the expert
rules and the learned grounders, first call for a landmark (features / backbone) and cached
calls (another relation on the same landmark); the learned grounders with each number of
dihedral views given (``--views``; the default grounder averages 4). With ``--kinds``, each kind
of landmark (building, street, intersection, place) apart, with the relations that apply to it,
for the grounders that take it; ``--load N`` also measures with N busy processes beside it.
Prints figures; asserts nothing.

    .venv/bin/python benchmarks/bench_ground.py [--repeat 5] [--views 1 4] [--kinds] [--load 2]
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


def measure(g, repeat: int, kind: str = "building") -> tuple[float, float, float]:
    """(first-call median, cached median, cached p95) in ms over landmarks of ``kind`` and the
    relations that apply to them."""
    from chatsearch.ground.semantics import relations_for

    firsts, cached = [], []
    for k in range(repeat):
        load_region.cache_clear()
        m = load_region(DEFAULT_MAP)  # fresh map object: empty caches
        grid = Grid.for_map(m, 1.0)
        lms = m.landmarks(kind)
        lm = lms[k % len(lms)]
        t = time.perf_counter()
        g.likelihood(Observation("bag", "near", lm.id), m, grid)
        firsts.append((time.perf_counter() - t) * 1e3)
        lm, rels = lm.id, relations_for(m, lm)
        for rel in rels:
            t = time.perf_counter()
            g.likelihood(Observation("bag", rel, lm), m, grid)
            cached.append((time.perf_counter() - t) * 1e3)
    cached.sort()
    return statistics.median(firsts), statistics.median(cached), cached[int(0.95 * (len(cached) - 1))]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--views", type=int, nargs="+", default=[1, 4], choices=[1, 2, 4, 8])
    ap.add_argument("--kinds", action="store_true", help="each kind of landmark apart")
    ap.add_argument("--load", type=int, default=0, help="also measure with this many busy processes")
    args = ap.parse_args()
    print(f"torch threads: {torch.get_num_threads()}; grid 200 x 200 cells of 1 m on {DEFAULT_MAP}")
    if args.kinds:
        return by_kind(args)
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


def by_kind(args) -> None:
    """Each kind of landmark apart, idle and (``--load``) beside busy processes."""
    from chatsearch.ground.base import grounds_kind
    from chatsearch.world.types import LANDMARK_KINDS

    from _load import busy

    runs = [("expert", {})] + [("fplgn", {"views": v}) for v in args.views]
    grounders = {}
    for name, kw in runs:
        label = name + (f" ({kw['views']} view{'s' * (kw['views'] > 1)})" if kw else "")
        try:
            grounders[label] = get_grounder(name, **kw)
        except ChatsearchError as e:
            print(f"{label:18s} unavailable: {e}")
    for load in ([0, args.load] if args.load else [0]):
        with busy(load):
            print(f"-- {'idle' if not load else f'{load} busy processes beside it'}")
            for label, g in grounders.items():
                for kind in LANDMARK_KINDS:
                    if not grounds_kind(g, kind):
                        print(f"{label:18s} {kind:12s} not grounded by these weights")
                        continue
                    f, c, p95 = measure(g, args.repeat, kind)
                    print(f"{label:18s} {kind:12s} first call median {f:7.1f} ms; cached (another relation) "
                          f"median {c:6.1f} ms, p95 {p95:6.1f} ms")


if __name__ == "__main__":
    main()
