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
                     "streets": len(m.streets), "intersections": len(m.intersections), "places": len(m.places),
                     "default": name == DEFAULT_MAP})
    if args.json:
        print(json.dumps({"n": len(rows), "default": DEFAULT_MAP, "maps": rows}))
        return 0
    from rich.console import Console

    con = Console()
    t = _regions_table(rows, narrow=False)
    full = con.measure(t, options=con.options.update_width(1000)).maximum
    if not con.is_terminal:  # a pipe or file gets the whole table, not one squeezed to 80 columns
        con = Console(width=max(con.width, full))
    elif full > con.width:
        t = _regions_table(rows, narrow=True)
    con.print(t)
    con.print("streets: named roads; corners: where two streets meet; places: named points of interest "
              "outside buildings (those inside are the buildings' aliases)", width=min(con.width, 100))
    return 0


#: maps list columns: row key -> (header, header in a narrow terminal)
_COLUMNS = {"buildings": ("buildings", "build-\nings"), "entrances": ("entrances", "entr-\nances"),
            "roads": ("roads", "roads"), "streets": ("streets", "streets"),
            "intersections": ("corners", "cor-\nners"), "places": ("places", "places")}


def _regions_table(rows: list[dict], narrow: bool):
    """The regions as a rich Table; ``narrow`` (a terminal narrower than the full table): two-line headers,
    no borders and, when every region has one size, that size in the title instead of a column."""
    from rich import box
    from rich.table import Table

    sizes = {f"{r['width_m']:.0f} x {r['height_m']:.0f} m" for r in rows}
    size_col = not narrow or len(sizes) > 1
    each = "" if size_col else f", each {sizes.pop()}"
    t = Table(title=f"{len(rows)} bundled regions{each} (real OpenStreetMap data, ODbL)",
              box=None if narrow else box.SIMPLE_HEAD, collapse_padding=narrow, pad_edge=not narrow)
    t.add_column("name", no_wrap=True, vertical="bottom")
    if size_col:
        t.add_column("size", justify="right", no_wrap=True, vertical="bottom")
    for wide_head, narrow_head in _COLUMNS.values():
        t.add_column(narrow_head if narrow else wide_head, justify="right", no_wrap=True, vertical="bottom")
    for r in rows:
        size = [f"{r['width_m']:.0f} x {r['height_m']:.0f} m"] if size_col else []
        t.add_row(r["name"] + (" (default)" if r["default"] else ""), *size, *(str(r[c]) for c in _COLUMNS))
    return t


def _maps_show(args) -> int:
    from rich.console import Console

    from chatsearch.ui.mapview import MapView
    from chatsearch.world.regions import load_map

    m = load_map(args.map)
    if args.width is not None and args.width < 8:
        raise ChatsearchError(f"--width {args.width} is too narrow; give at least 8 columns")
    Console().print(MapView(m, max_width=args.width, landmarks=True))
    return 0


def _maps_cut(args) -> int:
    from chatsearch.world.geojson import save_geojson
    from chatsearch.world.regions import cut_around, load_map

    at = None
    if args.at is not None:
        try:
            at = tuple(float(v) for v in args.at.split(","))
            assert len(at) == 2
        except (ValueError, AssertionError):
            raise ChatsearchError(f"--at {args.at!r}: give the centre as X,Y in metres, e.g. --at 400,650") from None
    m = load_map(args.map)
    region = cut_around(m, args.size, at=at, around=args.around, name=args.name)
    save_geojson(region, args.out)
    print(f"{region.name}: {region.width:.0f} m x {region.height:.0f} m, {len(region.buildings)} buildings, "
          f"{len(region.roads)} road segments -> {args.out} (use it with --map {args.out})")
    return 0


def add(sub) -> None:
    from chatsearch.cli._common import ArgParser

    maps = sub.add_parser("maps", help="list the bundled maps or draw one")
    msub = maps.add_subparsers(dest="maps_command", parser_class=ArgParser)
    ml = msub.add_parser("list", help="the bundled regions: name, size, buildings, streets, corners, places")
    ml.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ml.set_defaults(func=_maps_list)
    ms = msub.add_parser("show", help="draw a map in the terminal: buildings, roads, street names, places")
    ms.add_argument("map", nargs="?", default=None,
                    help="bundled region name or a .geojson/.osm/.osm.pbf file (default: the default region)")
    ms.add_argument("--width", type=int, default=None, help="at most this many columns (default: terminal width)")
    ms.set_defaults(func=_maps_show)
    mc = msub.add_parser("cut", help="cut a region of a map (e.g. of a large .osm.pbf) into a .geojson to search on")
    mc.add_argument("map", help="bundled region name or a .geojson/.osm/.osm.pbf file")
    mc.add_argument("--around", default=None, metavar="BUILDING",
                    help="centre the region on this building (building N or its OSM name; see `maps show`)")
    mc.add_argument("--at", default=None, metavar="X,Y", help="or centre it on this point, metres from the "
                    "map's south-west corner")
    mc.add_argument("--size", type=float, default=200.0, help="side of the square region in metres (default 200)")
    mc.add_argument("--name", default=None, help="the region's name (default: the map's name + '-cut')")
    mc.add_argument("--out", required=True, metavar="FILE.geojson", help="where to write the region")
    mc.set_defaults(func=_maps_cut)
    maps.set_defaults(func=_maps_list, json=False)
