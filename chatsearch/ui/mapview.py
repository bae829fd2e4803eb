"""rich renderable of a ``Map``: buildings (numbered on their footprints), roads, entrances and,
with ``landmarks=True``, street names along (or beside) their streets and places as lettered
markers explained by the legend.

Colour terminals get two map rows per character row (the upper half block ``▀`` carries the
north row as foreground, the south row as background), so cells stay square. Without colour
(``NO_COLOR`` or a dumb terminal) each character shows the most important thing in its two
rows as a glyph, explained by the legend.

On a heatmap the heat ramp (black, red, orange, yellow) is used by nothing else: building
outlines are one blue, entrances magenta, roads grey the heat under them and camera views tint
it cyan, and the legend shows each of them. The highlighted landmark is white: a building's
outline, a street's centre line, the point of an intersection or place.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import shapely
from rich.console import Console, ConsoleOptions, RenderResult
from rich.style import Style
from rich.text import Text

from chatsearch.world.raster import building_index, static_layers
from chatsearch.world.types import Grid, Map

EMPTY, ROAD, BUILDING, ENTRANCE, LANDMARK = 0, 1, 2, 3, 4
GLYPHS = {EMPTY: " ", ROAD: ".", BUILDING: "#", ENTRANCE: "e", LANDMARK: "o"}
HIGHLIGHT_COLOUR = "#ffffff"
STREET_GLYPH = "="  # a highlighted street's centre line without colour (a point is "o")
BG = "#1c1c1c"
ROAD_COLOUR = "#6c6c6c"
ENTRANCE_COLOUR = "#ffd700"
ROAD_TINT = (128, 128, 128)
BUILDING_COLOURS = ("#5f87af", "#5faf87", "#af875f", "#875faf", "#af5f5f", "#5fafaf")


#: heat ramp (low -> high) for colour terminals: black, dark red, red, orange, yellow; no outline,
#: entrance, road or camera colour of a heatmap is on it
HEAT_ANCHORS = np.array([[14, 14, 14], [96, 16, 20], [190, 30, 30], [250, 128, 20], [255, 232, 96]], float)
OUTLINE_COLOUR = "#5f87ff"     # building outlines on a heatmap
HEAT_ENTRANCE_COLOUR = "#ff5fff"  # entrances on a heatmap
CAMERA_TINT = (90, 200, 220)
HEAT_GLYPHS = " .,:;+*%@"
STREET_LABEL_COLOUR = "#d7d7ff"
PLACE_COLOUR = "#ff5faf"


def place_key(k: int) -> str:
    """The marker of the ``k``-th place: ``*A`` .. ``*Z``, then ``*AA`` ..."""
    s = ""
    k += 1
    while k:
        k, r = divmod(k - 1, 26)
        s = chr(65 + r) + s
    return "*" + s


@lru_cache(maxsize=4096)
def _tint(hex_colour: str, towards=CAMERA_TINT, share: float = 0.35) -> str:
    """``hex_colour`` mixed ``share`` of the way to a cyan tint (camera cones)."""
    rgb = [int(hex_colour[k:k + 2], 16) for k in (1, 3, 5)]
    return "#%02x%02x%02x" % tuple(int(round(a + share * (b - a))) for a, b in zip(rgb, towards))


def heat_colour(v: float) -> str:
    """Hex colour for a heat value in [0, 1]."""
    v = float(np.clip(v, 0.0, 1.0)) * (len(HEAT_ANCHORS) - 1)
    k = min(int(v), len(HEAT_ANCHORS) - 2)
    c = HEAT_ANCHORS[k] + (v - k) * (HEAT_ANCHORS[k + 1] - HEAT_ANCHORS[k])
    return "#%02x%02x%02x" % tuple(int(round(x)) for x in c)


HEAT_LUT = [heat_colour(k / 255.0) for k in range(256)]  # heat quantised to 256 levels for drawing
ROAD_LUT = [_tint(c, ROAD_TINT, 0.45) for c in HEAT_LUT]  # a road greys the heat under it


@lru_cache(maxsize=65536)
def _style(fg: str | None, bg: str | None, bold: bool) -> Style:
    return Style(color=fg, bgcolor=bg, bold=bold)


class MapView:
    """Render ``m`` fitted to the console width (at most ``max_width`` columns and, when given,
    ``max_rows`` character rows: the map keeps its aspect and fits both).

    With ``heat`` (an [H, W] array on ``heat_grid``, row 0 south) the map becomes a heatmap:
    every cell shows its value scaled by ``heat_max`` (default the larger of the array's maximum
    and ``heat_floor``, so a flat belief is drawn flat and dark, not at full heat), buildings are
    drawn as outlines with their numbers, ``highlight`` (a landmark id: a building's outline,
    a street's centre line, an intersection's or place's point) in white."""

    def __init__(self, m: Map, max_width: int | None = None, title: bool = True, heat: np.ndarray | None = None,
                 heat_grid: Grid | None = None, heat_max: float | None = None, highlight: str | None = None,
                 caption: str | None = None, marks: list[tuple] | None = None,
                 shade: np.ndarray | None = None, legend_extra: str | None = None, max_rows: int | None = None,
                 legend: bool = True, heat_floor: float = 0.0, heat_label: str | None = None,
                 landmarks: bool = False):
        """``marks``: (x, y, text, colour[, background]) drawn over the map in order (later ones on
        top), the text from the mark's column to the east; ``shade``: a bool mask on ``heat_grid``
        (e.g. camera cones) tinted on colour terminals; ``legend_extra``: a line appended to the
        legend (what the marks mean); ``legend=False`` leaves the legend out (``legend_lines``
        gives it apart); ``heat_label``: what the heat ramp means (default its value range);
        ``landmarks``: label the streets and mark the places (``landmark_cells``)."""
        self.marks, self.shade, self.legend_extra = marks or [], shade, legend_extra
        self.map, self.max_width, self.title, self.max_rows = m, max_width, title, max_rows
        self.heat, self.heat_grid, self.heat_max, self.heat_floor = heat, heat_grid, heat_max, heat_floor
        self.highlight, self.caption, self.legend, self.heat_label = highlight, caption, legend, heat_label
        self.landmarks = landmarks
        self._unlabelled: list[str] = []  # streets the last drawing found no room to name
        if heat is not None and (heat_grid is None or heat.shape != heat_grid.shape):
            raise ValueError("heat needs the grid it lives on (same shape)")

    def heat_top(self) -> float:
        """The heat value drawn at full heat."""
        if self.heat_max:
            return float(self.heat_max)
        return max(float(np.max(self.heat)), float(self.heat_floor)) or 1.0

    def sampled_heat(self, grid: Grid) -> np.ndarray | None:
        """The heat resampled (nearest cell) onto the display grid, scaled to [0, 1]."""
        if self.heat is None:
            return None
        X, Y = grid.centers()
        r, c = self.heat_grid.world_to_cell(X, Y)
        r = np.clip(r, 0, self.heat_grid.shape[0] - 1)
        c = np.clip(c, 0, self.heat_grid.shape[1] - 1)
        return np.clip(self.heat[r, c] / self.heat_top(), 0.0, 1.0)

    def sampled_shade(self, grid: Grid) -> np.ndarray | None:
        if self.shade is None or self.heat_grid is None:
            return None
        X, Y = grid.centers()
        r, c = self.heat_grid.world_to_cell(X, Y)
        ok = (r >= 0) & (r < self.heat_grid.shape[0]) & (c >= 0) & (c < self.heat_grid.shape[1])
        return ok & self.shade[np.clip(r, 0, self.heat_grid.shape[0] - 1), np.clip(c, 0, self.heat_grid.shape[1] - 1)]

    def mark_cells(self, grid: Grid, rows: int) -> dict[tuple[int, int], tuple[str, str, str | None]]:
        """(character row, column) -> (character, colour, background or None) for the marks
        inside the map; a longer text runs east from its mark (cut at the map's edge)."""
        out = {}
        for mk in self.marks:
            x, y, text, colour = mk[:4]
            bg = mk[4] if len(mk) > 4 else None
            r, c = grid.world_to_cell(x, y)
            if 0 <= r < grid.shape[0] and 0 <= c < grid.shape[1]:
                c0 = min(int(c), grid.shape[1] - len(text))
                for k, ch in enumerate(text):
                    if c0 + k >= 0:
                        out[(rows - 1 - int(r) // 2, c0 + k)] = (ch, colour, bg)
        return out

    def layout(self, cols: int) -> tuple[Grid, int]:
        """The display grid for ``cols`` character columns (fewer when ``max_rows`` would be
        exceeded), and the number of character rows."""
        m = self.map
        cols = max(8, cols)
        if self.max_rows:
            cols = max(8, min(cols, int(2 * self.max_rows * m.width / m.height)))
        cell = m.width / cols
        rows_cells = int(math.ceil(m.height / cell - 1e-9))
        rows_cells += rows_cells % 2
        return Grid((m.bounds[0], m.bounds[1]), cell, (rows_cells, cols)), rows_cells // 2

    def classes(self, grid: Grid) -> tuple[np.ndarray, np.ndarray]:
        """(class per cell, building index per cell), both [H, W] with row 0 = south.
        With heat, only building outlines (cells with a non-building 4-neighbour) count."""
        idx = building_index(self.map, grid)
        ent, road = static_layers(self.map, grid)
        cls = np.zeros(grid.shape, dtype=np.int8)
        if self.heat is None:
            cls[road > 0] = ROAD
            cls[idx > 0] = BUILDING
            cls[ent > 0] = ENTRANCE
            return cls, idx
        b = idx > 0
        pad = np.pad(b, 1, constant_values=False)
        interior = pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
        cls[road > 0] = ROAD  # drawn as a grey tint of the heat (colour only)
        cls[b & ~interior] = BUILDING
        cls[ent > 0] = ENTRANCE
        return cls, idx

    def _highlighted(self):
        """The highlighted landmark when it is not a building (drawn as ``LANDMARK`` cells), else None."""
        if not self.highlight or any(b.id == self.highlight for b in self.map.buildings):
            return None
        return self.map.landmark(self.highlight)

    def highlight_mask(self, grid: Grid) -> np.ndarray | None:
        """bool [H, W]: the display cells on a highlighted street's centre line (every cell it
        crosses) or within a cell of an intersection's or place's point(s); None for a building."""
        lm = self._highlighted()
        if lm is None:
            return None
        X, Y = grid.centers()
        d = shapely.distance(lm.geometry, shapely.points(X.ravel(), Y.ravel())).reshape(grid.shape)
        return d <= grid.cell * (0.71 if lm.kind == "street" else 1.0)

    def labels(self, grid: Grid, rows: int) -> dict[tuple[int, int], str]:
        """Building numbers placed at each footprint's representative point (character coords),
        skipping any that would overwrite another label."""
        out: dict[tuple[int, int], str] = {}
        for b in self.map.buildings:
            p = shapely.point_on_surface(b.footprint)
            r, c = grid.world_to_cell(p.x, p.y)
            crow = rows - 1 - r // 2
            text = str(b.number)
            c0 = min(max(0, c - len(text) // 2), grid.shape[1] - len(text))
            spots = [(crow, c0 + k) for k in range(len(text))]
            if any(s in out or (s[0], s[1] - 1) in out or (s[0], s[1] + 1) in out for s in spots):
                continue
            for s, ch in zip(spots, text):
                out[s] = ch
        return out

    def landmark_cells(self, grid: Grid, rows: int, taken, cls: np.ndarray
                       ) -> tuple[dict[tuple[int, int], tuple[str, str, None]], list[str]]:
        """Place markers (``place_key``, at each point of a place) and street names, on character
        cells clear of ``taken`` (the building numbers) and of each other, names off buildings
        (``cls``, the display classes): a name runs along its street where it runs more east-west;
        beside it (east, else west), else down along it, where more north-south; tried at the
        middle of its longest stretch, then further along. Returns the cells and the streets that
        found no room."""
        out: dict[tuple[int, int], tuple[str, str, None]] = {}
        busy = set(taken)
        W = grid.shape[1]
        H = cls.shape[0]
        on_building = (cls[H - 1::-2] == BUILDING) | (cls[H - 2::-2] == BUILDING)  # [rows, W], row 0 north

        def at(x: float, y: float) -> tuple[int, int]:
            r, c = grid.world_to_cell(x, y)
            return rows - 1 - r // 2, c

        def put(spots, text, colour, avoid: bool = True) -> bool:
            if not all(0 <= r < rows and 0 <= c < W and not busy & {(r, c - 1), (r, c), (r, c + 1)}
                       and not (avoid and on_building[r, c]) for r, c in spots):
                return False
            for sp, ch in zip(spots, text):
                out[sp] = (ch, colour, None)
            busy.update(spots)
            return True

        for k, p in enumerate(self.map.places):
            key = place_key(k)
            for g in shapely.get_parts(p.geometry):
                r, c = at(g.x, g.y)
                put([(r, c + i) for i in range(len(key))], key, PLACE_COLOUR, avoid=False)
        unlabelled = []
        for st in sorted(self.map.streets, key=lambda s: (-s.geometry.length, s.name)):
            line = max(shapely.get_parts(st.geometry), key=lambda g: g.length)
            n, off = len(st.name), int(math.ceil(st.width / 2 / grid.cell)) + 1
            for f in (0.5, 0.35, 0.65, 0.2, 0.8):
                (x0, y0), (x1, y1) = [line.interpolate(min(max(f + d, 0), 1), normalized=True).coords[0]
                                      for d in (-0.05, 0.05)]
                r, c = at(*line.interpolate(f, normalized=True).coords[0])
                if abs(x1 - x0) >= abs(y1 - y0) / 2:  # a character is two map rows tall
                    tries = [[(r, c - n // 2 + i) for i in range(n)]]
                else:
                    tries = [[(r, c + off + i) for i in range(n)], [(r, c - off - n + 1 + i) for i in range(n)],
                             [(r - n // 2 + i, c) for i in range(n)]]
                if any(put(spots, st.name, STREET_LABEL_COLOUR) for spots in tries):
                    break
            else:
                unlabelled.append(st.name)
        return out, unlabelled

    def cells(self, cols: int, colour: bool) -> list[list[tuple[str, str | None, str | None, bool]]]:
        """The map as character rows of (character, foreground, background, bold); colours are
        hex strings (None without colour). ``__rich_console__`` and the full-screen console
        (``ui/console.py``) both draw from it."""
        grid, rows = self.layout(cols)
        cls, idx = self.classes(grid)
        on_landmark = self.highlight_mask(grid)
        if on_landmark is not None:
            cls[on_landmark] = LANDMARK
        hl_glyph = STREET_GLYPH if on_landmark is not None and self._highlighted().kind == "street" else GLYPHS[LANDMARK]
        heat = self.sampled_heat(grid)
        labels = self.labels(grid, rows)
        marks = self.mark_cells(grid, rows)
        if self.landmarks:
            named, self._unlabelled = self.landmark_cells(grid, rows, labels, cls)
            marks = {**named, **marks}
        shade = self.sampled_shade(grid)
        hl = None
        if self.highlight and on_landmark is None:
            hl = 1 + next(i for i, b in enumerate(self.map.buildings) if b.id == self.highlight)
        cgrid = self._colour_grid(cls, idx, heat, shade, hl) if colour else None
        out = []
        H = grid.shape[0]
        for r in range(rows):
            north, south = H - 1 - 2 * r, H - 2 - 2 * r
            line = []
            for c in range(grid.shape[1]):
                label = labels.get((r, c))
                mark = marks.get((r, c))
                if colour:
                    tcol, bcol = cgrid[north, c], cgrid[south, c]
                    if mark:
                        line.append((mark[0], mark[1], mark[2] or bcol, True))
                    elif label:
                        line.append((label, "#ffffff", tcol if cls[north, c] == BUILDING else bcol, True))
                    else:
                        line.append(("▀", tcol, bcol, False))
                    continue
                top, bot = int(cls[north, c]), int(cls[south, c])
                if mark:
                    ch = mark[0]
                elif LANDMARK in (top, bot) and not label:
                    ch = hl_glyph
                elif heat is not None:
                    if label or max(top, bot) == BUILDING:
                        ch = label or "#"
                    elif ENTRANCE in (top, bot):
                        ch = "e"
                    else:
                        v = max(heat[north, c], heat[south, c])
                        k = min(int(v * len(HEAT_GLYPHS)), len(HEAT_GLYPHS) - 1)
                        seen = shade is not None and (shade[north, c] or shade[south, c])
                        ch = "'" if seen and k <= 1 else HEAT_GLYPHS[k]
                else:
                    ch = label or GLYPHS[max(top, bot)]
                line.append((ch, None, None, False))
            out.append(line)
        return out

    def _colour_grid(self, cls, idx, heat, shade, hl) -> np.ndarray:
        """Each display cell's colour (hex strings, [H, W]), as ``_colour`` and ``_tint`` say."""
        if heat is not None:
            k = (heat * 255.0 + 0.5).astype(np.int64)
            base = np.array(HEAT_LUT, dtype=object)[k]
            road = np.array(ROAD_LUT, dtype=object)[k]
            out = np.where(cls == ROAD, road, base)
            out = np.where(cls == ENTRANCE, HEAT_ENTRANCE_COLOUR, out)
            out = np.where(cls == BUILDING, OUTLINE_COLOUR, out)
        else:
            bcol = np.array(BUILDING_COLOURS, dtype=object)[(np.maximum(idx, 1) - 1) % len(BUILDING_COLOURS)]
            out = np.full(cls.shape, BG, dtype=object)
            out = np.where(cls == ROAD, ROAD_COLOUR, out)
            out = np.where(cls == BUILDING, bcol, out)
            out = np.where(cls == ENTRANCE, ENTRANCE_COLOUR, out)
        if hl is not None:
            out = np.where((cls == BUILDING) & (idx == hl), HIGHLIGHT_COLOUR, out)
        out = np.where(cls == LANDMARK, HIGHLIGHT_COLOUR, out)
        if shade is not None:
            tint = shade & (cls != BUILDING)
            if tint.any():
                out = out.copy()
                out[tint] = [_tint(c) for c in out[tint]]
        return out

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        cols = options.max_width if self.max_width is None else min(self.max_width, options.max_width)
        colour = not console.no_color and console.color_system is not None
        if self.title:
            grid, _ = self.layout(cols)
            yield Text(f"{self.map.name}: {self.map.width:.0f} m x {self.map.height:.0f} m, "
                       f"{len(self.map.buildings)} buildings, {len(self.map.entrances)} entrances, "
                       f"{len(self.map.roads)} roads; north is up, 1 column = {grid.cell:.1f} m",
                       style="bold")
        for row in self.cells(cols, colour):
            line = Text()
            for ch, fg, bg, bold in row:
                if fg is None and bg is None:
                    line.append(ch)
                else:
                    line.append(ch, _style(fg, bg, bold))
            yield line
        if self.legend:
            yield from self.legend_lines(console)
        if self.caption:
            yield Text(self.caption)
        if self.map.attribution and self.legend:
            yield Text(self.map.attribution, style="dim")

    def legend_lines(self, console: Console) -> list[Text]:
        """The legend: every colour or glyph the map uses (and ``legend_extra``)."""
        colour = not console.no_color and console.color_system is not None
        heat = self.heat is not None
        if heat:
            what = self.heat_label or f"0 .. {self.heat_top():.3g}"
            if colour:
                legend = Text("legend: ")
                for v in np.linspace(0, 1, 10):
                    legend.append(" ", Style(bgcolor=heat_colour(v)))
                legend.append(f" {what}   ")
                legend.append("  ", Style(bgcolor=OUTLINE_COLOUR)).append(" building outline (number = id)  ")
                legend.append(" ", Style(bgcolor=_tint(heat_colour(0.0), ROAD_TINT, 0.45)))
                legend.append(" ", Style(bgcolor=_tint(heat_colour(1.0), ROAD_TINT, 0.45))).append(" road (heat greyed)  ")
                legend.append("  ", Style(bgcolor=HEAT_ENTRANCE_COLOUR)).append(" entrance")
                if self.shade is not None:
                    legend.append("  ").append(" ", Style(bgcolor=_tint(heat_colour(0.0))))
                    legend.append(" ", Style(bgcolor=_tint(heat_colour(1.0)))).append(" camera view (heat tinted)")
            else:
                legend = Text(f"legend: '{HEAT_GLYPHS}' = {what if self.heat_label else what + ' (low to high)'}"
                              "   # building outline (number = id)"
                              "   e entrance" + ("   ' camera view, near zero" if self.shade is not None else ""))
        elif colour:
            legend = Text("legend: ")
            legend.append("  ", Style(bgcolor=BUILDING_COLOURS[0])).append(" building (number = id)  ")
            legend.append("  ", Style(bgcolor=ROAD_COLOUR)).append(" road  ")
            legend.append("  ", Style(bgcolor=ENTRANCE_COLOUR)).append(" entrance")
        else:
            legend = Text("legend: # building (number = id)   . road   e entrance")
        lm = self._highlighted()
        if lm is not None:
            what = f"{lm.id} ({'street centre line' if lm.kind == 'street' else lm.kind})"
            if colour:
                legend.append("  ").append("  ", Style(bgcolor=HIGHLIGHT_COLOUR)).append(f" {what}")
            else:
                legend.append(f"   {STREET_GLYPH if lm.kind == 'street' else GLYPHS[LANDMARK]} {what}")
        return [legend] + self._landmark_legend(colour) + ([Text(self.legend_extra)] if self.legend_extra else [])

    def _landmark_legend(self, colour: bool) -> list[Text]:
        """With ``landmarks``: what each place marker is, and the streets left unnamed on the map."""
        if not self.landmarks:
            return []
        out = []
        if self.map.places:
            line = Text("places: ")
            for k, p in enumerate(self.map.places):
                line.append(place_key(k), Style(color=PLACE_COLOUR, bold=True) if colour else None)
                what = p.id if p.id != p.name else f"{p.name} ({p.category})"  # an id may carry the category
                line.append(f" {what}" + ("  " if k + 1 < len(self.map.places) else ""))
            out.append(line)
        if self._unlabelled:
            out.append(Text(f"streets not named on the map (no room): {', '.join(self._unlabelled)}"))
        return out
