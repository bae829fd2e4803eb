"""The learned grounders' input window: a landmark-centred grid, the network input on it, and
query points in window pixels. Shared by training (``train.py``) and inference (``fplgn.py``)."""

from __future__ import annotations

import numpy as np
import shapely

from chatsearch.ground.lgn import LGNConfig
from chatsearch.world.raster import distance_channels, rasterize, reference_channels
from chatsearch.world.types import Grid, Map


def landmark_window(m: Map, landmark: str, cfg: LGNConfig) -> Grid:
    """The network's input grid: ``window_px`` cells of ``cell_m`` centred on the landmark's centroid."""
    c = shapely.centroid(m.building(landmark).footprint)
    half = cfg.window_px * cfg.cell_m / 2.0
    return Grid((c.x - half, c.y - half), cfg.cell_m, (cfg.window_px, cfg.window_px))


def lgn_input(m: Map, landmark: str, cfg: LGNConfig, grid: Grid | None = None) -> np.ndarray:
    """The network input on the landmark's window: float32 [in_channels, S, S] = the four
    ``rasterize`` channels, then (with 8 or 10 channels) the four ``distance_channels``, then
    (with 10) the two ``reference_channels`` (its own entrances, its front road)."""
    if cfg.in_channels not in (4, 8, 10):
        raise ValueError(f"in_channels must be 4, 8 or 10, not {cfg.in_channels}")
    grid = grid or landmark_window(m, landmark, cfg)
    binary = rasterize(m, landmark, grid)
    if cfg.in_channels == 4:
        return binary
    parts = [binary, distance_channels(m, landmark, grid, binary)]
    if cfg.in_channels == 10:
        parts.append(reference_channels(m, landmark, grid))
    return np.concatenate(parts)


def to_window_px(grid: Grid, x, y) -> np.ndarray:
    """Query points (metres) -> window pixel coordinates (px, py), shape (N, 2)."""
    return np.stack([(np.asarray(x) - grid.origin[0]) / grid.cell, (np.asarray(y) - grid.origin[1]) / grid.cell], 1)
