"""Evaluation speed: the wall time of Table I (``chatsearch evaluate``: every shipped grounder's
NLL on the simulated crowd's held-out test split) per model, and C-LGN's first call for a
landmark (a new landmark's likelihood over the full 200 x 200 grid of 1 m cells of the default
region: input window, backbone, every cell's map embedding, the head), on idle cores and while
other processes keep every core busy (the benchmark starts that load itself). Prints figures
only; asserts nothing.

    .venv/bin/python benchmarks/bench_evaluate.py [--regions 14] [--landmarks 5] [--load 2] [--threads 1,2]

torch's threads wait passively (``OMP_WAIT_POLICY=PASSIVE``, which ``chatsearch.ground.fplgn``
sets unless the environment says otherwise): run with ``OMP_WAIT_POLICY=ACTIVE`` to see what
spinning threads cost on a busy machine. The crowd data comes from the cache (``chatsearch data``
builds it, a few minutes the first time).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from _load import busy  # benchmarks/_load.py

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def table_one(crowd) -> dict[str, tuple[float, float]]:
    """model -> (seconds, mean NLL) of ``predict`` over ``crowd``, fresh grounders (empty caches)."""
    from chatsearch.lab.evaluate import available_grounders, nll, predict

    models, missing = available_grounders()
    for name, why in missing.items():
        print(f"    {name:18s} missing: {why}")
    y = crowd.label.astype(float)
    out = {}
    for name, g in models.items():
        t = time.perf_counter()
        p = predict(g, crowd)
        out[name] = (time.perf_counter() - t, float(nll(p, y).mean()))
    return out


def fresh_map():
    """The default region as a new map object (nothing cached on it), the shared one untouched."""
    from chatsearch.world.regions import DEFAULT_MAP, load_region

    return load_region.__wrapped__(DEFAULT_MAP)


def first_calls(landmarks: int) -> list[float]:
    """Seconds of C-LGN's ``likelihood`` for each of ``landmarks`` landmarks of the default
    region, each time by a freshly loaded grounder on a freshly loaded map (nothing cached)."""
    from chatsearch.ground.base import get_grounder
    from chatsearch.vocab import Observation
    from chatsearch.world.types import Grid

    out = []
    for k in range(landmarks):
        g, m = get_grounder("clgn"), fresh_map()
        grid = Grid.for_map(m, 1.0)
        lm = m.buildings[(k + 1) % len(m.buildings)].id
        t = time.perf_counter()
        g.likelihood(Observation("bag", "near", lm), m, grid)
        out.append(time.perf_counter() - t)
    return out


def main() -> None:
    import numpy as np
    import torch

    from chatsearch.errors import ChatsearchError
    from chatsearch.ground.base import get_grounder
    from chatsearch.lab.data import DataConfig, build_data, load_crowd_csv
    from chatsearch.vocab import Observation
    from chatsearch.world.regions import DEFAULT_MAP, load_region
    from chatsearch.world.types import Grid

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regions", default="14",
                    help="held-out regions of Table I to time: how many (the first in name order; 14, the default: "
                         "the full table) or their names, comma-separated")
    ap.add_argument("--landmarks", type=int, default=5, help="landmarks for C-LGN's first call")
    ap.add_argument("--load", type=int, default=os.cpu_count() or 2, help="busy processes for the loaded runs")
    ap.add_argument("--threads", default=str(torch.get_num_threads()), help="torch thread counts to measure")
    ap.add_argument("--skip-table", action="store_true", help="only C-LGN's first call")
    args = ap.parse_args()

    crowd = load_crowd_csv(build_data(DataConfig()).crowd_test)
    regions = sorted(set(crowd.region.tolist()))
    regions = regions[: int(args.regions)] if args.regions.isdigit() else args.regions.split(",")
    crowd = crowd.subset(np.isin(crowd.region, regions))
    t = time.perf_counter()
    for r in regions:
        load_region(r)
    maps_s = time.perf_counter() - t
    print(f"Table I on {len(crowd)} judgements over {len(regions)} held-out regions (maps loaded in {maps_s:.1f} s, "
          f"not counted); C-LGN first call on {args.landmarks} landmarks of {DEFAULT_MAP}, 200 x 200 cells of 1 m; "
          f"{os.cpu_count()} cores; OMP_WAIT_POLICY={os.environ['OMP_WAIT_POLICY']}")
    try:
        get_grounder("clgn")
        clgn = True
    except ChatsearchError as e:
        clgn = False
        print(f"clgn unavailable: {e}")
    for th in (int(x) for x in args.threads.split(",")):
        torch.set_num_threads(th)
        if clgn:  # the process's very first call (one-time set-up), not counted below
            g, m = get_grounder("clgn"), fresh_map()
            t = time.perf_counter()
            g.likelihood(Observation("bag", "near", m.buildings[0].id), m, Grid.for_map(m, 1.0))
            print(f"torch threads {th}: warm-up call {time.perf_counter() - t:.2f} s")
        for loaded in (False, True):
            where = f"under load ({args.load} busy processes)" if loaded else "idle cores"
            print(f"  {where} (load average before: {os.getloadavg()[0]:.1f})")
            with busy(args.load if loaded else 0):
                if clgn:
                    f = first_calls(args.landmarks)
                    print(f"    C-LGN first call per landmark: mean {statistics.mean(f):.2f} s, "
                          f"max {max(f):.2f} s")
                if not args.skip_table:
                    res = table_one(crowd)
            if args.skip_table:
                continue
            total = sum(s for s, _ in res.values())
            print(f"    Table I: {total:6.1f} s in all")
            for name, (s, v) in res.items():
                print(f"      {name:18s} {s:6.1f} s  (mean NLL {v:.6f})")


if __name__ == "__main__":
    main()
