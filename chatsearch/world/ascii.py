"""Small maps written as ASCII art, for tests and examples (one character = one cell).

    A A . B        letters: building cells (same letter = same building, its footprint the
    A A . B                 union of the cells); '.' free; '=' road (a footpath-width centre
    = = = =                 line along a row's '=' cells); 'e' an entrance cell, attached to the
    . e . .                 building of an orthogonal neighbour (its point on the shared edge)

The top row is north. Buildings are numbered by the usual reading order (``number_buildings``)
and keep their letter as ``name`` ("A"), so tests can refer to either.
"""

from __future__ import annotations

import shapely
from shapely.geometry import LineString, box

from chatsearch.errors import InvalidInput
from chatsearch.world.osm import assemble_map
from chatsearch.world.types import Map


def parse_ascii_map(text: str, cell: float = 1.0, name: str = "ascii") -> Map:
    """A ``Map`` from ASCII art; rejects ragged rows and unknown characters."""
    rows = [ln.split() for ln in text.strip("\n").splitlines() if ln.strip()]
    if not rows:
        raise InvalidInput("ASCII map is empty")
    width = len(rows[0])
    for k, r in enumerate(rows):
        if len(r) != width:
            raise InvalidInput(f"ASCII map row {k + 1} has {len(r)} cells, row 1 has {width}; rows must be equal")
    H = len(rows)
    cells: dict[str, list] = {}
    ents, road_cells = [], []
    for k, r in enumerate(rows):
        i = H - 1 - k  # row index from the south
        for j, ch in enumerate(r):
            if len(ch) != 1 or not (ch.isalpha() and ch.isupper() or ch in ".=e"):
                raise InvalidInput(f"ASCII map row {k + 1}: unknown cell {ch!r}; use A-Z, '.', '=', 'e'")
            if ch.isupper():
                cells.setdefault(ch, []).append(box(j * cell, i * cell, (j + 1) * cell, (i + 1) * cell))
            elif ch == "e":
                ents.append((i, j))
            elif ch == "=":
                road_cells.append((i, j))
    if not cells:
        raise InvalidInput("ASCII map has no buildings (use capital letters for building cells)")
    grid = {(H - 1 - k, j): ch for k, r in enumerate(rows) for j, ch in enumerate(r)}
    entrance_pts = []
    for i, j in ents:
        for di, dj in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            if grid.get((i + di, j + dj), ".").isupper():
                cx, cy = (j + 0.5) * cell, (i + 0.5) * cell
                entrance_pts.append((cx + dj * cell / 2, cy + di * cell / 2))
                break
    letters = sorted(cells)
    footprints = [shapely.union_all(cells[L]) for L in letters]
    roads = []
    for i in sorted({i for i, _ in road_cells}):
        js = sorted(j for ii, j in road_cells if ii == i)
        if len(js) > 1:
            y = (i + 0.5) * cell
            roads.append(("path", None, LineString([(js[0] * cell, y), ((js[-1] + 1) * cell, y)])))
    return assemble_map(name, (0.0, 0.0, width * cell, H * cell), footprints,
                        [(None, L) for L in letters], entrance_pts, roads)
