"""The NLL evaluation (the paper's Table I) and the expert fit.

Per-judgement NLL: ``-[y log p + (1 - y) log(1 - p)]`` for each yes/no label ``y`` of the
held-out crowd, with ``p`` the grounder's probability at the judged point (clipped to
[1e-4, 1 - 1e-4] by every grounder). Models are compared pairwise on the same judgements with a
paired t-test and a Wilcoxon signed-rank test.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Callable, Iterable

import numpy as np
from scipy import stats

from chatsearch.ground.base import Grounder
from chatsearch.lab.data import CrowdData, Progress
from chatsearch.vocab import RELATIONS
from chatsearch.world.regions import load_region
from chatsearch.world.types import Map


def landmark_groups(crowd: CrowdData) -> Iterable[tuple[tuple[str, str], np.ndarray]]:
    """((region, landmark), row indices) of ``crowd``, in a stable order: every relation
    judged about one landmark together."""
    keys = np.char.add(np.char.add(crowd.region.astype(str), "\x1f"), crowd.landmark.astype(str))
    uniq, inv = np.unique(keys, return_inverse=True)
    order = np.argsort(inv, kind="stable")
    bounds = np.searchsorted(inv[order], np.arange(len(uniq) + 1))
    for k, key in enumerate(uniq):
        yield tuple(str(key).split("\x1f")), order[bounds[k]:bounds[k + 1]]


def predict(g: Grounder, crowd: CrowdData, maps: Callable[[str], Map] = load_region,
            progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """The grounder's probability at every judgement of ``crowd``, shape (N,); ``progress(done,
    total)`` counts judgements.

    A grounder with ``likelihood_many(relations, landmark, map, x, y)`` (a relation per point;
    the learned ones) is asked once per (region, landmark), every relation at once, so that it
    can share the work between the relations (its map embedding of each point) and between the
    three workers who judged each point; any other is asked ``likelihood_at`` once per (region,
    landmark, relation), in ``CrowdData.groups`` order (the chance baseline draws its numbers in
    that order)."""
    p = np.empty(len(crowd))
    done, total = 0, len(crowd)
    many = getattr(g, "likelihood_many", None)
    if many is not None:
        groups = ((key, idx, crowd.relation[idx]) for key, idx in landmark_groups(crowd))
    else:
        groups = (((region, landmark), idx, rel) for (region, landmark, rel), idx in crowd.groups())
    for (region, landmark), idx, rel in groups:
        m = maps(region)
        if many is not None:
            p[idx] = many(rel, landmark, m, crowd.x[idx], crowd.y[idx])
        else:
            p[idx] = g.likelihood_at(rel, landmark, m, crowd.x[idx], crowd.y[idx])
        done += len(idx)
        if progress:
            progress(done, total)
    return p


def nll(p: np.ndarray, y: np.ndarray) -> np.ndarray:
    p = np.clip(p, 1e-12, 1 - 1e-12)
    return -(y * np.log(p) + (1 - y) * np.log1p(-p))


@dataclass
class Evaluation:
    n: int
    nll: dict[str, np.ndarray]          # per-judgement NLL of each model
    per_relation: dict[str, dict[str, float]]
    missing: dict[str, str]             # model -> why it is not there

    def summary(self) -> dict:
        models = {k: {"mean_nll": float(v.mean()), "sd_nll": float(v.std(ddof=1))} for k, v in self.nll.items()}
        tests = {}
        for a, b in combinations(self.nll, 2):
            da, db = self.nll[a], self.nll[b]
            t = stats.ttest_rel(da, db)
            w = stats.wilcoxon(da, db)
            tests[f"{a}_vs_{b}"] = {"p": float(t.pvalue), "t": float(t.statistic), "p_wilcoxon": float(w.pvalue),
                                    "mean_diff": float((da - db).mean())}
        return {"n": self.n, "models": models, "tests": tests, "per_relation": self.per_relation,
                "missing": self.missing}


def evaluate(models: dict[str, Grounder], crowd: CrowdData, missing: dict[str, str] | None = None,
             progress: Progress | None = None) -> Evaluation:
    """Every model's per-judgement NLL on ``crowd``. ``progress(stage, done, total)`` gets one
    stage per model (its name; judgements done of ``len(crowd)``) and the stage "evaluate"
    (models done)."""
    out, per_rel = {}, {}
    y = crowd.label.astype(float)
    for k, (name, g) in enumerate(models.items()):
        tick = (lambda done, total, name=name: progress(name, done, total)) if progress else None
        if tick:
            tick(0, len(crowd))
        v = nll(predict(g, crowd, progress=tick), y)
        out[name] = v
        per_rel[name] = {r: float(v[crowd.relation == r].mean()) for r in RELATIONS if (crowd.relation == r).any()}
        if progress:
            progress("evaluate", k + 1, len(models))
    return Evaluation(len(crowd), out, per_rel, dict(missing or {}))


def available_grounders(views: int | None = None) -> tuple[dict[str, Grounder], dict[str, str]]:
    """name -> grounder, and name -> why it is missing, for the evaluation (the learned ones
    averaging ``views`` dihedral views; default: the grounder's)."""
    from chatsearch import registry
    from chatsearch.errors import ChatsearchError
    from chatsearch.ground.chance import ChanceGrounder

    found, missing = {}, {}
    for name in ("fplgn", "expert", "clgn", "fplgn_stage3only"):
        try:
            g = registry.create("grounder", name, **(registry.supported("grounder", name, views=views) if views else {}))
        except ChatsearchError as e:
            missing[name] = str(e)
            continue
        found[name] = g
    found["chance"] = ChanceGrounder(seed=0)
    return found, missing
