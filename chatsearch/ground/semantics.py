"""Parametric semantic fields for the 14 relations: ``f(features; params) in [0, 1]``, the
probability that a person says the relation holds at a point. The expert model fits these
parameters by maximum likelihood; the simulated crowd draws its own per annotator.

Families (``σ`` the logistic function, ``d`` the distance to the footprint, ``sd`` the signed
distance, ``S = sqrt(area)/10`` the landmark's size in tens of metres; lengths in metres):

- **distance** (at, by, next to, near, around): ``σ((τ0 + τ1·S - d)/s)``, times
  ``1 - (1 - k_in)·σ(-sd/0.5)`` so that inside the footprint it is scaled by ``k_in``;
- **far** (far from): ``σ((d - τ0 - τ1·S)/s)``;
- **inside**: ``σ((o - sd)/s)``;
- **directional** (compass, in front of, behind, across from): beyond a face (or an entrance)
  along a direction: ``σ((u + a)/s) · σ((R - u)/(0.2R + 1)) · σ((m + w·max(u, 0) - v)/2)``, a
  cone of reach ``R`` that widens with slope ``w`` from lateral margin ``m``; for "in front of"
  with entrances the maximum over entrance cones; for "across from" ``u`` is measured from the
  far edge of the nearest street.

Every field is mixed with a lapse rate ``λ``: ``p = λ/2 + (1 - λ)·f``.

Streets, intersections and places share these families and their parameters with the buildings
(``geometry.StreetFeatures``, ``geometry.PointFeatures``): their footprints (a carriageway, a
small disc) have no inside, so the ``k_in`` factor is left out, and "at" a street reaches over
its pavement. Relations that mean nothing for a kind (``REFUSED``; for a place without a street
near it ``STREET_SIDE``) raise ``RelationNotApplicable`` (``check_relation``) instead of giving a map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import expit

from chatsearch.errors import RelationNotApplicable
from chatsearch.ground.geometry import COMPASS, PLACE_STREET_M, LandmarkFeatures, StreetFeatures, near_street
from chatsearch.vocab import RELATIONS
from chatsearch.world.types import Landmark, Map


@dataclass(frozen=True)
class Spec:
    family: str
    names: tuple[str, ...]
    default: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]


_DIST = ("tau0", "tau1", "s", "k_in", "lapse")
_DIR = ("a", "R", "m", "w", "s", "lapse")
_LO_DIST, _HI_DIST = (0.0, -5.0, 0.2, 0.0, 1e-3), (150.0, 40.0, 40.0, 1.0, 0.5)
_LO_DIR, _HI_DIR = (-20.0, 2.0, -10.0, 0.0, 0.2, 1e-3), (20.0, 250.0, 60.0, 3.0, 20.0, 0.5)

SPECS: dict[str, Spec] = {
    "at": Spec("distance", _DIST, (2.0, 0.5, 1.0, 0.9, 0.05), _LO_DIST, _HI_DIST),
    "by": Spec("distance", _DIST, (6.0, 1.0, 2.0, 0.1, 0.05), _LO_DIST, _HI_DIST),
    "next to": Spec("distance", _DIST, (5.0, 1.0, 2.0, 0.05, 0.05), _LO_DIST, _HI_DIST),
    "near": Spec("distance", _DIST, (15.0, 3.0, 5.0, 0.5, 0.05), _LO_DIST, _HI_DIST),
    "around": Spec("distance", _DIST, (12.0, 2.0, 4.0, 0.05, 0.05), _LO_DIST, _HI_DIST),
    "far from": Spec("far", _DIST[:3] + ("lapse",), (50.0, 5.0, 10.0, 0.05),
                     (0.0, -10.0, 0.5, 1e-3), (250.0, 60.0, 60.0, 0.5)),
    "inside": Spec("inside", ("o", "s", "lapse"), (0.0, 0.5, 0.02), (-10.0, 0.05, 1e-3), (10.0, 10.0, 0.5)),
    **{r: Spec("directional", _DIR, (0.0, 60.0, 5.0, 0.8, 2.0, 0.05), _LO_DIR, _HI_DIR) for r in COMPASS},
    "in front of": Spec("directional", _DIR, (0.0, 25.0, 4.0, 0.5, 1.5, 0.05), _LO_DIR, _HI_DIR),
    "behind": Spec("directional", _DIR, (0.0, 25.0, 3.0, 0.4, 1.5, 0.05), _LO_DIR, _HI_DIR),
    "across from": Spec("directional", _DIR, (0.0, 25.0, 3.0, 0.3, 1.5, 0.05), _LO_DIR, _HI_DIR),
}
assert set(SPECS) == set(RELATIONS)

#: per family, the indices of the length-like parameters and of the softness parameters (for
#: the semantic jitter of the simulated crowd and of curriculum stage 2)
LENGTH_PARAMS = {"distance": (0, 1), "far": (0, 1), "inside": (), "directional": (1, 2)}
SOFT_PARAMS = {"distance": (2,), "far": (2,), "inside": (1,), "directional": (4,)}


def default_params() -> dict[str, np.ndarray]:
    return {r: np.array(SPECS[r].default, dtype=float) for r in RELATIONS}


def _cone(u, v, a, R, m, w, s):
    return expit((u + a) / s) * expit((R - u) / (0.2 * R + 1.0)) * expit((m + w * np.maximum(u, 0.0) - v) / 2.0)


def directional_uv(rel: str, f: LandmarkFeatures, front_mode: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (u, v) pairs whose cones make up a directional relation (max over the list)."""
    if rel in COMPASS:
        return [f.face_uv(COMPASS[rel])]
    if rel == "across from":
        s = f.street
        if s is None:
            return [f.face_uv((0.0, -1.0))]
        n, dist, width = s
        u, v = f.face_uv(n)
        return [(u - dist - width / 2.0, v)]
    fr = f.front(front_mode)
    if rel == "in front of":
        if fr.face:
            return [f.face_uv(fr.normals[0])]
        return [f.cone_uv(o, n) for o, n in zip(fr.origins, fr.normals)]
    if rel == "behind":
        return [f.face_uv(-fr.normals.mean(axis=0))]
    raise KeyError(rel)


def field(rel: str, f: LandmarkFeatures | StreetFeatures, params, front_mode: str = "entrance") -> np.ndarray:
    """``p`` in (0, 1) for relation ``rel`` at the feature points, shape (N,)."""
    spec = SPECS[rel]
    p = np.asarray(params, dtype=float)
    lapse = p[-1]
    if spec.family == "distance":
        tau0, tau1, s, k_in, _ = p
        d = np.maximum(f.d_out - f.pavement, 0.0) if rel == "at" and f.pavement else f.d_out
        g = expit((tau0 + tau1 * f.size / 10.0 - d) / s)
        if f.interior:
            g = g * (1.0 - (1.0 - k_in) * expit(-f.signed / 0.5))
    elif spec.family == "far":
        tau0, tau1, s, _ = p
        g = expit((f.d_out - tau0 - tau1 * f.size / 10.0) / s)
    elif spec.family == "inside":
        o, s, _ = p
        g = expit((o - f.signed) / s)
    else:
        a, R, m, w, s, _ = p
        cones = [_cone(u, v, a, R, m, w, s) for u, v in directional_uv(rel, f, front_mode)]
        g = cones[0] if len(cones) == 1 else np.max(cones, axis=0)
        if rel != "across from":
            g = g * (1.0 - expit(-f.signed / 0.5))  # not inside the landmark itself
    return lapse / 2.0 + (1.0 - lapse) * g


# --- which relations apply to which kind of landmark --------------------------------------------
_NO_SIDES = "it has no front or back"
#: per kind, the relations that mean nothing for it, each with the reason it is refused
REFUSED: dict[str, dict[str, str]] = {
    "building": {},
    "street": {"inside": "a street has no inside (at means on it)", "in front of": _NO_SIDES, "behind": _NO_SIDES,
               "across from": "across needs a side of the street to start from: say across from a building "
                              "or place beside it"},
    "intersection": {"inside": "a corner is a point", "in front of": _NO_SIDES, "behind": _NO_SIDES,
                     "across from": "a corner lies on both its streets, so there is no one street to be across"},
    "place": {"inside": "a place is mapped as a point, with no outline to be inside"},
}
#: relations a place takes only with a street within ``PLACE_STREET_M``: its front faces that street
STREET_SIDE = ("in front of", "behind", "across from")


def refused(m: Map, landmark: Landmark) -> dict[str, str]:
    """The relations that do not apply to ``landmark`` on ``m``, each with the reason."""
    out = dict(REFUSED[landmark.kind])
    if landmark.kind == "place" and near_street(m, landmark) is None:
        out.update({r: f"there is no street within {PLACE_STREET_M:g} m of it to face or to be across"
                    for r in STREET_SIDE})
    return out


def relations_for(m: Map, landmark: Landmark) -> tuple[str, ...]:
    """The relations that apply to ``landmark`` on ``m``, in ``RELATIONS`` order."""
    no = refused(m, landmark)
    return tuple(r for r in RELATIONS if r not in no)


def check_relation(relation: str, m: Map, landmark: Landmark) -> None:
    """Raise ``RelationNotApplicable`` (one line, with the relations that do apply) when
    ``relation`` means nothing for ``landmark``."""
    no = refused(m, landmark)
    if relation in no:
        kind = landmark.kind
        ok = ", ".join(r for r in RELATIONS if r not in no)
        raise RelationNotApplicable(f"{relation!r} does not apply to a{'n' if kind[0] in 'aeiou' else ''} {kind} "
                                    f"({landmark.id}): {no[relation]}; use {ok}")
