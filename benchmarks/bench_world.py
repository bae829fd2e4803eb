"""Map-layer speed: load every bundled region, rasterise a region at 1 m/cell, and a
500 m x 500 m procedural map. Prints figures; asserts nothing.

    .venv/bin/python benchmarks/bench_world.py [--repeat 20]
"""

from __future__ import annotations

import argparse
import statistics
import time

from chatsearch.world.procedural import procedural_map
from chatsearch.world.raster import rasterize
from chatsearch.world.regions import DEFAULT_MAP, list_regions, load_region
from chatsearch.world.types import Grid


def timed(fn, repeat: int) -> tuple[float, float]:
    """(median, best) wall time in milliseconds over ``repeat`` calls."""
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t) * 1e3)
    return statistics.median(ts), min(ts)


def raster_figures(make_map, label: str, repeat: int) -> None:
    """First call (empty cache: building index, entrances, roads) and cached calls."""
    firsts = []
    for _ in range(repeat):
        m = make_map()  # a fresh object, so its cache starts empty
        grid = Grid.for_map(m, 1.0)
        t = time.perf_counter()
        rasterize(m, "building 1", grid)
        firsts.append((time.perf_counter() - t) * 1e3)
    refs = [b.id for b in m.buildings]
    k = iter(range(10**9))
    med, best = timed(lambda: rasterize(m, refs[next(k) % len(refs)], grid), repeat * 5)
    print(f"rasterise {label} ({grid.shape[0]}x{grid.shape[1]} cells at 1 m, {len(m.buildings)} buildings): "
          f"first call median {statistics.median(firsts):.1f} ms; cached median {med:.2f} ms (best {best:.2f} ms)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    names = list_regions()

    def load_all():
        load_region.cache_clear()
        for n in names:
            load_region(n)

    med, best = timed(load_all, max(3, args.repeat // 4))
    print(f"load all {len(names)} bundled regions (GeoJSON): median {med:.0f} ms (best {best:.0f} ms)")

    def fresh_region():
        load_region.cache_clear()
        return load_region(DEFAULT_MAP)

    raster_figures(fresh_region, f"region {DEFAULT_MAP}", args.repeat)
    big = procedural_map(0, size=(500.0, 500.0))
    print(f"procedural 500 m x 500 m map: {len(big.buildings)} buildings, generated in "
          f"{timed(lambda: procedural_map(0, size=(500.0, 500.0)), 5)[0]:.0f} ms (median of 5)")
    raster_figures(lambda: procedural_map(0, size=(500.0, 500.0)), "procedural 500 m x 500 m", max(3, args.repeat // 4))


if __name__ == "__main__":
    main()
