"""Crowd B: a second **SIMULATED** crowd whose semantics are *not* the expert's field families.
Not human data; nothing here says anything about real people.

Crowd A (``chatsearch.lab.crowd``) draws its annotators around the expert's own fields, so the
expert is nearly the true model there. Crowd B's annotators answer "is this location <relation>
the building?" by other functional forms, taken (and simplified to a map) from the
spatial-language literature. Every form below is our own operationalisation; the papers are where
the idea comes from, not a claim that they fitted these numbers.

Forms (``d`` the distance from the point to the landmark's footprint, 0 inside; ``S`` the
landmark's size ``sqrt(area)``; ``sig`` the logistic):

- **north/south/east/west of**: the *attention vector-sum* (AVS) model of Regier & Carlson (2001,
  "Grounding spatial language in perception", J. Exp. Psychol. General 130(2)): the landmark is a
  set of points ``P_k`` (a grid over the footprint plus its hull's corners); attention is focused
  on the landmark point ``F`` nearest the target, ``a_k = exp(-|P_k - F| / (lambda * sigma))`` with
  ``sigma = |x - F|``; the direction is the attention-weighted sum of the vectors ``x - P_k``, and
  its angular deviation ``delta`` from the axis gives ``g = clip(1 - delta / delta_max, 0, 1)``;
  times AVS's *height* term, ``sig(gain * (u - u0))`` with ``u`` how far the point lies beyond
  the landmark's extreme along the axis; times a proximity fall-off ``exp(-(d / D)^2)``
  (D ~ 120 m: a map-scale judgement).
- **in front of / behind**: the same AVS along the landmark's *intrinsic* front (its reverse for
  behind), with a size-relative fall-off ``exp(-(d / (k S + 4))^2)``. Each annotator has its own
  convention for where the front is (Levinson 2003, *Space in Language and Cognition*: intrinsic
  vs relative frames; Miller & Johnson-Laird 1976, the canonical front): the **entrance** side
  (outward wall normal at the first entrance, 45 %), the side facing the **nearest road** (35 %),
  or the side facing the map's **south**, the viewer's side of a north-up map (the "canonical
  view", 20 %). No entrance: road side; no road: south.
- **at / by / next to / near**: *proximity relative to competing landmarks* (Kelleher, Kruijff &
  Costello 2006, "Proximity in context", COLING-ACL): an absolute term relative to the landmark's
  size (Carlson & Covey 2005, "How far is near?", Psychonomic Bull. & Rev.: "near" scales with the
  objects), ``A = exp(-(d / (k S))^beta)``, times a relative term on the ratio of the distance to
  the landmark to that to the nearest *other* building ``d_o``:
  ``R = sig((tau - log((d + c) / (d_o + c))) / s)``, mixed as ``A * (1 - w + w R)``. "next to"
  and "by" are exterior (times ``1 - inside``, softened for "by"); "at" accepts the inside.
- **far from**: relative to the map's extent (context, Carlson & Covey 2005):
  ``sig((d / diag - f0) / s)``, ``diag`` the map's diagonal.
- **inside**: a broad boundary, the *egg-yolk* region of Cohn & Gotts (1996, "The 'egg-yolk'
  representation of regions with indeterminate boundaries"): 1 deeper than ``b_in`` inside the
  wall, 0 beyond ``b_out`` outside it, linear between (signed distance to the outline).
- **around**: *surrounding*, as angular coverage (after Herskovits 1986, *Language and Spatial
  Cognition*): the visual angle ``theta`` that the landmark's convex hull subtends at the point
  (360 degrees inside the hull), ``sig((theta - theta0) / s)``; an annotator discounts points
  inside the building by its own factor.
- **across from**: *by the road between*: for each road within 30 m of the landmark, the point
  counts when the shortest segment from the landmark to it crosses the road's centre line, it lies
  within a band of the road (``sig((band - (d_road - width/2)) / 3)``) and it is roughly opposite
  (its position along the road within ``tol`` of the landmark's extent:
  ``exp(-(offset / tol)^2)``); the best road counts. Without a road between, almost never.

Per annotator (seeded, workers ``simb-w01`` ...): log-normal factors on every length (sd 0.3) and
on sharpness (sd 0.3), its own AVS attention width ``lambda``, angle cut-off ``delta_max`` and
height offset, its front convention, relative-proximity thresholds ``tau`` (sd 0.3), and a lapse
rate (Beta(1.2, 40), about 3 %): ``p = lapse / 2 + (1 - lapse) g``. ``CrowdBOracle`` is the
population mean, the floor on this crowd's data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
import shapely.ops

from chatsearch.ground.geometry import LandmarkFeatures, wall_normal
from chatsearch.vocab import RELATIONS
from chatsearch.world.raster import front_road
from chatsearch.world.types import Building, Map

SIMULATED = "SIMULATED crowd B (literature forms, not the expert's families): not human data"
AXES = {"north of": (0.0, 1.0), "south of": (0.0, -1.0), "east of": (1.0, 0.0), "west of": (-1.0, 0.0)}
FRONT_MODES = ("entrance", "road", "south")
FRONT_WEIGHTS = (0.45, 0.35, 0.2)
PROXIMITY = ("at", "by", "next to", "near")
#: population centre for the proximity words: (k, beta, tau, s, w, exterior)
PROX_BASE = {
    "at": (0.15, 2.0, -0.8, 0.35, 0.9, 0.0),
    "by": (0.45, 1.5, -0.2, 0.4, 0.7, 0.7),
    "next to": (0.3, 2.0, -0.4, 0.35, 0.8, 1.0),
    "near": (1.3, 1.5, 0.4, 0.5, 0.5, 0.0),
}
ADJACENT_ROAD_M = 30.0
_EPS = 1e-9


def _sig(z):
    return 1.0 / (1.0 + np.exp(-np.clip(z, -60.0, 60.0)))


# --- landmark-level geometry (cached on the map) ---------------------------------------------

def _landmark_points(m: Map, b: Building) -> np.ndarray:
    """The AVS model's landmark points: a grid of about 48 over the footprint plus the hull's
    corners, (K, 2)."""
    key = ("crowd_b_points", b.id)
    if key not in m._cache:
        fp = b.footprint
        x0, y0, x1, y1 = fp.bounds
        step = max(np.sqrt(fp.area / 48.0), 0.5)
        gx, gy = np.meshgrid(np.arange(x0 + step / 2, x1, step), np.arange(y0 + step / 2, y1, step))
        gx, gy = gx.ravel(), gy.ravel()
        ok = shapely.contains_xy(fp, gx, gy)
        hull = np.asarray(shapely.get_coordinates(fp.convex_hull))[:-1]
        m._cache[key] = np.vstack([np.c_[gx[ok], gy[ok]], hull])
    return m._cache[key]


def front_direction(m: Map, b: Building, mode: str) -> np.ndarray:
    """Unit vector of the landmark's front by one convention: "entrance" (outward wall normal at
    its first entrance), "road" (towards the nearest road) or "south" (the map viewer's side),
    each falling back to the next when the building has no entrance / the map no road."""
    key = ("crowd_b_front", b.id, mode)
    if key not in m._cache:
        n = None
        if mode == "entrance" and b.entrances:
            n = wall_normal(b.footprint, b.entrances[0])
        if n is None and mode in ("entrance", "road"):
            road = front_road(m, b)
            if road is not None:
                p_b, p_r = shapely.ops.nearest_points(b.footprint, road.centerline)
                v = np.array([p_r.x - p_b.x, p_r.y - p_b.y])
                if np.hypot(*v) < 1e-6:
                    c = b.footprint.centroid
                    v = np.array([p_r.x - c.x, p_r.y - c.y])
                if np.hypot(*v) > 1e-6:
                    n = v / np.hypot(*v)
        m._cache[key] = np.array([0.0, -1.0]) if n is None else np.asarray(n, float)
    return m._cache[key]


def _adjacent_roads(m: Map, b: Building):
    """[(centre line, width, (s_min, s_max) the landmark's extent along the road)] for roads
    within ``ADJACENT_ROAD_M`` of the landmark."""
    key = ("crowd_b_roads", b.id)
    if key not in m._cache:
        out = []
        if m.roads:
            lines = np.asarray([r.centerline for r in m.roads], dtype=object)
            d = shapely.distance(lines, b.footprint)
            hull = shapely.points(np.asarray(shapely.get_coordinates(b.footprint.convex_hull)))
            for r, dr in zip(m.roads, d):
                if dr <= ADJACENT_ROAD_M:
                    s = shapely.line_locate_point(r.centerline, hull)
                    out.append((r.centerline, r.width, (float(s.min()), float(s.max()))))
        m._cache[key] = out
    return m._cache[key]


# --- point-level geometry (cached on the features object) ------------------------------------

class _Geo:
    """Crowd B's geometric features of the points of one ``LandmarkFeatures``, computed once and
    shared by every annotator."""

    def __init__(self, f: LandmarkFeatures):
        self.f, self.m, self.b = f, f.map, f.building
        self.X = np.c_[f.x, f.y]
        self._c: dict = {}

    def get(self, name):
        if name not in self._c:
            self._c[name] = getattr(self, "_" + name)()
        return self._c[name]

    def _d(self):  # distance to the silhouette, 0 inside
        return shapely.distance(self.b.footprint, self.f.points)

    def _inside(self):
        return shapely.contains_xy(self.b.footprint, self.f.x, self.f.y)

    def _signed(self):
        d = self.get("d").copy()
        ins = self.get("inside")
        if ins.any():
            d[ins] = -shapely.distance(self.b.footprint.boundary, self.f.points[ins])
        return d

    def _size(self):
        return float(np.sqrt(self.b.footprint.area))

    def _d_other(self):
        return np.minimum(self.f.d_other, 1e6)

    def _avs(self):  # (P, dist point->landmark points (N, K), focus distance (N, K), sigma (N,))
        P = _landmark_points(self.m, self.b)
        diff = self.X[:, None, :] - P[None, :, :]
        D = np.hypot(diff[..., 0], diff[..., 1])
        k = np.argmin(D, axis=1)
        F = P[k]
        dF = np.hypot(P[None, :, 0] - F[:, None, 0], P[None, :, 1] - F[:, None, 1])
        sigma = np.maximum(D[np.arange(len(k)), k], 0.5)
        return P, diff, dF, sigma

    def _subtended(self):  # degrees the convex hull subtends at each point (360 inside it)
        V = np.asarray(shapely.get_coordinates(self.b.footprint.convex_hull))[:-1]
        ang = np.sort(np.arctan2(V[None, :, 1] - self.X[:, None, 1], V[None, :, 0] - self.X[:, None, 0]), axis=1)
        gaps = np.diff(np.concatenate([ang, ang[:, :1] + 2 * np.pi], axis=1), axis=1)
        theta = np.degrees(2 * np.pi - gaps.max(axis=1))
        in_hull = shapely.contains_xy(self.b.footprint.convex_hull, self.f.x, self.f.y)
        return np.where(in_hull, 360.0, theta)

    def _across(self):  # per adjacent road: (crosses (N,), distance beyond the kerb (N,), offset (N,))
        roads = _adjacent_roads(self.m, self.b)
        if not roads:
            return []
        links = shapely.shortest_line(self.b.footprint, self.f.points)
        out = []
        for line, width, (s0, s1) in roads:
            cross = shapely.intersects(links, line) & ~self.get("inside")
            beyond = shapely.distance(line, self.f.points) - width / 2.0
            s = shapely.line_locate_point(line, self.f.points)
            offset = np.maximum(0.0, np.maximum(s0 - s, s - s1))
            out.append((cross, beyond, offset))
        return out

    def avs(self, n, lam: float, delta_max: float, gain: float, u0: float) -> np.ndarray:
        """The AVS acceptability along unit direction ``n`` (angle and height terms)."""
        P, diff, dF, sigma = self.get("avs")
        a = np.exp(-dF / (lam * sigma[:, None]))
        V = np.einsum("nk,nkc->nc", a, diff)
        norm = np.hypot(V[:, 0], V[:, 1])
        cosd = (V @ np.asarray(n)) / np.maximum(norm, _EPS)
        delta = np.degrees(np.arccos(np.clip(cosd, -1.0, 1.0)))
        delta = np.where(norm < _EPS, 180.0, delta)
        g = np.clip(1.0 - delta / delta_max, 0.0, 1.0)
        u = self.X @ np.asarray(n) - (P @ np.asarray(n)).max()
        return g * _sig(gain * (u - u0))


def _geo(f: LandmarkFeatures) -> _Geo:
    g = f.__dict__.get("_crowd_b")
    if g is None:
        g = f.__dict__["_crowd_b"] = _Geo(f)
    return g


# --- annotators -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Annotator:
    """One SIMULATED crowd-B worker's semantics (``params``: relation -> tuple of floats)."""

    worker: str
    front_mode: str  # "entrance", "road" or "south"
    lapse: float
    params: dict

    def probability(self, rel: str, sil: LandmarkFeatures, hull: LandmarkFeatures | None = None) -> np.ndarray:
        """p that this annotator says yes at the points of ``sil`` (``hull`` is accepted for
        crowd A's interface and ignored: crowd B reads the silhouette)."""
        if rel not in RELATIONS:
            raise ValueError(f"unknown relation {rel!r}")
        G = _geo(sil)
        p = self.params[rel]
        d = G.get("d")
        if rel in AXES:
            lam, dmax, gain, u0, D = p
            g = G.avs(AXES[rel], lam, dmax, gain, u0) * np.exp(-(d / D) ** 2)
        elif rel in ("in front of", "behind"):
            lam, dmax, gain, u0, k = p
            n = front_direction(sil.map, sil.building, self.front_mode)
            if rel == "behind":
                n = -n
            g = G.avs(n, lam, dmax, gain, u0) * np.exp(-(d / (k * G.get("size") + 4.0)) ** 2)
        elif rel in PROXIMITY:
            k, beta, tau, s, w, ext = p
            A = np.exp(-(d / (k * G.get("size") + 1e-6)) ** beta)
            c = 2.0
            R = _sig((tau - np.log((d + c) / (G.get("d_other") + c))) / s)
            g = A * (1.0 - w + w * R) * (1.0 - ext * G.get("inside"))
        elif rel == "far from":
            f0, s = p
            diag = float(np.hypot(sil.map.width, sil.map.height))
            g = _sig((d / diag - f0) / s)
        elif rel == "inside":
            b_in, b_out = p
            g = np.clip((b_out - G.get("signed")) / (b_out + b_in), 0.0, 1.0)
        elif rel == "around":
            theta0, s, ins = p
            g = _sig((G.get("subtended") - theta0) / s) * (1.0 - ins * G.get("inside"))
        else:  # across from
            band, tol = p
            g = np.zeros(len(d))
            for cross, beyond, offset in G.get("across"):
                g = np.maximum(g, cross * _sig((band - beyond) / 3.0) * np.exp(-(offset / tol) ** 2))
        return self.lapse / 2.0 + (1.0 - self.lapse) * g


def population(n: int = 56, seed: int = 0) -> list[Annotator]:
    """``n`` SIMULATED crowd-B annotators, seeded (``simb-w01`` ...); independent of crowd A's
    population for the same seed."""
    rng = np.random.default_rng([seed, 0xB])
    out = []
    for k in range(n):
        sharp = float(np.exp(rng.normal(0.0, 0.3)))  # > 1: crisper judgements
        length = lambda: float(np.exp(rng.normal(0.0, 0.3)))  # noqa: E731
        lam = float(np.exp(rng.normal(np.log(1.0), 0.3)))
        dmax = float(np.clip(rng.normal(115.0, 15.0), 80.0, 160.0))
        params: dict[str, tuple] = {}
        for r in AXES:
            params[r] = (lam, dmax, 0.35 * sharp, float(rng.normal(-1.0, 1.5)), 120.0 * length())
        for r in ("in front of", "behind"):
            params[r] = (lam, dmax * float(np.exp(rng.normal(0, 0.1))), 0.5 * sharp, float(rng.normal(-1.0, 1.0)),
                         (1.2 if r == "in front of" else 0.9) * length())
        for r, (kk, beta, tau, s, w, ext) in PROX_BASE.items():
            params[r] = (kk * length(), beta, tau + float(rng.normal(0.0, 0.3)), s / sharp,
                         float(np.clip(w + rng.normal(0.0, 0.1), 0.0, 1.0)), ext)
        params["far from"] = (0.3 * length(), 0.06 / sharp)
        params["inside"] = (float(rng.uniform(0.3, 3.0)), float(rng.uniform(0.0, 2.0)))
        params["around"] = (float(np.clip(rng.normal(75.0, 15.0), 30.0, 140.0)), 12.0 / sharp,
                            float(rng.uniform(0.0, 0.8)))
        params["across from"] = (float(rng.uniform(8.0, 25.0)), float(rng.uniform(5.0, 20.0)))
        out.append(Annotator(
            worker=f"simb-w{k + 1:02d}",
            front_mode=FRONT_MODES[int(rng.choice(3, p=FRONT_WEIGHTS))],
            lapse=float(rng.beta(1.2, 40.0)),
            params=params,
        ))
    return out


class CrowdBOracle:
    """The SIMULATED crowd B's own mean probability over its annotators: the floor on the NLL any
    grounder can reach on crowd-B data, not a model anyone could build from data."""

    name = "crowd-b-oracle"

    def __init__(self, annotators: list[Annotator] | None = None):
        self.pool = annotators or population()

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        sil = LandmarkFeatures(m, m.building(landmark), x, y)
        p = np.mean([a.probability(relation, sil) for a in self.pool], axis=0)
        return np.clip(p, 1e-4, 1 - 1e-4)
