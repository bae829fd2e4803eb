"""The Expert baseline: rule-based semantic fields (``semantics.py``) for all 14 relations,
with their parameters fitted by maximum likelihood on the training crowd labels, as the paper
fitted its expert model. The expert reads "in front of" as the entrance side (the street side
for buildings without entrances) and uses each building's silhouette.

It grounds every kind of landmark (``Map.landmark``): streets from their carriageway,
intersections and places from a small disc round their point(s) (``geometry.features``), each
kind with its own parameters where they were fitted (``kind_params``, by maximum likelihood on
judgements about that kind: ``fit_kinds``), else the buildings'; a relation that means nothing
for the kind ("inside" a street) raises ``RelationNotApplicable`` (``semantics.check_relation``).
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.optimize import minimize

from chatsearch.cache import MapLRU
from chatsearch.errors import ChatsearchError
from chatsearch.ground.base import GrounderUnavailable, clip
from chatsearch.ground.geometry import LandmarkFeatures, StreetFeatures, features, features_on_grid
from chatsearch.ground.semantics import SPECS, check_relation, default_params, field
from chatsearch.paths import models_dir
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.types import Grid, Map

PARAMS_FILE = "expert_params.json"


def grid_features(m: Map, landmark: str, grid: Grid, hull: bool = False) -> "LandmarkFeatures | StreetFeatures":
    """Features of every cell centre of ``grid`` for ``landmark`` (any kind)."""
    return features_on_grid(m, m.landmark(landmark), grid, hull=hull)


class ExpertGrounder:
    """Rule-based likelihoods; ``params`` maps each relation to its parameter vector."""

    name = "expert"
    kinds = ("building", "street", "intersection", "place")  #: every kind of landmark (``LANDMARK_KINDS``)
    #: landmarks whose grid features stay cached (about 1 MB each on a 200 m map at 1 m cells)
    CACHE_LANDMARKS = 64

    def __init__(self, params: dict[str, np.ndarray] | None = None, source: str = "literature defaults",
                 kind_params: dict[str, dict[str, np.ndarray]] | None = None):
        """``params``: the buildings' parameters (every relation); ``kind_params``: per other kind
        of landmark, the relations fitted for it (the rest fall back to the buildings')."""
        self.params = {r: np.asarray(v, float) for r, v in (params or default_params()).items()}
        self.kind_params = {k: {r: np.asarray(v, float) for r, v in ps.items()} for k, ps in (kind_params or {}).items()}
        self.source = source
        self._features = MapLRU(self.CACHE_LANDMARKS)

    def fingerprint(self) -> dict:
        """What changes this grounder's answers: its parameters."""
        rnd = lambda ps: {r: [round(float(v), 12) for v in ps[r]] for r in sorted(ps)}  # noqa: E731
        d = rnd(self.params)
        if self.kind_params:
            d["kinds"] = {k: rnd(ps) for k, ps in sorted(self.kind_params.items())}
        blob = json.dumps(d, sort_keys=True)
        return {"params": hashlib.sha256(blob.encode()).hexdigest()[:16]}

    def params_for(self, kind: str, relation: str) -> np.ndarray:
        """The parameters of ``relation`` for a landmark of ``kind``: its own if fitted, else the buildings'."""
        return self.kind_params.get(kind, {}).get(relation, self.params[relation])

    @property
    def fitted(self) -> bool:
        return self.source != "literature defaults"

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        lm = m.landmark(obs.landmark)
        check_relation(obs.relation, m, lm)
        f = self._features.get(m, (lm.kind, lm.id, grid), lambda: features_on_grid(m, lm, grid))
        return clip(field(obs.relation, f, self.params_for(lm.kind, obs.relation))).reshape(grid.shape)

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        lm = m.landmark(landmark)
        check_relation(relation, m, lm)
        return clip(field(relation, features(m, lm, x, y), self.params_for(lm.kind, relation)))

    # --- persistence ----------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The parameters as the parameter file holds them (``from_dict`` reads them back)."""
        named = lambda ps: {r: dict(zip(SPECS[r].names, map(float, ps[r]))) for r in RELATIONS if r in ps}  # noqa: E731
        out = {"relations": named(self.params), "source": self.source}
        if self.kind_params:
            out["kinds"] = {k: named(ps) for k, ps in self.kind_params.items()}
        return out

    @classmethod
    def from_dict(cls, data: dict, source: str | None = None) -> "ExpertGrounder":
        """The expert of ``to_dict`` 's (or a parameter file's) dictionary; KeyError, TypeError or
        ValueError where it is incomplete."""
        params = {r: np.array([data["relations"][r][n] for n in SPECS[r].names]) for r in RELATIONS}
        kinds = {k: {r: np.array([v[n] for n in SPECS[r].names]) for r, v in ps.items()}
                 for k, ps in data.get("kinds", {}).items()}
        return cls(params, source=str(data.get("source", source)), kind_params=kinds)

    def save(self, path: Path, meta: dict | None = None) -> None:
        path.write_text(json.dumps({**self.to_dict(), **(meta or {})}, indent=1) + "\n")

    @classmethod
    def load(cls, path: Path | None = None) -> "ExpertGrounder":
        path = Path(path) if path else models_dir() / PARAMS_FILE
        try:
            return cls.from_dict(json.loads(path.read_text()), source=path.name)
        except FileNotFoundError:
            raise ChatsearchError(f"{path}: no fitted expert parameters; make them with "
                                  "`chatsearch train --arch expert`") from None
        except (ValueError, KeyError, TypeError) as e:  # ValueError: JSONDecodeError, UnicodeDecodeError
            raise ChatsearchError(f"{path}: corrupt expert parameters ({e!r}); regenerate with "
                                  "`chatsearch train --arch expert`") from None


def log_odds(p: np.ndarray) -> np.ndarray:
    """float32 ``log(p / (1 - p))`` of the expert's (clipped) likelihoods."""
    return (np.log(p) - np.log1p(-p)).astype(np.float32)


def expert_logits(expert: "ExpertGrounder", m: Map, landmark: str, relations, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """float32 [n]: ``expert`` 's logit at each point for its relation (a name per point), the
    input of an ``expert_prior`` network (``LGN.mix``)."""
    out = np.empty(len(x), np.float32)
    rels = np.asarray(relations)
    for r in np.unique(rels):
        i = np.flatnonzero(rels == r)
        p = expert.likelihood_at(str(r), landmark, m, x[i], y[i])
        out[i] = log_odds(p)
    return out


def make(params_file: str | None = None) -> ExpertGrounder:
    """The expert with fitted parameters (``params_file``, default the shipped ones); missing
    parameters are an error, never a silent fall back to the unfitted defaults."""
    path = Path(params_file) if params_file else models_dir() / PARAMS_FILE
    if not path.is_file():
        raise GrounderUnavailable(f"{path}: no fitted expert parameters; make them with "
                                  "`chatsearch train --arch expert`")
    return ExpertGrounder.load(path)


def _nll(p: np.ndarray, pos: np.ndarray, n: np.ndarray) -> float:
    p = np.clip(p, 1e-6, 1 - 1e-6)
    return float(-(pos * np.log(p) + (n - pos) * np.log1p(-p)).sum())


def fit_relation(rel: str, groups: list[tuple[LandmarkFeatures, np.ndarray, np.ndarray]],
                 init: np.ndarray | None = None, restarts: int = 3, seed: int = 0) -> tuple[np.ndarray, float]:
    """Maximum-likelihood parameters of one relation.

    groups: (features of the points, positive counts, trial counts) per landmark.
    Returns (params, mean NLL per judgement). L-BFGS-B within the spec's bounds, from the
    default (or ``init``) and ``restarts - 1`` random starts; the best optimum wins."""
    spec = SPECS[rel]
    lo, hi = np.array(spec.lower), np.array(spec.upper)
    total = sum(float(n.sum()) for _, _, n in groups)

    def objective(theta):
        return sum(_nll(field(rel, f, theta), pos, n) for f, pos, n in groups) / total

    rng = np.random.default_rng(seed)
    starts = [np.array(spec.default if init is None else init, float)]
    for _ in range(restarts - 1):
        starts.append(lo + (hi - lo) * rng.uniform(0.05, 0.5, size=len(lo)))
    best = None
    for x0 in starts:
        res = minimize(objective, np.clip(x0, lo, hi), method="L-BFGS-B", bounds=list(zip(lo, hi)),
                       options={"maxiter": 300})
        if best is None or (math.isfinite(res.fun) and res.fun < best.fun):
            best = res
    return np.asarray(best.x), float(best.fun)


def fit_expert(crowd, maps: Callable[[str], Map] | None = None, restarts: int = 3, seed: int = 0,
               progress: Callable[[str, int, int], None] | None = None) -> tuple[ExpertGrounder, dict[str, float]]:
    """Maximum-likelihood expert parameters for every relation on ``crowd``; also returns the
    training NLL per relation. ``crowd`` is a ``chatsearch.lab.data.CrowdData`` (or anything
    with its ``groups()``, ``x``, ``y`` and ``label``); ``maps`` resolves its region names
    (default: the bundled regions)."""
    groups = _groups(crowd, maps)
    params, train_nll = {}, {}
    for k, rel in enumerate(RELATIONS):
        params[rel], train_nll[rel] = fit_relation(rel, groups.get(("building", rel), []), restarts=restarts, seed=seed)
        if progress:
            progress("fit expert", k + 1, len(RELATIONS))
    return ExpertGrounder(params, source="fitted by maximum likelihood on the simulated crowd's training regions"), train_nll


def _groups(crowd, maps) -> dict[tuple[str, str], list]:
    """(kind, relation) -> [(features, labels, ones)] per (region, landmark) of ``crowd``."""
    if maps is None:
        from chatsearch.world.regions import load_region as maps
    groups: dict[tuple[str, str], list] = {}
    for (region, landmark, rel), idx in crowd.groups():
        m = maps(region)
        lm = m.landmark(landmark)
        f = features(m, lm, crowd.x[idx], crowd.y[idx])
        groups.setdefault((lm.kind, rel), []).append((f, crowd.label[idx].astype(float), np.ones(len(idx))))
    return groups


def fit_kinds(crowd, maps: Callable[[str], Map] | None = None, restarts: int = 3, seed: int = 0,
              init: dict[str, np.ndarray] | None = None, progress: Callable[[str, int, int], None] | None = None
              ) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, float]]]:
    """Maximum-likelihood parameters, per kind of landmark other than buildings and per relation
    judged about it in ``crowd``, each fit started from ``init`` (the buildings' parameters;
    default the literature defaults) and ``restarts - 1`` random starts; also the training NLL.
    Returns ({kind: {relation: params}}, {kind: {relation: nll}})."""
    groups = {k: g for k, g in _groups(crowd, maps).items() if k[0] != "building"}
    params: dict[str, dict] = {}
    nll: dict[str, dict] = {}
    for n, (kind, rel) in enumerate(sorted(groups, key=lambda k: (k[0], RELATIONS.index(k[1])))):
        x0 = None if init is None else init[rel]
        p, v = fit_relation(rel, groups[(kind, rel)], init=x0, restarts=restarts, seed=seed)
        params.setdefault(kind, {})[rel], nll.setdefault(kind, {})[rel] = p, v
        if progress:
            progress("fit kinds", n + 1, len(groups))
    return params, nll
