"""``chatsearch maps list|show``: the bundled regions."""

from __future__ import annotations

import json

from chatsearch.errors import ChatsearchError


def _maps_list(args) -> int:
    from chatsearch.world.regions import DEFAULT_MAP, list_regions, load_region

    rows = []
    for name in list_regions():
        m = load_region(name)
        rows.append({"name": name, "width_m": round(m.width, 1), "height_m": round(m.height, 1),
                     "buildings": len(m.buildings), "entrances": len(m.entrances), "roads": len(m.roads),
                     "default": name == DEFAULT_MAP})
    if args.json:
        print(json.dumps({"n": len(rows), "default": DEFAULT_MAP, "maps": rows}))
        return 0
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"{len(rows)} bundled regions (real OpenStreetMap data, ODbL)")
    for col in ("name", "size", "buildings", "entrances", "roads"):
        t.add_column(col, justify="left" if col == "name" else "right")
    for r in rows:
        mark = " (default)" if r["default"] else ""
        t.add_row(r["name"] + mark, f"{r['width_m']:.0f} x {r['height_m']:.0f} m", str(r["buildings"]),
                  str(r["entrances"]), str(r["roads"]))
    Console().print(t)
    return 0


def _maps_show(args) -> int:
    from rich.console import Console

    from chatsearch.ui.mapview import MapView
    from chatsearch.world.regions import load_map

    m = load_map(args.map)
    if args.width is not None and args.width < 8:
        raise ChatsearchError(f"--width {args.width} is too narrow; give at least 8 columns")
    Console().print(MapView(m, max_width=args.width))
    return 0


def add(sub) -> None:
    from chatsearch.cli._common import ArgParser

    maps = sub.add_parser("maps", help="list the bundled maps or draw one")
    msub = maps.add_subparsers(dest="maps_command", parser_class=ArgParser)
    ml = msub.add_parser("list", help="the bundled regions: name, size, buildings")
    ml.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ml.set_defaults(func=_maps_list)
    ms = msub.add_parser("show", help="draw a map in the terminal")
    ms.add_argument("map", nargs="?", default=None,
                    help="bundled region name or a .geojson/.osm/.osm.pbf file (default: the default region)")
    ms.add_argument("--width", type=int, default=None, help="at most this many columns (default: terminal width)")
    ms.set_defaults(func=_maps_show)
    maps.set_defaults(func=_maps_list, json=False)
