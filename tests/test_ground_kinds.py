"""Expert grounding of every kind of landmark: streets, intersections and places on the default
region, the relations each kind refuses, the command line, and buildings unchanged."""

import hashlib
import re

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, Point, box

from chatsearch.cli import main
from chatsearch.errors import KindNotSupported, NotABuilding, RelationNotApplicable
from chatsearch.ground.base import building_for
from chatsearch.ground.chance import ChanceGrounder
from chatsearch.ground.expert import make
from chatsearch.ground.geometry import PAVEMENT_M, POINT_RADIUS_M
from chatsearch.ground.semantics import REFUSED, STREET_SIDE, relations_for
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.regions import load_map
from chatsearch.world.types import Building, Grid, Map, Place, Road

MAP = "helsinki-paasivuorenkatu"
STREET, CORNER, PLACE = "Paasivuorenkatu", "corner of Paasivuorenkatu and Saariniemenkatu", "Nyrkkeilijät"


@pytest.fixture(scope="module")
def world():
    m = load_map(MAP)
    return m, make(), Grid.for_map(m, 1.0)


def lik(world, relation, landmark):
    m, g, grid = world
    return g.likelihood(Observation("bag", relation, landmark), m, grid)


def dist_to(world, geom) -> np.ndarray:
    m, _, grid = world
    X, Y = grid.centers()
    return shapely.distance(geom, shapely.points(X.ravel(), Y.ravel())).reshape(grid.shape)


def value(world, p, x, y) -> float:
    r, c = world[2].world_to_cell(x, y)
    return float(p[r, c])


# -- buildings: the same likelihoods as before streets, corners and places were grounded ----------
#: sha256 of the 14 likelihoods (rounded to 1e-10) on the 1 m grid of the default region with the
#: shipped expert_params.json, computed with the building-only expert; a refit of that file
#: changes them (recompute them then from the buildings' code path)
BUILDING_DIGESTS = {"building 1": "1fd1aade4f9d7c792ff45aed", "building 3": "0f13c74a6a1715a2ff61e2c8",
                    "building 8": "c6affb4b59eb36cc13685b21"}
AT_DIGEST = "006ba47db9e4e40a37d87997"  # likelihood_at, building 2, 37 points on the diagonal


def test_buildings_unchanged(world):
    m, g, _ = world
    for b, want in BUILDING_DIGESTS.items():
        h = hashlib.sha256()
        for r in RELATIONS:
            h.update(np.round(lik(world, r, b), 10).tobytes())
        assert h.hexdigest()[:24] == want, b
    x = np.linspace(m.bounds[0], m.bounds[2], 37)
    y = np.linspace(m.bounds[1], m.bounds[3], 37)[::-1]
    h = hashlib.sha256()
    for r in RELATIONS:
        h.update(np.round(g.likelihood_at(r, "building 2", m, x, y), 10).tobytes())
    assert h.hexdigest()[:24] == AT_DIGEST


# -- streets ------------------------------------------------------------------------------------
def test_near_street_high_on_and_beside_it_low_60_m_away(world):
    m = world[0]
    st = m.landmark(STREET)
    p, d = lik(world, "near", STREET), dist_to(world, st.geometry)
    assert p[d <= st.width / 2].min() > 0.8  # on the carriageway
    assert p[(d > st.width / 2) & (d <= st.width / 2 + 3)].min() > 0.75  # beside it
    assert p[d >= 60].max() < 0.05
    assert p[d >= 60].size > 1000


def test_at_street_is_the_carriageway_and_its_pavement(world):
    m = world[0]
    st = m.landmark(STREET)
    p, d = lik(world, "at", STREET), dist_to(world, st.geometry)
    kerb = st.width / 2
    assert p[d <= kerb].min() > 0.6 and p[(d > kerb) & (d <= kerb + PAVEMENT_M)].min() > 0.6
    assert p[d >= kerb + PAVEMENT_M + 9].max() < 0.1
    assert p[d >= kerb + PAVEMENT_M + 9].mean() < 0.02


def test_north_of_an_east_west_street(world):
    # Paasivuorenkatu's southern stretch runs east-west at y ~ 148-153 from x = 48 to 150
    north, south = lik(world, "north of", STREET), lik(world, "south of", STREET)
    for x in (70, 100, 130):
        y0 = 148 + 5 * (x - 48) / 102  # its centre line
        for dy, high, low in ((8, 0.75, 0.1), (15, 0.9, 0.05)):
            assert value(world, north, x, y0 + dy) > high and value(world, north, x, y0 - dy) < low
            assert value(world, south, x, y0 - dy) > high and value(world, south, x, y0 + dy) < low
        assert value(world, north, x, y0) < 0.05  # not on the street itself


def test_compass_of_a_north_south_street_is_beyond_its_end(world):
    # Saariniemenkatu runs north-south at x ~ 46-51 from y = 200 down to its southern end at (48, 81)
    south = lik(world, "south of", "Saariniemenkatu")
    east = lik(world, "east of", "Saariniemenkatu")
    assert value(world, south, 48, 55) > 0.8  # beyond its southern end
    assert max(value(world, south, x, 140) for x in (30, 65, 70)) < 0.05  # beside it: not south of it
    assert value(world, east, 70, 140) > 0.8 and value(world, east, 25, 140) < 0.05


# -- intersections and places -------------------------------------------------------------------------
@pytest.mark.parametrize("name", [CORNER, PLACE])
def test_near_a_point_peaks_there(world, name):
    m = world[0]
    geom = m.landmark(name).geometry
    p, d = lik(world, "near", name), dist_to(world, geom)
    assert d.flat[np.argmax(p)] <= POINT_RADIUS_M
    assert p[d <= POINT_RADIUS_M].min() > 0.8 and p[d >= 60].max() < 0.05
    at = lik(world, "at", name)
    assert d.flat[np.argmax(at)] <= POINT_RADIUS_M and at[d >= 20].max() < 0.05


def test_place_front_faces_its_street(world):
    # Nyrkkeilijät (124, 175) is nearest Paasivuorenkatu's northern stretch (y ~ 194): its front is north
    front, behind, across = (lik(world, r, PLACE) for r in ("in front of", "behind", "across from"))
    assert value(world, front, 124, 186) > 0.8 and value(world, front, 124, 164) < 0.05
    assert value(world, behind, 124, 164) > 0.7 and value(world, behind, 124, 186) < 0.05
    assert value(world, across, 124, 198) > value(world, across, 124, 186)


def test_north_of_a_point_is_a_cone(world):
    m = world[0]
    c = m.landmark(CORNER).geometry
    p = lik(world, "north of", CORNER)
    assert value(world, p, c.x, c.y + 20) > 0.8 and value(world, p, c.x, c.y - 20) < 0.05
    assert value(world, p, c.x + 40, c.y + 5) < 0.05


# -- what does not apply -------------------------------------------------------------------------------
def test_inside_a_street_is_one_line_error(world):
    with pytest.raises(RelationNotApplicable) as e:
        lik(world, "inside", STREET)
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("'inside' does not apply to a street (Paasivuorenkatu): a street has no inside")
    assert msg.endswith("use at, by, near, next to, far from, around, north of, south of, east of, west of")


def test_refused_relations_per_kind(world):
    m = world[0]
    assert relations_for(m, m.landmark("building 3")) == RELATIONS
    for name, no in ((STREET, REFUSED["street"]), (CORNER, REFUSED["intersection"]), (PLACE, REFUSED["place"])):
        lm = m.landmark(name)
        assert set(relations_for(m, lm)) == set(RELATIONS) - set(no)
        for r in no:
            with pytest.raises(RelationNotApplicable, match=f"^'{r}' does not apply to a"):
                lik(world, r, name)
            with pytest.raises(RelationNotApplicable):
                world[1].likelihood_at(r, name, m, np.zeros(2), np.zeros(2))
    assert {"inside", "in front of", "behind", "across from"} == set(REFUSED["street"]) == set(REFUSED["intersection"])


def test_place_without_a_street_refuses_its_sides():
    road = Road(LineString([(0, 5), (200, 5)]), "residential", "Alpha Street")
    m = Map("lonely", (0, 0, 200, 200), (Building("building 1", box(10, 10, 30, 30)),), (road,),
            places=(Place("Old Fountain", "Old Fountain", Point(100, 150), (("amenity", "fountain"),)),
                    Place("Kiosk", "Kiosk", Point(100, 30), (("shop", "kiosk"),))))
    g, grid = make(), Grid.for_map(m, 2.0)
    far = m.landmark("Old Fountain")
    assert relations_for(m, far) == tuple(r for r in RELATIONS if r not in ("inside",) + STREET_SIDE)
    with pytest.raises(RelationNotApplicable, match="no street within 30 m of it"):
        g.likelihood(Observation("bag", "across from", "Old Fountain"), m, grid)
    p = g.likelihood(Observation("bag", "across from", "Kiosk"), m, grid)  # 25 m from Alpha Street
    assert value((m, g, grid), p, 100, 1) > 0.5 and value((m, g, grid), p, 100, 40) < 0.05


def test_building_only_grounders_name_the_kind(world):
    m = world[0]
    with pytest.raises(KindNotSupported) as e:
        building_for("fplgn", m, STREET)
    assert str(e.value) == "fplgn grounds buildings only; Paasivuorenkatu is a street: use --grounder expert"
    assert isinstance(e.value, NotABuilding)
    assert building_for("fplgn", m, "building 3") is m.building("building 3")


def test_chance_takes_every_kind_but_not_what_does_not_apply(world):
    m, _, grid = world
    p = ChanceGrounder(0).likelihood(Observation("bag", "near", STREET), m, grid)
    assert p.shape == grid.shape and 0 < p.min() and p.max() < 1
    with pytest.raises(RelationNotApplicable):
        ChanceGrounder(0).likelihood(Observation("bag", "inside", CORNER), m, grid)


@pytest.mark.parametrize("region", [MAP, "helsinki-mikonkatu", "helsinki-elielinaukio", "kotka-mahlakatu"])
def test_every_kind_every_relation_is_a_probability(region):
    m = load_map(region)
    g, grid = make(), Grid.for_map(m, 4.0)
    X, Y = grid.centers()
    kinds = set()
    for lm in m.landmarks():
        if lm.kind == "building" and lm is not m.buildings[0]:
            continue
        kinds.add(lm.kind)
        for r in relations_for(m, lm):
            p = g.likelihood(Observation("bag", r, lm.id), m, grid)
            assert p.shape == grid.shape and np.isfinite(p).all() and p.min() > 0 and p.max() < 1, (lm.id, r)
            q = g.likelihood_at(r, lm.id, m, X.ravel(), Y.ravel())
            np.testing.assert_allclose(q, p.ravel(), atol=1e-4, err_msg=f"{lm.id}, {r}")
    assert kinds >= {"building", "street"}


# -- the command line ----------------------------------------------------------------------------
@pytest.mark.parametrize("landmark, glyph, what", [
    (STREET, "=", "Paasivuorenkatu (street centre line)"),
    ("Saariniemenkatu & Paasivuorenkatu", "o", f"{CORNER} (intersection)"),
    (PLACE, "o", "Nyrkkeilijät (place)"),
])
def test_cli_ground_other_kinds(capsys, monkeypatch, landmark, glyph, what):
    monkeypatch.setenv("NO_COLOR", "1")
    monkeypatch.setenv("COLUMNS", "100")
    assert main(["ground", "--map", MAP, "--landmark", landmark, "--relation", "near", "--cell", "2"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert f"{glyph} {what}" in out  # the legend names the highlighted landmark
    lm = load_map(MAP).landmark(landmark)
    assert f"p(bag is near {lm.id}) by expert" in out and "fitted on judgements about buildings" not in out


def test_cli_ground_street_draws_its_centre_line(capsys, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    monkeypatch.setenv("COLUMNS", "100")
    assert main(["ground", "--map", MAP, "--landmark", STREET, "--relation", "north of", "--cell", "2"]) == 0
    rows = capsys.readouterr().out.splitlines()[2:52]
    assert sum(r.count("=") for r in rows) > 100  # about 300 m of street at 2 m a column
    assert re.search(r"={20,}", "\n".join(rows))  # its east-west stretches


@pytest.mark.parametrize("args, msg", [
    (["--landmark", STREET, "--relation", "inside"], "chatsearch: 'inside' does not apply to a street (Paasivuorenkatu)"),
    (["--landmark", STREET, "--relation", "in"], "chatsearch: 'inside' does not apply to a street"),
    (["--landmark", CORNER, "--relation", "behind"], "chatsearch: 'behind' does not apply to an intersection"),
    (["--landmark", PLACE, "--relation", "outside"], "chatsearch: 'inside' does not apply to a place (Nyrkkeilijät)"),
])
def test_cli_ground_refuses_in_one_line(capsys, args, msg):
    assert main(["ground", "--map", MAP, "--cell", "4", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith(msg) and err.count("\n") == 1


@pytest.mark.torch
def test_cli_ground_clgn_refuses_a_street(capsys):
    """C-LGN's weights were trained on buildings only: a street is refused, never swapped."""
    assert main(["ground", "--map", MAP, "--landmark", STREET, "--relation", "near", "--grounder", "clgn"]) == 2
    assert capsys.readouterr().err == ("chatsearch: clgn grounds buildings only; Paasivuorenkatu is a street: "
                                       "use --grounder expert\n")


@pytest.mark.torch
def test_cli_ground_fplgn_grounds_a_street_and_refuses_inside(capsys, monkeypatch):
    """The shipped FP-LGN was trained on every kind of landmark."""
    monkeypatch.setenv("NO_COLOR", "1")
    assert main(["ground", "--map", MAP, "--landmark", STREET, "--relation", "near", "--grounder", "fplgn",
                 "--cell", "4"]) == 0
    assert "p(bag is near Paasivuorenkatu) by fplgn" in " ".join(capsys.readouterr().out.split())
    assert main(["ground", "--map", MAP, "--landmark", STREET, "--relation", "inside", "--grounder", "fplgn"]) == 2
    assert capsys.readouterr().err.startswith("chatsearch: 'inside' does not apply to a street (Paasivuorenkatu)")


def test_cli_ground_png_of_a_street(tmp_path, capsys):
    png = tmp_path / "street.png"
    assert main(["ground", "--map", MAP, "--landmark", STREET, "--relation", "next to", "--cell", "4",
                 "--png", str(png)]) == 0
    assert png.stat().st_size > 10_000 and "figure:" in capsys.readouterr().out
