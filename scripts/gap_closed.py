"""How much of the gap between a baseline and a crowd's floor a model closes, and whether it
closes at least a given share of it, from the per-judgement NLLs of
``chatsearch evaluate --reference --nll FILE.npz``.

    python scripts/gap_closed.py FILE.npz --model "fplgn fine-tuned" --base "expert refitted" \
        [--versus "clgn fine-tuned"] [--share 0.5]

The floor is the simulator's own mean semantics (``--reference``), so this applies to simulated
crowds only. The share closed is (base - model) / (base - floor) in mean NLL. Test of "closes at
least ``--share``": the per-judgement difference d = (1 - s) * base + s * floor - model has mean
> 0 exactly when the share closed exceeds s; its one-sided paired t-test is given per judgement
and per location (the judgements of one point, landmark and relation averaged: the three workers
who judged a point are not independent), with a 95 % bootstrap interval of the share over
locations. ``--versus``: the same per-location test of model against another model."""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy import stats


def per_location(keys: np.ndarray, *cols: np.ndarray) -> list[np.ndarray]:
    _, inv = np.unique(keys, return_inverse=True)
    n = np.bincount(inv)
    return [np.bincount(inv, weights=c) / n for c in cols]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("npz")
    ap.add_argument("--model", required=True)
    ap.add_argument("--base", required=True)
    ap.add_argument("--versus", default=None)
    ap.add_argument("--share", type=float, default=0.5)
    ap.add_argument("--boot", type=int, default=2000)
    ap.add_argument("--per-relation", action="store_true",
                    help="also a markdown table per relation: mean NLL of each model named, the share closed, "
                         "and the per-location p of model against base (and --versus)")
    a = ap.parse_args(argv)
    z = np.load(a.npz)
    names = [k[4:] for k in z.files if k.startswith("nll/")]
    refs = [k for k in z.files if k.startswith("reference/")]
    for want in filter(None, (a.model, a.base, a.versus)):
        if f"nll/{want}" not in z.files:
            print(f"{a.npz}: no model {want!r}; it has {', '.join(names)}", file=sys.stderr)
            return 2
    if not refs:
        print(f"{a.npz}: no reference (the floor); write it with `chatsearch evaluate --reference --nll FILE`",
              file=sys.stderr)
        return 2
    m, b, f = z[f"nll/{a.model}"], z[f"nll/{a.base}"], z[refs[0]]
    keys = np.char.add(np.char.add(np.char.add(z["region"], "|"), z["landmark"]),
                       np.char.add(np.char.add("|" + z["relation"], "|"),
                                   np.char.add(np.round(z["x"], 2).astype(str), np.round(z["y"], 2).astype(str))))
    s = a.share
    closed = (b.mean() - m.mean()) / (b.mean() - f.mean())
    print(f"{len(m)} judgements; mean NLL: {a.model} {m.mean():.4f}, {a.base} {b.mean():.4f}, "
          f"floor ({refs[0][10:]}) {f.mean():.4f}")
    print(f"share of the gap closed: {closed:.1%}")
    d = (1 - s) * b + s * f - m
    t = stats.ttest_1samp(d, 0.0, alternative="greater")
    mb, bb, fb = per_location(keys, m, b, f)
    dl = (1 - s) * bb + s * fb - mb
    tl = stats.ttest_1samp(dl, 0.0, alternative="greater")
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(mb), size=(a.boot, len(mb)))
    boot = (bb[idx].mean(1) - mb[idx].mean(1)) / (bb[idx].mean(1) - fb[idx].mean(1))
    lo, hi = np.percentile(boot, [2.5, 97.5])
    print(f"closes more than {s:.0%}: one-sided p = {t.pvalue:.2g} per judgement, {tl.pvalue:.2g} over "
          f"{len(mb)} locations; 95 % bootstrap interval of the share (locations) {lo:.1%} to {hi:.1%}")
    if a.versus:
        v = z[f"nll/{a.versus}"]
        (vb,) = per_location(keys, v)
        tv = stats.ttest_rel(mb, vb)
        tj = stats.ttest_rel(m, v)
        print(f"{a.model} against {a.versus}: {m.mean() - v.mean():+.4f} nats; paired p = {tj.pvalue:.2g} per "
              f"judgement, {tv.pvalue:.2g} per location")
    if a.per_relation:
        per_relation_table(z, keys, a, f)
    return 0


def per_relation_table(z, keys: np.ndarray, a, floor: np.ndarray) -> None:
    cols = [c for c in (a.model, a.base, a.versus) if c]
    head = ["relation", "n"] + cols + ["floor", "share closed", f"p vs {a.base}"] + ([f"p vs {a.versus}"] if a.versus else [])
    print("\n| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    rels = list(dict.fromkeys(z["relation"].tolist()))
    for r in rels:
        sel = z["relation"] == r
        v = {c: z[f"nll/{c}"][sel] for c in cols}
        locs = per_location(keys[sel], *(v[c] for c in cols))
        loc = dict(zip(cols, locs))
        f = floor[sel].mean()
        gap = v[a.base].mean() - f
        share = f"{(v[a.base].mean() - v[a.model].mean()) / gap:.0%}" if gap >= 0.01 else f"(gap {gap:.3f})"
        row = [r, str(int(sel.sum()))] + [f"{v[c].mean():.3f}" for c in cols] + [f"{f:.3f}", share]
        row.append(f"{stats.ttest_rel(loc[a.model], loc[a.base]).pvalue:.1g}")
        if a.versus:
            row.append(f"{stats.ttest_rel(loc[a.model], loc[a.versus]).pvalue:.1g}")
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    sys.exit(main())
