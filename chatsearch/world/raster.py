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

from chatsearch.world.types import Grid, Map, Road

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


def _rings(geom) -> list[np.ndarray]:
    polys = [geom] if geom.geom_type == "Polygon" else list(geom.geoms)
    return [np.asarray(r.coords) for p in polys for r in (p.exterior, *p.interiors)]


def grid_boundary_distance(xs: np.ndarray, ys: np.ndarray, geom) -> np.ndarray:
    """Distance from every grid point (ys[i], xs[j]) to the outline of ``geom``, shape (H, W).

    One pass per edge over the (H, W) grid, broadcasting the separable coordinates (float32,
    error below 1e-4 m at map scale); equal to ``shapely.distance(geom.boundary, points)``."""
    xs = np.asarray(xs, np.float32)
    ys = np.asarray(ys, np.float32)
    best = np.full((len(ys), len(xs)), np.inf, np.float32)
    for ring in _rings(geom):
        for (ax, ay), (bx, by) in zip(ring[:-1], ring[1:]):
            dx, dy = np.float32(bx - ax), np.float32(by - ay)
            l2 = max(float(dx * dx + dy * dy), 1e-12)
            apx = (xs - np.float32(ax))[None, :]
            apy = (ys - np.float32(ay))[:, None]
            t = np.clip(apx * np.float32(dx / l2) + apy * np.float32(dy / l2), 0.0, 1.0)
            ex = apx - t * dx
            ey = apy - t * dy
            np.minimum(best, ex * ex + ey * ey, out=best)
    return np.sqrt(best, dtype=np.float32).astype(np.float64)


#: The footprint of a point landmark (an intersection, a place): a disc of this radius, metres.
POINT_RADIUS_M = 5.0


def landmark_footprint(lm):
    """The area a landmark of any kind covers: a building's footprint, a street's carriageway
    (its centre lines widened by half its width each side), a disc of ``POINT_RADIUS_M`` round
    each point of an intersection or place."""
    if lm.kind == "building":
        return lm.footprint
    if lm.kind == "street":
        return shapely.buffer(lm.geometry, lm.width / 2.0, quad_segs=8)
    return shapely.union_all(shapely.buffer(shapely.get_parts(lm.geometry), POINT_RADIUS_M, quad_segs=8))


def _footprint(m: Map, reference: str):
    """``landmark_footprint`` of the landmark ``reference`` names, prepared (cached on the map by id)."""
    lm = m.landmark(reference)
    key = ("footprint", lm.kind, lm.id)
    if key not in m._cache:
        fp = landmark_footprint(lm)
        shapely.prepare(fp)
        m._cache[key] = fp
    return m._cache[key]


DISTANCE_SCALE_M = 32.0
DISTANCE_CLIP = 4.0


def distance_channels(m: Map, reference: str, grid: Grid, binary: np.ndarray | None = None) -> np.ndarray:
    """float32 [4, H, W]: distances (metres / ``DISTANCE_SCALE_M``, clipped to +-``DISTANCE_CLIP``)
    from each cell centre to the reference outline (exact; negative inside), and to the nearest
    other-building, entrance and road cell (Euclidean distance transform of ``rasterize``'s
    channels 1-3; cells beyond the grid count as empty)."""
    from scipy.ndimage import distance_transform_edt

    binary = rasterize(m, reference, grid) if binary is None else binary
    out = np.empty((4,) + grid.shape, dtype=np.float32)
    d = grid_boundary_distance(grid.xs(), grid.ys(), _footprint(m, reference))
    out[0] = np.where(binary[0] > 0, -d, d)
    big = DISTANCE_CLIP * DISTANCE_SCALE_M
    for k, ch in enumerate(binary[1:4], start=1):
        out[k] = distance_transform_edt(ch == 0) * grid.cell if ch.any() else big
    np.clip(out / DISTANCE_SCALE_M, -DISTANCE_CLIP, DISTANCE_CLIP, out=out)
    return out


def front_road(m: Map, building) -> "Road | None":
    """The road whose centre line comes nearest ``building``'s footprint (its street side; for an
    intersection or place, its geometry), or None on a map without roads."""
    key = ("front_road", building.id) if building.kind == "building" else ("front_road", building.kind, building.id)
    if key not in m._cache:
        if not m.roads:
            m._cache[key] = None
        else:
            d = shapely.distance(np.asarray([r.centerline for r in m.roads], dtype=object), building.geometry)
            m._cache[key] = m.roads[int(np.argmin(d))]
    return m._cache[key]


def reference_channels(m: Map, reference: str, grid: Grid) -> np.ndarray:
    """float32 [2, H, W]: distances (metres / ``DISTANCE_SCALE_M``, clipped to ``DISTANCE_CLIP``)
    from each cell centre to the nearest of the **reference's own** entrances and to the centre
    line of its front road (``front_road``); ``DISTANCE_CLIP`` everywhere when it has none.

    The map-wide channels cannot say which entrance or street belongs to the landmark; these two
    can, which is what "in front of", "behind" and "across from" hinge on. Only a building has
    entrances; a street's own road is its centre lines; an intersection's or place's, the road
    nearest its point."""
    ref = m.landmark(reference)
    X, Y = grid.centers()
    out = np.full((2,) + grid.shape, DISTANCE_CLIP * DISTANCE_SCALE_M, dtype=np.float32)
    if ref.kind == "building" and ref.entrances:
        E = np.asarray(ref.entrances, dtype=np.float64)
        d2 = np.min((X[None] - E[:, 0, None, None]) ** 2 + (Y[None] - E[:, 1, None, None]) ** 2, axis=0)
        out[0] = np.sqrt(d2)
    road = ref.geometry if ref.kind == "street" else getattr(front_road(m, ref), "centerline", None)
    if road is not None:
        out[1] = shapely.distance(road, shapely.points(X.ravel(), Y.ravel())).reshape(grid.shape)
    np.clip(out / DISTANCE_SCALE_M, 0.0, DISTANCE_CLIP, out=out)
    return out


def rasterize(m: Map, reference: str, grid: Grid) -> np.ndarray:
    """float32 [4, H, W]: ``CHANNELS`` for reference landmark ``reference`` (id or name, any
    kind: the reference channel is its ``landmark_footprint``; for a street, intersection or
    place every building is an other building)."""
    ref = m.landmark(reference)
    idx = building_index(m, grid)
    out = np.empty((4,) + grid.shape, dtype=np.float32)
    if ref.kind == "building":
        k = 1 + next(i for i, b in enumerate(m.buildings) if b.id == ref.id)
        np.equal(idx, k, out=out[0], casting="unsafe")
        np.greater(idx, 0, out=out[1], casting="unsafe")
        out[1] -= out[0]
    else:
        X, Y = grid.centers()
        out[0] = shapely.contains_xy(_footprint(m, ref.id), X, Y)
        np.greater(idx, 0, out=out[1], casting="unsafe")
    out[2:] = static_layers(m, grid)
    return out
