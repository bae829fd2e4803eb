"""Rasterise a ``Map`` into the FP-LGN input channels on a ``Grid``.

Channels (float32, shape ``[4, H, W]``, row 0 = south, see ``chatsearch.world.types``):

0. reference footprint — cells whose centre lies inside the reference landmark;
1. other buildings — cells whose centre lies inside any other building;
2. entrances — cells whose centre is within ``ENTRANCE_RADIUS_M`` (at least half a cell) of an
   entrance of any building;
3. roads — cells whose centre is within half the road's width of its centre line.

The three map-wide layers (a building-index layer, entrances, roads) depend only on the map and
the grid, so they are computed once per (map, grid) and cached on the map; each call then costs
one comparison against the reference's index.
"""

from __future__ import annotations

import numpy as np
import shapely

from chatsearch.world.types import Grid, Map

CHANNELS = ("reference", "other_buildings", "entrances", "roads")
ENTRANCE_RADIUS_M = 1.5


def _window(grid: Grid, bounds, pad: float = 0.0):
    """Row/col slices of the cells whose centres can fall inside ``bounds`` (+ ``pad``)."""
    x0, y0 = grid.origin
    c = grid.cell
    j0 = max(0, int(np.floor((bounds[0] - pad - x0) / c - 0.5)))
    j1 = min(grid.shape[1], int(np.ceil((bounds[2] + pad - x0) / c + 0.5)))
    i0 = max(0, int(np.floor((bounds[1] - pad - y0) / c - 0.5)))
    i1 = min(grid.shape[0], int(np.ceil((bounds[3] + pad - y0) / c + 0.5)))
    return slice(i0, max(i0, i1)), slice(j0, max(j0, j1))


def _fill(out: np.ndarray, grid: Grid, geom, value, xs: np.ndarray, ys: np.ndarray) -> None:
    """Set ``out`` to ``value`` at cells whose centre is inside ``geom`` (only its bbox is tested)."""
    rs, cs = _window(grid, geom.bounds)
    if rs.start >= rs.stop or cs.start >= cs.stop:
        return
    X, Y = np.meshgrid(xs[cs], ys[rs])
    shapely.prepare(geom)
    inside = shapely.contains_xy(geom, X, Y)
    out[rs, cs][inside] = value


def building_index(m: Map, grid: Grid) -> np.ndarray:
    """int32 [H, W]: 1 + the index in ``m.buildings`` of the building covering each cell centre,
    0 where none does (where footprints overlap, the later building wins)."""
    key = ("building_index", grid)
    if key not in m._cache:
        xs, ys = grid.xs(), grid.ys()
        idx = np.zeros(grid.shape, dtype=np.int32)
        for k, b in enumerate(m.buildings, start=1):
            _fill(idx, grid, b.footprint, k, xs, ys)
        idx.setflags(write=False)
        m._cache[key] = idx
    return m._cache[key]


def static_layers(m: Map, grid: Grid) -> np.ndarray:
    """float32 [2, H, W]: entrances and roads (cached per map and grid)."""
    key = ("static", grid)
    if key not in m._cache:
        xs, ys = grid.xs(), grid.ys()
        out = np.zeros((2,) + grid.shape, dtype=np.float32)
        ents = m.entrances
        if ents:
            r = max(ENTRANCE_RADIUS_M, grid.cell / 2)
            blobs = shapely.union_all(shapely.buffer(shapely.points([(e.x, e.y) for e in ents]), r, quad_segs=4))
            _fill(out[0], grid, blobs, 1.0, xs, ys)
        for road in m.roads:
            half = max(road.width / 2, grid.cell / 2)
            _fill(out[1], grid, road.centerline.buffer(half, quad_segs=4), 1.0, xs, ys)
        out.setflags(write=False)
        m._cache[key] = out
    return m._cache[key]


def rasterize(m: Map, reference: str, grid: Grid) -> np.ndarray:
    """float32 [4, H, W]: ``CHANNELS`` for reference landmark ``reference`` (id or OSM name)."""
    ref = m.building(reference)
    k = 1 + next(i for i, b in enumerate(m.buildings) if b.id == ref.id)
    idx = building_index(m, grid)
    out = np.empty((4,) + grid.shape, dtype=np.float32)
    np.equal(idx, k, out=out[0], casting="unsafe")
    np.greater(idx, 0, out=out[1], casting="unsafe")
    out[1] -= out[0]
    out[2:] = static_layers(m, grid)
    return out
