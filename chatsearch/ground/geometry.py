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

The other kinds of landmark (``features`` picks the class): a street's footprint is its
carriageway and its compass directions follow its local course (``StreetFeatures``); an
intersection's or place's is a disc of ``POINT_RADIUS_M`` round its point(s), its front the
side facing the nearest named street (``PointFeatures``).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely
import shapely.ops

from chatsearch.world.raster import POINT_RADIUS_M, front_road, grid_boundary_distance, landmark_footprint
from chatsearch.world.types import Building, Map, Street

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

    #: whether the footprint has an inside people stand in (scales the distance relations there
    #: by ``k_in``); streets and points have none
    interior: bool = True
    #: metres beyond the footprint that still count as "at" it (a street's pavement)
    pavement: float = 0.0

    def __init__(self, m: Map, building: Building, x: np.ndarray, y: np.ndarray, hull: bool = False):
        self.map, self.building, self.landmark = m, building, building
        self.x = np.asarray(x, dtype=float).ravel()
        self.y = np.asarray(y, dtype=float).ravel()
        self.fp = self.footprint_of(building, hull)
        shapely.prepare(self.fp)
        self._dir: dict = {}
        self._front: dict = {}

    @staticmethod
    def footprint_of(building: Building, hull: bool = False):
        """The shape the features are measured from: the footprint (or its convex hull)."""
        return building.footprint.convex_hull if hull else building.footprint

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
        return None if road is None else self._side(self.building.footprint, road.centerline, road.width)

    def _side(self, shape, line, width: float) -> tuple[np.ndarray, float, float]:
        """(unit normal from ``shape`` towards the centre ``line``, distance face->line, ``width``)."""
        p_b, p_r = shapely.ops.nearest_points(shape, line)
        n = np.array([p_r.x - p_b.x, p_r.y - p_b.y])
        if np.hypot(*n) < 1e-6:  # the centre line touches the landmark: face away from its centre
            c = shape.centroid
            n = np.array([p_r.x - c.x, p_r.y - c.y])
        n = _unit(n)
        h = (self._verts @ n).max()
        dist = float(np.array([p_r.x, p_r.y]) @ n - h)
        return n, max(dist, 0.0), width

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



# --- streets, intersections and places -------------------------------------------------------
#: The footprint of a point landmark (an intersection, a place): a disc of ``POINT_RADIUS_M``
#: metres (``chatsearch.world.raster``, where the learned grounders' input is drawn from it too).
#: Metres beside a street's carriageway that count as "at" (on) it: its pavement. A literature
#: value, not fitted: 3 m, an urban sidewalk (FHWA's pedestrian course: 1.5 m at the least, 2.4 m
#: in shopping districts; urban design guides ask 3 m, 10 ft).
PAVEMENT_M = 3.0
#: How near a street must come to a place for its front, back and far side ("in front of",
#: "behind", "across from"), metres from the place's point(s) to the centre line.
PLACE_STREET_M = 30.0
#: Street classes without a carriageway: no street to face or to be across from.
WALKWAYS = frozenset({"footway", "path", "steps", "cycleway", "bridleway", "corridor"})
_CHUNK = 4096


def line_segments(geom) -> tuple[np.ndarray, np.ndarray]:
    """The segments of the line(s) ``geom``: their start and end points, float [S, 2] each."""
    parts = [np.asarray(g.coords, dtype=float)[:, :2] for g in shapely.get_parts(geom)]
    return np.concatenate([c[:-1] for c in parts]), np.concatenate([c[1:] for c in parts])


def nearest_segment(A: np.ndarray, B: np.ndarray, x: np.ndarray, y: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point, the segment ``A[k]``-``B[k]`` nearest it: (distance, ``k``, the position
    ``t`` in [0, 1] of the nearest point along it). One numpy pass over the segments, ``_CHUNK``
    points at a time."""
    AB = B - A
    L2 = np.maximum((AB * AB).sum(1), 1e-12)
    dist, k, t = np.empty(len(x)), np.empty(len(x), dtype=np.int64), np.empty(len(x))
    for j in range(0, len(x), _CHUNK):
        px, py = x[j:j + _CHUNK, None], y[j:j + _CHUNK, None]
        tj = np.clip(((px - A[:, 0]) * AB[:, 0] + (py - A[:, 1]) * AB[:, 1]) / L2, 0.0, 1.0)
        d2 = (px - A[:, 0] - tj * AB[:, 0]) ** 2 + (py - A[:, 1] - tj * AB[:, 1]) ** 2
        kj = np.argmin(d2, axis=1)
        r = np.arange(len(kj))
        dist[j:j + _CHUNK], k[j:j + _CHUNK], t[j:j + _CHUNK] = np.sqrt(d2[r, kj]), kj, tj[r, kj]
    return dist, k, t


def near_street(m: Map, landmark, within: float = PLACE_STREET_M) -> "Street | None":
    """The named street (``Map.streets``, not one of ``WALKWAYS``) whose centre line comes
    nearest ``landmark``'s geometry, if within ``within`` metres; else None (cached on the map)."""
    key = ("near_street", landmark.kind, landmark.id, within)
    if key not in m._cache:
        streets = [s for s in m.streets if s.highway.removesuffix("_link") not in WALKWAYS]
        street = None
        if streets:
            d = shapely.distance(np.asarray([s.geometry for s in streets], dtype=object), landmark.geometry)
            k = int(np.argmin(d))
            street = streets[k] if d[k] <= within else None
        m._cache[key] = street
    return m._cache[key]


class PointFeatures(LandmarkFeatures):
    """Features relative to a point landmark (an intersection, a place): its footprint is a disc
    of ``POINT_RADIUS_M`` round each point, with no inside to stand in; the compass directions
    are cones beyond the disc's faces, as for a building; the front ("in front of", "behind",
    "across from") is the side facing the nearest named street within ``PLACE_STREET_M``
    (``near_street``; without one those relations are refused before any field is made), as a
    building's without entrances faces its street."""

    interior = False

    @staticmethod
    def footprint_of(landmark, hull: bool = False):
        return landmark_footprint(landmark)

    @cached_property
    def street(self):
        """(unit normal towards the nearest street within ``PLACE_STREET_M``, distance face->its
        centre line, its width) or None."""
        st = near_street(self.map, self.landmark)
        return None if st is None else self._side(self.fp, st.geometry, st.width)

    def front(self, mode: str) -> Front:
        s = self.street
        n = s[0] if s is not None else np.array([0.0, -1.0])
        return Front(np.zeros((1, 2)), n[None, :], face=True)


class StreetFeatures:
    """Features of points ``(x, y)`` relative to a street. Its footprint is the carriageway, the
    centre lines widened by half the street's ``width`` each side: ``d_out`` is the distance to
    the kerb (0 on the carriageway), ``signed`` negative on it, there is no inside, ``size`` is
    the width, and "at" reaches ``PAVEMENT_M`` further (the pavement).

    Compass directions follow the street's local course: each point is judged against the
    stretch of carriageway nearest it (a segment of the centre line simplified to
    ``SIMPLIFY_M``, as wide as the street). A stretch running more across ``n`` than along it
    is judged by its side facing ``n``: ``u`` is how far the point lies beyond the kerb below it
    (along ``n``), ``v`` how far sideways beyond the stretch's ends; so beside an east-west
    street "north of" is the half-plane to the north, beside a slanting one the side facing
    north. A stretch running more along ``n`` is judged by its end, as a building's face:
    beside a north-south street "north of" is low, and it holds in the cone beyond its northern
    end."""

    interior = False
    pavement = PAVEMENT_M
    #: tolerance (metres) of the simplified centre line the compass directions are read from
    SIMPLIFY_M = 1.0

    def __init__(self, m: Map, street, x: np.ndarray, y: np.ndarray):
        self.map, self.landmark = m, street
        self.x = np.asarray(x, dtype=float).ravel()
        self.y = np.asarray(y, dtype=float).ravel()
        self.half = street.width / 2.0
        self._dir: dict = {}

    @classmethod
    def on_grid(cls, m: Map, street, grid, hull: bool = False) -> "StreetFeatures":
        X, Y = grid.centers()
        return cls(m, street, X, Y)

    @cached_property
    def inside(self) -> np.ndarray:
        """On the carriageway."""
        return self.signed <= 0.0

    @cached_property
    def signed(self) -> np.ndarray:
        """Distance to the kerb, negative on the carriageway."""
        return nearest_segment(*line_segments(self.landmark.geometry), self.x, self.y)[0] - self.half

    @cached_property
    def d_out(self) -> np.ndarray:
        return np.maximum(self.signed, 0.0)

    @property
    def size(self) -> float:
        return float(self.landmark.width)

    @cached_property
    def _course(self) -> tuple[np.ndarray, ...]:
        """Per point: its nearest stretch's ends a, b [N, 2], unit direction s [N, 2], length,
        and the nearest point's position t along it."""
        A, B = line_segments(shapely.simplify(self.landmark.geometry, self.SIMPLIFY_M))
        _, k, t = nearest_segment(A, B, self.x, self.y)
        a, b = A[k], B[k]
        length = np.hypot(*(b - a).T)
        return a, b, (b - a) / np.maximum(length, 1e-12)[:, None], length, t

    def face_uv(self, n) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) for direction ``n`` against each point's nearest stretch (class docstring)."""
        n = _unit(n)
        key = (round(n[0], 9), round(n[1], 9))
        if key not in self._dir:
            a, b, s, length, t = self._course
            tn = np.array([-n[1], n[0]])
            p = np.stack([self.x, self.y], axis=1)
            sn, st = s @ n, s @ tn  # the stretch's course along n and across it
            across = np.abs(sn) <= np.abs(st)  # runs more across n: judged by its side
            q = a + t[:, None] * (b - a)
            dq = p - q
            lat = dq @ tn
            reach = np.where(lat * st > 0, (1.0 - t) * length, np.where(lat * st < 0, t * length,
                                                                         np.minimum(t, 1.0 - t) * length))
            u_side = dq @ n - self.half * np.abs(st)
            v_side = np.abs(lat) - self.half * np.abs(sn) - reach * np.abs(st)
            # its end, as a building's face: beyond the stretch's furthest point along n
            u_end = p @ n - np.maximum(a @ n, b @ n) - self.half * np.abs(st)
            ct = (a @ tn + b @ tn) / 2.0
            v_end = np.abs(p @ tn - ct) - np.abs((b - a) @ tn) / 2.0 - self.half * np.abs(sn)
            self._dir[key] = (np.where(across, u_side, u_end), np.where(across, v_side, v_end))
        return self._dir[key]


def features(m: Map, landmark, x, y, hull: bool = False) -> "LandmarkFeatures | StreetFeatures":
    """The features of points ``(x, y)`` relative to a landmark of any kind: ``LandmarkFeatures``
    for a building, ``StreetFeatures`` for a street, ``PointFeatures`` for an intersection or place."""
    if landmark.kind == "building":
        return LandmarkFeatures(m, landmark, x, y, hull=hull)
    return (StreetFeatures if landmark.kind == "street" else PointFeatures)(m, landmark, x, y)


def features_on_grid(m: Map, landmark, grid, hull: bool = False) -> "LandmarkFeatures | StreetFeatures":
    """``features`` of every cell centre of ``grid`` (flattened row-major, row 0 south)."""
    cls = {"building": LandmarkFeatures, "street": StreetFeatures}.get(landmark.kind, PointFeatures)
    return cls.on_grid(m, landmark, grid, hull=hull)
