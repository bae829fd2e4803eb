"""The NLL evaluation (the paper's Table I) and the expert fit.

Per-judgement NLL: ``-[y log p + (1 - y) log(1 - p)]`` for each yes/no label ``y`` of the
held-out crowd, with ``p`` the grounder's probability at the judged point (clipped to
[1e-4, 1 - 1e-4] by every grounder). Models are compared pairwise on the same judgements with a
paired t-test and a Wilcoxon signed-rank test.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Callable

import numpy as np
from scipy import stats

from chatsearch.ground.base import Grounder
from chatsearch.lab.data import CrowdData, Progress
from chatsearch.vocab import RELATIONS
from chatsearch.world.regions import load_region
from chatsearch.world.types import Map


def predict(g: Grounder, crowd: CrowdData, maps: Callable[[str], Map] = load_region) -> np.ndarray:
    """The grounder's probability at every judgement of ``crowd``, shape (N,)."""
    p = np.empty(len(crowd))
    for (region, landmark, rel), idx in crowd.groups():
        p[idx] = g.likelihood_at(rel, landmark, maps(region), crowd.x[idx], crowd.y[idx])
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
    out, per_rel = {}, {}
    y = crowd.label.astype(float)
    for k, (name, g) in enumerate(models.items()):
        v = nll(predict(g, crowd), y)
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
