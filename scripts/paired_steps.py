"""Paired comparison of one mode's steps between two experiment runs on the same scenarios, from
their per-scenario results in the experiment cache (``cache_dir()/experiment-<digest>/``; the
newest two directories are the last two runs). Prints figures; changes nothing.

    .venv/bin/python scripts/paired_steps.py DIR_A DIR_B [--mode human-robot]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import stats


def steps(d: Path, mode: str) -> dict[str, int]:
    return {f.stem: json.loads(f.read_text())[mode]["steps"] for f in sorted(d.glob("scenario-*.json"))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--mode", default="human-robot")
    args = ap.parse_args()
    a, b = steps(args.a, args.mode), steps(args.b, args.mode)
    keys = sorted(set(a) & set(b))
    x, y = np.array([a[k] for k in keys], float), np.array([b[k] for k in keys], float)
    print(f"{len(keys)} scenarios, {args.mode}: A {x.mean():.1f} steps, B {y.mean():.1f} steps; "
          f"A needs {100 * (y.mean() - x.mean()) / y.mean():.1f} % fewer than B; "
          f"paired t p = {stats.ttest_rel(x, y).pvalue:.2g}, Wilcoxon p = {stats.wilcoxon(x, y).pvalue:.2g}")


if __name__ == "__main__":
    main()
