import pytest
import shapely

from chatsearch.errors import MapFileError
from chatsearch.world.osm import LocalProjection, load_osm, number_buildings

from conftest import DATA, ROOT


def test_tiny_osm_way_relation_entrance_road():
    m = load_osm(DATA / "tiny.osm")
    assert [b.id for b in m.buildings] == ["building 1", "building 2"]
    lib, school = m.buildings
    assert lib.name == "Old Library" and lib.osm_id == "way/10"
    assert school.osm_id == "relation/40" and len(school.footprint.interiors) == 1  # courtyard kept
    # 0.00036 deg lon at 60.17 N is ~20 m; 0.00018 deg lat is ~20 m
    minx, miny, maxx, maxy = lib.footprint.bounds
    assert maxx - minx == pytest.approx(20.0, abs=0.1) and maxy - miny == pytest.approx(20.0, abs=0.1)
    assert len(lib.entrances) == 1 and lib.footprint.exterior.distance(shapely.Point(lib.entrances[0])) < 0.01
    assert school.entrances == ()
    (road,) = m.roads  # the landuse area is neither a building nor a road
    assert road.name == "Testikatu" and road.width == 6.0
    assert m.bounds[:2] == (0.0, 0.0) and m.attribution.startswith("Map data (c) OpenStreetMap")
    # x east, y north: the school lies east of the library, the street south of both
    assert school.footprint.centroid.x > lib.footprint.centroid.x
    assert road.centerline.centroid.y < lib.footprint.bounds[1]


def test_projection_is_metric():
    p = LocalProjection(24.94, 60.17)
    x, y = p(24.95, 60.18)
    assert x == pytest.approx(554.0, rel=0.01) and y == pytest.approx(1112.0, rel=0.01)


def test_numbering_reads_north_to_south_then_west_to_east():
    fps = [shapely.box(100, 0, 110, 10), shapely.box(0, 100, 10, 110), shapely.box(0, 0, 10, 10),
           shapely.box(100, 100, 110, 110)]
    assert number_buildings(fps) == [1, 3, 2, 0]


def test_real_helsinki_pbf():
    m = load_osm(ROOT / "data/osm/Helsinki.osm.pbf")
    assert len(m.buildings) > 400 and len(m.entrances) > 250 and len(m.roads) > 2000
    assert any(b.osm_id.startswith("relation/") for b in m.buildings)
    assert 900 < m.width < 1100 and 1500 < m.height < 1800  # the sample covers ~1 km x 1.7 km


@pytest.mark.parametrize("content, msg", [
    (None, "no such file"),
    ("<osm><node id=", "not a readable OSM file"),
])
def test_bad_files(tmp_path, content, msg):
    p = tmp_path / "x.osm"
    if content is not None:
        p.write_text(content)
    with pytest.raises(MapFileError, match=msg):
        load_osm(p)


def test_garbage_pbf(tmp_path):
    p = tmp_path / "x.osm.pbf"
    p.write_bytes(b"\x00\x01garbage" * 10)
    with pytest.raises(MapFileError, match="not a readable OSM file"):
        load_osm(p)


def test_no_buildings():
    with pytest.raises(MapFileError, match="no buildings"):
        load_osm(DATA / "no_buildings.osm")
