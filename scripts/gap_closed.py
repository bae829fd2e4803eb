"""How much of the gap between a baseline and a crowd's floor a model closes, and whether it
closes at least a given share of it, from the per-judgement NLLs of
``chatsearch evaluate --reference --nll FILE.npz``.

    python scripts/gap_closed.py FILE.npz --model "fplgn fine-tuned" --base "expert refitted" \
        [--versus "clgn fine-tuned"] [--share 0.5] [--per-relation]

The floor is the simulator's own mean semantics (``--reference``), so this applies to simulated
crowds only. The share closed is (base - model) / (base - floor) in mean NLL per judgement; the
baseline must be above the floor. Test of "closes more than ``--share`` s": the per-judgement
difference d = (1 - s) * base + s * floor - model has mean > 0 exactly when the share closed
exceeds s (given base > floor); one-sided t-tests of d per judgement, per location (the
judgements of one point about one landmark and relation averaged: the workers who judged a point
are not independent) and per landmark (all its locations averaged: a coarser, more cautious
unit), with a 95 % bootstrap interval of the share over locations (locations weighted equally:
the same as per judgement when every location has the same number of judgements, as in the
simulated crowds). ``--versus``: a two-sided paired t-test of model against another model's NLL,
per judgement, location and landmark."""

from __future__ import annotations

import argparse
import sys
import zipfile

import numpy as np
from scipy import stats


def means_by(ids: np.ndarray, *cols: np.ndarray) -> list[np.ndarray]:
    """Each column's mean per id (``ids`` 0..k-1)."""
    n = np.bincount(ids)
    return [np.bincount(ids, weights=c) / n for c in cols]


def share_bootstrap(base: np.ndarray, model: np.ndarray, floor: np.ndarray, boot: int, seed: int = 0,
                    chunk: int = 50) -> tuple[float, float]:
    """95 % interval of (mean base - mean model) / (mean base - mean floor) over resampled rows."""
    rng = np.random.default_rng(seed)
    n, out = len(base), []
    cols = np.stack([base, model, floor])
    for start in range(0, boot, chunk):
        k = min(chunk, boot - start)
        w = rng.multinomial(n, np.full(n, 1.0 / n), size=k) / n  # k x n resampling weights
        b, m, f = (w @ cols.T).T
        out.append((b - m) / (b - f))
    lo, hi = np.percentile(np.concatenate(out), [2.5, 97.5])
    return float(lo), float(hi)


def fail(msg: str) -> int:
    print(f"gap_closed: {msg}", file=sys.stderr)
    return 2


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("npz")
    ap.add_argument("--model", required=True)
    ap.add_argument("--base", required=True)
    ap.add_argument("--versus", default=None)
    ap.add_argument("--share", type=float, default=0.5, help="the share to test against, in (0, 1]")
    ap.add_argument("--boot", type=int, default=2000, help="bootstrap resamples (at least 10)")
    ap.add_argument("--per-relation", action="store_true",
                    help="also a markdown table per relation: mean NLL of each model named, the floor, the share "
                         "closed, and the per-location p of model against base (and --versus)")
    a = ap.parse_args(argv)
    if not 0 < a.share <= 1:
        return fail(f"--share {a.share}: give a share in (0, 1], e.g. 0.5")
    if a.boot < 10:
        return fail(f"--boot {a.boot}: give at least 10 resamples")
    if a.versus is not None and a.versus == a.model:
        return fail("--versus names the --model itself; name another model")
    try:
        z = np.load(a.npz)
        files = set(z.files)
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        return fail(f"{a.npz}: not readable as the .npz of `chatsearch evaluate --nll` ({type(e).__name__})")
    names = sorted(k[4:] for k in files if k.startswith("nll/"))
    for want in filter(None, (a.model, a.base, a.versus)):
        if f"nll/{want}" not in files:
            return fail(f"{a.npz}: no model {want!r}; it has {', '.join(names) or 'none'}")
    refs = sorted(k for k in files if k.startswith("reference/"))
    if not refs:
        return fail(f"{a.npz}: no reference (the floor); write it with `chatsearch evaluate --reference --nll FILE` "
                    "on a simulated crowd")
    if not {"location", "region", "landmark", "relation"} <= files:
        return fail(f"{a.npz}: no location ids; write it again with this version's `chatsearch evaluate --nll`")
    m, b, f = z[f"nll/{a.model}"], z[f"nll/{a.base}"], z[refs[0]]
    if b.mean() - f.mean() <= 1e-6:
        return fail(f"{a.base!r} is not above the floor ({b.mean():.4f} against {f.mean():.4f}): there is no gap")
    loc = z["location"]
    lm_key = np.char.add(np.char.add(z["region"].astype(str), "\x1f"), z["landmark"].astype(str))
    lm = np.unique(lm_key, return_inverse=True)[1].reshape(-1)
    s = a.share
    closed = (b.mean() - m.mean()) / (b.mean() - f.mean())
    print(f"{len(m)} judgements, {loc.max() + 1} locations, {lm.max() + 1} landmarks; mean NLL: {a.model} "
          f"{m.mean():.4f}, {a.base} {b.mean():.4f}, floor ({refs[0][len('reference/'):]}) {f.mean():.4f}")
    print(f"share of the gap closed: {closed:.1%}")
    d = (1 - s) * b + s * f - m
    (dl,), (dk,) = means_by(loc, d), means_by(lm, d)
    ps = [stats.ttest_1samp(v, 0.0, alternative="greater").pvalue for v in (d, dl, dk)]
    mb, bb, fb = means_by(loc, m, b, f)
    lo, hi = share_bootstrap(bb, mb, fb, a.boot)
    print(f"closes more than {s:.0%}: one-sided p = {ps[0]:.2g} per judgement, {ps[1]:.2g} per location, "
          f"{ps[2]:.2g} per landmark; 95 % bootstrap interval of the share (locations) {lo:.1%} to {hi:.1%}")
    if a.versus:
        v = z[f"nll/{a.versus}"]
        diff = m - v
        (dl,), (dk,) = means_by(loc, diff), means_by(lm, diff)
        pv = [stats.ttest_1samp(x, 0.0).pvalue for x in (diff, dl, dk)]
        print(f"{a.model} against {a.versus}: {diff.mean():+.4f} nats; paired p = {pv[0]:.2g} per judgement, "
              f"{pv[1]:.2g} per location, {pv[2]:.2g} per landmark")
    if a.per_relation:
        per_relation_table(z, loc, a, f)
    return 0


def per_relation_table(z, loc: np.ndarray, a, floor: np.ndarray) -> None:
    cols = [c for c in (a.model, a.base, a.versus) if c]
    head = ["relation", "n"] + cols + ["floor", "share closed", f"p vs {a.base}"] + ([f"p vs {a.versus}"] if a.versus else [])
    print("\n| " + " | ".join(head) + " |\n|" + "---|" * len(head))
    rel = z["relation"].astype(str)
    for r in dict.fromkeys(rel.tolist()):
        sel = rel == r
        v = {c: z[f"nll/{c}"][sel] for c in cols}
        ids = np.unique(loc[sel], return_inverse=True)[1].reshape(-1)
        per = dict(zip(cols, means_by(ids, *(v[c] for c in cols))))
        f = floor[sel].mean()
        gap = v[a.base].mean() - f
        share = f"{(v[a.base].mean() - v[a.model].mean()) / gap:.0%}" if gap >= 0.01 else f"(gap {gap:.3f})"
        row = [r, str(int(sel.sum()))] + [f"{v[c].mean():.3f}" for c in cols] + [f"{f:.3f}", share]
        row.append(f"{stats.ttest_rel(per[a.model], per[a.base]).pvalue:.1g}")
        if a.versus:
            row.append(f"{stats.ttest_rel(per[a.model], per[a.versus]).pvalue:.1g}")
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    sys.exit(main())
