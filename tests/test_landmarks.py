"""Landmarks of every kind: streets, intersections, places (and building aliases), their lookup,
their GeoJSON round trip, the bundled regions that carry them and the `maps` commands."""

import json
from dataclasses import replace

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, MultiPoint, Point, box

from chatsearch.cli import main
from chatsearch.errors import AmbiguousLandmark, ChatsearchError, MapFileError, NotABuilding, UnknownLandmark
from chatsearch.world.geojson import geojson_to_map, load_geojson, map_to_geojson, save_geojson
from chatsearch.world.osm import assemble_map, load_osm
from chatsearch.world.raster import building_index, rasterize, static_layers
from chatsearch.world.regions import DEFAULT_MAP, cut_region, load_region
from chatsearch.world.types import CORNER_PHRASES, Building, Grid, Map, Place, Road

from conftest import DATA


def crossing_map(**extra_roads) -> Map:
    """100 m x 100 m: Main Street (east-west, y = 50) crosses Cross Road (north-south, x = 50);
    a building in each of two corners."""
    roads = [Road(LineString([(0, 50), (50, 50)]), "residential", "Main Street"),
             Road(LineString([(50, 50), (100, 50)]), "residential", "Main Street"),
             Road(LineString([(50, 0), (50, 100)]), "primary", "Cross Road"),
             *extra_roads.values()]
    blds = (Building("building 1", box(10, 60, 40, 90), name="Town Hall"), Building("building 2", box(60, 10, 90, 40)))
    return Map("crossing", (0, 0, 100, 100), blds, tuple(roads))


# -- streets ------------------------------------------------------------------------------------------------


def test_streets_grouped_by_name_width_from_class():
    m = crossing_map(service=Road(LineString([(60, 50), (70, 50)]), "service", "main street"),
                     unnamed=Road(LineString([(0, 10), (100, 10)]), "residential"))
    assert [s.id for s in m.streets] == ["Cross Road", "Main Street"]  # unnamed roads are no street
    cross, main_st = m.streets
    assert (cross.kind, cross.highway, cross.width) == ("street", "primary", 10.0)
    assert (main_st.highway, main_st.width) == ("residential", 6.0)  # the class covering the most length
    assert main_st.geometry.length == pytest.approx(100.0)  # union of the centre lines (overlap counted once)
    assert m.landmark("MAIN STREET") is main_st and m.landmark("main street").names == ("Main Street",)


# -- intersections ------------------------------------------------------------------------------------------


def test_two_crossing_streets_meet_once():
    m = crossing_map()
    (x,) = m.intersections
    assert x.kind == "intersection" and x.id == "corner of Cross Road and Main Street"
    assert x.streets == ("Cross Road", "Main Street") and (x.geometry.x, x.geometry.y) == (50.0, 50.0)


def test_no_intersection_for_unnamed_or_parallel_roads():
    m = crossing_map(unnamed=Road(LineString([(20, 0), (20, 100)]), "service"),
                     parallel=Road(LineString([(60, 70), (100, 70)]), "residential", "Side Street"))
    assert [x.id for x in m.intersections] == ["corner of Cross Road and Main Street"]
    lone = Map("lone", (0, 0, 100, 100), (Building("building 1", box(0, 0, 5, 5)),),
               (Road(LineString([(0, 50), (100, 50)]), name="A"), Road(LineString([(0, 60), (100, 60)]), name="B")))
    assert lone.intersections == ()


def test_near_miss_and_several_meeting_points():
    stub = Road(LineString([(80, 0), (80, 49.5)]), "residential", "Stub Lane")  # ends 0.5 m short of Main
    # a U-shaped street that meets Main Street twice 10 m apart (one corner) and once far east
    loop = Road(LineString([(20, 50), (20, 30), (30, 30), (30, 50), (30, 55), (95, 55), (95, 50)]), name="Loop")
    m = crossing_map(stub=stub, loop=loop)
    ids = {x.id: x for x in m.intersections}
    near = ids["corner of Main Street and Stub Lane"].geometry
    assert near.distance(Point(80, 49.75)) < 1e-9
    # Loop meets Main at x = 20, 30 (nearest the centre, averaged) and 95; Loop crosses Cross Road too
    loop_main = ids["corner of Loop and Main Street"].geometry
    assert (loop_main.x, loop_main.y) == (25, 50)
    assert "corner of Cross Road and Loop" in ids


@pytest.mark.parametrize("phrase", sorted({p.format(a=a, b=b) for p in CORNER_PHRASES
                                           for a, b in (("Main Street", "Cross Road"), ("Cross Road", "Main Street"))}))
def test_every_corner_phrasing(phrase):
    m = crossing_map()
    assert m.landmark(phrase).id == "corner of Cross Road and Main Street"
    assert m.landmark(phrase.upper()).kind == "intersection"


# -- places -------------------------------------------------------------------------------------------------


def places_map() -> Map:
    """Building 1 a 20 m square at (0..20, 0..20), building 2 far east; places inside, 5 m and 30 m out."""
    fps = [box(0, 0, 20, 20), box(150, 0, 170, 20)]
    raw = [("node/1", "Café Inside", (("amenity", "cafe"),), 10.0, 10.0),
           ("node/2", "Bar Five", (("amenity", "bar"),), 25.0, 10.0),
           ("node/3", "Old Fountain", (("amenity", "fountain"),), 50.0, 10.0),
           ("node/4", "Stop", (("highway", "bus_stop"),), 10.0, 25.0),  # 5 m out, but a bus stop: free
           ("node/5", "Stop", (("highway", "bus_stop"),), 12.0, 27.0),  # its pair: one landmark
           ("node/6", "Testikatu", (("shop", "kiosk"),), 100.0, 60.0)]   # a street's name: id gets the kind
    roads = [("residential", "Testikatu", LineString([(0, 40), (200, 40)]))]
    return assemble_map("places", (0, 0, 200, 80), fps, [("way/1", None), ("way/2", "Depot")], [], roads, places=raw)


def test_places_inside_or_near_become_aliases_others_landmarks():
    m = places_map()
    b1 = m.building("building 1")
    assert b1.aliases == ("Bar Five", "Café Inside") and m.building("building 2").aliases == ()
    assert [p.id for p in m.places] == ["Old Fountain", "Stop", "Testikatu (kiosk)"]
    fountain, stop, kiosk = m.places
    assert fountain.kind == "place" and fountain.geometry == Point(50, 10) and fountain.category == "fountain"
    assert isinstance(stop.geometry, MultiPoint) and stop.osm_ids == ("node/4", "node/5")
    assert kiosk.name == "Testikatu" and kiosk.tags == (("shop", "kiosk"),)
    assert m.landmark("café inside") is b1 and m.building("Bar Five") is b1  # an alias finds its building
    assert m.landmark("the old fountain") is fountain and m.landmark("testikatu").kind == "street"
    assert m.landmark("Testikatu (kiosk)") is kiosk
    assert m.landmark_names() == {"building 1": "building 1", "building 2": "building 2", "depot": "building 2"}


def test_places_from_an_osm_file(tmp_path):
    extra = """
  <node id="100" lat="60.17009" lon="24.94018" version="1">
    <tag k="amenity" v="cafe"/><tag k="name" v="Cafe Inside"/></node>
  <node id="101" lat="60.17009" lon="24.94045" version="1"><tag k="amenity" v="bar"/><tag k="name" v="Bar Five"/></node>
  <node id="102" lat="60.1701" lon="24.9425" version="1">
    <tag k="amenity" v="fountain"/><tag k="name" v="Big Fountain"/></node>
  <node id="103" lat="60.16995" lon="24.9402" version="1">
    <tag k="highway" v="bus_stop"/><tag k="name" v="Testikatu"/></node>
  <node id="104" lat="60.1701" lon="24.9426" version="1"><tag k="name" v="No Tags"/></node>
  <node id="111" lat="60.17015" lon="24.9423" version="1"/><node id="112" lat="60.17015" lon="24.9424" version="1"/>
  <node id="113" lat="60.1702" lon="24.9424" version="1"/>
  <way id="110" version="1"><nd ref="111"/><nd ref="112"/><nd ref="113"/><nd ref="111"/>
    <tag k="shop" v="kiosk"/><tag k="name" v="Kioski"/></way>
  <node id="121" lat="60.1699" lon="24.9400" version="1"/><node id="122" lat="60.1699" lon="24.9430" version="1"/>
  <node id="123" lat="60.1705" lon="24.9430" version="1"/>
  <way id="120" version="1"><nd ref="121"/><nd ref="122"/><nd ref="123"/><nd ref="121"/>
    <tag k="leisure" v="park"/><tag k="name" v="Huge Park"/></way>
  <node id="131" lat="60.16990" lon="24.9418" version="1"/><node id="132" lat="60.16990" lon="24.9430" version="1"/>
  <way id="130" version="1"><nd ref="131"/><nd ref="132"/>
    <tag k="highway" v="residential"/><tag k="name" v="Itäkatu"/></way>
</osm>"""
    p = tmp_path / "poi.osm"
    p.write_text((DATA / "tiny.osm").read_text().replace("</osm>", extra))
    m = load_osm(p)
    plain = load_osm(DATA / "tiny.osm")
    assert [(b.id, b.osm_id) for b in m.buildings] == [(b.id, b.osm_id) for b in plain.buildings]
    assert m.building("Old Library").aliases == ("Bar Five", "Cafe Inside")
    assert [(q.id, q.category) for q in m.places] == [("Big Fountain", "fountain"), ("Kioski", "kiosk"),
                                                     ("Testikatu (bus stop)", "bus stop")]
    assert m.places[1].osm_ids == ("way/110",) and m.landmark("corner of itäkatu and testikatu").kind == "intersection"


# -- lookup and errors --------------------------------------------------------------------------------------


def test_landmark_lookup_every_kind_and_errors():
    m = places_map()
    kinds = {lm.kind for lm in m.landmarks()}
    assert kinds == {"building", "street", "place"} and m.landmarks("street")[0].id == "Testikatu"
    assert m.landmark("Building 1").kind == "building" and m.landmark("depot").id == "building 2"
    with pytest.raises(NotABuilding, match="^Testikatu is a street, not a building; only buildings"):
        m.building("Testikatu")
    with pytest.raises(NotABuilding, match=r"^the old fountain \(Old Fountain\) is a place, not a building"):
        m.building("the old fountain")
    with pytest.raises(UnknownLandmark, match="Closest on this map: old fountain"):
        m.landmark("old fountian")
    with pytest.raises(UnknownLandmark, match="no landmark 'nowhere'"):
        m.building("nowhere")
    with pytest.raises(ChatsearchError, match="landmark kind 'river'"):
        m.landmarks("river")
    b1, b2 = m.buildings
    twice = replace(m, buildings=(replace(b1, aliases=("Kiosk",)), replace(b2, aliases=("kiosk",))), _cache={})
    with pytest.raises(AmbiguousLandmark, match="'Kiosk' names 2 landmarks on this map: building 1, building 2"):
        twice.landmark("Kiosk")
    assert "kiosk" not in twice.all_landmark_names() and twice.all_landmark_names()["testikatu"] == "Testikatu"


def test_place_validation():
    with pytest.raises(ChatsearchError, match="Point or MultiPoint"):
        Place("x", "x", LineString([(0, 0), (1, 1)]))
    with pytest.raises(ChatsearchError, match="place ids .* not unique"):
        Map("m", (0, 0, 10, 10), (Building("building 1", box(0, 0, 1, 1)),),
            places=(Place("A", "A", Point(5, 5)), Place("a", "a", Point(6, 6))))


# -- GeoJSON ------------------------------------------------------------------------------------------------


def _landmarks(m):
    return [(lm.kind, lm.id, lm.names, lm.geometry.wkb) for lm in m.landmarks()]


@pytest.mark.parametrize("make", [places_map, lambda: load_region(DEFAULT_MAP),
                                  lambda: load_region("helsinki-elielinaukio")])
def test_geojson_round_trip_exact(tmp_path, make):
    m = make()
    save_geojson(m, tmp_path / "m.geojson")
    back = load_geojson(tmp_path / "m.geojson")
    assert back == m and _landmarks(back) == _landmarks(m)
    assert [b.aliases for b in back.buildings] == [b.aliases for b in m.buildings]


def test_geojson_fields(tmp_path):
    d = map_to_geojson(places_map())
    props = [f["properties"] for f in d["features"]]
    assert props[0] == {"kind": "building", "id": "building 1", "osm_id": "way/1",
                        "aliases": ["Bar Five", "Café Inside"]}
    stop = next(f for f in d["features"] if f["properties"].get("id") == "Stop")
    assert stop["properties"] == {"kind": "place", "id": "Stop", "name": "Stop", "tags": {"highway": "bus_stop"},
                                  "osm_ids": ["node/4", "node/5"]}
    assert stop["geometry"]["type"] == "MultiPoint"
    assert not any(p["kind"] in ("street", "intersection") for p in props)  # derived from the roads, not stored


def test_old_files_load():
    poly = {"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]]}
    old = {"type": "FeatureCollection", "name": "old", "bounds": [0, 0, 50, 50], "features": [
        {"type": "Feature", "properties": {"kind": "building", "id": "building 1", "name": "Hall"}, "geometry": poly},
        {"type": "Feature",
         "properties": {"kind": "road", "highway": "residential", "name": "Vanha katu", "width": 6.0},
         "geometry": {"type": "LineString", "coordinates": [[0, 20], [50, 20]]}}]}
    m = geojson_to_map(old)
    assert m.places == () and m.buildings[0].aliases == () and [s.id for s in m.streets] == ["Vanha katu"]
    assert m.landmark("hall").id == "building 1"


@pytest.mark.parametrize("feature, msg", [
    ({"properties": {"kind": "place", "id": "P", "tags": {}},
      "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}},
     "feature 1: place 'P': geometry must be a non-empty Point or MultiPoint"),
    ({"properties": {"kind": "place", "id": "P", "tags": ["shop"]},
      "geometry": {"type": "Point", "coordinates": [1, 1]}},
     "feature 1: a place's tags must be an object"),
    ({"properties": {"kind": "place", "tags": {}}, "geometry": {"type": "Point", "coordinates": [1, 1]}},
     "feature 1: a place needs a non-empty id and name"),
])
def test_bad_place_features_one_line(tmp_path, capsys, feature, msg):
    poly = {"type": "Polygon", "coordinates": [[[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]]}
    building = {"properties": {"kind": "building", "id": "building 1"}, "geometry": poly}
    d = {"type": "FeatureCollection", "features": [building, feature]}
    p = tmp_path / "bad.geojson"
    p.write_text(json.dumps(d))
    with pytest.raises(MapFileError, match=msg):
        load_geojson(p)
    assert main(["maps", "show", str(p)]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1


def test_places_draw_nothing_into_the_rasters():
    m = places_map()
    bare = replace(m, places=(), buildings=tuple(replace(b, aliases=()) for b in m.buildings), _cache={})
    grid = Grid.for_map(m, 1.0)
    assert np.array_equal(static_layers(m, grid), static_layers(bare, grid))
    assert np.array_equal(building_index(m, grid), building_index(bare, grid))
    assert np.array_equal(rasterize(m, "building 1", grid), rasterize(bare, "building 1", grid))


def test_cut_region_keeps_aliases_and_places():
    m = places_map()
    cut = cut_region(m, (0, 0, 100, 80), "cut")
    assert [b.aliases for b in cut.buildings] == [("Bar Five", "Café Inside")]
    assert [p.id for p in cut.places] == ["Old Fountain", "Stop"]  # the kiosk lies outside the window
    assert cut.places[1].geometry == m.places[1].geometry


# -- the bundled regions and the CLI -------------------------------------------------------------------------


def test_default_region_streets_intersections_places():
    m = load_region(DEFAULT_MAP)
    assert [s.id for s in m.streets] == ["Paasivuorenkatu", "Pitkänsillanranta", "Saariniemenkatu"]
    assert m.landmark("Paasivuorenkatu").width == 6.0
    corner = m.landmark("Saariniemenkatu & Paasivuorenkatu")
    assert corner.id == "corner of Paasivuorenkatu and Saariniemenkatu"
    assert corner.geometry.distance(m.landmark("paasivuorenkatu").geometry) < 1.0
    assert corner.geometry.distance(m.landmark("saariniemenkatu").geometry) < 1.0
    assert [x.id for x in m.intersections] == ["corner of Paasivuorenkatu and Saariniemenkatu",
                                               "corner of Pitkänsillanranta and Saariniemenkatu"]
    assert [(p.id, p.category) for p in m.places] == [("Nyrkkeilijät", "artwork"), ("Paasivuoren puistikko", "park")]
    assert m.building("Vuorovaikutus-reliefi").id == "building 2"
    assert shapely.box(*m.bounds).contains(shapely.union_all([p.geometry for p in m.places]))
    with pytest.raises(NotABuilding, match="Paasivuorenkatu is a street"):
        m.building("Paasivuorenkatu")


def test_maps_list_counts(capsys):
    assert main(["maps", "list", "--json"]) == 0
    row = next(r for r in json.loads(capsys.readouterr().out)["maps"] if r["name"] == DEFAULT_MAP)
    assert (row["streets"], row["intersections"], row["places"]) == (3, 2, 2)
    assert main(["maps", "list"]) == 0
    out = capsys.readouterr().out
    assert "streets" in out and "corners" in out and "places" in out
    line = next(ln for ln in out.splitlines() if DEFAULT_MAP in ln)
    assert line.split()[-3:] == ["3", "2", "2"] and max(len(ln) for ln in out.splitlines()) <= 120


def test_maps_show_labels_streets_and_places(capsys):
    assert main(["maps", "show", "--width", "100"]) == 0
    out = capsys.readouterr().out
    body = "\n".join(out.splitlines()[2:-3])
    assert "Paasivuorenkatu" in body and "Pitkänsillanranta" in body and "*A" in body and "*B" in body
    assert "places: *A Nyrkkeilijät (artwork)  *B Paasivuoren puistikko (park)" in out
