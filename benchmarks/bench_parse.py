"""Parser speed: model load, the first call, and per-sentence latency (median, p95) of the default
(tuned) LLM parser on a parse benchmark's sentences, on idle cores and while other processes
keep every core busy (the benchmark starts that load itself). Prints figures only.

    .venv/bin/python benchmarks/bench_parse.py [FILE.jsonl ...] [--threads 1,2] [--n 120]

llama.cpp's threads wait passively (``OMP_WAIT_POLICY=PASSIVE``, which the parser sets unless the
environment says otherwise): spinning threads fight a busy machine for its cores.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

from _load import busy  # benchmarks/_load.py

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")



def _measure(parser, records) -> list[float]:
    lat = []
    for r in records:
        t = time.perf_counter()
        parser.parse_utterance(r.sentence, r.context)
        lat.append((time.perf_counter() - t) * 1e3)
    return sorted(lat)


def main() -> None:
    from chatsearch.parse.evaluate import load_benchmark
    from chatsearch.parse.tuned import TunedParser

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", default=["tests/data/parse_heldout.jsonl", "tests/data/parse_external_dev.jsonl"])
    ap.add_argument("--llm", default=None)
    ap.add_argument("--threads", default="1,2", help="llama.cpp thread counts to measure")
    ap.add_argument("--n", type=int, default=120, help="sentences per measurement (spread over the files)")
    ap.add_argument("--load", type=int, default=os.cpu_count() or 2, help="busy processes for the loaded runs")
    args = ap.parse_args()
    records = [r for f in args.files for r in load_benchmark(f)]
    step = max(1, len(records) // args.n)
    records = records[::step][: args.n]
    print(f"{len(records)} sentences from {', '.join(args.files)}; {os.cpu_count()} cores; "
          f"OMP_WAIT_POLICY={os.environ['OMP_WAIT_POLICY']}")
    for th in (int(x) for x in args.threads.split(",")):
        t = time.perf_counter()
        parser = TunedParser(args.llm, n_threads=th)
        load = time.perf_counter() - t
        t = time.perf_counter()
        parser.warm_up(records[0].context)
        first = time.perf_counter() - t
        print(f"threads {th}: load {load * 1e3:.0f} ms, first sentence {first * 1e3:.0f} ms")
        for loaded in (False, True):
            with busy(args.load if loaded else 0):
                lat = _measure(parser, records)
            print(f"  {'under load (' + str(args.load) + ' busy processes)' if loaded else 'idle cores':32s} "
                  f"median {statistics.median(lat):.0f} ms, p95 {lat[int(0.95 * (len(lat) - 1))]:.0f} ms, "
                  f"max {lat[-1]:.0f} ms")
        del parser


if __name__ == "__main__":
    main()
