"""The dihedral group on maps, windows, points and relation labels: every quarter turn and
mirror, in one place. Training augments with it (``chatsearch.lab.train``) and FP-LGN averages
its predictions over it at inference (``chatsearch.ground.fplgn``)."""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np
import shapely

from chatsearch.vocab import RELATIONS
from chatsearch.world.types import Map

#: where each compass relation goes under a 90° counter-clockwise rotation, and a mirror x -> -x
ROT90 = {"north of": "west of", "west of": "south of", "south of": "east of", "east of": "north of"}
MIRROR = {"east of": "west of", "west of": "east of"}


def dihedral_relation(rel: str, k: int, mirror: bool) -> str:
    """The relation a label keeps after mirroring (first) and ``k`` quarter turns."""
    if mirror:
        rel = MIRROR.get(rel, rel)
    for _ in range(k % 4):
        rel = ROT90.get(rel, rel)
    return rel


def dihedral_relation_index(k: int, mirror: bool) -> np.ndarray:
    """int64 [14]: the index (into ``RELATIONS``) each relation's index becomes under
    ``dihedral_relation``."""
    return np.array([RELATIONS.index(dihedral_relation(r, k, mirror)) for r in RELATIONS], np.int64)


def dihedral_map(m: Map, k: int, mirror: bool) -> tuple[Map, Callable]:
    """``m`` mirrored (x -> -x, first) and turned ``k`` quarter turns counter-clockwise about its
    centre; returns the new map and the point transform ``(x, y) -> (x', y')``."""
    cx, cy = (m.bounds[0] + m.bounds[2]) / 2, (m.bounds[1] + m.bounds[3]) / 2
    k %= 4

    def pts(x, y):
        x, y = np.asarray(x, float) - cx, np.asarray(y, float) - cy
        if mirror:
            x = -x
        for _ in range(k):
            x, y = -y, x
        return x + cx, y + cy

    geom = lambda g: shapely.transform(g, lambda c: np.column_stack(pts(c[:, 0], c[:, 1])))  # noqa: E731
    fix = lambda g: shapely.orient_polygons(g) if hasattr(shapely, "orient_polygons") else g  # noqa: E731
    blds = tuple(replace(b, footprint=fix(geom(b.footprint)),
                         entrances=tuple(zip(*[a.tolist() for a in pts(*np.array(b.entrances).T)])) if b.entrances else ())
                 for b in m.buildings)
    roads = tuple(replace(r, centerline=geom(r.centerline)) for r in m.roads)
    w, h = m.width, m.height
    if k % 2:
        w, h = h, w
    bounds = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
    places = tuple(replace(p, geometry=geom(p.geometry)) for p in m.places)
    return replace(m, buildings=blds, roads=roads, bounds=bounds, places=places, _cache={}), pts


#: per input width, the channels that change sign when the map is mirrored: the pose channels'
#: two "across" coordinates (a mirror reverses which side is left)
MIRROR_NEGATED = {14: (11, 13), 19: (11, 13), 25: (11, 13)}
#: per input width, the compass channels (beyond the north, east, south, west face; off the
#: north-south, east-west faces), which trade places when the map is turned or mirrored
COMPASS_CHANNELS = {25: (19, 20, 21, 22, 23, 24)}


def _compass_permutation(c: int, k: int, mirror: bool) -> np.ndarray | None:
    """The channel order that turns the compass channels with the map (mirror first, then ``k``
    quarter turns counter-clockwise); None for an input without them."""
    if c not in COMPASS_CHANNELS:
        return None
    N, E, S, W, NS, EW = COMPASS_CHANNELS[c]
    order = np.arange(c)
    if mirror:  # east and west trade places
        order[[E, W]] = order[[W, E]]
    for _ in range(k % 4):  # a quarter turn: what faced east now faces north, north -> west ...
        order[[N, W, S, E, NS, EW]] = order[[E, N, W, S, EW, NS]]
    return order


def dihedral_window(raster: np.ndarray, q: np.ndarray, k: int, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """A landmark window and its query points (window px) as seen on the map mirrored (x -> -x,
    first) and turned ``k`` quarter turns counter-clockwise: the window is centred on the
    landmark and its cell centres are symmetric about that centre, so flipping / rotating the
    array is the same picture (``MIRROR_NEGATED`` channels change sign under the mirror, the
    ``COMPASS_CHANNELS`` trade places).
    raster [C, S, S] (row 0 south), q [N, 2] -> the same shapes. Relations are relabelled by
    the caller (``dihedral_relation``)."""
    r = raster
    if mirror:
        r = r[:, :, ::-1]
        neg = MIRROR_NEGATED.get(r.shape[0], ())
        if neg:
            r = r.copy()
            r[list(neg)] *= -1
    r = np.rot90(r, k=-(k % 4), axes=(1, 2))  # row 0 is south: this is counter-clockwise on the map
    order = _compass_permutation(r.shape[0], k, mirror)
    if order is not None:
        r = r[order]
    return np.ascontiguousarray(r), dihedral_points(q, k, mirror, raster.shape[-1])


def dihedral_points(q: np.ndarray, k: int, mirror: bool, size: int) -> np.ndarray:
    """Query points [N, 2] (px of a ``size`` x ``size`` window) under ``dihedral_window``'s turn."""
    q = np.array(q, dtype=np.float32).reshape(-1, 2)
    if mirror:
        q[:, 0] = size - q[:, 0]
    for _ in range(k % 4):
        q = np.stack([size - q[:, 1], q[:, 0]], 1)
    return q.astype(np.float32)
