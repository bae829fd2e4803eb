"""Landmarks beyond buildings, derived from a map's roads and OSM points of interest.

- **Streets** (``types.streets_of``): the road segments sharing an OSM name (compared case-insensitively)
  are one street; its geometry is the union of their centre lines, its class the one covering the
  most length, its width that class's (``types.road_width``).
- **Intersections** (``types.intersections_of``): two streets whose centre lines touch, cross or pass
  within ``INTERSECTION_TOLERANCE_M`` meet; each pair is one landmark. Where a pair meets at
  several points, the point nearest the map's centre is taken, averaged with the other meeting
  points within ``CORNER_CLUSTER_M`` of it (the two carriageways of one junction are one corner).
  Roads carry no levels, so a bridge over a street counts as meeting it.
- **Places** (``place_landmarks``): a named point of interest inside a building, or within
  ``PLACE_SNAP_M`` of its outline (street furniture, ``OUTDOOR_TAGS``: only inside), becomes an
  alias of that building; the others are free-standing ``Place`` landmarks, one per (name, tags)
  with all its points.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Point

from chatsearch.world.types import Place, norm_name, place_category

PLACE_SNAP_M = 10.0

#: OSM keys that make a named node (or small way) a place; ``highway=bus_stop`` counts too.
PLACE_KEYS = ("amenity", "shop", "tourism", "leisure")

#: Street furniture: a place with one of these tags joins a building only when inside it.
OUTDOOR_TAGS = frozenset({("highway", "bus_stop"), ("amenity", "bicycle_rental"), ("amenity", "fountain"),
                          ("amenity", "bench"), ("amenity", "taxi")})

#: (osm_id or None, name, tags, x, y): one OSM point of interest in metres, before attachment.
RawPlace = tuple[str | None, str, tuple[tuple[str, str], ...], float, float]


def place_tags(tags) -> tuple[tuple[str, str], ...]:
    """The tags (key, value) that make an OSM object a place; empty when it is not one."""
    out = [(k, tags[k]) for k in PLACE_KEYS if k in tags and tags[k] != "no"]
    if tags.get("highway") == "bus_stop":
        out.append(("highway", "bus_stop"))
    return tuple(out)


def place_landmarks(footprints: list, raw: list[RawPlace], taken: set[str]
                    ) -> tuple[dict[int, list[str]], tuple[Place, ...]]:
    """Attach each raw place to the footprint holding it or nearest within ``PLACE_SNAP_M``:
    (footprint index -> place names, in input order; the free-standing ``Place`` landmarks, sorted
    by id). ``taken``: names other landmarks answer to (lower case); a place whose name is taken
    (or is the name of an attached place) gets the id ``name (category)`` (then ``name (category 2)``, ...)."""
    attached: dict[int, list[str]] = {}
    free: dict[tuple, list[tuple[float, float, str | None]]] = {}
    if raw:
        hit: dict[int, int] = {}
        if footprints:
            tree = shapely.STRtree(np.asarray(footprints, dtype=object))
            pts = shapely.points(np.asarray([(x, y) for *_, x, y in raw], dtype=float))
            (ip, ib), dist = tree.query_nearest(pts, max_distance=PLACE_SNAP_M, return_distance=True,
                                                all_matches=False)
            hit = {int(p): int(b) for p, b, d in zip(ip, ib, dist)
                   if d == 0 or not OUTDOOR_TAGS.intersection(raw[int(p)][2])}
        for k, (oid, name, tags, x, y) in enumerate(raw):
            if k in hit:
                attached.setdefault(hit[k], []).append(name)
            else:
                free.setdefault((name, tuple(sorted(tags))), []).append((float(x), float(y), oid))
    taken = set(taken) | {norm_name(n) for names in attached.values() for n in names}
    places = []
    for (name, tags), pts in sorted(free.items(), key=lambda kv: (kv[0][0].casefold(), kv[0])):
        pts.sort(key=lambda p: (p[0], p[1], p[2] or ""))
        geom = Point(pts[0][:2]) if len(pts) == 1 else MultiPoint([p[:2] for p in pts])
        cat = place_category(tags)
        pid, n = name, 1
        while norm_name(pid) in taken:
            n += 1
            pid = f"{name} ({cat})" if n == 2 else f"{name} ({cat} {n - 1})"
        taken.add(norm_name(pid))
        oids = tuple(p[2] for p in pts) if all(p[2] for p in pts) else ()
        places.append(Place(pid, name, geom, tags, oids))
    return attached, tuple(sorted(places, key=lambda p: (p.id.casefold(), p.id)))


def place_points(p: Place) -> list[tuple[str | None, float, float]]:
    """(osm_id or None, x, y) of each point of a place, in its geometry's order."""
    pts = [(g.x, g.y) for g in shapely.get_parts(p.geometry)]
    oids = p.osm_ids if len(p.osm_ids) == len(pts) else (None,) * len(pts)
    return [(o, x, y) for o, (x, y) in zip(oids, pts)]
