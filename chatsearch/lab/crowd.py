"""A **simulated** crowd standing in for the paper's Prolific study (56 workers). Not human data.

Each simulated annotator has its own semantics, drawn around a population centre
(``CROWD_BASE``, the same field families as ``semantics.py``):

- its own length scales (a log-normal factor per relation, sd 0.25) and sharpness (sd 0.3);
- its own reading of "in front of"/"behind": the **entrance side** (60 %) or the **street side**;
- with probability 0.8 it follows the **convex hull** of a small concave building (area under
  2,500 m², solidity under 0.85) rather than its silhouette, the behaviour the paper observed;
- *landmark competition*: for at/by/next to/near/around it is less willing to relate a point
  to the landmark when another building is clearly closer (strength 0.3-0.8);
- *context scaling*: distances for at/by/next to/near/around/far from stretch with the spacing
  of the neighbourhood: times ``clip((d_nn + 5) / 20, 0.6, 1.6)``, ``d_nn`` the gap from the
  landmark to its nearest other building (in a dense block "near" is nearer);
- a lapse rate (Beta(1.2, 40), about 3 %): a random answer now and then.

An annotator shown (location, relation, landmark) answers yes with its own probability ``p_a(x)``.
The expert rules omit the front-convention mixture, the hull, competition and context scaling, so a
learned model has something to find; none of this says anything about real people.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from chatsearch.ground.geometry import LandmarkFeatures, others_union
from chatsearch.ground.semantics import LENGTH_PARAMS, SOFT_PARAMS, SPECS, field
from chatsearch.vocab import RELATIONS
from chatsearch.world.types import Building, Map

#: The simulated population's central semantics (lapse entries are replaced per annotator).
CROWD_BASE: dict[str, tuple[float, ...]] = {
    "at": (2.5, 0.5, 1.2, 0.85, 0.0),
    "by": (7.0, 1.5, 2.5, 0.1, 0.0),
    "next to": (5.0, 1.0, 2.0, 0.05, 0.0),
    "near": (20.0, 4.0, 6.0, 0.4, 0.0),
    "around": (14.0, 2.0, 4.0, 0.05, 0.0),
    "far from": (60.0, 6.0, 12.0, 0.0),
    "inside": (0.0, 0.6, 0.0),
    **{r: (0.0, 80.0, 5.0, 0.9, 3.0, 0.0) for r in ("north of", "south of", "east of", "west of")},
    "in front of": (0.0, 30.0, 5.0, 0.6, 2.0, 0.0),
    "behind": (0.0, 30.0, 4.0, 0.5, 2.0, 0.0),
    "across from": (0.0, 30.0, 4.0, 0.4, 2.0, 0.0),
}
assert set(CROWD_BASE) == set(RELATIONS)

COMPETING = ("at", "by", "next to", "near", "around")
CONTEXT_SCALED = COMPETING + ("far from",)


def context_scale(m: Map, b: Building) -> float:
    """How far this neighbourhood stretches distance words: ``clip((d_nn + 5) / 20, 0.6, 1.6)``."""
    key = ("context_scale", b.id)
    if key not in m._cache:
        others = others_union(m, b)
        d_nn = 20.0 if others is None else float(shapely.distance(others, b.footprint))
        m._cache[key] = float(np.clip((d_nn + 5.0) / 20.0, 0.6, 1.6))
    return m._cache[key]


def small_concave(b: Building) -> bool:
    hull = b.footprint.convex_hull
    return b.footprint.area < 2500.0 and b.footprint.area / hull.area < 0.85


@dataclass(frozen=True)
class Annotator:
    """One simulated worker's semantics."""

    worker: str
    front_mode: str  # "entrance" or "street"
    follows_hull: bool
    competition: float
    lapse: float
    params: dict  # relation -> parameter vector (lapse slot 0: applied separately)

    def probability(self, rel: str, sil: LandmarkFeatures, hull: LandmarkFeatures | None) -> np.ndarray:
        """p that this annotator says yes at the feature points (hull features used when it
        follows the hull of a small concave landmark; pass None when not applicable)."""
        f = hull if (self.follows_hull and hull is not None) else sil
        params = self.params[rel]
        if rel in CONTEXT_SCALED:
            params = params.copy()
            params[:2] *= context_scale(sil.map, sil.building)
        g = field(rel, f, params, front_mode=self.front_mode)
        if rel in COMPETING:
            closer = 1.0 / (1.0 + np.exp(-(sil.d_out - sil.d_other - 3.0) / 2.0))
            g = g * (1.0 - self.competition * closer)
        return self.lapse / 2.0 + (1.0 - self.lapse) * g


def population(n: int = 56, seed: int = 0) -> list[Annotator]:
    """``n`` simulated annotators, seeded (``sim-w01`` ...)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        params = {}
        sharp = float(np.exp(rng.normal(0.0, 0.3)))
        for r in RELATIONS:
            p = np.array(CROWD_BASE[r], dtype=float)
            fam = SPECS[r].family
            scale = float(np.exp(rng.normal(0.0, 0.25)))
            for i in LENGTH_PARAMS[fam]:
                p[i] *= scale
            for i in SOFT_PARAMS[fam]:
                p[i] *= sharp
            if fam == "directional":
                p[3] *= float(np.exp(rng.normal(0.0, 0.2)))  # cone spread
                p[0] += float(rng.normal(0.0, 1.0))  # offset from the face
            if fam == "inside":
                p[0] += float(rng.normal(0.0, 0.3))
            p[-1] = 0.0
            params[r] = p
        out.append(Annotator(
            worker=f"sim-w{k + 1:02d}",
            front_mode="entrance" if rng.random() < 0.6 else "street",
            follows_hull=bool(rng.random() < 0.8),
            competition=float(rng.uniform(0.3, 0.8)),
            lapse=float(rng.beta(1.2, 40.0)),
            params=params,
        ))
    return out


class CrowdOracle:
    """The simulated population's own mean probability (over its annotators) at each point.

    Not a model anyone could build from data: it is the floor on the NLL any grounder can reach
    on the simulated crowd, reported beside the models as a reference."""

    name = "crowd-oracle"

    def __init__(self, annotators: list[Annotator] | None = None):
        self.pool = annotators or population()

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        b = m.building(landmark)
        sil = LandmarkFeatures(m, b, x, y)
        hull = LandmarkFeatures(m, b, x, y, hull=True) if small_concave(b) else None
        p = np.mean([a.probability(relation, sil, hull) for a in self.pool], axis=0)
        return np.clip(p, 1e-4, 1 - 1e-4)
