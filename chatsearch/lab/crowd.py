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

Streets, intersections and named places (``Map.landmarks``) are judged by the same annotators
with the same fields, measured from the kind's own geometry (``geometry.features``), and twists
of their own (``KIND_BASE``, drawn per annotator from a stream of their own, so the buildings'
judgements are those of a crowd without other kinds):

- **streets**: distance words stretch with the street's width (times ``clip((width + 4) / 12,
  0.7, 1.6)``: "near" a six-lane road reaches further than near a lane); a share of annotators
  (``kerb_only``, 40 %) do not count the pavement as "at" (on) the street;
- **intersections and places**: each annotator has its own extent of the point (``point_radius``,
  3-12 m, where the expert's disc is 5 m) and, as for buildings, landmark competition (a
  building clearly closer makes it less willing to say "near the fountain"); a place's distance
  words scale with the gap to the nearest building, as a building's do.

An annotator shown (location, relation, landmark) answers yes with its own probability ``p_a(x)``.
The expert rules omit the front-convention mixture, the hull, competition, context scaling and the
kinds' twists, so a learned model has something to find; none of this says anything about real people.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import shapely

from chatsearch.ground.geometry import POINT_RADIUS_M, LandmarkFeatures, features, others_union
from chatsearch.ground.semantics import LENGTH_PARAMS, SOFT_PARAMS, SPECS, field
from chatsearch.vocab import RELATIONS
from chatsearch.world.types import Map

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


def context_scale(m: Map, b) -> float:
    """How far this neighbourhood stretches distance words: ``clip((d_nn + 5) / 20, 0.6, 1.6)``
    for a building or point landmark (``d_nn`` the gap to the nearest other building);
    ``clip((width + 4) / 12, 0.7, 1.6)`` for a street."""
    key = ("context_scale", b.kind, b.id)
    if key not in m._cache:
        if b.kind == "street":
            m._cache[key] = float(np.clip((b.width + 4.0) / 12.0, 0.7, 1.6))
        else:
            others = others_union(m, b)
            d_nn = 20.0 if others is None else float(shapely.distance(others, b.geometry))
            m._cache[key] = float(np.clip((d_nn + 5.0) / 20.0, 0.6, 1.6))
    return m._cache[key]


def small_concave(b) -> bool:
    """A small concave building (area under 2,500 m², solidity under 0.85); never another kind."""
    if b.kind != "building":
        return False
    hull = b.footprint.convex_hull
    return b.footprint.area < 2500.0 and b.footprint.area / hull.area < 0.85


#: the kinds' twists (module docstring): the share of annotators who do not count a street's
#: pavement as on it, and the range of the extent annotators give a point landmark (metres)
KIND_BASE = {"kerb_only": 0.4, "point_radius": (3.0, 12.0)}


class _Extent:
    """A point landmark's features as one annotator sees it: its disc of ``radius`` metres in
    place of the expert's ``POINT_RADIUS_M`` (distances and the side of the disc shift by the
    difference; directions are read from the same faces)."""

    def __init__(self, f, radius: float):
        self._f, self._shift = f, POINT_RADIUS_M - radius
        self.d_out = np.maximum(f.d_out + self._shift, 0.0)
        self.signed = f.signed + self._shift

    def __getattr__(self, name):
        return getattr(self._f, name)


class _Kerb:
    """A street's features for an annotator who does not count the pavement as on it."""

    pavement = 0.0

    def __init__(self, f):
        self._f = f

    def __getattr__(self, name):
        return getattr(self._f, name)


@dataclass(frozen=True)
class Annotator:
    """One simulated worker's semantics."""

    worker: str
    front_mode: str  # "entrance" or "street"
    follows_hull: bool
    competition: float
    lapse: float
    params: dict  # relation -> parameter vector (lapse slot 0: applied separately)
    kerb_only: bool = False  # a street's pavement is not "at" (on) it
    point_radius: float = POINT_RADIUS_M  # the extent it gives an intersection or a place

    def probability(self, rel: str, sil, hull: LandmarkFeatures | None = None) -> np.ndarray:
        """p that this annotator says yes at the feature points (hull features used when it
        follows the hull of a small concave landmark; pass None when not applicable). ``sil``
        are the features of any kind of landmark (``geometry.features``)."""
        f = hull if (self.follows_hull and hull is not None) else sil
        kind = sil.landmark.kind
        if kind == "street" and self.kerb_only:
            f = _Kerb(f)
        elif kind in ("intersection", "place"):
            f = sil = _Extent(f, self.point_radius)
        params = self.params[rel]
        if rel in CONTEXT_SCALED:
            params = params.copy()
            params[:2] *= context_scale(sil.map, sil.landmark)
        g = field(rel, f, params, front_mode=self.front_mode)
        if rel in COMPETING and kind != "street":
            closer = 1.0 / (1.0 + np.exp(-(sil.d_out - sil.d_other - 3.0) / 2.0))
            g = g * (1.0 - self.competition * closer)
        return self.lapse / 2.0 + (1.0 - self.lapse) * g

    def judge(self, rel: str, m: Map, landmark, x, y) -> np.ndarray:
        """p that this annotator says yes at points ``(x, y)`` for ``rel`` of ``landmark`` (a
        ``Landmark`` of any kind, or a name ``Map.landmark`` knows)."""
        lm = m.landmark(landmark) if isinstance(landmark, str) else landmark
        sil = features(m, lm, x, y)
        hull = features(m, lm, x, y, hull=True) if small_concave(lm) else None
        return self.probability(rel, sil, hull)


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
    kinds = np.random.default_rng([seed, 16])  # the kinds' twists: a stream of their own
    lo, hi = KIND_BASE["point_radius"]
    return [replace(a, kerb_only=bool(kinds.random() < KIND_BASE["kerb_only"]),
                    point_radius=float(kinds.uniform(lo, hi))) for a in out]


class CrowdOracle:
    """The simulated population's own mean probability (over its annotators) at each point.

    Not a model anyone could build from data: it is the floor on the NLL any grounder can reach
    on the simulated crowd, reported beside the models as a reference."""

    name = "crowd-oracle"

    def __init__(self, annotators: list[Annotator] | None = None):
        self.pool = annotators or population()

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        lm = m.landmark(landmark)
        sil = features(m, lm, x, y)
        hull = features(m, lm, x, y, hull=True) if small_concave(lm) else None
        p = np.mean([a.probability(relation, sil, hull) for a in self.pool], axis=0)
        return np.clip(p, 1e-4, 1 - 1e-4)
