"""Check that rebuilt regions keep every building, entrance and road of the shipped ones.

    python scripts/check_regions.py OLD_DIR [NEW_DIR]

OLD_DIR and NEW_DIR hold ``*.geojson`` regions (and ``regions_index.json`` beside the folder
or inside it); NEW_DIR defaults to the package's regions. For every region: the same names; the
building, entrance and road features equal value for value (a building's new ``aliases`` aside)
and in the same order; the loaded maps' buildings (id, footprint, name, entrances, osm_id),
roads and bounds equal; the raster layers the grounders read (``building_index``,
``static_layers``, ``rasterize`` and ``lgn_input`` for every building) equal. Exits 1 on any
difference, naming it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from chatsearch.ground.lgn import LGNConfig
from chatsearch.ground.window import lgn_input
from chatsearch.world.geojson import load_geojson
from chatsearch.world.raster import building_index, rasterize, static_layers
from chatsearch.world.types import Grid

PACKAGE = Path(__file__).resolve().parents[1] / "chatsearch" / "data" / "regions"
OLD_KINDS = ("building", "entrance", "road")


def old_features(data: dict) -> list[dict]:
    """The features of the kinds an old file has, without the properties the old format lacks."""
    out = []
    for f in data["features"]:
        if f["properties"]["kind"] in OLD_KINDS:
            f = dict(f, properties={k: v for k, v in f["properties"].items() if k != "aliases"})
            out.append(f)
    return out


def compare(old_path: Path, new_path: Path) -> list[str]:
    problems = []
    a, b = json.loads(old_path.read_text()), json.loads(new_path.read_text())
    for key in ("type", "name", "bounds", "frame", "attribution"):
        if a.get(key) != b.get(key):
            problems.append(f"{key} differs")
    if old_features(a) != old_features(b):
        problems.append("building/entrance/road features differ")
    ma, mb = load_geojson(old_path), load_geojson(new_path)
    if ma.bounds != mb.bounds or len(ma.buildings) != len(mb.buildings):
        problems.append("bounds or building count differ")
        return problems
    for x, y in zip(ma.buildings, mb.buildings):
        if (x.id, x.name, x.entrances, x.osm_id) != (y.id, y.name, y.entrances, y.osm_id) \
                or not x.footprint.equals_exact(y.footprint, 0.0):
            problems.append(f"{x.id} differs")
    if ma.roads != mb.roads:
        problems.append("roads differ")
    grid = Grid.for_map(ma, 1.0)
    if not np.array_equal(building_index(ma, grid), building_index(mb, grid)) \
            or not np.array_equal(static_layers(ma, grid), static_layers(mb, grid)):
        problems.append("raster layers differ")
    cfg = LGNConfig()
    for bld in ma.buildings:
        if not np.array_equal(rasterize(ma, bld.id, grid), rasterize(mb, bld.id, grid)) \
                or not np.array_equal(lgn_input(ma, bld.id, cfg), lgn_input(mb, bld.id, cfg)):
            problems.append(f"network input of {bld.id} differs")
    return problems


def _index(folder: Path) -> list[dict] | None:
    for p in (folder / "regions_index.json", folder.parent / "regions_index.json"):
        if p.is_file():
            return json.loads(p.read_text())
    return None


def main() -> int:
    if len(sys.argv) not in (2, 3):
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    old, new = Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) == 3 else PACKAGE
    names_old = sorted(p.stem for p in old.glob("*.geojson"))
    names_new = sorted(p.stem for p in new.glob("*.geojson"))
    bad = 0
    if names_old != names_new:
        print(f"region names differ: only old {sorted(set(names_old) - set(names_new))}, "
              f"only new {sorted(set(names_new) - set(names_old))}")
        bad += 1
    n_b = n_r = 0
    for name in sorted(set(names_old) & set(names_new)):
        problems = compare(old / f"{name}.geojson", new / f"{name}.geojson")
        m = load_geojson(new / f"{name}.geojson")
        n_b, n_r = n_b + len(m.buildings), n_r + len(m.roads)
        if problems:
            bad += 1
            print(f"{name}: {'; '.join(problems)}")
    io, inew = _index(old), _index(new)
    if io is not None and inew is not None:
        keys = ("name", "source", "window_m", "buildings", "entrances", "roads")
        if [{k: e[k] for k in keys} for e in io] != [{k: e[k] for k in keys} for e in inew]:
            print("regions_index.json: windows or building/entrance/road counts differ")
            bad += 1
    print(f"{len(names_old)} old, {len(names_new)} new regions; {n_b} buildings, {n_r} roads compared; "
          + ("all identical" if not bad else f"{bad} difference(s)"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
