"""Sensor models: visibility (range, field of view, occlusion by buildings) and the robot's
360° camera as a detector with true-positive and true-negative rates.

Detector likelihoods, ``x`` the target's cell and ``V`` the cells the camera sees:

- ``P(detected | x) = TPR`` for ``x in V``, ``1 - TNR`` (a false alarm) otherwise;
- ``P(not detected | x) = 1 - TPR`` for ``x in V``, ``TNR`` otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from chatsearch.world.types import Grid


def visibility(grid: Grid, origin: tuple[float, float], range_m: float, blocked: np.ndarray | None = None,
               heading_deg: float | None = None, fov_deg: float = 360.0) -> np.ndarray:
    """bool [H, W]: cell centres within ``range_m`` of ``origin`` (metres), inside the field of
    view (``fov_deg`` centred on ``heading_deg``, 0 = east, counter-clockwise), and, when
    ``blocked`` (bool [H, W], True = building) is given, with a clear line of sight: no blocked
    cell on the segment between (sampled every half cell), the target cell itself excepted."""
    X, Y = grid.centers()
    dx, dy = X - origin[0], Y - origin[1]
    vis = dx * dx + dy * dy <= range_m * range_m
    if heading_deg is not None and fov_deg < 360.0:
        ang = np.degrees(np.arctan2(dy, dx))
        diff = (ang - heading_deg + 180.0) % 360.0 - 180.0
        vis &= np.abs(diff) <= fov_deg / 2.0
    if blocked is None or not vis.any():
        return vis
    rows, cols = np.nonzero(vis)
    k = max(2, int(math.ceil(range_m / (grid.cell / 2.0))))
    t = np.linspace(0.0, 1.0, k, endpoint=False)[1:, None]  # exclude the origin... and the end
    px = origin[0] + t * dx[rows, cols][None, :]
    py = origin[1] + t * dy[rows, cols][None, :]
    r, c = grid.world_to_cell(px, py)
    inside = (r >= 0) & (r < grid.shape[0]) & (c >= 0) & (c < grid.shape[1])
    hit = np.zeros(r.shape, bool)
    hit[inside] = blocked[r[inside], c[inside]]
    own = (r == rows[None, :]) & (c == cols[None, :])
    clear = ~(hit & ~own).any(axis=0)
    out = np.zeros_like(vis)
    out[rows[clear], cols[clear]] = True
    return out


@dataclass(frozen=True)
class Detector:
    """The robot's camera: 360°, ``range_m`` metres, rates as in the paper's experiment."""

    range_m: float = 25.0
    tpr: float = 0.8
    tnr: float = 0.8
    occlusion: bool = False

    def __post_init__(self):
        for name in ("tpr", "tnr"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise ValueError(f"{name} must lie strictly between 0 and 1, got {v}")
        if self.range_m <= 0:
            raise ValueError(f"range_m must be positive, got {self.range_m}")

    def view(self, grid: Grid, pose: tuple[float, float], blocked: np.ndarray | None = None) -> np.ndarray:
        return visibility(grid, pose, self.range_m, blocked if self.occlusion else None)

    def likelihood(self, detected: bool, view: np.ndarray) -> np.ndarray:
        """P(reading | target in each cell), given the camera's view mask."""
        if detected:
            return np.where(view, self.tpr, 1.0 - self.tnr)
        return np.where(view, 1.0 - self.tpr, self.tnr)

    def read(self, target_visible: bool, rng: np.random.Generator) -> bool:
        """Simulate one reading: detected with prob TPR if the target is seen, else 1 - TNR."""
        return bool(rng.random() < (self.tpr if target_visible else 1.0 - self.tnr))


class RayTable:
    """``visibility`` for an observer standing on a cell centre, precomputed: the cells each ray
    of a ``range_m`` disc passes through are the same relative offsets from every cell centre,
    so a view is one gather from the blocked mask instead of a ray march per call."""

    def __init__(self, cell: float, range_m: float):
        n = int(math.ceil(range_m / cell))
        g = Grid((-(n + 0.5) * cell, -(n + 0.5) * cell), cell, (2 * n + 1, 2 * n + 1))
        X, Y = g.centers()
        inside = X * X + Y * Y <= range_m * range_m
        self.dr, self.dc = (v - n for v in np.nonzero(inside))
        k = max(2, int(math.ceil(range_m / (cell / 2.0))))
        t = np.linspace(0.0, 1.0, k, endpoint=False)[1:, None]
        px, py = t * X[inside][None, :], t * Y[inside][None, :]
        r, c = g.world_to_cell(px, py)
        sr, sc = r - n, c - n  # the cells each sample point of each ray falls in
        own = (sr == self.dr[None, :]) & (sc == self.dc[None, :])  # a ray's own target cell never blocks it
        self.n = n
        # the same test as a sparse matrix: crossings[j] = number of blocked cells ray j passes
        # (its own target cell excluded), = rays @ window of the blocked mask, flattened
        side = 2 * n + 1
        j = np.broadcast_to(np.arange(sr.shape[1]), sr.shape)[~own]
        w = ((sr + n) * side + (sc + n))[~own]
        from scipy.sparse import csr_matrix

        rays = csr_matrix((np.ones(len(j), np.float32), (j, w)), shape=(sr.shape[1], side * side))
        rays.sum_duplicates()
        rays.data[:] = 1.0
        self.rays = rays

    def view(self, blocked: np.ndarray, r0: int, c0: int) -> np.ndarray:
        """bool [H, W]: what an observer on cell (r0, c0) sees (equal to ``visibility`` from
        that cell's centre with ``blocked``)."""
        H, W = blocked.shape
        n = self.n
        if getattr(self, "_pad_of", None) is not blocked:  # the same mask every step: pad once
            self._pad, self._pad_of = np.pad(blocked, n, constant_values=False), blocked
        pad = self._pad
        window = pad[r0:r0 + 2 * n + 1, c0:c0 + 2 * n + 1].ravel().astype(np.float32)
        clear = (self.rays @ window) == 0
        rr, cc = self.dr + r0, self.dc + c0
        ok = clear & (rr >= 0) & (rr < H) & (cc >= 0) & (cc < W)
        out = np.zeros((H, W), bool)
        out[rr[ok], cc[ok]] = True
        return out
