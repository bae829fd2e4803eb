"""The belief and the cameras in an operator's words: "most likely: north of building 6 (34 %)",
"90 % within 40 m of building 6", "camera 12, north-east corner of building 4".

The places come from the conversation's own vocabulary (``agent/answers.py``: ``Places``,
``compass``), so the panel and the robot's answers describe the belief alike.
"""

from __future__ import annotations

import numpy as np

from chatsearch.agent.answers import _name, _pct, compass

FLAT_RATIO = 1.5  # a belief whose peak is under 1.5 x the flat value is called flat
SHARE = 0.9       # "90 % within R m of it"


class Describer:
    """Words for one world; keeps the per-building distance fields it needs (one each)."""

    def __init__(self, world):
        self.world = world
        self._dist: dict[int, np.ndarray] = {}

    def distance_to(self, k: int) -> np.ndarray:
        """Metres from each cell centre to building ``k``'s footprint (0 inside), [H, W]."""
        if k not in self._dist:
            from scipy.ndimage import distance_transform_edt

            from chatsearch.world.raster import building_index

            idx = building_index(self.world.map, self.world.grid)
            inside = idx == k + 1
            self._dist[k] = (distance_transform_edt(~inside) * self.world.grid.cell if inside.any()
                             else np.full(self.world.grid.shape, np.inf))
        return self._dist[k]

    def is_flat(self, p: np.ndarray) -> bool:
        free = self.world.reachable
        n = max(1, int(free.sum()))
        return float(p.max()) < FLAT_RATIO / n

    def belief(self, p: np.ndarray, places) -> list[str]:
        """Two or three short lines saying where the belief lies, in landmark words."""
        if self.is_flat(p):
            return ["nothing known yet: the belief is flat over the open ground"]
        top = places.top(p, k=3)
        if not top:
            return ["no buildings to describe the belief by"]
        name, share = top[0]
        out = [f"most likely: {name} ({_pct(share)})"]
        if len(top) > 1:
            out.append("then: " + ", ".join(f"{n} ({_pct(v)})" for n, v in top[1:]))
        k = next((i for i, b in enumerate(self.world.map.buildings) if name.endswith(_name(b))), None)
        if k is not None:
            d = self.distance_to(k)
            ok = np.isfinite(d) & (p > 0)
            if ok.any():
                order = np.argsort(d[ok], kind="stable")
                cum = np.cumsum(p[ok][order])
                i = min(int(np.searchsorted(cum, SHARE * cum[-1])), len(order) - 1)
                r = max(5, int(np.ceil(float(d[ok][order][i]) / 5.0)) * 5)
                out.append(f"{_pct(SHARE)} within {r} m of {self.world.map.buildings[k].id}")
        return out


def camera_place(m, x: float, y: float) -> str:
    """Where a camera is: "north-east corner of building 4", "west side of building 2", or "12 m
    south of building 3" when it stands away from every building."""
    import shapely

    if not m.buildings:
        return f"at ({x:.0f}, {y:.0f}) m"
    pt = shapely.Point(x, y)
    d = [b.footprint.distance(pt) for b in m.buildings]
    k = int(np.argmin(d))
    b = m.buildings[k]
    x0, y0, x1, y1 = b.footprint.bounds
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    if d[k] > 4.0:
        return f"{d[k]:.0f} m {compass(x - cx, y - cy)} of {b.id}"
    nx = (x - cx) / max(1e-6, (x1 - x0) / 2)
    ny = (y - cy) / max(1e-6, (y1 - y0) / 2)
    ns = "north" if ny > 0 else "south"
    ew = "east" if nx > 0 else "west"
    if abs(nx) > 0.6 and abs(ny) > 0.6:
        return f"{ns}-{ew} corner of {b.id}"
    return f"{ns if abs(ny) >= abs(nx) else ew} side of {b.id}"


def camera_feed(session) -> list[str]:
    """One line per camera that sees the target, naming where the camera is."""
    cams = session.scenario.cameras
    return [f"camera {k}, {camera_place(session.world.map, cams[k - 1].x, cams[k - 1].y)}, sees the "
            f"{session.target}" for k in session.cameras_seeing_target()]
