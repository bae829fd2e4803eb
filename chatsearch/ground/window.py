"""The learned grounders' input window: a landmark-centred grid, the network input on it, and
query points in window pixels. Shared by training (``chatsearch.lab.train``) and inference (``fplgn.py``)."""

from __future__ import annotations

import numpy as np
import shapely

from chatsearch.ground.geometry import COMPASS, _unit, features, line_segments
from chatsearch.ground.lgn import LGNConfig
from chatsearch.world.raster import DISTANCE_CLIP, DISTANCE_SCALE_M, distance_channels, rasterize, reference_channels
from chatsearch.world.types import Grid, Map


def _centre(m: Map, landmark: str, anchor=None):
    """The window's centre: ``anchor`` (x, y) when given (a stretch of a street, ``street_anchors``),
    else a building's footprint centroid, another kind's geometry centroid (for a street, of its
    centre lines)."""
    if anchor is not None:
        return shapely.Point(float(anchor[0]), float(anchor[1]))
    lm = m.landmark(landmark)
    return shapely.centroid(lm.footprint if lm.kind == "building" else lm.geometry)


def landmark_window(m: Map, landmark: str, cfg: LGNConfig, anchor=None) -> Grid:
    """The network's input grid: ``window_px`` cells of ``cell_m`` centred on the landmark's
    centroid (or on ``anchor``)."""
    c = _centre(m, landmark, anchor)
    half = cfg.window_px * cfg.cell_m / 2.0
    return Grid((c.x - half, c.y - half), cfg.cell_m, (cfg.window_px, cfg.window_px))


def street_anchors(m: Map, landmark: str, cfg: LGNConfig) -> np.ndarray | None:
    """float64 [K, 2]: with ``cfg.follow_m`` > 0, the window centres along a street: the
    midpoints of its ``K = ceil(length / follow_m)`` equal stretches (measured along its centre
    lines); None for another kind or without ``follow_m`` (one window at the centroid)."""
    if not cfg.follow_m:
        return None
    lm = m.landmark(landmark)
    if lm.kind != "street":
        return None
    key = ("street_anchors", lm.id, cfg.follow_m)
    if key not in m._cache:
        line = lm.geometry
        k = max(1, int(np.ceil(line.length / cfg.follow_m)))
        d = (np.arange(k) + 0.5) * line.length / k
        m._cache[key] = shapely.get_coordinates(shapely.line_interpolate_point(line, d)).astype(np.float64)
    return m._cache[key]


def anchor_of(m: Map, landmark: str, cfg: LGNConfig, x, y) -> np.ndarray | None:
    """int64 [N]: for each point, the ``street_anchors`` window it is seen in: that of the
    stretch holding the street's point nearest it; None where the landmark has one window."""
    anchors = street_anchors(m, landmark, cfg)
    if anchors is None:
        return None
    line = m.landmark(landmark).geometry
    d = shapely.line_locate_point(line, shapely.points(np.asarray(x, float), np.asarray(y, float)))
    k = len(anchors)
    return np.clip((np.asarray(d) / max(line.length, 1e-9) * k).astype(np.int64), 0, k - 1)


def street_normal(m: Map, street) -> np.ndarray:
    """A street's facing direction: the unit normal of its length-weighted principal course,
    turned towards the nearest building's side (the way the window turns with the map; north
    on a map without buildings)."""
    key = ("street_normal", street.id)
    if key not in m._cache:
        m._cache[key] = _street_normal(m, street)
    return m._cache[key]


def _street_normal(m: Map, street) -> np.ndarray:
    A, B = line_segments(street.geometry)
    d = B - A
    # principal direction of the segments (sign-free): the leading eigenvector of sum(d d^T) / |d|
    w = 1.0 / np.maximum(np.hypot(*d.T), 1e-9)
    C = (d * w[:, None]).T @ d
    s = np.linalg.eigh(C)[1][:, -1]
    n = np.array([-s[1], s[0]])
    c = shapely.centroid(street.geometry)
    if m.buildings:
        blds = np.asarray([b.footprint for b in m.buildings], dtype=object)
        nb = m.buildings[int(np.argmin(shapely.distance(blds, c)))].footprint
        p = shapely.get_coordinates(shapely.shortest_line(c, nb))[-1]
        side = (p - np.array([c.x, c.y])) @ n
    else:
        side = n[1]
    return -n if side < 0 else n


def landmark_axes(m: Map, landmark: str) -> np.ndarray:
    """float64 [2, 2]: the unit directions the landmark faces: its **entrance side** (the mean
    outward wall normal at its own entrances; the street side where it has none) and its
    **street side** (towards the nearest point of its front road; south on a map without
    roads) — the two readings of "in front of" in ``chatsearch.ground.geometry``. A street faces
    ``street_normal`` both ways; an intersection or place its front (the side facing its
    nearest street, ``PointFeatures.front``) both ways."""
    b = m.landmark(landmark)
    if b.kind == "street":
        n = street_normal(m, b)
        return np.stack([n, n])
    f = features(m, b, np.zeros(0), np.zeros(0))
    if b.kind != "building":
        n = _unit(f.front("street").normals[0])
        return np.stack([n, n])
    # -unit(-mean) rather than unit(mean): the same direction, except that when the normals cancel
    # (entrances on opposite walls) "behind" (the negative side) is the simulator's fallback face
    entrance = -_unit(-f.front("entrance").normals.mean(axis=0))
    return np.stack([entrance, _unit(f.front("street").normals[0])])


def pose_channels(m: Map, landmark: str, grid: Grid, anchor=None) -> np.ndarray:
    """float32 [4, H, W]: each cell centre's coordinates in the landmark's two facing frames
    (``landmark_axes``): along and across the entrance side, along and across the street side,
    measured from the landmark's centroid, or ``anchor`` (metres / ``DISTANCE_SCALE_M``, clipped to
    +-``DISTANCE_CLIP``). With them, "in front of" and "behind" are a matter of sign near the
    landmark instead of a direction the network must infer from the whole window."""
    c = _centre(m, landmark, anchor)
    X, Y = grid.centers()
    dx, dy = X - c.x, Y - c.y
    out = np.empty((4,) + grid.shape, dtype=np.float32)
    for k, (nx, ny) in enumerate(landmark_axes(m, landmark)):
        out[2 * k] = dx * nx + dy * ny
        out[2 * k + 1] = -dx * ny + dy * nx
    np.clip(out / DISTANCE_SCALE_M, -DISTANCE_CLIP, DISTANCE_CLIP, out=out)
    return out


def facing_channels(m: Map, landmark: str, grid: Grid) -> np.ndarray:
    """float32 [5, H, W]: each cell centre in the landmark's **facing frames**, the coordinates
    the directional semantics (``chatsearch.ground.semantics``) are written in: forward and
    lateral distance from its nearest own entrance, along that entrance's outward wall normal
    (its street face where it has no entrances); forward distance beyond its street face (the
    face towards its front road) and lateral distance off that face; forward distance beyond the
    far edge of the front road ("across from"). Metres / ``DISTANCE_SCALE_M``, clipped to
    +-``DISTANCE_CLIP``. Without roads the street face is the south face, as in the semantics.

    The pose channels say where a cell lies from the landmark's centre; these say where it lies
    from the landmark's entrance, face and street. Every value is a distance along directions
    that turn with the map (but for the south face of a map without roads), so a flip or turn of
    the window leaves them as they are."""
    from chatsearch.ground.semantics import directional_uv

    X, Y = grid.centers()
    lm = m.landmark(landmark)
    f = features(m, lm, X, Y)
    if lm.kind == "street":  # no entrances and no front: the faces its ``street_normal`` makes
        n = street_normal(m, lm)
        u, v = f.face_uv(n)
        out = np.stack([u, v, u, v, f.face_uv(-n)[0]]).reshape((5,) + grid.shape).astype(np.float32)
        np.clip(out / DISTANCE_SCALE_M, -DISTANCE_CLIP, DISTANCE_CLIP, out=out)
        return out
    (u_s, v_s), = directional_uv("in front of", f, "street")
    (u_across, _), = directional_uv("across from", f, "entrance")
    cones = np.array(directional_uv("in front of", f, "entrance"))  # [K, 2, N], one per entrance
    origins = f.front("entrance").origins
    nearest = np.argmin((f.x[None] - origins[:, 0, None]) ** 2 + (f.y[None] - origins[:, 1, None]) ** 2, axis=0)
    u_e, v_e = cones[nearest, :, np.arange(len(f.x))].T
    out = np.stack([u_e, v_e, u_s, v_s, u_across]).reshape((5,) + grid.shape).astype(np.float32)
    np.clip(out / DISTANCE_SCALE_M, -DISTANCE_CLIP, DISTANCE_CLIP, out=out)
    return out


def compass_channels(m: Map, landmark: str, grid: Grid) -> np.ndarray:
    """float32 [6, H, W]: each cell centre's forward distance beyond the landmark's north, east,
    south and west face, and its lateral distance off the north-south and the east-west faces
    (the (u, v) of the compass relations in ``chatsearch.ground.semantics``; metres /
    ``DISTANCE_SCALE_M``, clipped to +-``DISTANCE_CLIP``). These name map directions, so a turn
    or flip of the window moves them between channels (``COMPASS_CHANNELS``)."""
    X, Y = grid.centers()
    f = features(m, m.landmark(landmark), X, Y)
    uv = {r: f.face_uv(COMPASS[r]) for r in ("north of", "east of", "south of", "west of")}
    out = np.stack([uv["north of"][0], uv["east of"][0], uv["south of"][0], uv["west of"][0],
                    uv["north of"][1], uv["east of"][1]]).reshape((6,) + grid.shape).astype(np.float32)
    np.clip(out / DISTANCE_SCALE_M, -DISTANCE_CLIP, DISTANCE_CLIP, out=out)
    return out


def lgn_input(m: Map, landmark: str, cfg: LGNConfig, grid: Grid | None = None, anchor=None) -> np.ndarray:
    """The network input on the landmark's window: float32 [in_channels, S, S] = the four
    ``rasterize`` channels, then (with 8 or more channels) the four ``distance_channels``, then
    (with 10 or more) the two ``reference_channels`` (its own entrances, its front road), then
    (with 14 or more) the four ``pose_channels``, then (with 19 or 25) the five
    ``facing_channels``, then (with 25, the default) the six ``compass_channels``. ``anchor``:
    the window's centre when it is not the landmark's centroid (``street_anchors``)."""
    if cfg.in_channels not in (4, 8, 10, 14, 19, 25):
        raise ValueError(f"in_channels must be 4, 8, 10, 14, 19 or 25, not {cfg.in_channels}")
    grid = grid or landmark_window(m, landmark, cfg, anchor)
    binary = rasterize(m, landmark, grid)
    if cfg.in_channels == 4:
        return binary
    parts = [binary, distance_channels(m, landmark, grid, binary)]
    if cfg.in_channels >= 10:
        parts.append(reference_channels(m, landmark, grid))
    if cfg.in_channels >= 14:
        parts.append(pose_channels(m, landmark, grid, anchor))
    if cfg.in_channels >= 19:
        parts.append(facing_channels(m, landmark, grid))
    if cfg.in_channels == 25:
        parts.append(compass_channels(m, landmark, grid))
    return np.concatenate(parts)


def to_window_px(grid: Grid, x, y) -> np.ndarray:
    """Query points (metres) -> window pixel coordinates (px, py), shape (N, 2)."""
    return np.stack([(np.asarray(x) - grid.origin[0]) / grid.cell, (np.asarray(y) - grid.origin[1]) / grid.cell], 1)
