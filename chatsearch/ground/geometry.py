"""Geometric features of query points relative to a landmark, shared by the expert rules and
the simulated crowd. All arrays are float64 of shape (N,), in metres, in the map frame.

For a direction ``n`` (unit vector) the landmark's *face plane* is the supporting line
``{x : x·n = h(n)}`` with ``h(n) = max_{v in footprint} v·n``. A point's

- ``u`` = ``p·n - h(n)``: how far it lies beyond that face (negative: behind it);
- ``v`` = ``|p·t - c_t| - L_t``: how far it lies sideways beyond the footprint's extent along
  ``t = (-n_y, n_x)`` (``c_t`` the extent's centre, ``L_t`` its half-length; ``v <= 0`` within).

The *front* of a building is either its **entrance side** (outward normal of the wall each
entrance sits on; the cone starts at the entrance point) or its **street side** (the direction to
the nearest road centre line); buildings without entrances use the street side; a map with no
roads falls back to south.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
import shapely.ops

from chatsearch.world.raster import front_road, grid_boundary_distance
from chatsearch.world.types import Building, Map

COMPASS = {"north of": (0.0, 1.0), "south of": (0.0, -1.0), "east of": (1.0, 0.0), "west of": (-1.0, 0.0)}


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = np.hypot(*v)
    return v / n if n > 1e-9 else np.array([0.0, -1.0])


def wall_normal(footprint, point) -> np.ndarray:
    """Outward unit normal of the footprint edge nearest ``point``."""
    rings = [footprint] if footprint.geom_type == "Polygon" else list(footprint.geoms)
    best, best_d = None, np.inf
    p = np.asarray(point, float)
    for poly in rings:
        c = np.asarray(poly.exterior.coords)
        a, b = c[:-1], c[1:]
        ab = b - a
        t = np.clip(((p - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0, 1)
        d = np.hypot(*(a + t[:, None] * ab - p).T)
        k = int(np.argmin(d))
        if d[k] < best_d:
            best_d, best = d[k], ab[k]
    n = _unit((best[1], -best[0]))  # right-hand normal; flip if it points inside
    probe = p + 0.25 * n
    if footprint.contains(shapely.Point(probe)):
        n = -n
    return n


def others_union(m: Map, b: Building):
    """The union of every building but ``b`` (prepared; cached on the map), or None."""
    key = ("others_union", b.id)
    if key not in m._cache:
        others = [o.footprint for o in m.buildings if o.id != b.id]
        u = shapely.union_all(others) if others else None
        if u is not None:
            shapely.prepare(u)
        m._cache[key] = u
    return m._cache[key]


@dataclass(frozen=True)
class Front:
    """A front reference: cones from ``origins`` (K, 2) along ``normals`` (K, 2); ``face`` is
    True for a whole-face front (street side), False for entrance cones."""

    origins: np.ndarray
    normals: np.ndarray
    face: bool


class LandmarkFeatures:
    """Lazily computed features of points ``(x, y)`` relative to ``building`` on ``m``.

    ``hull=True`` uses the footprint's convex hull in place of its silhouette (what people do
    for small concave buildings, per the paper)."""

    def __init__(self, m: Map, building: Building, x: np.ndarray, y: np.ndarray, hull: bool = False):
        self.map, self.building = m, building
        self.x = np.asarray(x, dtype=float).ravel()
        self.y = np.asarray(y, dtype=float).ravel()
        self.fp = building.footprint.convex_hull if hull else building.footprint
        shapely.prepare(self.fp)
        self._dir: dict = {}
        self._front: dict = {}

    @classmethod
    def on_grid(cls, m: Map, building: Building, grid, hull: bool = False) -> "LandmarkFeatures":
        """Features of every cell centre of ``grid`` (flattened row-major, row 0 south), with the
        distances computed by the separable grid pass instead of per-point GEOS calls."""
        X, Y = grid.centers()
        f = cls(m, building, X, Y, hull=hull)
        inside = shapely.contains_xy(f.fp, X, Y).ravel()
        d_b = grid_boundary_distance(grid.xs(), grid.ys(), f.fp).ravel()
        f.__dict__["inside"] = inside
        f.__dict__["d_out"] = np.where(inside, 0.0, d_b)
        f.__dict__["signed"] = np.where(inside, -d_b, d_b)
        return f

    # --- distance -------------------------------------------------------------------------
    @cached_property
    def points(self):
        return shapely.points(self.x, self.y)

    @cached_property
    def inside(self) -> np.ndarray:
        return shapely.contains_xy(self.fp, self.x, self.y)

    @cached_property
    def d_out(self) -> np.ndarray:
        """Distance to the footprint (0 inside)."""
        return shapely.distance(self.fp, self.points)

    @cached_property
    def signed(self) -> np.ndarray:
        """Signed distance to the outline: negative inside (depth), positive outside."""
        sd = self.d_out.copy()
        ins = self.inside
        if ins.any():
            sd[ins] = -shapely.distance(self.fp.boundary, self.points[ins])
        return sd

    @cached_property
    def size(self) -> float:
        """sqrt(area) of the footprint, metres."""
        return float(np.sqrt(self.fp.area))

    @cached_property
    def d_other(self) -> np.ndarray:
        """Distance to the nearest *other* building (inf when there is none)."""
        others = others_union(self.map, self.building)
        if others is None:
            return np.full(self.x.shape, np.inf)
        return shapely.distance(others, self.points)

    # --- direction ------------------------------------------------------------------------
    @cached_property
    def _verts(self) -> np.ndarray:
        return np.asarray(shapely.get_coordinates(self.fp.convex_hull))

    def face_uv(self, n) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) for the face with outward direction ``n`` (see module docstring)."""
        n = _unit(n)
        key = (round(n[0], 9), round(n[1], 9))
        if key not in self._dir:
            t = np.array([-n[1], n[0]])
            V = self._verts
            h = (V @ n).max()
            vt = V @ t
            ct, lt = (vt.max() + vt.min()) / 2, (vt.max() - vt.min()) / 2
            u = self.x * n[0] + self.y * n[1] - h
            v = np.abs(self.x * t[0] + self.y * t[1] - ct) - lt
            self._dir[key] = (u, v)
        return self._dir[key]

    def cone_uv(self, origin, n) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) for a cone from ``origin`` along ``n``: forward distance, lateral distance."""
        n = _unit(n)
        dx, dy = self.x - origin[0], self.y - origin[1]
        return dx * n[0] + dy * n[1], np.abs(-dx * n[1] + dy * n[0])

    @cached_property
    def street(self):
        """(unit normal towards the nearest road, distance face->road centre, road width) or None."""
        road = front_road(self.map, self.building)
        if road is None:
            return None
        p_b, p_r = shapely.ops.nearest_points(self.building.footprint, road.centerline)
        n = np.array([p_r.x - p_b.x, p_r.y - p_b.y])
        if np.hypot(*n) < 1e-6:  # the centre line touches the building: face away from its centre
            c = self.building.footprint.centroid
            n = np.array([p_r.x - c.x, p_r.y - c.y])
        n = _unit(n)
        h = (self._verts @ n).max()
        dist = float(np.array([p_r.x, p_r.y]) @ n - h)
        return n, max(dist, 0.0), road.width

    def front(self, mode: str) -> Front:
        """The front by ``mode``: "entrance" (falls back to street without entrances) or "street"."""
        if mode not in self._front:
            if mode == "entrance" and self.building.entrances:
                E = np.asarray(self.building.entrances, dtype=float)
                N = np.asarray([wall_normal(self.building.footprint, e) for e in E])
                self._front[mode] = Front(E, N, face=False)
            else:
                s = self.street
                n = s[0] if s is not None else np.array([0.0, -1.0])
                self._front[mode] = Front(np.zeros((1, 2)), n[None, :], face=True)
        return self._front[mode]

