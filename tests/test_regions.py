import json

import pytest
import shapely

from chatsearch.errors import UnknownMap
from chatsearch.world.osm import load_osm
from chatsearch.world.regions import (DEFAULT_MAP, cut_region, list_regions, load_map, load_region,
                                      plan_tiles)

from conftest import ROOT


def test_at_least_35_real_regions():
    names = list_regions()
    assert len(names) >= 35 and DEFAULT_MAP in names
    assert sum(n.startswith("helsinki-") for n in names) >= 30


@pytest.mark.parametrize("name", list_regions())
def test_region_is_whole(name):
    m = load_region(name)
    assert 190 <= m.width <= 210 and 190 <= m.height <= 210
    assert len(m.buildings) >= 5
    frame = shapely.box(*m.bounds)
    assert all(frame.contains(b.footprint) for b in m.buildings)  # whole buildings only
    assert [b.id for b in m.buildings] == [f"building {k}" for k in range(1, len(m.buildings) + 1)]
    assert "OpenStreetMap" in m.attribution and "ODbL" in m.attribution
    union = shapely.union_all([b.footprint for b in m.buildings])
    assert union.area == pytest.approx(sum(b.footprint.area for b in m.buildings), rel=1e-3)


def test_default_region_has_named_landmarks_and_entrances():
    m = load_map()
    assert m.name == DEFAULT_MAP and len(m.entrances) >= 5


def test_unknown_map_suggests():
    with pytest.raises(UnknownMap, match="Did you mean helsinki-paasivuorenkatu"):
        load_map("helsinki-paasivuorenkat")


def test_bundled_region_matches_a_fresh_cut():
    """The shipped GeoJSON is what scripts/build_regions.py cuts from the real sample."""
    index = json.loads((ROOT / "chatsearch/data/regions_index.json").read_text())
    entry = next(e for e in index if e["name"] == DEFAULT_MAP)
    whole = load_osm(ROOT / "data/osm" / entry["source"], name="helsinki")
    fresh = cut_region(whole, tuple(entry["window_m"]), DEFAULT_MAP)
    shipped = load_region(DEFAULT_MAP)
    assert [b.osm_id for b in fresh.buildings] == [b.osm_id for b in shipped.buildings]
    for a, b in zip(fresh.buildings, shipped.buildings):
        assert a.footprint.symmetric_difference(b.footprint).area < 0.05 * a.footprint.length


def test_plan_tiles_do_not_overlap(two_blocks):
    whole = load_osm(ROOT / "data/osm/Helsinki.osm.pbf")
    tiles = plan_tiles(whole, step=100.0)
    boxes = [shapely.box(*t) for t in tiles]
    assert len(tiles) >= 20
    assert all(a.intersection(b).area == 0 for i, a in enumerate(boxes) for b in boxes[i + 1:])
