"""A* on the grid: 8-connected, step cost 1 (orthogonal) or sqrt(2) (diagonal), blocked cells
(buildings) impassable, no corner cutting (a diagonal step needs both orthogonal neighbours
free). An unreachable goal gives ``None``, never a made-up path."""

from __future__ import annotations

import heapq
import math

import numpy as np

SQRT2 = math.sqrt(2.0)
MOVES = [(-1, 0, 1.0), (1, 0, 1.0), (0, -1, 1.0), (0, 1, 1.0),
         (-1, -1, SQRT2), (-1, 1, SQRT2), (1, -1, SQRT2), (1, 1, SQRT2)]


def octile(a: tuple[int, int], b: tuple[int, int]) -> float:
    """Admissible, consistent heuristic for 8-connected grids."""
    dr, dc = abs(a[0] - b[0]), abs(a[1] - b[1])
    return (dr + dc) + (SQRT2 - 2.0) * min(dr, dc)


class GridPlanner:
    """A* over one fixed obstacle mask, with each free cell's legal moves precomputed (flat
    indices), so repeated plans on the same map skip the per-step bounds and corner checks."""

    def __init__(self, blocked: np.ndarray):
        self.blocked = np.asarray(blocked, dtype=bool)
        H, W = self.shape = self.blocked.shape
        b = self.blocked
        free = ~b
        nbrs: list[list[tuple[int, float]]] = [[] for _ in range(H * W)]
        pad = np.pad(free, 1, constant_values=False)
        for dr, dc, cost in MOVES:
            ok = free & pad[1 + dr:1 + dr + H, 1 + dc:1 + dc + W]
            if dr and dc:  # no squeezing between two diagonal obstacles
                ok &= pad[1 + dr:1 + dr + H, 1:1 + W] & pad[1:1 + H, 1 + dc:1 + dc + W]
            step = dr * W + dc
            for i in np.flatnonzero(ok).tolist():
                nbrs[i].append((i + step, cost))
        self.nbrs = nbrs

    def plan(self, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]] | None:
        """Shortest path of cells from ``start`` to ``goal`` (both included), or None."""
        H, W = self.shape
        for name, (r, c) in (("start", start), ("goal", goal)):
            if not (0 <= r < H and 0 <= c < W):
                raise ValueError(f"{name} {(r, c)} lies outside the {H}x{W} grid")
        if self.blocked[start] or self.blocked[goal]:
            return None
        if start == goal:
            return [start]
        s, g = start[0] * W + start[1], goal[0] * W + goal[1]
        gr, gcol = goal
        k = SQRT2 - 2.0
        best = {s: 0.0}
        parent: dict[int, int] = {}
        closed = bytearray(H * W)
        nbrs = self.nbrs
        heap = [(octile(start, goal), 0.0, s)]
        pop, push = heapq.heappop, heapq.heappush
        while heap:
            _, gc, cur = pop(heap)
            if closed[cur]:
                continue
            if cur == g:
                path = [cur]
                while cur in parent:
                    cur = parent[cur]
                    path.append(cur)
                return [divmod(i, W) for i in reversed(path)]
            closed[cur] = 1
            for nb, cost in nbrs[cur]:
                if closed[nb]:
                    continue
                ng = gc + cost
                if ng < best.get(nb, math.inf):
                    best[nb] = ng
                    parent[nb] = cur
                    r, c = divmod(nb, W)
                    dr, dc = abs(r - gr), abs(c - gcol)
                    push(heap, (ng + dr + dc + k * (dr if dr < dc else dc), ng, nb))
        return None


def astar(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[tuple[int, int]] | None:
    """Shortest path of cells from ``start`` to ``goal`` (both included), or None."""
    return GridPlanner(blocked).plan(start, goal)


def path_length(path: list[tuple[int, int]]) -> float:
    return sum(math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in zip(path, path[1:]))
