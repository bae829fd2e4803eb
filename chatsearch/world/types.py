"""Map dataclasses, in a local metric frame: x east, y north, metres.

``Grid`` arrays are indexed ``[row, col]`` with row ``i`` covering
``y in [y0 + i*cell, y0 + (i+1)*cell)`` (row 0 is the **south** edge) and column ``j`` covering
``x in [x0 + j*cell, x0 + (j+1)*cell)``. Renderers flip rows so north is up.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon

from chatsearch.errors import InvalidInput, UnknownLandmark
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


@dataclass(frozen=True)
class Building:
    """A building: ``id`` is ``building N``; ``footprint`` a (multi)polygon in metres;
    ``entrances`` points in metres (each on or near the footprint's boundary)."""

    id: str
    footprint: Polygon | MultiPolygon
    name: str | None = None
    entrances: tuple[tuple[float, float], ...] = ()
    osm_id: str | None = None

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

    @property
    def number(self) -> int:
        return int(self.id.split()[1])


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
class Map:
    """A search area: buildings (ids ``building 1..N``), roads, and the entrances they carry."""

    name: str
    bounds: Bounds
    buildings: tuple[Building, ...]
    roads: tuple[Road, ...] = ()
    attribution: str | None = None
    _cache: dict = field(default_factory=dict, compare=False, repr=False, hash=False)

    def __post_init__(self) -> None:
        if not self.name or not self.name.strip():
            raise InvalidInput("map name must be a non-empty string")
        if len(self.bounds) != 4 or not (self.bounds[0] < self.bounds[2] and self.bounds[1] < self.bounds[3]):
            raise InvalidInput(f"map bounds {self.bounds!r} must be (min_x, min_y, max_x, max_y) with min < max")
        object.__setattr__(self, "bounds", tuple(float(v) for v in self.bounds))
        object.__setattr__(self, "buildings", tuple(self.buildings))
        object.__setattr__(self, "roads", tuple(self.roads))
        if not self.buildings:
            raise InvalidInput(f"map {self.name!r} has no buildings; a search map needs at least one landmark")
        ids = [b.id for b in self.buildings]
        if len(set(ids)) != len(ids):
            dup = sorted({i for i in ids if ids.count(i) > 1})
            raise InvalidInput(f"map {self.name!r} has duplicate building ids: {', '.join(dup)}")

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
        """The building with this id or OSM name (case-insensitive); raises ``UnknownLandmark``."""
        key = " ".join(name.lower().split())
        names = self.landmark_names()
        if key in names:
            bid = names[key]
            return next(b for b in self.buildings if b.id == bid)
        closest = difflib.get_close_matches(key, list(names), n=3, cutoff=0.6)
        raise UnknownLandmark(name, closest)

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
