"""Latency of the conversation on the default region: choosing the robot's question (the chat's
budget: <= 100 ms) and answering the operator's questions, idle and under load.

    .venv/bin/python benchmarks/bench_ask.py            # idle, then with 2 busy processes
    .venv/bin/python benchmarks/bench_ask.py --load 0   # idle only

Prints figures; nothing here is asserted. The session uses the rule parser (answers are timed
from the parse on) and the fitted expert grounder; the chooser grounds its candidates once
(``warm-up``, paid when the chat starts) and then only scores them.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the chat sets it (chatsearch/cli/__init__.py)
import numpy as np  # noqa: E402


def _busy(stop) -> None:  # a CPU hog: numpy work, like another engineer's training run
    a = np.random.default_rng(0).random((300, 300))
    while not stop.is_set():
        a = np.tanh(a @ a / 300.0)


def measure(score: str, reps: int) -> dict:
    from chatsearch.agent.session import SearchSession
    from chatsearch.ground.expert import ExpertGrounder
    from chatsearch.parse.rules import RuleParser
    from chatsearch.sim.scenario import random_scenario
    from chatsearch.world.regions import DEFAULT_MAP

    s = SearchSession(random_scenario(DEFAULT_MAP, 0), RuleParser(), ExpertGrounder.load(), ask="auto",
                      ask_score=score)
    t0 = time.perf_counter()
    s.chooser().warm_up()
    warm = time.perf_counter() - t0
    s.say("the bag is near building 3")
    choose, answer = [], []
    questions = ["where are you?", "where are you going?", "how long have you searched?",
                 "did you check behind building 4?", "where do you think it is?", "what did I tell you?"]
    for k in range(reps):
        list(s.steps(2))
        t0 = time.perf_counter()
        q = s.maybe_ask(force=True)
        choose.append(time.perf_counter() - t0)
        if q is not None:
            s.say("no" if k % 2 else "yes")
        t0 = time.perf_counter()
        s.say(questions[k % len(questions)])
        answer.append(time.perf_counter() - t0)
    ms = lambda v: (1000 * float(np.median(v)), 1000 * float(np.percentile(v, 95)))  # noqa: E731
    return {"warm": warm, "choose": ms(choose), "answer": ms(answer),
            "candidates": len(s.chooser().candidates(s.belief.posterior))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--load", type=int, default=2, help="busy processes for the loaded run (0: idle only)")
    ap.add_argument("--reps", type=int, default=40)
    args = ap.parse_args()
    runs = [("idle", 0)] + ([(f"{args.load} busy processes", args.load)] if args.load else [])
    for label, n in runs:
        stop = mp.Event()
        hogs = [mp.Process(target=_busy, args=(stop,), daemon=True) for _ in range(n)]
        for h in hogs:
            h.start()
        try:
            for score in ("eig", "steps"):
                r = measure(score, args.reps)
                print(f"{label:>18} | {score:5} | {r['candidates']} candidates | warm-up {r['warm'] * 1000:.0f} ms | "
                      f"choose median {r['choose'][0]:.1f} ms, p95 {r['choose'][1]:.1f} ms | "
                      f"answer median {r['answer'][0]:.1f} ms, p95 {r['answer'][1]:.1f} ms")
        finally:
            stop.set()
            for h in hogs:
                h.join()


if __name__ == "__main__":
    main()
