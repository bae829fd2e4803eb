"""Seeded procedural maps for pretraining (curriculum stages 1 and 2).

A street grid (block sizes drawn per seed) splits the area into blocks; each block into 1-4 lots;
each lot holds one building, or stays open (a square or a car park). Building shapes:
rectangular, L, T, U, courtyard (a polygon with a hole) and multi-wing (E or H), each with
1-3 entrances on its outline, the first on the side facing the nearest street with probability
``p_street_entrance`` (else on another side), so "in front of" by entrance and by street can
disagree, as in real towns.
"""

from __future__ import annotations

import numpy as np
import shapely
import shapely.affinity
from shapely.geometry import LineString, Polygon, box

from chatsearch.world.osm import assemble_map
from chatsearch.world.types import Map

SHAPES = ("rect", "L", "T", "U", "courtyard", "wings")
NAMES = ("Library", "Gym", "Cafeteria", "Clinic", "Post Office", "Warehouse", "Town Hall",
         "Workshop", "Museum", "Hostel", "Garage", "Chapel", "Depot", "Lab", "Archive")


def _unit_shape(kind: str, rng: np.random.Generator) -> Polygon:
    """A footprint inside the unit square [0, 1]^2 (x right, y up)."""
    t = rng.uniform(0.3, 0.5)  # wing thickness, as a fraction of the box
    if kind == "rect":
        return box(0, 0, 1, 1)
    if kind == "L":
        g = box(0, 0, t, 1).union(box(0, 0, 1, t))
    elif kind == "T":
        a = (1 - t) / 2
        g = box(0, 1 - t, 1, 1).union(box(a, 0, a + t, 1))
    elif kind == "U":
        g = box(0, 0, t, 1).union(box(1 - t, 0, 1, 1)).union(box(0, 0, 1, t))
    elif kind == "courtyard":
        w = rng.uniform(0.22, 0.35)
        return Polygon([(0, 0), (1, 0), (1, 1), (0, 1)], [[(w, w), (w, 1 - w), (1 - w, 1 - w), (1 - w, w)]])
    elif kind == "wings":  # E (3 wings off a spine) or H
        s = t * 0.8
        if rng.random() < 0.5:
            g = box(0, 0, s, 1).union(box(0, 0, 1, s)).union(box(0, 1 - s, 1, 1)).union(box(0, 0.5 - s / 2, 1, 0.5 + s / 2))
        else:
            g = box(0, 0, s, 1).union(box(1 - s, 0, 1, 1)).union(box(0, 0.5 - s / 2, 1, 0.5 + s / 2))
    else:
        raise ValueError(f"unknown shape {kind!r}; use one of {SHAPES}")
    return shapely.normalize(g.simplify(0))


def _entrances(fp: Polygon, roads: list[LineString], n: int, p_street: float, rng) -> list[tuple[float, float]]:
    """``n`` points on the exterior; the first on the edge nearest a street with prob ``p_street``."""
    coords = np.asarray(fp.exterior.coords)
    edges = [(coords[k], coords[k + 1]) for k in range(len(coords) - 1)]
    lengths = np.array([np.hypot(*(b - a)) for a, b in edges])
    mids = shapely.points([(a + b) / 2 for a, b in edges])
    street = shapely.union_all(roads) if roads else None
    dist = shapely.distance(mids, street) if street is not None else rng.random(len(edges))
    long_enough = lengths >= 3.0
    order = np.argsort(np.where(long_enough, dist, np.inf))
    first = int(order[0]) if rng.random() < p_street else int(rng.choice(np.flatnonzero(long_enough)))
    chosen = [first]
    others = [k for k in np.flatnonzero(long_enough) if k != first]
    rng.shuffle(others)
    chosen += [int(k) for k in others[: n - 1]]
    pts = []
    for k in chosen:
        a, b = edges[k]
        u = rng.uniform(0.3, 0.7)
        p = a + u * (b - a)
        pts.append((round(float(p[0]), 3), round(float(p[1]), 3)))
    return pts


def _cuts(lo: float, hi: float, rng, mean: float, spread: float) -> list[float]:
    """Street positions between ``lo`` and ``hi``: gaps drawn around ``mean`` (+- ``spread``)."""
    xs, x = [], lo + rng.uniform(0.2, 0.8) * mean
    while x < hi - 0.35 * mean:
        xs.append(x)
        x += rng.uniform(mean - spread, mean + spread)
    return xs


def procedural_map(seed: int, size: tuple[float, float] = (200.0, 200.0), block: float = 75.0,
                   p_open: float = 0.12, p_street_entrance: float = 0.75, name: str | None = None) -> Map:
    """A seeded synthetic town of ``size`` (width, height) metres with mean block side ``block``."""
    rng = np.random.default_rng(seed)
    W, H = size
    vx = _cuts(0.0, W, rng, block, block * 0.3)
    hy = _cuts(0.0, H, rng, block, block * 0.3)
    roads = []
    for k, x in enumerate(vx):
        roads.append(("primary" if k == len(vx) // 2 and rng.random() < 0.5 else "residential", LineString([(x, 0), (x, H)])))
    for y in hy:
        roads.append(("residential", LineString([(0, y), (W, y)])))
    widths = {"primary": 10.0, "residential": 6.0}
    lines = [ln for _, ln in roads]
    xe = [0.0] + vx + [W]
    ye = [0.0] + hy + [H]
    footprints, meta, ents = [], [], []
    for i in range(len(xe) - 1):
        for j in range(len(ye) - 1):
            # block interior: street half-widths plus a 2-4 m pavement setback
            def edge(v, inner, bound):
                if v in (0.0, bound):
                    return v + (inner * rng.uniform(1.0, 3.0))
                return v + inner * (widths["residential"] / 2 + rng.uniform(2.0, 4.0))
            bx0, bx1 = edge(xe[i], 1, W), edge(xe[i + 1], -1, W)
            by0, by1 = edge(ye[j], 1, H), edge(ye[j + 1], -1, H)
            if bx1 - bx0 < 12 or by1 - by0 < 12:
                continue
            nx = 2 if bx1 - bx0 > 45 and rng.random() < 0.6 else 1
            ny = 2 if by1 - by0 > 45 and rng.random() < 0.6 else 1
            for a in range(nx):
                for b in range(ny):
                    if rng.random() < p_open:
                        continue
                    lx0 = bx0 + (bx1 - bx0) * a / nx
                    lx1 = bx0 + (bx1 - bx0) * (a + 1) / nx
                    ly0 = by0 + (by1 - by0) * b / ny
                    ly1 = by0 + (by1 - by0) * (b + 1) / ny
                    m = 2.0  # gap between neighbouring lots
                    w = (lx1 - lx0 - 2 * m) * rng.uniform(0.6, 1.0)
                    h = (ly1 - ly0 - 2 * m) * rng.uniform(0.6, 1.0)
                    if w < 6 or h < 6:
                        continue
                    kind = SHAPES[int(rng.integers(len(SHAPES)))]
                    g = _unit_shape(kind, rng)
                    g = shapely.affinity.rotate(g, 90 * int(rng.integers(4)), origin=(0.5, 0.5))
                    ox = lx0 + m + rng.uniform(0, lx1 - lx0 - 2 * m - w)
                    oy = ly0 + m + rng.uniform(0, ly1 - ly0 - 2 * m - h)
                    g = shapely.affinity.affine_transform(g, [w, 0, 0, h, ox, oy])
                    g = shapely.transform(g, lambda c: np.round(c, 3))
                    footprints.append(g)
                    meta.append((None, NAMES[int(rng.integers(len(NAMES)))] if rng.random() < 0.15 else None))
                    ents += _entrances(g, lines, int(rng.integers(1, 4)), p_street_entrance, rng)
    # names must stay unique aliases: keep the first use of each
    seen: set[str] = set()
    for k, (oid, nm) in enumerate(meta):
        if nm in seen:
            meta[k] = (oid, None)
        elif nm:
            seen.add(nm)
    return assemble_map(name or f"procedural-{seed}", (0.0, 0.0, float(W), float(H)), footprints, meta,
                        ents, [(hw, None, ln) for hw, ln in roads],
                        attribution="procedural (simulated) map, seed %d" % seed)


#: street names of ``named_town`` (any names: only the geometry and the names' distinctness matter)
STREET_NAMES = ("Alder Street", "Birch Road", "Cedar Lane", "Dock Street", "Elm Avenue", "Ferry Road",
                "Garden Street", "Harbour Road", "Iron Lane", "Juniper Street", "Kiln Road", "Linden Avenue")
PLACE_TAGS = (("amenity", "cafe"), ("amenity", "fountain"), ("shop", "kiosk"), ("highway", "bus_stop"),
              ("amenity", "bench"), ("tourism", "artwork"))


def named_town(seed: int, places: int = 3) -> Map:
    """``procedural_map(seed)`` with every road a named street (so its crossings are
    intersections) and ``places`` free-standing named places on open ground (at least 2 m from
    any building and beside the carriageway), for the learned grounders' synthetic curriculum
    data about streets, intersections and places. Seeded; a simulated town."""
    from dataclasses import replace

    from shapely.geometry import Point

    from chatsearch.world.types import Place

    m = procedural_map(seed)
    rng = np.random.default_rng([seed, 5])
    order = rng.permutation(len(STREET_NAMES))
    roads = tuple(replace(r, name=STREET_NAMES[int(order[k % len(order)])] + ("" if k < len(order) else f" {k}"))
                  for k, r in enumerate(m.roads))
    blocked = shapely.union_all([shapely.buffer(b.footprint, 2.0) for b in m.buildings]
                                + [shapely.buffer(r.centerline, r.width / 2 + 1.0) for r in roads])
    x0, y0, x1, y1 = m.bounds
    out = []
    while len(out) < places:
        x, y = rng.uniform(x0 + 10, x1 - 10), rng.uniform(y0 + 10, y1 - 10)
        if not blocked.contains(Point(x, y)):
            tag = PLACE_TAGS[int(rng.integers(len(PLACE_TAGS)))]
            name = f"Place {len(out) + 1}"
            out.append(Place(id=name, name=name, geometry=Point(round(x, 2), round(y, 2)), tags=(tag,)))
    return replace(m, name=f"named-{seed}", roads=roads, places=tuple(out),
                   attribution=f"procedural (simulated) town with named streets, seed {seed}", _cache={})
