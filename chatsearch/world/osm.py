"""Load OpenStreetMap ``.osm`` / ``.osm.pbf`` files with pyosmium into a metric ``Map``.

Buildings come from closed ways and multipolygon relations tagged ``building=*`` (via
libosmium's area assembler), entrances from nodes tagged ``entrance=*`` (attached to the
building whose outline is nearest, within ``ENTRANCE_SNAP_M``), roads from ways tagged
``highway=*``, named places from nodes (and closed ways of at most ``PLACE_MAX_AREA_M2``) with a
``name`` and an ``amenity``/``shop``/``tourism``/``leisure`` tag or ``highway=bus_stop`` (each
becomes an alias of the building holding it, or a free-standing place: ``world/landmarks.py``;
they never move the map's frame, which buildings and roads set). Longitude/latitude are
projected to a local equirectangular frame about a reference point: x east, y north, metres
(error < 1 cm over a few km at these latitudes).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import LineString, MultiPolygon, Polygon

from chatsearch.errors import MapFileError
from chatsearch.world.landmarks import place_landmarks, place_tags
from chatsearch.world.types import Building, Map, Road, norm_name

EARTH_RADIUS_M = 6_371_008.8
ENTRANCE_SNAP_M = 3.0
PLACE_MAX_AREA_M2 = 2500.0  # a named way larger than this (a park, a campus) is not a point place
OSM_ATTRIBUTION = "Map data (c) OpenStreetMap contributors, ODbL 1.0 (https://www.openstreetmap.org/copyright)"


class LocalProjection:
    """Equirectangular projection about (lon0, lat0): metres east and north of that point."""

    def __init__(self, lon0: float, lat0: float):
        self.lon0, self.lat0 = lon0, lat0
        self.kx = EARTH_RADIUS_M * math.cos(math.radians(lat0)) * math.pi / 180.0
        self.ky = EARTH_RADIUS_M * math.pi / 180.0

    def __call__(self, lon, lat):
        lon, lat = np.asarray(lon, float), np.asarray(lat, float)
        return (lon - self.lon0) * self.kx, (lat - self.lat0) * self.ky

    def geometry(self, geom):
        return shapely.transform(geom, lambda c: np.column_stack(self(c[:, 0], c[:, 1])))


def number_buildings(footprints: list, band_m: float = 50.0) -> list[int]:
    """Deterministic reading order for buildings: bands of ``band_m`` from north to south,
    west to east inside a band (by centroid). Returns indices into ``footprints`` in order."""
    if not footprints:
        return []
    c = shapely.centroid(np.asarray(footprints, dtype=object))
    cx, cy = shapely.get_x(c), shapely.get_y(c)
    top = cy.max()
    band = np.floor((top - cy) / band_m)
    return [int(i) for i in np.lexsort((np.round(cx, 3), band))]


def _polygonal(geom) -> Polygon | MultiPolygon | None:
    """The polygonal part of ``geom`` made valid, or None."""
    if not geom.is_valid:
        geom = shapely.make_valid(geom)
    if isinstance(geom, (Polygon, MultiPolygon)):
        return None if geom.is_empty else geom
    polys = [g for g in getattr(geom, "geoms", []) if isinstance(g, (Polygon, MultiPolygon))]
    if not polys:
        return None
    u = shapely.union_all(polys)
    return u if isinstance(u, (Polygon, MultiPolygon)) and not u.is_empty else None


def drop_nested(footprints: list, meta: list, cover: float = 0.8):
    """Drop buildings that lie mostly (``cover`` of their area) inside a larger one: OSM often
    tags a complex and its parts both as ``building``; one landmark per place is kept, the outer."""
    if len(footprints) < 2:
        return footprints, meta
    arr = np.asarray(footprints, dtype=object)
    areas = shapely.area(arr)
    tree = shapely.STRtree(arr)
    keep = np.ones(len(arr), dtype=bool)
    for i in np.argsort(-areas, kind="stable"):
        if not keep[i]:
            continue
        for j in tree.query(arr[i], predicate="intersects"):
            if j != i and keep[j] and areas[j] <= areas[i]:
                if shapely.area(shapely.intersection(arr[i], arr[j])) >= cover * areas[j]:
                    keep[j] = False
    return [f for f, k in zip(footprints, keep) if k], [m for m, k in zip(meta, keep) if k]


def read_osm(path: str | Path):
    """Raw features of an OSM file in lon/lat: (buildings, entrances, roads, places).

    buildings: list of (osm_id, name, geometry); entrances: list of (lon, lat);
    roads: list of (highway, name, LineString); places: list of (osm_id, name, tags, geometry),
    a Point for a node, a (multi)polygon for a closed way. Raises ``MapFileError``.
    """
    import osmium  # imported here: only OSM loading needs it

    path = Path(path)
    if not path.is_file():
        raise MapFileError(f"{path}: no such file; give the path of an .osm or .osm.pbf file")
    wkb = osmium.geom.WKBFactory()
    buildings, entrances, roads, places = [], [], [], []

    class Handler(osmium.SimpleHandler):
        def node(self, n):
            if "entrance" in n.tags and n.tags["entrance"] != "no":
                entrances.append((n.location.lon, n.location.lat))
            if n.tags.get("name", "").strip() and (tags := place_tags(n.tags)):
                places.append((f"node/{n.id}", n.tags["name"].strip(), tags,
                               shapely.Point(n.location.lon, n.location.lat)))

        def way(self, w):
            if "highway" in w.tags and len(w.nodes) >= 2:
                try:
                    line = shapely.from_wkb(wkb.create_linestring(w))
                except Exception:  # a way with missing node locations or < 2 distinct nodes
                    return
                roads.append((w.tags["highway"], w.tags.get("name"), line))

        def area(self, a):
            if a.tags.get("building", "no") == "no":
                if a.from_way() and a.tags.get("name", "").strip() and (tags := place_tags(a.tags)):
                    try:
                        geom = shapely.from_wkb(wkb.create_multipolygon(a))
                    except Exception:
                        return
                    places.append((f"way/{a.orig_id()}", a.tags["name"].strip(), tags, geom))
                return
            try:
                geom = shapely.from_wkb(wkb.create_multipolygon(a))
            except Exception:  # an area libosmium could not assemble
                return
            kind = "way" if a.from_way() else "relation"
            if isinstance(geom, MultiPolygon) and len(geom.geoms) == 1:
                geom = geom.geoms[0]
            buildings.append((f"{kind}/{a.orig_id()}", a.tags.get("name"), geom))

    try:
        Handler().apply_file(str(path), locations=True)
    except RuntimeError as e:
        raise MapFileError(f"{path}: not a readable OSM file ({str(e).splitlines()[0]}); "
                           "give an .osm (XML) or .osm.pbf file") from None
    return buildings, entrances, roads, places


def load_osm(path: str | Path, name: str | None = None, origin: tuple[float, float] | None = None) -> Map:
    """A ``Map`` of a whole OSM file, in metres about ``origin`` (lon, lat; default the data's
    centre), shifted so the map's south-west corner is (0, 0). Raises ``MapFileError``."""
    path = Path(path)
    raw_b, raw_e, raw_r, raw_p = read_osm(path)
    if not raw_b:
        raise MapFileError(f"{path}: no buildings (no ways or relations tagged building=*); "
                           "a search map needs buildings as landmarks")
    if origin is None:
        allb = shapely.bounds(np.asarray([g for _, _, g in raw_b], dtype=object))
        origin = (float((allb[:, 0].min() + allb[:, 2].max()) / 2), float((allb[:, 1].min() + allb[:, 3].max()) / 2))
    proj = LocalProjection(*origin)
    b_geoms, b_meta = [], []
    for osm_id, bname, g in raw_b:
        pg = _polygonal(proj.geometry(g))
        if pg is not None:
            b_geoms.append(pg)
            b_meta.append((osm_id, bname))
    if not b_geoms:
        raise MapFileError(f"{path}: no building has a valid footprint")
    b_geoms, b_meta = drop_nested(b_geoms, b_meta)
    roads = [(hw, rn, proj.geometry(line)) for hw, rn, line in raw_r]
    ex, ey = proj([e[0] for e in raw_e], [e[1] for e in raw_e])
    ents = list(zip(np.atleast_1d(ex).tolist(), np.atleast_1d(ey).tolist())) if raw_e else []
    geoms = b_geoms + [r[2] for r in roads]
    b = shapely.bounds(np.asarray(geoms, dtype=object))
    minx, miny, maxx, maxy = b[:, 0].min(), b[:, 1].min(), b[:, 2].max(), b[:, 3].max()
    frame = shapely.box(minx, miny, maxx, maxy)
    places = []
    for osm_id, pname, tags, g in raw_p:
        g = proj.geometry(g)
        if not isinstance(g, shapely.Point):
            if not g.is_valid or g.area > PLACE_MAX_AREA_M2:
                continue
            g = g.point_on_surface()
        if frame.contains(g):
            places.append((osm_id, pname, tags, g.x - minx, g.y - miny))
    return assemble_map(
        name or path.name.split(".")[0].lower(),
        (0.0, 0.0, float(maxx - minx), float(maxy - miny)),
        [shapely.affinity.translate(g, -minx, -miny) for g in b_geoms],
        b_meta,
        [(x - minx, y - miny) for x, y in ents],
        [(hw, rn, shapely.affinity.translate(g, -minx, -miny)) for hw, rn, g in roads],
        attribution=OSM_ATTRIBUTION, places=places,
    )


def assemble_map(name, bounds, footprints, meta, entrances, roads, attribution=None, places=()) -> Map:
    """Number buildings in reading order, attach entrances (nearest outline within
    ``ENTRANCE_SNAP_M``; others are dropped) and places (``landmarks.place_landmarks``) and
    build the ``Map``.

    footprints: polygons in metres; meta: (osm_id, name) or (osm_id, name, aliases) per
    footprint; entrances: (x, y) points; roads: (highway, name, LineString); places:
    (osm_id, name, tags, x, y) points of interest."""
    order = number_buildings(footprints)
    attached: dict[int, list[tuple[float, float]]] = {i: [] for i in range(len(footprints))}
    if entrances and footprints:
        tree = shapely.STRtree(shapely.boundary(np.asarray(footprints, dtype=object)))
        pts = shapely.points(np.asarray(entrances, dtype=float))
        idx_pts, idx_b = tree.query_nearest(pts, max_distance=ENTRANCE_SNAP_M, all_matches=False)
        for p, bi in zip(idx_pts, idx_b):
            attached[int(bi)].append(tuple(entrances[int(p)]))
    taken = {norm_name(m[1]) for m in meta if m[1]} | {norm_name(rn) for _, rn, _ in roads if rn}
    taken |= {f"building {n}" for n in range(1, len(footprints) + 1)}
    taken |= {norm_name(a) for m in meta for a in (m[2] if len(m) > 2 else ())}
    inside, free = place_landmarks(footprints, list(places), taken)
    buildings = []
    for n, i in enumerate(order, start=1):
        osm_id, bname = meta[i][:2]
        aliases: dict[str, str] = {}  # lower case -> the first spelling; never the building's own name
        for a in (*(meta[i][2] if len(meta[i]) > 2 else ()), *inside.get(i, ())):
            if norm_name(a) != norm_name(bname or ""):
                aliases.setdefault(norm_name(a), a)
        buildings.append(Building(f"building {n}", footprints[i], bname or None, tuple(sorted(attached[i])), osm_id,
                                  tuple(sorted(aliases.values(), key=lambda a: (a.casefold(), a)))))
    road_objs = []
    for hw, rn, line in roads:
        parts = [line] if isinstance(line, LineString) else [g for g in getattr(line, "geoms", []) if isinstance(g, LineString)]
        road_objs += [Road(p, hw, rn or None) for p in parts if not p.is_empty and p.length > 0]
    return Map(name, bounds, tuple(buildings), tuple(road_objs), attribution, free)
