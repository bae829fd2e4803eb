"""Map dataclasses, in a local metric frame: x east, y north, metres.

``Grid`` arrays are indexed ``[row, col]`` with row ``i`` covering
``y in [y0 + i*cell, y0 + (i+1)*cell)`` (row 0 is the **south** edge) and column ``j`` covering
``x in [x0 + j*cell, x0 + (j+1)*cell)``. Renderers flip rows so north is up.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from typing import ClassVar, Iterator, Protocol

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import LineString, MultiLineString, MultiPoint, MultiPolygon, Point, Polygon
from shapely.geometry.base import BaseGeometry

from chatsearch.errors import AmbiguousLandmark, InvalidInput, NotABuilding, UnknownLandmark
from chatsearch.vocab import is_building_id

#: Carriageway width in metres by OSM ``highway`` class; unlisted classes get ``DEFAULT_ROAD_WIDTH``.
ROAD_WIDTHS: dict[str, float] = {
    "motorway": 14.0,
    "trunk": 12.0,
    "primary": 10.0,
    "secondary": 9.0,
    "tertiary": 8.0,
    "unclassified": 6.0,
    "residential": 6.0,
    "living_street": 5.0,
    "service": 4.0,
    "pedestrian": 4.0,
    "cycleway": 2.5,
    "footway": 2.0,
    "path": 1.5,
    "steps": 2.0,
    "track": 3.0,
}
DEFAULT_ROAD_WIDTH = 3.0


def road_width(highway: str) -> float:
    """Width in metres for an OSM highway class (``primary_link`` counts as ``primary``)."""
    return ROAD_WIDTHS.get(highway.removesuffix("_link"), DEFAULT_ROAD_WIDTH)


Bounds = tuple[float, float, float, float]  # (min_x, min_y, max_x, max_y) in metres

#: The kinds of landmark, in the order ``Map.landmarks()`` lists them.
LANDMARK_KINDS = ("building", "street", "intersection", "place")


def norm_name(name: str) -> str:
    """A landmark name as the name indexes hold it: lower case, single spaces."""
    return " ".join(str(name).lower().split())


class Landmark(Protocol):
    """What every kind of landmark offers: a unique ``id`` on its map, its ``kind`` (one of
    ``LANDMARK_KINDS``), a shapely ``geometry`` in metres and the ``names`` it answers to (the
    id first)."""

    kind: ClassVar[str]

    @property
    def id(self) -> str: ...

    @property
    def geometry(self) -> BaseGeometry: ...

    @property
    def names(self) -> tuple[str, ...]: ...


def _names(*names: str | None) -> tuple[str, ...]:
    """``names`` without Nones and without repeats (compared case-insensitively), in order."""
    out: dict[str, str] = {}
    for n in names:
        if n:
            out.setdefault(norm_name(n), n)
    return tuple(out.values())


@dataclass(frozen=True)
class Building:
    """A building: ``id`` is ``building N``; ``footprint`` a (multi)polygon in metres;
    ``entrances`` points in metres (each on or near the footprint's boundary); ``aliases`` the
    names of the places (shops, cafés, ...) inside it or next to it, besides its own ``name``."""

    id: str
    footprint: Polygon | MultiPolygon
    name: str | None = None
    entrances: tuple[tuple[float, float], ...] = ()
    osm_id: str | None = None
    aliases: tuple[str, ...] = ()
    kind: ClassVar[str] = "building"

    def __post_init__(self) -> None:
        if not is_building_id(self.id):
            raise InvalidInput(f"building id {self.id!r} must look like 'building 7' (lower case, N >= 1)")
        if not isinstance(self.footprint, (Polygon, MultiPolygon)) or self.footprint.is_empty:
            raise InvalidInput(f"{self.id}: footprint must be a non-empty Polygon or MultiPolygon")
        if not self.footprint.is_valid:
            raise InvalidInput(
                f"{self.id}: footprint is not a valid polygon ({shapely.is_valid_reason(self.footprint)}); "
                "fix the ring order or self-intersection"
            )
        if self.name is not None and not self.name.strip():
            raise InvalidInput(f"{self.id}: name must be None or a non-empty string")
        object.__setattr__(self, "entrances", tuple((float(x), float(y)) for x, y in self.entrances))
        object.__setattr__(self, "aliases", tuple(self.aliases))
        if not all(isinstance(a, str) and a.strip() for a in self.aliases):
            raise InvalidInput(f"{self.id}: aliases must be non-empty strings, got {self.aliases!r}")

    @property
    def number(self) -> int:
        return int(self.id.split()[1])

    @property
    def geometry(self) -> Polygon | MultiPolygon:
        return self.footprint

    @property
    def names(self) -> tuple[str, ...]:
        return _names(self.id, self.name, *self.aliases)


@dataclass(frozen=True)
class Entrance:
    """An entrance point (metres) and the id of the building it belongs to."""

    x: float
    y: float
    building: str


@dataclass(frozen=True)
class Road:
    """A road centre line in metres; ``width`` in metres (by OSM highway class unless given)."""

    centerline: LineString
    highway: str = "residential"
    name: str | None = None
    width: float = -1.0

    def __post_init__(self) -> None:
        if not isinstance(self.centerline, LineString) or self.centerline.is_empty:
            raise InvalidInput("road centerline must be a non-empty LineString")
        if self.width < 0:
            object.__setattr__(self, "width", road_width(self.highway))
        elif self.width == 0:
            raise InvalidInput("road width must be positive (metres)")


@dataclass(frozen=True)
class Street:
    """Every road segment sharing one OSM ``name``: ``geometry`` the union of their centre lines;
    ``highway`` the class covering the most length (ties: alphabetical), ``width`` its width."""

    name: str
    geometry: LineString | MultiLineString
    highway: str
    width: float
    kind: ClassVar[str] = "street"

    @property
    def id(self) -> str:
        return self.name

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name,)


#: How an intersection of streets A and B may be named (lower-cased before matching).
CORNER_PHRASES = ("corner of {a} and {b}", "the corner of {a} and {b}", "intersection of {a} and {b}",
                  "the intersection of {a} and {b}", "junction of {a} and {b}", "the junction of {a} and {b}",
                  "{a} and {b}", "{a} & {b}", "corner of {a} & {b}", "{a} / {b}", "{a}/{b}")


@dataclass(frozen=True)
class Intersection:
    """Where two named streets meet: ``streets`` (alphabetical), ``geometry`` the meeting point."""

    streets: tuple[str, str]
    geometry: Point
    kind: ClassVar[str] = "intersection"

    def __post_init__(self) -> None:
        a, b = sorted(self.streets, key=lambda n: (n.casefold(), n))
        if norm_name(a) == norm_name(b):
            raise InvalidInput(f"an intersection needs two different streets, got {self.streets!r}")
        object.__setattr__(self, "streets", (a, b))

    @property
    def id(self) -> str:
        return "corner of {} and {}".format(*self.streets)

    @property
    def names(self) -> tuple[str, ...]:
        a, b = self.streets
        return _names(*(p.format(a=x, b=y) for x, y in ((a, b), (b, a)) for p in CORNER_PHRASES))


def place_category(tags: tuple[tuple[str, str], ...]) -> str:
    """What kind of place, in words: ``cafe``, ``fountain``, ``bus stop``; the key for a bare
    ``shop=yes``; ``place`` without tags."""
    if not tags:
        return "place"
    k, v = tags[0]
    return (k if v == "yes" else v).replace("_", " ")


@dataclass(frozen=True)
class Place:
    """A named point of interest that no building holds (a fountain, a kiosk, a bus stop):
    ``geometry`` a Point, or a MultiPoint for several OSM points of one name and kind (the two
    stops of a stop pair); ``tags`` the OSM ``amenity``/``shop``/``tourism``/``leisure`` (and
    ``highway=bus_stop``) tags as sorted (key, value) pairs; ``id`` is ``name`` unless another
    landmark holds that name, then ``name (category)``."""

    id: str
    name: str
    geometry: Point | MultiPoint
    tags: tuple[tuple[str, str], ...] = ()
    osm_ids: tuple[str, ...] = ()
    kind: ClassVar[str] = "place"

    def __post_init__(self) -> None:
        if not (isinstance(self.id, str) and self.id.strip() and isinstance(self.name, str) and self.name.strip()):
            raise InvalidInput(f"a place needs a non-empty id and name, got {self.id!r}, {self.name!r}")
        if not isinstance(self.geometry, (Point, MultiPoint)) or self.geometry.is_empty:
            raise InvalidInput(f"place {self.id!r}: geometry must be a non-empty Point or MultiPoint")
        try:
            tags = tuple(sorted((str(k), str(v)) for k, v in (self.tags.items() if isinstance(self.tags, dict)
                                                             else self.tags)))
        except (TypeError, ValueError):
            raise InvalidInput(f"place {self.id!r}: tags must be (key, value) pairs, got {self.tags!r}") from None
        object.__setattr__(self, "tags", tags)
        object.__setattr__(self, "osm_ids", tuple(str(o) for o in self.osm_ids))

    @property
    def category(self) -> str:
        return place_category(self.tags)

    @property
    def names(self) -> tuple[str, ...]:
        return _names(self.id, self.name)


@dataclass(frozen=True)
class Map:
    """A search area: buildings (ids ``building 1..N``), roads, the entrances they carry and the
    free-standing named places. Streets and intersections are derived from the roads
    (``chatsearch.world.landmarks``); ``landmarks()`` lists every kind."""

    name: str
    bounds: Bounds
    buildings: tuple[Building, ...]
    roads: tuple[Road, ...] = ()
    attribution: str | None = None
    places: tuple[Place, ...] = ()
    _cache: dict = field(default_factory=dict, compare=False, repr=False, hash=False)

    def __post_init__(self) -> None:
        if not self.name or not self.name.strip():
            raise InvalidInput("map name must be a non-empty string")
        if len(self.bounds) != 4 or not (self.bounds[0] < self.bounds[2] and self.bounds[1] < self.bounds[3]):
            raise InvalidInput(f"map bounds {self.bounds!r} must be (min_x, min_y, max_x, max_y) with min < max")
        object.__setattr__(self, "bounds", tuple(float(v) for v in self.bounds))
        object.__setattr__(self, "buildings", tuple(self.buildings))
        object.__setattr__(self, "roads", tuple(self.roads))
        object.__setattr__(self, "places", tuple(self.places))
        if not self.buildings:
            raise InvalidInput(f"map {self.name!r} has no buildings; a search map needs at least one landmark")
        ids = [b.id for b in self.buildings]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise InvalidInput(f"map {self.name!r} has duplicate building ids: {', '.join(dup)}")
        pids = [norm_name(p.id) for p in self.places]
        clash = sorted({i for i in pids if pids.count(i) > 1} | (set(pids) & set(ids)))
        if clash:
            raise InvalidInput(f"map {self.name!r}: place ids {', '.join(clash)} are not unique")

    def __hash__(self) -> int:  # identity: maps are large, and equal maps rarely meet in one cache
        return id(self)

    @property
    def width(self) -> float:
        return self.bounds[2] - self.bounds[0]

    @property
    def height(self) -> float:
        return self.bounds[3] - self.bounds[1]

    @property
    def entrances(self) -> tuple[Entrance, ...]:
        return tuple(Entrance(x, y, b.id) for b in self.buildings for x, y in b.entrances)

    def landmark_names(self) -> dict[str, str]:
        """Every name a landmark answers to (lower case) -> its canonical id."""
        out: dict[str, str] = {}
        for b in self.buildings:
            out[b.id] = b.id
            if b.name:
                out.setdefault(b.name.lower(), b.id)
        return out

    def building(self, name: str) -> Building:
        """The building with this id or OSM name (case-insensitive), else the one landmark of
        ``landmark(name)`` if it is a building (a place inside it); raises ``UnknownLandmark``
        (``NotABuilding`` for a street, intersection or place)."""
        key = norm_name(name)
        names = self.landmark_names()
        if key in names:
            bid = names[key]
            return next(b for b in self.buildings if b.id == bid)
        try:
            lm = self.landmark(name)
        except AmbiguousLandmark:
            raise
        except UnknownLandmark:
            raise UnknownLandmark(name, difflib.get_close_matches(key, list(names), n=3, cutoff=0.6)) from None
        if isinstance(lm, Building):
            return lm
        raise NotABuilding(name, lm.kind, lm.id)

    @property
    def streets(self) -> tuple[Street, ...]:
        """One ``Street`` per OSM road name, sorted by name (derived from ``roads``, cached)."""
        if "streets" not in self._cache:
            self._cache["streets"] = streets_of(self.roads)
        return self._cache["streets"]

    @property
    def intersections(self) -> tuple[Intersection, ...]:
        """One ``Intersection`` per pair of streets that meet (``intersections_of``)."""
        if "intersections" not in self._cache:
            c = ((self.bounds[0] + self.bounds[2]) / 2, (self.bounds[1] + self.bounds[3]) / 2)
            self._cache["intersections"] = intersections_of(self.streets, c)
        return self._cache["intersections"]

    def landmarks(self, kind: str | None = None) -> tuple[Landmark, ...]:
        """Every landmark: buildings, streets, intersections, places (only ``kind``'s, if given)."""
        if kind is not None and kind not in LANDMARK_KINDS:
            raise InvalidInput(f"landmark kind {kind!r}: use one of {', '.join(LANDMARK_KINDS)}")
        groups = {"building": self.buildings, "street": self.streets, "intersection": self.intersections,
                  "place": self.places}
        return tuple(lm for k in LANDMARK_KINDS if kind in (None, k) for lm in groups[k])

    def _name_index(self) -> tuple[dict[str, Landmark], dict[str, tuple[str, ...]]]:
        """(name -> landmark, ambiguous name -> candidate ids), cached. Precedence: every id,
        then building OSM names (first building wins, as ``landmark_names``), then every other
        name; an other name two landmarks answer to is ambiguous."""
        if "names" not in self._cache:
            out: dict[str, Landmark] = {}
            lms = self.landmarks()
            for lm in lms:
                out.setdefault(norm_name(lm.id), lm)
            for b in self.buildings:
                if b.name:
                    out.setdefault(norm_name(b.name), b)
            rest: dict[str, list[Landmark]] = {}
            for lm in lms:
                for n in lm.names:
                    k = norm_name(n)
                    if k not in out:
                        rest.setdefault(k, []).append(lm)
            amb = {k: tuple(x.id for x in v) for k, v in rest.items() if len(v) > 1}
            out.update({k: v[0] for k, v in rest.items() if len(v) == 1})
            self._cache["names"] = (out, amb)
        return self._cache["names"]

    def all_landmark_names(self) -> dict[str, str]:
        """Every name a landmark of any kind answers to (lower case) -> its id; names that fit
        several landmarks are left out (``landmark`` says which)."""
        return {k: lm.id for k, lm in self._name_index()[0].items()}

    def landmark(self, name: str) -> Landmark:
        """The landmark of any kind with this id or name (case-insensitive; a leading "the" may
        be left out); raises ``UnknownLandmark`` with the closest names, ``AmbiguousLandmark``
        for a name several landmarks answer to."""
        index, amb = self._name_index()
        key = norm_name(name)
        for k in (key, key.removeprefix("the ")):
            if k in index:
                return index[k]
            if k in amb:
                raise AmbiguousLandmark(name, list(amb[k]))
        raise UnknownLandmark(name, difflib.get_close_matches(key, list(index), n=3, cutoff=0.6))

    def __iter__(self) -> Iterator[Building]:
        return iter(self.buildings)


@dataclass(frozen=True)
class Grid:
    """A regular grid: ``origin`` (x0, y0) is the south-west corner, ``cell`` metres, ``shape`` (H, W)."""

    origin: tuple[float, float]
    cell: float
    shape: tuple[int, int]

    def __post_init__(self) -> None:
        if not (self.cell > 0 and math.isfinite(self.cell)):
            raise InvalidInput(f"grid cell size must be a positive number of metres, got {self.cell!r}")
        if len(self.shape) != 2 or min(self.shape) < 1:
            raise InvalidInput(f"grid shape must be (H, W) with H, W >= 1, got {self.shape!r}")
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))
        object.__setattr__(self, "shape", (int(self.shape[0]), int(self.shape[1])))

    @classmethod
    def for_map(cls, m: Map, cell: float = 1.0) -> "Grid":
        """The grid covering ``m.bounds`` with square cells of ``cell`` metres."""
        if not cell > 0:
            raise InvalidInput(f"grid cell size must be positive, got {cell!r}")
        h = max(1, int(math.ceil(m.height / cell - 1e-9)))
        w = max(1, int(math.ceil(m.width / cell - 1e-9)))
        return cls((m.bounds[0], m.bounds[1]), cell, (h, w))

    @property
    def bounds(self) -> Bounds:
        x0, y0 = self.origin
        return (x0, y0, x0 + self.shape[1] * self.cell, y0 + self.shape[0] * self.cell)

    def xs(self) -> np.ndarray:
        """Cell-centre x coordinates, shape (W,)."""
        return self.origin[0] + (np.arange(self.shape[1]) + 0.5) * self.cell

    def ys(self) -> np.ndarray:
        """Cell-centre y coordinates, shape (H,)."""
        return self.origin[1] + (np.arange(self.shape[0]) + 0.5) * self.cell

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """Cell-centre coordinates as two (H, W) arrays ``(X, Y)``."""
        return np.meshgrid(self.xs(), self.ys())

    def world_to_cell(self, x, y):
        """(row, col) of the cell containing world point(s) (x, y); may fall outside the grid."""
        col = np.floor((np.asarray(x, dtype=float) - self.origin[0]) / self.cell).astype(int)
        row = np.floor((np.asarray(y, dtype=float) - self.origin[1]) / self.cell).astype(int)
        if np.ndim(col) == 0:
            return int(row), int(col)
        return row, col

    def cell_to_world(self, row, col):
        """World coordinates of the centre of cell(s) (row, col)."""
        x = self.origin[0] + (np.asarray(col, dtype=float) + 0.5) * self.cell
        y = self.origin[1] + (np.asarray(row, dtype=float) + 0.5) * self.cell
        if np.ndim(x) == 0:
            return float(x), float(y)
        return x, y

    def contains_cell(self, row: int, col: int) -> bool:
        return 0 <= row < self.shape[0] and 0 <= col < self.shape[1]


# -- streets and intersections, derived from the roads (docs: world/landmarks.py) -------------------
INTERSECTION_TOLERANCE_M = 1.0
CORNER_CLUSTER_M = 25.0


def streets_of(roads: tuple[Road, ...] | list[Road]) -> tuple[Street, ...]:
    """One ``Street`` per road name, sorted by name (case-folded). A name spelt two ways takes
    the spelling covering the most length."""
    groups: dict[str, list[Road]] = {}
    for r in roads:
        if r.name:
            groups.setdefault(norm_name(r.name), []).append(r)
    out = []
    for rs in groups.values():
        by_name: dict[str, float] = {}
        by_class: dict[str, float] = {}
        for r in rs:
            by_name[r.name] = by_name.get(r.name, 0.0) + r.centerline.length
            by_class[r.highway] = by_class.get(r.highway, 0.0) + r.centerline.length
        name = min(by_name, key=lambda n: (-by_name[n], n))
        hw = min(by_class, key=lambda h: (-by_class[h], h))
        geom = shapely.line_merge(shapely.union_all([r.centerline for r in rs]))
        out.append(Street(name, geom, hw, road_width(hw)))
    return tuple(sorted(out, key=lambda s: (s.name.casefold(), s.name)))


def _meeting_points(a, b) -> np.ndarray:
    """float [K, 2]: where the lines ``a`` and ``b`` touch or cross (the middle of a shared
    stretch; the midpoint of the closest approach when they only pass within the tolerance)."""
    pts = []
    for part in shapely.get_parts(shapely.intersection(a, b)):
        if isinstance(part, Point):
            pts.append((part.x, part.y))
        elif isinstance(part, LineString) and not part.is_empty:
            p = part.interpolate(0.5, normalized=True)
            pts.append((p.x, p.y))
    if not pts:
        p, q = shapely.ops.nearest_points(a, b)
        pts.append(((p.x + q.x) / 2, (p.y + q.y) / 2))
    return np.unique(np.asarray(pts, dtype=float), axis=0)


def intersections_of(streets: tuple[Street, ...], centre: tuple[float, float]) -> tuple[Intersection, ...]:
    """One ``Intersection`` per pair of streets that meet (see the module docstring), sorted by id."""
    if len(streets) < 2:
        return ()
    geoms = np.asarray([s.geometry for s in streets], dtype=object)
    tree = shapely.STRtree(geoms)
    pairs = tree.query(geoms, predicate="dwithin", distance=INTERSECTION_TOLERANCE_M)
    out = []
    for i, j in sorted({(int(i), int(j)) for i, j in pairs.T if i < j}):
        pts = _meeting_points(geoms[i], geoms[j])
        d = np.hypot(pts[:, 0] - centre[0], pts[:, 1] - centre[1])
        k = int(np.lexsort((pts[:, 1], pts[:, 0], d))[0])
        near = pts[np.hypot(pts[:, 0] - pts[k, 0], pts[:, 1] - pts[k, 1]) <= CORNER_CLUSTER_M]
        out.append(Intersection((streets[i].name, streets[j].name), Point(near.mean(axis=0))))
    return tuple(sorted(out, key=lambda x: (x.id.casefold(), x.id)))
