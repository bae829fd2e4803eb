import json

import pytest

from chatsearch.errors import MapFileError
from chatsearch.world.geojson import load_geojson, map_to_geojson, save_geojson
from chatsearch.world.osm import load_osm
from chatsearch.world.procedural import procedural_map
from chatsearch.world.regions import load_region

from conftest import DATA


def _same(a, b):
    assert a == b  # dataclass equality: names, bounds, every footprint, entrance and road exactly
    for x, y in zip(a.buildings, b.buildings):
        assert x.footprint.equals_exact(y.footprint, 0.0)


@pytest.mark.parametrize("make", [
    lambda: load_region("helsinki-paasivuorenkatu"),
    lambda: procedural_map(3),
    lambda: load_osm(DATA / "tiny.osm"),
])
def test_round_trip_exact(tmp_path, make):
    m = make()
    save_geojson(m, tmp_path / "m.geojson")
    _same(m, load_geojson(tmp_path / "m.geojson"))


def test_fixture_round_trip(tmp_path, two_blocks):
    save_geojson(two_blocks, tmp_path / "m.geojson", indent=1)
    _same(two_blocks, load_geojson(tmp_path / "m.geojson"))


def test_format(two_blocks):
    d = map_to_geojson(two_blocks)
    assert d["type"] == "FeatureCollection" and d["name"] == "two-blocks"
    kinds = [f["properties"]["kind"] for f in d["features"]]
    assert kinds == ["building", "building", "entrance", "road"]
    assert d["features"][0]["properties"] == {"kind": "building", "id": "building 1", "name": "A"}
    assert d["features"][2]["properties"] == {"kind": "entrance", "building": "building 1"}


def _write(tmp_path, obj):
    p = tmp_path / "m.geojson"
    p.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return p


POLY = {"type": "Polygon", "coordinates": [[[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]]]}


@pytest.mark.parametrize("obj, msg", [
    ("{not json", "malformed JSON at line 1"),
    ({"type": "Feature"}, "not a GeoJSON FeatureCollection"),
    ({"type": "FeatureCollection", "features": {}}, "\"features\" must be a list"),
    ({"type": "FeatureCollection", "features": []}, "no buildings"),
    ({"type": "FeatureCollection", "features": [{"properties": {"kind": "building", "id": "building 1"}}]},
     "feature 0 has no valid geometry"),
    ({"type": "FeatureCollection", "features": [{"properties": {"kind": "tree"}, "geometry": POLY}]},
     "must be building, entrance, road or place"),
    ({"type": "FeatureCollection", "features": [{"properties": {"kind": "building", "id": "b1"}, "geometry": POLY}]},
     "must look like 'building 7'"),
    ({"type": "FeatureCollection", "features": [
        {"properties": {"kind": "building", "id": "building 1"}, "geometry": POLY},
        {"properties": {"kind": "entrance", "building": "building 9"}, "geometry": {"type": "Point", "coordinates": [0, 0]}}]},
     "unknown building\\(s\\) building 9"),
])
def test_malformed(tmp_path, obj, msg):
    with pytest.raises(MapFileError, match=msg):
        load_geojson(_write(tmp_path, obj))


def test_missing_and_binary(tmp_path):
    with pytest.raises(MapFileError, match="no such file"):
        load_geojson(tmp_path / "nope.geojson")
    p = tmp_path / "bin.geojson"
    p.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(MapFileError, match="not a text file"):
        load_geojson(p)


def test_save_replaces_atomically(tmp_path, two_blocks):
    p = tmp_path / "m.geojson"
    p.write_text("old")
    save_geojson(two_blocks, p)
    assert load_geojson(p) == two_blocks and not (tmp_path / "m.geojson.tmp").exists()
