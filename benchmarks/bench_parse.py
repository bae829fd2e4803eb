"""Parser speed: model load, the first call (which fills the prompt prefix into the KV cache),
and per-sentence latency (median, p95) of the default LLM parser on a parse benchmark's
sentences, on this machine's cores. Prints figures only.

    .venv/bin/python benchmarks/bench_parse.py [FILE.jsonl] [--llm FILE.gguf] [--threads 2]
"""

from __future__ import annotations

import argparse
import statistics
import time

from chatsearch.errors import UnknownLandmark
from chatsearch.parse.evaluate import load_benchmark
from chatsearch.parse.llm import LlamaParser


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", default="tests/data/parse_dev.jsonl")
    ap.add_argument("--llm", default=None)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    records = load_benchmark(args.file)
    t = time.perf_counter()
    parser = LlamaParser(args.llm, n_threads=args.threads)
    load = time.perf_counter() - t
    t = time.perf_counter()
    parser.warm_up(records[0].context)
    first = time.perf_counter() - t
    lat = []
    for r in records:
        t = time.perf_counter()
        try:
            parser.parse(r.sentence, r.context)
        except UnknownLandmark:
            pass
        lat.append((time.perf_counter() - t) * 1e3)
    lat.sort()
    print(f"model {parser.model_path}")
    print(f"load {load * 1e3:.0f} ms; first sentence (prompt prefix into the KV cache) {first * 1e3:.0f} ms; "
          f"load + first {(load + first) * 1e3:.0f} ms")
    print(f"{len(lat)} sentences of {args.file}, {args.threads} threads: median {statistics.median(lat):.0f} ms, "
          f"p95 {lat[int(0.95 * (len(lat) - 1))]:.0f} ms, max {lat[-1]:.0f} ms; "
          f"{parser.calls - 1} of {len(lat)} reached the model")


if __name__ == "__main__":
    main()
