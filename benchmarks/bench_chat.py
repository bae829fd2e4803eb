"""Chat responsiveness: from Enter to the re-rendered screen (parse + ground + fuse + render)
with the default parser and grounder on the default map, and the time of one robot step with
its frame. Prints figures only.

    .venv/bin/python benchmarks/bench_chat.py [--sentences 30] [--width 140]
"""

from __future__ import annotations

import argparse
import io
import statistics
import time

import numpy as np
from rich.console import Console

from chatsearch.agent.parts import make_grounder
from chatsearch.parse.base import get_parser
from chatsearch.sim.scenario import random_scenario
from chatsearch.agent.session import SearchSession
from chatsearch.ui.chat import ChatLoop
from chatsearch.world.regions import DEFAULT_MAP

PHRASES = ("the bag is near {b}", "the bag's not in front of {b}", "there is a bag behind {b}",
           "the bag was left next to {b}", "i don't see the bag across from {b}", "it's north of {b}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sentences", type=int, default=30)
    ap.add_argument("--width", type=int, default=140)
    ap.add_argument("--parser", default="llm", help="llm (the default parser) or rules")
    args = ap.parse_args()
    parser, grounder = get_parser(args.parser), make_grounder(None)[0]
    session = SearchSession(random_scenario(DEFAULT_MAP, 0), parser, grounder, seed=0)
    out = io.StringIO()
    con = Console(file=out, width=args.width, force_terminal=True, color_system="truecolor")
    loop = ChatLoop(session, con)
    t = time.perf_counter()
    warm = session.warm_up()
    print(f"parser {parser.name}, grounder {grounder.name}, map {DEFAULT_MAP} ({len(session.world.map.buildings)} "
          f"buildings), {args.width} columns; grounder warm-up at start {warm * 1000:.0f} ms")
    rng = np.random.default_rng(0)
    ids = [b.id for b in session.world.map.buildings]
    times, new_landmark, seen = [], [], set()
    for k in range(args.sentences):
        b = ids[int(rng.integers(len(ids)))]
        text = PHRASES[k % len(PHRASES)].format(b=b)
        t = time.perf_counter()
        res = session.say(text)
        con.print(loop.screen())
        dt = time.perf_counter() - t
        (new_landmark if b not in seen else times).append(dt)
        seen.add(b)
        out.truncate(0), out.seek(0)
        if session.sentences and len(session.sentences) > 4:
            session.undo()  # keep the belief from collapsing onto one corner
        assert res.fused or res.error
    allt = times + new_landmark

    def fmt(v):
        return f"median {statistics.median(v) * 1000:.0f} ms, p95 {np.percentile(v, 95) * 1000:.0f} ms (n={len(v)})"

    print(f"Enter -> screen, all sentences: {fmt(allt)}")
    if new_landmark:
        print(f"  first sentence about a landmark: {fmt(new_landmark)}")
    if times:
        print(f"  landmark already grounded once: {fmt(times)}")
    steps = []
    for _ in range(50):
        t = time.perf_counter()
        for _ in session.steps(1):
            pass
        con.print(loop.screen())
        steps.append(time.perf_counter() - t)
        out.truncate(0), out.seek(0)
    print(f"one robot step + frame: {fmt(steps)}")


if __name__ == "__main__":
    main()
