"""Chat responsiveness, the operator's console as a person meets it. Prints figures only.

1. **Start -> prompt**: the real ``chatsearch chat`` (default parser and grounder) in a
   pseudo-terminal, from the process start to the first screen with the ``operator>`` prompt.
2. **Enter -> re-rendered screen**: the full-screen application (``ui/console.py``) fed keys
   through a pipe and drawing to a VT100 output of ``--cols`` x ``--rows``; for each sentence the
   time from the Enter key to the first frame drawn after it (the line echoed, the status line
   saying "parsing ..."), and, apart, the time from Enter to the frame after the worker finished
   the line (parsed, grounded, fused, the robot's ``--steps`` steps and its question). Sentences
   about landmarks not grounded before are counted in both and also shown apart: for those the
   expert's likelihood is fused first and the learned grounder's replaces it in the background,
   timed apart (Enter -> the belief holds the learned likelihood). Measured on idle cores and
   while ``--load`` busy processes (started here) keep the cores busy.

    .venv/bin/python benchmarks/bench_chat.py [--sentences 30] [--cols 160 --rows 50] [--parser llm]
"""

from __future__ import annotations

import argparse
import os
import select
import statistics
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from _load import busy  # benchmarks/_load.py

PHRASES = ("the bag is near {b}", "the bag's not in front of {b}", "there is a bag behind {b}",
           "the bag was left next to {b}", "i don't see the bag across from {b}", "it's north of {b}")


def fmt(v) -> str:
    if not v:
        return "n=0"
    return (f"median {statistics.median(v) * 1000:.0f} ms, p95 {np.percentile(v, 95) * 1000:.0f} ms, "
            f"max {max(v) * 1000:.0f} ms (n={len(v)})")


def start_to_prompt(cols: int, rows: int, runs: int, extra: list[str]) -> list[float]:
    """Seconds from spawning the chat in a pseudo-terminal to its first prompt on the screen."""
    import fcntl
    import struct
    import termios

    out = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as tmp:
            master, slave = os.openpty()
            fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
            env = {**os.environ, "TERM": "xterm-256color", "PROMPT_TOOLKIT_NO_CPR": "1", "CHATSEARCH_CACHE": tmp}
            t0 = time.perf_counter()
            proc = subprocess.Popen([sys.executable, "-m", "chatsearch", "chat", "--log", f"{tmp}/s.jsonl", *extra],
                                    stdin=slave, stdout=slave, stderr=slave, env=env, close_fds=True,
                                    start_new_session=True)
            os.close(slave)
            buf, seen = b"", None
            while time.perf_counter() - t0 < 120:
                r, _, _ = select.select([master], [], [], 0.05)
                if r:
                    try:
                        buf += os.read(master, 65536)
                    except OSError:
                        break
                    if b"operator>" in buf:
                        seen = time.perf_counter() - t0
                        break
            os.write(master, b"\x04")
            end = time.time() + 30
            while proc.poll() is None and time.time() < end:
                r, _, _ = select.select([master], [], [], 0.1)
                if r:
                    try:
                        os.read(master, 65536)
                    except OSError:
                        break
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            os.close(master)
            if seen is not None:
                out.append(seen)
    return out


class Driver:
    """The console application on a pipe input and a VT100 output, driven from this thread."""

    def __init__(self, args):
        from prompt_toolkit.data_structures import Size
        from prompt_toolkit.input import create_pipe_input
        from prompt_toolkit.output.vt100 import Vt100_Output

        from chatsearch import registry
        from chatsearch.agent.parts import make_parser
        from chatsearch.agent.session import SearchSession
        from chatsearch.cli._common import torch_threads
        from chatsearch.sim.scenario import random_scenario
        from chatsearch.ui.console import OperatorConsole, PendingParser, StandIn
        from chatsearch.world.regions import DEFAULT_MAP

        self.sink = open(os.devnull, "w")
        self.inp_cm = create_pipe_input()
        self.inp = self.inp_cm.__enter__()
        out = Vt100_Output(self.sink, lambda: Size(rows=args.rows, columns=args.cols), term="xterm-256color",
                           enable_cpr=False)
        name = args.grounder
        threads = {"n_threads": args.threads} if args.threads and args.parser != "rules" else {}
        expert = registry.create("grounder", "expert")
        g = expert if name == "expert" else StandIn(name, expert)
        session = SearchSession(random_scenario(DEFAULT_MAP, 0), PendingParser(args.parser), g, seed=0, ask=args.ask)

        def load_grounder():
            torch_threads(args)  # what `chatsearch chat --threads N` does
            return registry.create("grounder", name)

        self.t_start = time.perf_counter()
        self.con = OperatorConsole(session, steps_per_sentence=args.steps,
                                   load_parser=lambda: make_parser(args.parser, **threads)[0],
                                   load_grounder=None if name == "expert" else load_grounder, input=self.inp,
                                   output=out)
        self.events: list[tuple[str, float, object]] = []
        self.cv = threading.Condition()
        self.con.listeners.append(self._on)
        self.con.build()
        self.con.start_threads()
        self.thread = threading.Thread(target=self.con.app.run, daemon=True)
        self.thread.start()

    def _on(self, event, payload) -> None:
        with self.cv:
            self.events.append((event, time.perf_counter(), payload))
            self.cv.notify_all()

    def wait(self, pred, timeout=600.0):
        end = time.time() + timeout
        with self.cv:
            while not pred() and time.time() < end:
                self.cv.wait(0.5)
        return pred()

    def has(self, event) -> bool:
        return any(e == event for e, _, _ in self.events)

    def line(self, text: str) -> tuple[float, float]:
        """(Enter -> first frame after it, Enter -> the frame after the line is done), seconds."""
        with self.cv:
            k = len(self.events)
        t0 = time.perf_counter()
        self.inp.send_text(text + "\r")

        def after(i, name):
            return next((j for j in range(i, len(self.events)) if self.events[j][0] == name), None)

        def frame_after(name, payload_ok=lambda p: True):
            i = next((j for j in range(k, len(self.events)) if self.events[j][0] == name
                      and payload_ok(self.events[j][2])), None)
            if i is None:
                return None
            f = after(i + 1, "frame")
            return None if f is None else self.events[f][1]

        self.wait(lambda: frame_after("submitted") is not None)
        echo = frame_after("submitted")
        self.wait(lambda: frame_after("done", lambda p: p[0] == text) is not None)
        done = frame_after("done", lambda p: p[0] == text)
        return echo - t0, done - t0

    def close(self):
        self.con.quit(now=True)
        self.thread.join(timeout=10)
        self.inp_cm.__exit__(None, None, None)


def sentences(driver: Driver, n: int, rng, label: str) -> None:
    s = driver.con.s
    ids = [b.id for b in s.world.map.buildings]
    echo, done, echo_new, done_new, learned = [], [], [], [], []
    g = s.grounder
    for k in range(n):
        b = ids[int(rng.integers(len(ids)))]
        new = b not in driver.con.loop.grounded
        t0 = time.perf_counter()
        e, d = driver.line(PHRASES[k % len(PHRASES)].format(b=b))
        echo.append(e), done.append(d)
        if new:
            echo_new.append(e), done_new.append(d)
        if getattr(g, "pending", None):  # the learned grounder refines in the background: wait for it
            driver.wait(lambda: not g.pending and driver.con.background is None)
            ev = [t for name, t, p in driver.events if name == "learned" and p == b and t > t0]
            if ev:
                learned.append(ev[-1] - t0)
        if len(s.sentences) > 4:
            driver.line("/undo")  # keep the belief from collapsing onto one corner
    print(f"  {label}:")
    print(f"    Enter -> re-rendered screen (line echoed, status 'parsing ...'): {fmt(echo)}")
    print(f"      first sentence about a landmark: {fmt(echo_new)}")
    print(f"    Enter -> result frame (parsed, grounded, fused, robot moved, question chosen): {fmt(done)}")
    print(f"      first sentence about a landmark: {fmt(done_new)}")
    if learned:
        print(f"    Enter -> the learned grounder's likelihood in the belief, landmarks it had not grounded "
              f"(the expert's is shown until then): {fmt(learned)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sentences", type=int, default=30)
    ap.add_argument("--cols", type=int, default=160)
    ap.add_argument("--rows", type=int, default=50)
    ap.add_argument("--parser", default="llm", help="llm (the default parser) or rules")
    ap.add_argument("--grounder", default="fplgn", help="fplgn (the default grounder) or expert")
    ap.add_argument("--steps", type=int, default=10, help="robot steps after each fused sentence (the chat's default)")
    ap.add_argument("--ask", default="auto", choices=["auto", "never"])
    ap.add_argument("--load", type=int, default=os.cpu_count() or 2, help="busy processes for the loaded run")
    ap.add_argument("--starts", type=int, default=3, help="start -> prompt runs")
    ap.add_argument("--threads", type=int, default=None, help="threads for each model, as `chat --threads N` "
                    "(default: the chat's, 1 each)")
    ap.add_argument("--no-idle", action="store_true", help="only the loaded run (and start -> prompt)")
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores; parser {args.parser}, grounder {args.grounder}, {args.cols} x {args.rows}, "
          f"{args.steps} robot steps a sentence, ask {args.ask}, threads {args.threads or 1} per model")

    t = start_to_prompt(args.cols, args.rows, args.starts, ["--threads", str(args.threads)] if args.threads else [])
    print(f"start -> prompt, real `chatsearch chat` in a pseudo-terminal (default parts): {fmt(t)}; each "
          + ", ".join(f"{x:.2f} s" for x in t))

    for loaded in ((True,) if args.no_idle else (False, True)):
        label = f"{args.load} busy processes started by the benchmark" if loaded else "idle cores"
        with busy(args.load if loaded else 0):
            d = Driver(args)  # a fresh session and grounder: the first sentences about landmarks are first
            d.wait(lambda: d.has("parser"))
            tp = next(t for e, t, _ in d.events if e == "parser")
            print(f"{label}: console start -> parser loaded {tp - d.t_start:.1f} s", end="")
            if args.grounder != "expert":
                d.wait(lambda: d.has("grounder"))
                tg = next(t for e, t, _ in d.events if e == "grounder")
                print(f", learned grounder {args.grounder} ready (in the background) {tg - d.t_start:.1f} s", end="")
            print()
            sentences(d, args.sentences, np.random.default_rng(0), label)
            d.close()


if __name__ == "__main__":
    main()
