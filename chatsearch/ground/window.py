"""The learned grounders' input window: a landmark-centred grid, the network input on it, and
query points in window pixels. Shared by training (``train.py``) and inference (``fplgn.py``)."""

from __future__ import annotations

import numpy as np
import shapely

from chatsearch.ground.geometry import LandmarkFeatures, _unit
from chatsearch.ground.lgn import LGNConfig
from chatsearch.world.raster import DISTANCE_CLIP, DISTANCE_SCALE_M, distance_channels, rasterize, reference_channels
from chatsearch.world.types import Grid, Map


def landmark_window(m: Map, landmark: str, cfg: LGNConfig) -> Grid:
    """The network's input grid: ``window_px`` cells of ``cell_m`` centred on the landmark's centroid."""
    c = shapely.centroid(m.building(landmark).footprint)
    half = cfg.window_px * cfg.cell_m / 2.0
    return Grid((c.x - half, c.y - half), cfg.cell_m, (cfg.window_px, cfg.window_px))


def landmark_axes(m: Map, landmark: str) -> np.ndarray:
    """float64 [2, 2]: the unit directions the landmark faces: its **entrance side** (the mean
    outward wall normal at its own entrances; the street side where it has none) and its
    **street side** (towards the nearest point of its front road; south on a map without
    roads) — the two readings of "in front of" in ``chatsearch.ground.geometry``."""
    b = m.building(landmark)
    f = LandmarkFeatures(m, b, np.zeros(0), np.zeros(0))
    # -unit(-mean) rather than unit(mean): the same direction, except that when the normals cancel
    # (entrances on opposite walls) "behind" (the negative side) is the simulator's fallback face
    entrance = -_unit(-f.front("entrance").normals.mean(axis=0))
    return np.stack([entrance, _unit(f.front("street").normals[0])])


#: per input width, the channels that change sign when the map is mirrored: the pose channels'
#: two "across" coordinates (a mirror reverses which side is left)
MIRROR_NEGATED = {14: (11, 13)}


def dihedral_window(raster: np.ndarray, q: np.ndarray, k: int, mirror: bool) -> tuple[np.ndarray, np.ndarray]:
    """A landmark window and its query points (window px) as seen on the map mirrored (x -> -x,
    first) and turned ``k`` quarter turns counter-clockwise: the window is centred on the
    landmark and its cell centres are symmetric about that centre, so flipping / rotating the
    array is the same picture (``MIRROR_NEGATED`` channels change sign under the mirror).
    raster [C, S, S] (row 0 south), q [N, 2] -> the same shapes. Relations are relabelled by
    the caller (``data.dihedral_relation``)."""
    r = raster
    if mirror:
        r = r[:, :, ::-1]
        neg = MIRROR_NEGATED.get(r.shape[0], ())
        if neg:
            r = r.copy()
            r[list(neg)] *= -1
    r = np.rot90(r, k=-(k % 4), axes=(1, 2))  # row 0 is south: this is counter-clockwise on the map
    return np.ascontiguousarray(r), dihedral_points(q, k, mirror, raster.shape[-1])


def dihedral_points(q: np.ndarray, k: int, mirror: bool, size: int) -> np.ndarray:
    """Query points [N, 2] (px of a ``size`` x ``size`` window) under ``dihedral_window``'s turn."""
    q = np.array(q, dtype=np.float32).reshape(-1, 2)
    if mirror:
        q[:, 0] = size - q[:, 0]
    for _ in range(k % 4):
        q = np.stack([size - q[:, 1], q[:, 0]], 1)
    return q.astype(np.float32)


def pose_channels(m: Map, landmark: str, grid: Grid) -> np.ndarray:
    """float32 [4, H, W]: each cell centre's coordinates in the landmark's two facing frames
    (``landmark_axes``): along and across the entrance side, along and across the street side,
    measured from the landmark's centroid (metres / ``DISTANCE_SCALE_M``, clipped to
    +-``DISTANCE_CLIP``). With them, "in front of" and "behind" are a matter of sign near the
    landmark instead of a direction the network must infer from the whole window."""
    c = shapely.centroid(m.building(landmark).footprint)
    X, Y = grid.centers()
    dx, dy = X - c.x, Y - c.y
    out = np.empty((4,) + grid.shape, dtype=np.float32)
    for k, (nx, ny) in enumerate(landmark_axes(m, landmark)):
        out[2 * k] = dx * nx + dy * ny
        out[2 * k + 1] = -dx * ny + dy * nx
    np.clip(out / DISTANCE_SCALE_M, -DISTANCE_CLIP, DISTANCE_CLIP, out=out)
    return out


def lgn_input(m: Map, landmark: str, cfg: LGNConfig, grid: Grid | None = None) -> np.ndarray:
    """The network input on the landmark's window: float32 [in_channels, S, S] = the four
    ``rasterize`` channels, then (with 8 or more channels) the four ``distance_channels``, then
    (with 10 or 14) the two ``reference_channels`` (its own entrances, its front road), then
    (with 14) the four ``pose_channels``."""
    if cfg.in_channels not in (4, 8, 10, 14):
        raise ValueError(f"in_channels must be 4, 8, 10 or 14, not {cfg.in_channels}")
    grid = grid or landmark_window(m, landmark, cfg)
    binary = rasterize(m, landmark, grid)
    if cfg.in_channels == 4:
        return binary
    parts = [binary, distance_channels(m, landmark, grid, binary)]
    if cfg.in_channels >= 10:
        parts.append(reference_channels(m, landmark, grid))
    if cfg.in_channels == 14:
        parts.append(pose_channels(m, landmark, grid))
    return np.concatenate(parts)


def to_window_px(grid: Grid, x, y) -> np.ndarray:
    """Query points (metres) -> window pixel coordinates (px, py), shape (N, 2)."""
    return np.stack([(np.asarray(x) - grid.origin[0]) / grid.cell, (np.asarray(y) - grid.origin[1]) / grid.cell], 1)
