"""Learning to ground every kind of landmark: the simulated crowd's judgements about streets,
intersections and places, the expert fitted per kind, the learned grounders' input for every
kind, and Table I per kind."""

import json
from dataclasses import replace

import numpy as np
import pytest
import shapely

from chatsearch.cli import main
from chatsearch.errors import KindNotSupported, RelationNotApplicable
from chatsearch.ground.expert import ExpertGrounder, fit_kinds
from chatsearch.ground.geometry import features
from chatsearch.ground.semantics import REFUSED, default_params, field, relations_for
from chatsearch.lab.crowd import population
from chatsearch.lab.data import CrowdData, OTHER_KINDS, PointSet, load_crowd_csv, simulate_kinds
from chatsearch.lab.evaluate import Evaluation, evaluate, judgement_kinds
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.raster import landmark_footprint
from chatsearch.world.regions import load_region
from chatsearch.world.types import Grid

REGION = "helsinki-paasivuorenkatu"
STREET, CORNER, PLACE = "Paasivuorenkatu", "corner of Paasivuorenkatu and Saariniemenkatu", "Nyrkkeilijät"


@pytest.fixture(scope="module")
def m():
    return load_region(REGION)


@pytest.fixture(scope="module")
def crowd():
    return simulate_kinds([REGION, "helsinki-bulevardi"], 60, seed=3)


# --- the simulated crowd ------------------------------------------------------------------------

def test_kind_twists_leave_buildings_alone(m):
    a = population(8)[0]
    b = m.buildings[0]
    x, y = np.linspace(m.bounds[0], m.bounds[2], 40), np.full(40, sum(m.bounds[1::2]) / 2)
    other = replace(a, kerb_only=not a.kerb_only, point_radius=a.point_radius + 5.0)
    for rel in RELATIONS:
        np.testing.assert_array_equal(a.judge(rel, m, b, x, y), other.judge(rel, m, b, x, y))


def test_kerb_only_annotators_do_not_count_the_pavement(m):
    st = m.landmark(STREET)
    a = population(8)[0]
    # a point at the pavement's outer edge: 4 m beyond the kerb, beside the street's middle
    line = st.geometry if st.geometry.geom_type == "LineString" else max(st.geometry.geoms, key=lambda g: g.length)
    p = line.interpolate(0.5, normalized=True)
    q = line.interpolate(0.5 + 1.0 / line.length, normalized=True)
    d = np.array([q.x - p.x, q.y - p.y]) / np.hypot(q.x - p.x, q.y - p.y)
    off = st.width / 2 + 4.0
    x, y = np.array([p.x - d[1] * off]), np.array([p.y + d[0] * off])
    on = replace(a, kerb_only=False).judge("at", m, st, x, y)[0]
    kerb = replace(a, kerb_only=True).judge("at", m, st, x, y)[0]
    assert on > 0.5 > kerb


def test_point_radius_sets_how_far_at_a_place_reaches(m):
    pl = m.landmark(PLACE)
    c = shapely.centroid(pl.geometry)
    x, y = np.array([c.x + 9.0]), np.array([c.y])
    a = population(8)[0]
    wide, narrow = replace(a, point_radius=12.0), replace(a, point_radius=3.0)
    assert wide.judge("at", m, pl, x, y)[0] > narrow.judge("at", m, pl, x, y)[0] + 0.3


def test_simulated_kinds_crowd(crowd):
    kinds = judgement_kinds(crowd)
    assert set(kinds) == set(OTHER_KINDS)
    for k in OTHER_KINDS:  # a relation refused for a kind is never asked about it
        asked = set(crowd.relation[kinds == k])
        assert not asked & set(REFUSED[k]), k
    assert 0.05 < crowd.label.mean() < 0.95
    again = simulate_kinds([REGION, "helsinki-bulevardi"], 60, seed=3)
    np.testing.assert_array_equal(again.label, crowd.label)
    np.testing.assert_array_equal(again.x, crowd.x)


def test_crowd_csv_round_trip_with_streets(crowd, tmp_path):
    path = tmp_path / "kinds.csv"
    crowd.write_csv(path)
    back = load_crowd_csv(path)
    assert list(back.landmark) == list(crowd.landmark)
    np.testing.assert_array_equal(back.label, crowd.label)
    ps = PointSet.from_crowd(back)
    assert STREET in set(ps.landmark) or any(k.startswith("corner of") for k in ps.landmark)


def test_crowd_csv_names_an_unknown_landmark(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("region,landmark,x,y,relation,worker,label\n"
                    f"{REGION},Nosuchkatu,10,10,near,w1,1\n")
    from chatsearch.lab.data import CrowdFileError

    with pytest.raises(CrowdFileError, match="row 2.*Nosuchkatu"):
        load_crowd_csv(path)


# --- the expert per kind ----------------------------------------------------------------------------

def test_fit_kinds_recovers_a_street_semantics(m):
    """Labels drawn from known street parameters for "near" are fitted back."""
    rng = np.random.default_rng(0)
    st = m.landmark(STREET)
    true = np.array([30.0, 0.0, 4.0, 0.5, 0.02])
    x = rng.uniform(m.bounds[0], m.bounds[2], 3000)
    y = rng.uniform(m.bounds[1], m.bounds[3], 3000)
    p = field("near", features(m, st, x, y), true)
    lab = (rng.random(3000) < p).astype(np.int8)
    n = len(x)
    crowd = CrowdData(np.full(n, REGION, object), np.full(n, STREET, object), x, y, np.full(n, "near", object),
                      np.full(n, "w", object), lab)
    params, nll = fit_kinds(crowd, maps=lambda r: m, restarts=1, init=default_params())
    assert set(params) == {"street"} and set(params["street"]) == {"near"}
    fitted = params["street"]["near"]
    assert abs(fitted[0] + fitted[1] * st.width / 10 - 30.0) < 3.0  # the reach, tau0 + tau1 * width / 10
    assert 0.0 < nll["street"]["near"] < 0.7


def test_expert_kind_params_round_trip_and_fall_back(m, tmp_path):
    base = ExpertGrounder(default_params(), source="test")
    near = np.array(default_params()["near"]) * [3.0, 1.0, 1.0, 1.0, 1.0]
    ex = ExpertGrounder(default_params(), source="test", kind_params={"street": {"near": near}})
    assert ex.fingerprint() != base.fingerprint()
    path = tmp_path / "expert.json"
    ex.save(path)
    back = ExpertGrounder.load(path)
    np.testing.assert_allclose(back.params_for("street", "near"), near)
    np.testing.assert_allclose(back.params_for("street", "by"), default_params()["by"])  # not fitted: the buildings'
    np.testing.assert_allclose(back.params_for("building", "near"), default_params()["near"])
    assert back.fingerprint() == ex.fingerprint()
    grid = Grid.for_map(m, 2.0)
    wide = back.likelihood(Observation("bag", "near", STREET), m, grid)
    narrow = base.likelihood(Observation("bag", "near", STREET), m, grid)
    assert wide.sum() > narrow.sum() * 1.3
    b = m.buildings[0].id  # buildings keep their own parameters
    np.testing.assert_array_equal(back.likelihood(Observation("bag", "near", b), m, grid),
                                  base.likelihood(Observation("bag", "near", b), m, grid))


def test_expert_without_kinds_keeps_its_fingerprint():
    """A parameter file without kinds digests as before kinds existed."""
    import hashlib

    ex = ExpertGrounder(default_params())
    blob = json.dumps({r: [round(float(v), 12) for v in default_params()[r]] for r in RELATIONS}, sort_keys=True)
    assert ex.fingerprint()["params"] == hashlib.sha256(blob.encode()).hexdigest()[:16]


def test_shipped_expert_has_parameters_for_every_kind():
    from chatsearch.ground.expert import make

    ex = make()
    for kind in OTHER_KINDS:
        assert ex.kind_params.get(kind), kind
        for rel in ex.kind_params[kind]:
            assert rel not in REFUSED[kind]


# --- the learned grounders' input and the network for every kind -----------------------------------

@pytest.mark.parametrize("name", [STREET, CORNER, PLACE])
def test_lgn_input_reference_channel_is_the_landmark(m, name):
    from chatsearch.ground.lgn import LGNConfig
    from chatsearch.ground.window import landmark_window, lgn_input

    cfg = LGNConfig()
    grid = landmark_window(m, name, cfg)
    x = lgn_input(m, name, cfg, grid)
    assert x.shape == (cfg.in_channels, cfg.window_px, cfg.window_px) and np.isfinite(x).all()
    X, Y = grid.centers()
    fp = landmark_footprint(m.landmark(name))
    np.testing.assert_array_equal(x[0] > 0, shapely.contains_xy(fp, X, Y))
    blds = shapely.union_all([b.footprint for b in m.buildings])
    assert ((x[1] > 0) != shapely.contains_xy(blds, X, Y)).mean() < 1e-3  # every building is another building
    assert (x[8] == x[8].max()).all()  # no entrances of its own


def test_lgn_grounder_takes_the_kinds_its_weights_know(m):
    import torch

    from chatsearch.ground.fplgn import LGNGrounder
    from chatsearch.ground.lgn import LGNConfig, build_lgn

    torch.manual_seed(0)
    net = build_lgn(LGNConfig()).eval()
    grid = Grid.for_map(m, 4.0)
    with pytest.raises(KindNotSupported):
        LGNGrounder(net, {}, views=1).likelihood(Observation("bag", "near", STREET), m, grid)
    g = LGNGrounder(net, {"kinds": ["building", "street", "intersection", "place"]}, views=1)
    for name in (STREET, CORNER, PLACE):
        p = g.likelihood(Observation("bag", "near", name), m, grid)
        assert p.shape == grid.shape and np.isfinite(p).all() and (0 < p).all() and (p < 1).all()
    with pytest.raises(RelationNotApplicable, match="inside"):
        g.likelihood(Observation("bag", "inside", STREET), m, grid)
    g.learn(m, grid, STREET)
    assert g.holds(m, grid, STREET)


def test_images_from_a_crowd_about_streets(crowd):
    from chatsearch.ground.lgn import LGNConfig
    from chatsearch.lab.train import images_from

    ps = PointSet.from_crowd(crowd)
    imgs = images_from(ps, LGNConfig(), {0})
    lms = {lm for mi, lm in zip(ps.map_idx, ps.landmark) if mi == 0}
    assert len(imgs) == len(lms)
    assert sum(len(im.q) for im in imgs) == int((ps.map_idx == 0).sum())


def test_old_point_sets_load_with_building_numbers(tmp_path):
    path = tmp_path / "old.npz"
    np.savez_compressed(path, maps=np.array(["procedural:1"]), map_idx=np.zeros(2, np.int32),
                        landmark=np.array([3, 12], np.int32), relation=np.zeros(2, np.int8),
                        x=np.zeros(2, np.float32), y=np.zeros(2, np.float32), pos=np.ones(2, np.int16),
                        n=np.ones(2, np.int16), meta=np.array("{}"))
    assert list(PointSet.load(path).landmark) == ["building 3", "building 12"]


# --- Table I per kind ----------------------------------------------------------------------------------

def test_evaluation_per_kind_and_models_that_lack_a_kind(m, crowd):
    from chatsearch.ground.chance import ChanceGrounder
    from chatsearch.ground.expert import make

    class BuildingsOnly(ChanceGrounder):
        kinds = ("building",)

    ev = evaluate({"expert": make(), "chance": ChanceGrounder(), "bo": BuildingsOnly()}, crowd)
    s = ev.summary()
    assert "bo" in s["missing"] and "street" in s["missing"]["bo"]
    assert set(s["per_kind"]) == set(OTHER_KINDS)
    for kind, v in s["per_kind"].items():
        assert v["models"]["expert"]["mean_nll"] < v["models"]["chance"]["mean_nll"], kind
        assert "expert_vs_chance" in v["tests"]
    n = sum(v["n"] for v in s["per_kind"].values())
    assert n == len(crowd)
    one = Evaluation(3, {"a": np.ones(3)}, {}, {}, np.array(["building"] * 3, object))
    assert "per_kind" not in one.summary()


@pytest.mark.parametrize("argv, msg", [
    (["train", "--arch", "fplgn", "--kinds", "--crowd", "x.csv"], "--kinds"),
    (["train", "--arch", "parser", "--kinds"], "--kinds is for"),
    (["evaluate", "--kinds", "--crowd", "x.csv"], "--kinds"),
])
def test_cli_kinds_options_refuse_in_one_line(capsys, argv, msg):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and "Traceback" not in err and len(err.splitlines()) == 1


# --- the synthetic curriculum about streets, intersections and places -------------------------------

def test_named_town_has_streets_corners_and_places():
    from chatsearch.world.procedural import named_town, procedural_map

    m, plain = named_town(4), procedural_map(4)
    assert [b.footprint.wkb for b in m.buildings] == [b.footprint.wkb for b in plain.buildings]
    assert len(m.streets) == len(plain.roads) and m.intersections and len(m.places) == 3
    blds = shapely.union_all([b.footprint for b in m.buildings])
    assert not any(blds.intersects(p.geometry) for p in m.places)
    assert [p.id for p in named_town(4).places] == [p.id for p in m.places]


def test_synthetic_kinds_stages():
    from chatsearch.lab.data import synthetic_kinds

    s1 = synthetic_kinds(1, ["named:1", REGION], 12)
    s2 = synthetic_kinds(2, ["named:1", REGION], 12, trials=10)
    for s in (s1, s2):
        kinds = {load_region(REGION).landmark(lm).kind if mi == 1 else None for mi, lm in zip(s.map_idx, s.landmark)}
        assert {"street", "intersection", "place"} <= kinds
    assert set(np.unique(s1.n)) == {1} and set(np.unique(s2.n)) == {10}
    # stage 1 labels are the literature-default field's decision, at every point
    from chatsearch.lab.data import resolve_map

    for i in range(0, len(s1), 97):
        m = resolve_map(s1.maps[s1.map_idx[i]])
        lm, rel = m.landmark(str(s1.landmark[i])), RELATIONS[s1.relation[i]]
        assert rel in relations_for(m, lm)
        p = field(rel, features(m, lm, s1.x[i:i + 1].astype(float), s1.y[i:i + 1].astype(float)), default_params()[rel])
        assert int(p[0] > 0.5) == s1.pos[i], (lm.id, rel)


def test_point_sets_concatenate():
    from chatsearch.lab.data import synthetic_kinds

    a, b = synthetic_kinds(1, ["named:1"], 6), synthetic_kinds(1, ["named:2", "named:3"], 6)
    c = PointSet.concat([a, b])
    assert c.maps == ["named:1", "named:2", "named:3"] and len(c) == len(a) + len(b)
    np.testing.assert_array_equal(c.map_idx[len(a):], b.map_idx + 1)
    assert list(c.landmark[:len(a)]) == list(a.landmark)


def test_weights_kinds_reads_the_header_alone(tmp_path):
    from chatsearch.ground.base import weights_kinds

    assert weights_kinds("expert") is None
    assert weights_kinds("fplgn", tmp_path / "missing.safetensors") is None
    torch = pytest.importorskip("torch")
    from chatsearch.ground.fplgn import save_weights
    from chatsearch.ground.lgn import LGNConfig, build_lgn

    torch.manual_seed(0)
    net = build_lgn(LGNConfig())
    old = save_weights(net, tmp_path / "old.safetensors", {})
    new = save_weights(net, tmp_path / "new.safetensors", {"kinds": ["building", "street"]})
    assert weights_kinds("fplgn", old) == ("building",)
    assert weights_kinds("fplgn", new) == ("building", "street")


def test_console_stand_in_takes_what_the_weights_declare(m):
    from chatsearch.ground.expert import make
    from chatsearch.ui.console import StandIn

    ex = make()
    s = StandIn("fplgn", ex, kinds=("building", "street"))
    assert s.takes(STREET, m) and s.takes("building 1", m) and not s.takes(PLACE, m)
    grid = Grid.for_map(m, 4.0)
    np.testing.assert_array_equal(s.likelihood(Observation("bag", "near", STREET), m, grid),
                                  ex.likelihood(Observation("bag", "near", STREET), m, grid))
    assert STREET in s.pending  # the expert stands in until the learned grounder has it
    s.likelihood(Observation("bag", "near", PLACE), m, grid)
    assert PLACE not in s.pending  # the expert's for good
