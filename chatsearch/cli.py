"""The command line. The only place that prints results and sets exit codes:
0 success, 2 bad input (one line on stderr, no traceback)."""

from __future__ import annotations

import argparse
import json
import sys

from chatsearch.errors import ChatsearchError


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (exit 2)."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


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


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="chatsearch", description="Tell a search robot, in plain language, where to look.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    maps = sub.add_parser("maps", help="list the bundled maps or draw one")
    msub = maps.add_subparsers(dest="maps_command", parser_class=_Parser)
    ml = msub.add_parser("list", help="the bundled regions: name, size, buildings")
    ml.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ml.set_defaults(func=_maps_list)
    ms = msub.add_parser("show", help="draw a map in the terminal")
    ms.add_argument("map", nargs="?", default=None,
                    help="bundled region name or a .geojson/.osm/.osm.pbf file (default: the default region)")
    ms.add_argument("--width", type=int, default=None, help="at most this many columns (default: terminal width)")
    ms.set_defaults(func=_maps_show)
    maps.set_defaults(func=_maps_list, json=False)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except ChatsearchError as e:
        print(f"chatsearch: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("chatsearch: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
