"""The Expert baseline: rule-based semantic fields (``semantics.py``) for all 14 relations,
with their parameters fitted by maximum likelihood on the training crowd labels, as the paper
fitted its expert model. The expert reads "in front of" as the entrance side (the street side
for buildings without entrances) and uses each building's silhouette.

It grounds every kind of landmark (``Map.landmark``): streets from their carriageway,
intersections and places from a small disc round their point(s) (``geometry.features``), with
the buildings' fitted parameters; a relation that means nothing for the kind ("inside" a street)
raises ``RelationNotApplicable`` (``semantics.check_relation``).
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

    def __init__(self, params: dict[str, np.ndarray] | None = None, source: str = "literature defaults"):
        self.params = {r: np.asarray(v, float) for r, v in (params or default_params()).items()}
        self.source = source
        self._features = MapLRU(self.CACHE_LANDMARKS)

    def fingerprint(self) -> dict:
        """What changes this grounder's answers: its parameters."""
        blob = json.dumps({r: [round(float(v), 12) for v in self.params[r]] for r in RELATIONS}, sort_keys=True)
        return {"params": hashlib.sha256(blob.encode()).hexdigest()[:16]}

    @property
    def fitted(self) -> bool:
        return self.source != "literature defaults"

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        lm = m.landmark(obs.landmark)
        check_relation(obs.relation, m, lm)
        f = self._features.get(m, (lm.kind, lm.id, grid), lambda: features_on_grid(m, lm, grid))
        return clip(field(obs.relation, f, self.params[obs.relation])).reshape(grid.shape)

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        lm = m.landmark(landmark)
        check_relation(relation, m, lm)
        return clip(field(relation, features(m, lm, x, y), self.params[relation]))

    # --- persistence ----------------------------------------------------------------------
    def save(self, path: Path, meta: dict | None = None) -> None:
        out = {"relations": {r: dict(zip(SPECS[r].names, map(float, self.params[r]))) for r in RELATIONS},
               "source": self.source, **(meta or {})}
        path.write_text(json.dumps(out, indent=1) + "\n")

    @classmethod
    def load(cls, path: Path | None = None) -> "ExpertGrounder":
        path = Path(path) if path else models_dir() / PARAMS_FILE
        try:
            data = json.loads(path.read_text())
            params = {r: np.array([data["relations"][r][n] for n in SPECS[r].names]) for r in RELATIONS}
        except FileNotFoundError:
            raise ChatsearchError(f"{path}: no fitted expert parameters; make them with "
                                  "`chatsearch train --arch expert`") from None
        except (ValueError, KeyError, TypeError) as e:  # ValueError: JSONDecodeError, UnicodeDecodeError
            raise ChatsearchError(f"{path}: corrupt expert parameters ({e!r}); regenerate with "
                                  "`chatsearch train --arch expert`") from None
        return cls(params, source=str(data.get("source", path.name)))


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
    if maps is None:
        from chatsearch.world.regions import load_region as maps
    groups: dict[str, list] = {r: [] for r in RELATIONS}
    for (region, landmark, rel), idx in crowd.groups():
        m = maps(region)
        f = LandmarkFeatures(m, m.building(landmark), crowd.x[idx], crowd.y[idx])
        groups[rel].append((f, crowd.label[idx].astype(float), np.ones(len(idx))))
    params, train_nll = {}, {}
    for k, rel in enumerate(RELATIONS):
        params[rel], train_nll[rel] = fit_relation(rel, groups[rel], restarts=restarts, seed=seed)
        if progress:
            progress("fit expert", k + 1, len(RELATIONS))
    return ExpertGrounder(params, source="fitted by maximum likelihood on the simulated crowd's training regions"), train_nll
