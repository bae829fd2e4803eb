"""Memory over a long chat: the real ``chatsearch chat --script`` fed ``--sentences`` sentences
that name every landmark of a region in turn (buildings, streets, corners, places; each with
every relation, negated every third time), with the default parser and grounder. Samples the process's resident memory from
``/proc`` twice a second; prints the peak, the memory after each tenth of the sentences and the
wall time. Prints figures only.

    .venv/bin/python benchmarks/bench_soak.py [--sentences 500] [--map kotka-rauduskatu] [--steps 1] [--grounder expert]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

RELATIONS = ("near", "next to", "behind", "in front of", "north of", "south of", "east of", "west of", "far from",
             "across from", "around", "by", "at", "inside")


def status(pid: int) -> dict[str, int]:
    """VmRSS and VmHWM (peak) of ``pid`` in kB."""
    out = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith(("VmRSS:", "VmHWM:")):
                    k, v = line.split(":")
                    out[k] = int(v.split()[0])
    except OSError:
        pass
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sentences", type=int, default=500)
    ap.add_argument("--map", default="kotka-rauduskatu", help="a region with many landmarks (48 buildings)")
    ap.add_argument("--steps", type=int, default=1, help="robot steps after each sentence")
    ap.add_argument("--grounder", default=None, help="the chat's --grounder (default: the chat's default, fplgn)")
    args = ap.parse_args()
    from chatsearch.world.regions import load_map

    m = load_map(args.map)
    ids = [lm.id for lm in m.landmarks()]  # buildings, then streets, corners and places
    lines = []
    for k in range(args.sentences):
        b = ids[k % len(ids)]
        r = RELATIONS[(k // len(ids)) % len(RELATIONS)]
        lines.append(f"the bag is {'not ' if k % 3 == 2 else ''}{r} {b}")
        if k % 5 == 4:
            lines.append("/undo")  # the belief must not collapse onto one corner for 500 sentences
    with tempfile.TemporaryDirectory() as tmp:
        script = os.path.join(tmp, "soak.txt")
        with open(script, "w") as f:
            f.write("\n".join(lines) + "\n")
        log = os.path.join(tmp, "soak.jsonl")
        cmd = [sys.executable, "-m", "chatsearch", "chat", "--map", args.map, "--script", script, "--log", log,
               "--steps", str(args.steps), "--ask", "never", *(["--grounder", args.grounder] if args.grounder else [])]
        print(f"{args.sentences} sentences over the {len(ids)} landmarks of {args.map} ({len(m.buildings)} buildings); "
              f"{' '.join(cmd[2:])}")
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={**os.environ,
                                                                                             "CHATSEARCH_CACHE": tmp})
        peak, marks, next_mark = 0, [], max(1, args.sentences // 10)
        while proc.poll() is None:
            st = status(proc.pid)
            peak = max(peak, st.get("VmHWM", 0), st.get("VmRSS", 0))
            try:
                with open(log) as f:
                    done = sum('"type": "sentence"' in ln for ln in f)
            except OSError:
                done = 0
            if done >= next_mark and st:
                marks.append((done, st.get("VmRSS", 0), time.perf_counter() - t0))
                next_mark += max(1, args.sentences // 10)
            time.sleep(0.5)
        err = proc.stderr.read().decode(errors="replace").strip()
        wall = time.perf_counter() - t0
    print(f"exit {proc.returncode}; wall {wall:.0f} s; peak resident memory {peak / 1024:.0f} MB"
          + (f"; stderr: {err[-300:]}" if proc.returncode else ""))
    for done, rss, t in marks:
        print(f"  after {done:4d} sentences ({t:5.0f} s): resident {rss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
