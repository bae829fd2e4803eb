"""The NLL evaluation (the paper's Table I) and the expert fit.

Per-judgement NLL: ``-[y log p + (1 - y) log(1 - p)]`` for each yes/no label ``y`` of the
held-out crowd, with ``p`` the grounder's probability at the judged point (clipped to
[1e-4, 1 - 1e-4] by every grounder). Models are compared pairwise on the same judgements with a
paired t-test and a Wilcoxon signed-rank test.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
from scipy import stats

from chatsearch.ground.base import Grounder, grounds_kind
from chatsearch.lab.data import CrowdData, Progress
from chatsearch.vocab import RELATIONS
from chatsearch.world.regions import load_region
from chatsearch.world.types import LANDMARK_KINDS, Map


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
    kinds: np.ndarray | None = None     # the kind of landmark each judgement is about

    def per_kind(self) -> dict:
        """Per kind of landmark judged: n, each model's mean NLL and the paired tests (t-test,
        Wilcoxon) of every pair on that kind's judgements."""
        if self.kinds is None:
            return {}
        out = {}
        for kind in [k for k in LANDMARK_KINDS if (self.kinds == k).any()]:
            sel = self.kinds == kind
            sub = Evaluation(int(sel.sum()), {k: v[sel] for k, v in self.nll.items()}, {}, {})
            s = sub.summary()
            out[kind] = {"n": s["n"], "models": s["models"], "tests": s["tests"]}
        return out

    def summary(self) -> dict:
        models = {k: {"mean_nll": float(v.mean()), "sd_nll": float(v.std(ddof=1))} for k, v in self.nll.items()}
        tests = {}
        for a, b in combinations(self.nll, 2):
            da, db = self.nll[a], self.nll[b]
            t = stats.ttest_rel(da, db)
            w = stats.wilcoxon(da, db)
            tests[f"{a}_vs_{b}"] = {"p": float(t.pvalue), "t": float(t.statistic), "p_wilcoxon": float(w.pvalue),
                                    "mean_diff": float((da - db).mean())}
        out = {"n": self.n, "models": models, "tests": tests, "per_relation": self.per_relation,
               "missing": self.missing}
        if self.kinds is not None and len(set(self.kinds)) > 1:
            out["per_kind"] = self.per_kind()
        return out


def evaluate(models: dict[str, Grounder], crowd: CrowdData, missing: dict[str, str] | None = None,
             progress: Progress | None = None) -> Evaluation:
    """Every model's per-judgement NLL on ``crowd``. ``progress(stage, done, total)`` gets one
    stage per model (its name; judgements done of ``len(crowd)``) and the stage "evaluate"
    (models done)."""
    out, per_rel = {}, {}
    missing = dict(missing or {})
    y = crowd.label.astype(float)
    kinds = judgement_kinds(crowd)
    present = [k for k in LANDMARK_KINDS if (kinds == k).any()]
    for name, g in list(models.items()):
        lacks = [k for k in present if not grounds_kind(g, k)]
        if lacks:  # scored on every judgement or not at all: the tests pair judgements
            missing[name] = f"grounds no {', '.join(lacks)} (its weights know {', '.join(getattr(g, 'kinds', ()))})"
            models = {k: v for k, v in models.items() if k != name}
    for k, (name, g) in enumerate(models.items()):
        tick = (lambda done, total, name=name: progress(name, done, total)) if progress else None
        if tick:
            tick(0, len(crowd))
        v = nll(predict(g, crowd, progress=tick), y)
        out[name] = v
        per_rel[name] = {r: float(v[crowd.relation == r].mean()) for r in RELATIONS if (crowd.relation == r).any()}
        if progress:
            progress("evaluate", k + 1, len(models))
    return Evaluation(len(crowd), out, per_rel, missing, kinds)


def judgement_kinds(crowd: CrowdData, maps: Callable[[str], Map] = load_region) -> np.ndarray:
    """The kind of landmark ("building", "street", ...) each judgement of ``crowd`` is about."""
    out = np.empty(len(crowd), dtype=object)
    for (region, landmark), idx in landmark_groups(crowd):
        out[idx] = maps(region).landmark(landmark).kind
    return out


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


#: the names ``--add`` may not use: they would make the paired tests' keys ambiguous
_NAME_SEPARATOR = "_vs_"


def load_added(specs: list[str], taken: set[str], views: int | None = None) -> dict[str, tuple[Grounder, Path]]:
    """``evaluate --add NAME=FILE``: name -> (grounder, file) for trained weights (FP-LGN or C-LGN
    ``.safetensors``, the architecture read from the file) or fitted expert parameters
    (``.json``), each file loaded (so checked) at once; a bad spec or file raises
    ``ChatsearchError`` naming it."""
    from chatsearch.errors import ChatsearchError
    from chatsearch.ground.expert import ExpertGrounder

    out: dict[str, tuple[Grounder, Path]] = {}
    for spec in specs:
        name, sep, file = spec.partition("=")
        name, path = name.strip(), Path(file.strip())
        if not sep or not name or not file.strip():
            raise ChatsearchError(f"--add {spec!r}: give NAME=FILE, e.g. --add 'expert refitted=runs/b/expert_params.json'")
        if name in out or name in taken or _NAME_SEPARATOR in name:
            raise ChatsearchError(f"--add {spec!r}: the name {name!r} is taken or contains {_NAME_SEPARATOR!r}; "
                                  "choose another")
        if not path.is_file():
            raise ChatsearchError(f"--add {spec!r}: {path} is not a file")
        kind = path.suffix.lower()
        try:
            if kind == ".json":
                out[name] = ExpertGrounder.load(path), path
            elif kind == ".safetensors":
                from chatsearch.ground.fplgn import DEFAULT_VIEWS, LGNGrounder, load_weights

                net, meta = load_weights(path)
                out[name] = LGNGrounder(net, meta, views=views or DEFAULT_VIEWS), path
            else:
                raise ChatsearchError(f"{path} is neither weights (.safetensors) nor expert parameters (.json)")
        except ChatsearchError as e:
            msg = str(e).split("; regenerate")[0]  # the loaders' advice is about the shipped files
            raise ChatsearchError(f"--add {spec!r}: {msg}") from None
    return out


def check_nll_path(path: str) -> Path:
    """``evaluate --nll FILE``: the path, its folder made and checked writable before any scoring."""
    import os

    from chatsearch.errors import ChatsearchError

    p = Path(path)
    if p.is_dir():
        raise ChatsearchError(f"--nll {p}: is a folder; give a file name, e.g. {p / 'nll.npz'}")
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ChatsearchError(f"--nll {p}: cannot make its folder ({e.strerror or e}); give a writable path") from None
    if not os.access(p.parent, os.W_OK):
        raise ChatsearchError(f"--nll {p}: its folder is not writable; give a writable path")
    return p


def location_ids(crowd: CrowdData) -> np.ndarray:
    """An id per judgement, shared by the judgements of one point about one landmark and
    relation (the workers who judged it), in a stable order."""
    x = np.char.mod("%.2f", np.round(crowd.x.astype(float), 2) + 0.0)  # + 0.0: no "-0.00"
    y = np.char.mod("%.2f", np.round(crowd.y.astype(float), 2) + 0.0)
    sep = "\x1f"
    key = crowd.region.astype(str)
    for col in (crowd.landmark.astype(str), crowd.relation.astype(str), x, y):
        key = np.char.add(np.char.add(key, sep), col)
    return np.unique(key, return_inverse=True)[1].reshape(-1)


def write_nll(path: Path, crowd: CrowdData, ev: Evaluation, ref: Evaluation | None = None) -> Path:
    """Every model's per-judgement NLL (``nll/<name>``; a simulator's own semantics as
    ``reference/<name>``) with each judgement's region, landmark, relation, x, y, worker, label
    and ``location`` (``location_ids``), as one ``.npz`` written whole or not at all."""
    import os

    arrays = {f"nll/{k}": v for k, v in ev.nll.items()}
    arrays.update({f"reference/{k}": v for k, v in (ref.nll if ref else {}).items()})
    arrays.update(region=crowd.region.astype(str), landmark=crowd.landmark.astype(str),
                  relation=crowd.relation.astype(str), x=crowd.x, y=crowd.y, worker=crowd.worker.astype(str),
                  label=crowd.label, location=location_ids(crowd))
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("wb") as f:
        np.savez_compressed(f, **arrays)
    os.replace(tmp, path)
    return path
