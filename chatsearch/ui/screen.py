"""The chat's screen: the robot's belief as a heatmap with the robot, its path, the MAP
estimate and the camera cones drawn on it, beside a panel of what the session knows.

Wide terminals (>= 100 columns) get the panel on the right; narrow ones below the map.
"""

from __future__ import annotations

from rich.console import Console, ConsoleOptions, Group, RenderResult
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from chatsearch.ui.mapview import MapView

PANEL_WIDTH = 38
ROBOT, PATH, MAP_EST, TARGET, CAMERA, CAMERA_SEES = "R", "·", "X", "B", "c", "C"


def _plain(console: Console) -> bool:
    return console.no_color or console.color_system is None or not console.encoding.lower().startswith("utf")


def mark_legend(console: Console) -> str:
    path = "o" if _plain(console) else PATH
    view = "' marks what they see" if _plain(console) else "tinted: what they see"
    return (f"{ROBOT} robot   {path} planned path   {MAP_EST} most likely cell (MAP)   {CAMERA} security camera "
            f"({view})   {CAMERA_SEES} a camera that sees the bag   {TARGET} the bag, where a camera sees it")


class SearchScreen:
    """rich renderable of a ``SearchSession``; ``heat`` (and ``caption``) replace the belief,
    e.g. for ``/why`` (the likelihood of the last sentence)."""

    def __init__(self, session, heat=None, caption: str | None = None, status: str | None = None,
                 feed: list[str] | None = None):
        self.s, self.heat, self.caption, self.status, self.feed = session, heat, caption, status, feed or []

    def map_view(self, console: Console, width: int) -> MapView:
        s = self.s
        w = s.world
        g = w.grid
        marks = []
        seeing = s.cameras_seeing_target()
        for k, cam in enumerate(s.scenario.cameras, 1):
            marks.append((cam.x, cam.y, CAMERA_SEES if k in seeing else CAMERA, "#5fd7ff"))
        dot = "o" if _plain(console) else PATH
        for r, c in s.planned_path()[::2]:
            x, y = g.cell_to_world(r, c)
            marks.append((float(x), float(y), dot, "#87ff87"))
        if seeing:
            marks.append((*s.scenario.target, TARGET, "#ff3030"))
        if self.heat is None:
            marks.append((*s.map_estimate(), MAP_EST, "#ffffff"))
        marks.append((*s.robot_xy(), ROBOT, "#00ff5f"))
        shade = None
        if w.camera_views:
            import numpy as np

            shade = np.logical_or.reduce(w.camera_views)
        heat = s.belief.posterior if self.heat is None else self.heat
        return MapView(w.map, max_width=width, title=False, heat=heat, heat_grid=g,
                       heat_max=None if self.heat is None else 1.0, marks=marks, shade=shade,
                       legend_extra=mark_legend(console), caption=self.caption)

    def panel(self) -> Panel:
        s = self.s
        t = Table.grid(padding=(0, 1))
        t.add_column(style="bold", no_wrap=True)
        t.add_column()
        t.add_row("map", s.world.map.name)
        t.add_row("step", f"{s.step}" + ("  FOUND" if s.found else ""))
        t.add_row("sentences", f"{len(s.sentences)} fused of {s.said} typed")
        t.add_row("entropy", f"{s.belief.entropy():.2f} bits")
        x, y = s.map_estimate()
        t.add_row("MAP", f"({x:.0f}, {y:.0f}) m")
        t.add_row("parser", getattr(s.parser, "name", "?"))
        t.add_row("grounder", getattr(s.grounder, "name", "?"))
        body = [t]
        if s.last is not None:
            last = Text("last: ", style="bold").append(s.last.text[:200])
            body.append(last)
            for o in s.last.observations:
                body.append(Text(f"  {'NOT ' if o.negated else ''}{o.relation} {o.landmark} ({o.target})",
                                 style="green" if s.last.fused else "yellow"))
            if s.last.error:
                body.append(Text(f"  ! {s.last.error}", style="red"))
        for line in self.feed:
            body.append(Text(line, style="cyan"))
        if self.status:
            body.append(Text(self.status, style="bold"))
        return Panel(Group(*body), title="chatsearch", width=PANEL_WIDTH)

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
