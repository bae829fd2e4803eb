"""The chat's screen: the robot's belief as a heatmap with the robot, its path, the most likely
cell and the numbered cameras drawn on it, beside a panel of what the session knows, in words.

``SearchScreen`` prints as one rich renderable (scripted chats, ``/map``): wide terminals
(>= 100 columns) get the panel on the right, narrow ones below the map. The full-screen console
(``ui/console.py``) takes its parts apart: ``map_view`` fitted to a box, ``panel_lines`` and
``legend_lines``. It reads only what a ``SearchSession`` (or a ``console.Snapshot`` of one) has.
"""

from __future__ import annotations

from rich.console import Console, ConsoleOptions, Group, RenderResult
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

import numpy as np

from chatsearch.agent.answers import camera_facts
from chatsearch.ui.mapview import MapView
from chatsearch.ui.words import Describer, camera_feed

PANEL_WIDTH = 38
ROBOT, PATH, MAP_EST, TARGET = "R", "·", "X", "B"
CAMERA_COLOUR = "#00d7ff"
ROBOT_STYLE = ("#000000", "#00ff5f")    # (foreground, background)
TARGET_STYLE = ("#000000", "#ffffff")
MAP_EST_STYLE = ("#ffffff", "#000000")
PATH_COLOUR = "#5fff87"


def _plain(console: Console) -> bool:
    return console.no_color or console.color_system is None or not console.encoding.lower().startswith("utf")


NUMBERED_FROM = 60  # map columns from which every camera shows its number (narrower: only those that see)


def camera_label(k: int, console: Console, sees: bool = False, numbered: bool = True) -> str:
    """Colour: the camera's number (``c`` on a narrow map); no colour: ``c``; ``C12`` (no colour)
    or ``12`` for camera 12 when it sees the bag."""
    if console.no_color or console.color_system is None:
        return f"C{k}" if sees else "c"
    return str(k) if numbered or sees else "c"


def mark_legend(console: Console, numbered: bool = True) -> str:
    if _plain(console):
        return (f"{ROBOT} robot   o planned path   {MAP_EST} most likely cell   c security camera "
                "(' marks what the cameras see)   C12 camera 12, which sees the bag   "
                f"{TARGET} the bag, where a camera sees it")
    cams = "12 camera 12" if numbered else "c camera"
    return (f"{ROBOT} robot   {PATH} planned path   {MAP_EST} most likely cell   {cams} (cyan; tinted: what "
            f"it sees; inverse: a camera that sees the bag)   {TARGET} the bag, where a camera sees it")


def compact_legend(console: Console, numbered: bool = True) -> list[Text]:
    """The console's legend: every colour and mark of the map, in few lines."""
    from rich.style import Style

    from chatsearch.ui.mapview import (HEAT_ENTRANCE_COLOUR, HEAT_GLYPHS, OUTLINE_COLOUR, ROAD_TINT, _tint,
                                       heat_colour)

    if _plain(console):
        return [Text(f"legend: '{HEAT_GLYPHS}' belief low..high  # building (number = id)  e entrance  "
                     "' camera view"),
                Text(f"{ROBOT} robot  o path  {MAP_EST} most likely  c camera  C12 camera 12 sees the bag  "
                     f"{TARGET} bag")]
    t = Text("legend: ")
    for v in np.linspace(0, 1, 8):
        t.append(" ", Style(bgcolor=heat_colour(v)))
    t.append(" belief low..high (flat: dark)  ")
    t.append("  ", Style(bgcolor=OUTLINE_COLOUR)).append(" building (id)  ")
    t.append("  ", Style(bgcolor=HEAT_ENTRANCE_COLOUR)).append(" entrance  ")
    t.append(" ", Style(bgcolor=_tint(heat_colour(0.0), ROAD_TINT, 0.45)))
    t.append(" ", Style(bgcolor=_tint(heat_colour(1.0), ROAD_TINT, 0.45))).append(" road  ")
    t.append(" ", Style(bgcolor=_tint(heat_colour(0.0))))
    t.append(" ", Style(bgcolor=_tint(heat_colour(1.0)))).append(" camera view")
    m = Text()
    m.append(ROBOT, Style(color=ROBOT_STYLE[0], bgcolor=ROBOT_STYLE[1], bold=True)).append(" robot  ")
    m.append(PATH, Style(color=PATH_COLOUR, bold=True)).append(" path  ")
    m.append(MAP_EST, Style(color=MAP_EST_STYLE[0], bgcolor=MAP_EST_STYLE[1], bold=True)).append(" most likely  ")
    m.append("12" if numbered else "c", Style(color=CAMERA_COLOUR, bgcolor="#000000", bold=True))
    m.append(" camera" + (" 12" if numbered else "") + "  ")
    m.append("12", Style(color="#000000", bgcolor=CAMERA_COLOUR, bold=True)).append(" sees the bag  ")
    m.append(TARGET, Style(color=TARGET_STYLE[0], bgcolor=TARGET_STYLE[1], bold=True)).append(" the bag")
    return [t, m]


def belief_floor(s) -> float:
    """The heat drawn at full heat is at least 10 x the flat belief: a flat belief stays dark."""
    return 10.0 / max(1, int(s.world.reachable.sum()))


class SearchScreen:
    """rich renderable of a ``SearchSession``; ``heat`` (and ``caption``) replace the belief,
    e.g. for ``/why`` (the likelihood of the last sentence)."""

    def __init__(self, session, heat=None, caption: str | None = None, status: str | None = None,
                 feed: list[str] | None = None, describer: Describer | None = None, highlight: str | None = None):
        self.s, self.heat, self.caption, self.status = session, heat, caption, status
        self.highlight = highlight  # a landmark id drawn in white (``MapView``)
        self.feed = camera_feed(session) if feed is None else feed
        self.describer = describer

    def map_view(self, console: Console, width: int, max_rows: int | None = None, legend: bool = True) -> MapView:
        s = self.s
        w = s.world
        g = w.grid
        marks = []
        seeing = s.cameras_seeing_target()
        plain = _plain(console)
        numbered = min(width, int(2 * max_rows * w.map.width / w.map.height) if max_rows else width) >= NUMBERED_FROM
        for k, cam in enumerate(s.scenario.cameras, 1):
            text = camera_label(k, console, k in seeing, numbered)
            if k in seeing:
                marks.append((cam.x, cam.y, text, "#000000", CAMERA_COLOUR))
            else:
                marks.append((cam.x, cam.y, text, CAMERA_COLOUR, "#000000"))
        dot = "o" if plain else PATH
        for r, c in s.planned_path()[::2]:
            x, y = g.cell_to_world(r, c)
            marks.append((float(x), float(y), dot, PATH_COLOUR))
        if seeing:
            marks.append((*s.scenario.target, TARGET, *TARGET_STYLE))
        if self.heat is None and not self.flat():
            marks.append((*s.map_estimate(), MAP_EST, *MAP_EST_STYLE))
        marks.append((*s.robot_xy(), ROBOT, *ROBOT_STYLE))
        shade = None
        if w.camera_views:
            import numpy as np

            shade = np.logical_or.reduce(w.camera_views)
        heat = s.belief.posterior if self.heat is None else self.heat
        label = ("belief, low to high (flat: dark)" if self.heat is None else "likelihood 0 .. 1")
        return MapView(w.map, max_width=width, title=False, heat=heat, heat_grid=g,
                       heat_max=None if self.heat is None else 1.0, marks=marks, shade=shade, highlight=self.highlight,
                       legend_extra=mark_legend(console, numbered), caption=self.caption, max_rows=max_rows,
                       legend=legend, heat_floor=belief_floor(s) if self.heat is None else 0.0, heat_label=label)

    def flat(self) -> bool:
        return (self.describer or Describer(self.s.world)).is_flat(self.s.belief.posterior)

    def belief_words(self) -> list[str]:
        s = self.s
        if getattr(s, "summary", None) is not None:  # a snapshot carries its words
            return list(s.summary)
        d = self.describer or Describer(s.world)
        return d.belief(s.belief.posterior, s.places())

    def panel_lines(self, compact: bool = False) -> list[Text]:
        """What the session knows, most important first (``compact``: fewer lines, for the console)."""
        s = self.s
        out = [Text.assemble(("map ", "bold"), s.world.map.name, ("  step ", "bold"), f"{s.step}",
                             ("  FOUND" if s.found else "", "bold green"))]
        if compact:
            out[0].append_text(Text.assemble(("  sentences ", "bold"), f"{len(s.sentences)} fused of {s.said} typed"))
        else:
            out.append(Text.assemble(("sentences ", "bold"), f"{len(s.sentences)} fused of {s.said} typed"))
        for k, line in enumerate(self.belief_words()):
            out.append(Text(line, style="bold yellow" if k == 0 else ""))
        if s.last is not None:
            out.append(Text("last: ", style="bold").append(s.last.text[:200]))
            for o in s.last.observations:
                out.append(Text(f"  {'NOT ' if o.negated else ''}{o.relation} {o.landmark} ({o.target})",
                                style="green" if s.last.fused else "yellow"))
            for fact in camera_facts(s.last, s.target):
                out.append(Text(f"  {fact}", style="green" if s.last.fused else "yellow"))
            if s.last.error:
                out.append(Text(f"  ! {s.last.error}", style="red"))
        for line in self.feed:
            out.append(Text(line, style="cyan"))
        out.append(Text.assemble(("parser ", "bold"), getattr(s.parser, "name", "?"), ("  grounder ", "bold"),
                                 getattr(s.grounder, "name", "?")))
        if self.status:
            out.append(Text(self.status, style="bold"))
        return out

    def panel(self) -> Panel:
        return Panel(Group(*self.panel_lines()), title="chatsearch", width=PANEL_WIDTH)

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        width = options.max_width
        if width >= 100:
            grid = Table.grid(padding=(0, 1))
            grid.add_column()
            grid.add_column(width=PANEL_WIDTH)
            grid.add_row(self.map_view(console, width - PANEL_WIDTH - 1), self.panel())
            yield grid
        else:
            yield self.map_view(console, width)
            yield self.panel()
