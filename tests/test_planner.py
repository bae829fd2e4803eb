import math

import numpy as np
import pytest

from chatsearch.sim.planner import MOVES, astar, path_length


def dijkstra_cost(blocked, start, goal):
    """Slow reference: Dijkstra by repeated relaxation over every cell."""
    H, W = blocked.shape
    dist = np.full((H, W), np.inf)
    dist[start] = 0.0
    changed = True
    while changed:
        changed = False
        for r in range(H):
            for c in range(W):
                if blocked[r, c] or not np.isfinite(dist[r, c]):
                    continue
                for dr, dc, cost in MOVES:
                    nr, nc = r + dr, c + dc
                    if 0 <= nr < H and 0 <= nc < W and not blocked[nr, nc]:
                        if dr and dc and (blocked[r + dr, c] or blocked[r, c + dc]):
                            continue
                        if dist[r, c] + cost < dist[nr, nc] - 1e-12:
                            dist[nr, nc] = dist[r, c] + cost
                            changed = True
    return dist[goal]


def grid(text):
    return np.array([[ch == "#" for ch in row.split()] for row in text.strip().splitlines()])


MAZE = grid("""
. . . . . . .
. # # # # # .
. # . . . # .
. # . # . # .
. . . # . . .
""")


def test_shortest_and_valid():
    path = astar(MAZE, (2, 2), (0, 6))
    assert path[0] == (2, 2) and path[-1] == (0, 6)
    assert all(not MAZE[p] for p in path)
    assert all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) == 1 for a, b in zip(path, path[1:]))
    assert path_length(path) == pytest.approx(dijkstra_cost(MAZE, (2, 2), (0, 6)))


@pytest.mark.parametrize("seed", range(8))
def test_matches_dijkstra_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    b = rng.random((9, 11)) < 0.3
    free = np.argwhere(~b)
    s, g = map(tuple, free[rng.choice(len(free), 2, replace=False)])
    path = astar(b, s, g)
    ref = dijkstra_cost(b, s, g)
    if math.isinf(ref):
        assert path is None
    else:
        assert path_length(path) == pytest.approx(ref)


def test_unreachable_and_blocked_goal_give_none():
    walled = grid("""
. . # . .
. . # . .
. . # . .
""")
    assert astar(walled, (0, 0), (0, 4)) is None
    assert astar(MAZE, (0, 0), (1, 1)) is None  # the goal is a building
    assert astar(MAZE, (0, 0), (0, 0)) == [(0, 0)]
    with pytest.raises(ValueError, match="outside"):
        astar(MAZE, (0, 0), (9, 9))


def test_no_corner_cutting():
    b = grid("""
. #
# .
""")
    assert astar(b, (0, 0), (1, 1)) is None
