"""Crowd B: the second SIMULATED crowd (literature forms, not the expert's families)."""

import numpy as np
import pytest
from shapely.geometry import LineString, box

from chatsearch.ground.geometry import LandmarkFeatures
from chatsearch.lab.crowd_b import CrowdBOracle, front_direction, population
from chatsearch.lab.data import DataConfig, build_data, crowd_oracle, crowd_split, load_crowd_csv, simulate_crowd
from chatsearch.vocab import RELATIONS
from chatsearch.world.types import Building, Map, Road


@pytest.fixture(scope="module")
def town():
    """Landmark ``building 1`` (40 x 40 m, entrance on its south wall), a second building 30 m
    east of it, and a road along y = 60, 20 m south of the landmark."""
    lm = Building("building 1", box(80, 80, 120, 120), entrances=((100.0, 80.0),))
    other = Building("building 2", box(150, 80, 170, 120))
    road = Road(LineString([(0, 60), (200, 60)]), highway="residential")
    return Map("crowd-b-test", (0, 0, 200, 200), (lm, other), (road,))


@pytest.fixture(scope="module")
def oracle():
    return CrowdBOracle(population(56, seed=0))


def p(oracle, m, rel, *pts):
    xs, ys = zip(*pts)
    return oracle.likelihood_at(rel, "building 1", m, np.array(xs, float), np.array(ys, float))


def test_probabilities_in_range_on_bundled_regions():
    train, test = crowd_split()
    pool = population(8, seed=0)
    rng = np.random.default_rng(0)
    from chatsearch.world.regions import load_region
    for region in (train[0], test[0]):
        m = load_region(region)
        b = m.buildings[0]
        x = rng.uniform(m.bounds[0], m.bounds[2], 40)
        y = rng.uniform(m.bounds[1], m.bounds[3], 40)
        f = LandmarkFeatures(m, b, x, y)
        for rel in RELATIONS:
            for a in pool:
                q = a.probability(rel, f)
                assert q.shape == (40,) and np.isfinite(q).all() and (q >= 0).all() and (q <= 1).all()


def test_directions_follow_the_axis(town, oracle):
    n, s, e, w = (100, 140), (100, 40), (140, 100), (60, 100)
    for rel, good, bads in (("north of", n, (s, e, w)), ("south of", s, (n, e, w)),
                            ("east of", e, (n, s, w)), ("west of", w, (n, s, e))):
        q = p(oracle, town, rel, good, *bads)
        assert q[0] > 0.5 and (q[0] > q[1:] + 0.3).all(), (rel, q)
    # AVS: straight north of the landmark beats the same distance off to the north-east
    q = p(oracle, town, "north of", (100, 140), (140, 140))
    assert q[0] > q[1]


def test_near_is_relative_to_competing_buildings(town, oracle):
    # both 20 m from the landmark; the second is 10 m from the other building
    for rel in ("near", "by"):
        lone, crowded = p(oracle, town, rel, (60, 100), (140, 100))
        assert lone > crowded + 0.1, (rel, lone, crowded)
    # size-relative: next to the wall is more "next to" than 20 m off
    close, off = p(oracle, town, "next to", (77, 100), (60, 100))
    assert close > off + 0.3


def test_inside_around_far(town, oracle):
    ins, out = p(oracle, town, "inside", (100, 100), (100, 130))
    assert ins > 0.9 and out < 0.1
    near_ring, far_away = p(oracle, town, "around", (100, 125), (100, 190))
    assert near_ring > far_away + 0.3
    far, close = p(oracle, town, "far from", (195, 195), (100, 125))
    assert far > close + 0.3


def test_across_from_needs_the_road_between(town, oracle):
    # beyond the road (y = 60) / between the road and the landmark / north, no road between
    beyond, between, north = p(oracle, town, "across from", (100, 50), (100, 70), (100, 140))
    assert beyond > 0.6 and beyond > between + 0.4 and beyond > north + 0.4


def test_front_conventions(town, oracle):
    # entrance on the south wall, road to the south, map south: every convention agrees here
    fr, bk = p(oracle, town, "in front of", (100, 70), (100, 130))
    assert fr > bk + 0.3
    fr, bk = p(oracle, town, "behind", (100, 70), (100, 130))
    assert bk > fr + 0.3
    # a building whose entrance faces east and whose road runs north of it: three fronts
    b = Building("building 1", box(80, 80, 120, 120), entrances=((120.0, 100.0),))
    m = Map("fronts", (0, 0, 200, 200), (b,), (Road(LineString([(0, 140), (200, 140)])),))
    np.testing.assert_allclose(front_direction(m, b, "entrance"), (1, 0), atol=1e-6)
    np.testing.assert_allclose(front_direction(m, b, "road"), (0, 1), atol=1e-6)
    np.testing.assert_allclose(front_direction(m, b, "south"), (0, -1), atol=1e-6)
    # no entrance: the road side; no road either: south
    bare = Map("bare", (0, 0, 200, 200), (Building("building 1", box(80, 80, 120, 120)),))
    np.testing.assert_allclose(front_direction(bare, bare.buildings[0], "entrance"), (0, -1), atol=1e-6)


def test_population_is_seeded_varied_and_labelled_simulated():
    a, b, c = population(56, seed=0), population(56, seed=0), population(56, seed=1)
    assert [x.worker for x in a] == [f"simb-w{k:02d}" for k in range(1, 57)]
    assert all(x == y for x, y in zip(a, b))
    assert any(x.params != y.params for x, y in zip(a, c))
    assert {x.front_mode for x in a} == {"entrance", "road", "south"}
    assert 0 < np.mean([x.lapse for x in a]) < 0.1
    assert len({round(x.params["near"][0], 4) for x in a}) > 40
    import chatsearch.lab.crowd_b as mod
    assert "SIMULATED" in mod.__doc__


def test_simulated_crowd_b_is_reproducible_and_differs_from_a():
    _, test = crowd_split()
    b1 = simulate_crowd(test[:2], per_relation=28, seed=3, crowd_model="b")
    b2 = simulate_crowd(test[:2], per_relation=28, seed=3, crowd_model="b")
    a = simulate_crowd(test[:2], per_relation=28, seed=3, crowd_model="a")
    assert (b1.label == b2.label).all() and np.array_equal(b1.x, b2.x)
    assert all(str(w).startswith("simb-w") for w in b1.worker)
    assert np.array_equal(a.x, b1.x) and (a.label != b1.label).any()  # the same points, other answers
    with pytest.raises(ValueError, match="crowd_model"):
        simulate_crowd(test[:1], per_relation=14, crowd_model="c")


def test_expert_is_far_from_crowd_b_but_not_from_crowd_a():
    """The fitted expert's gap to each crowd's own floor (its oracle), on the same points."""
    from chatsearch.ground.expert import ExpertGrounder
    from chatsearch.lab.evaluate import evaluate

    _, test = crowd_split()
    expert = ExpertGrounder.load()
    gap = {}
    for model in "ab":
        c = simulate_crowd(test[:2], per_relation=42, seed=7, crowd_model=model)
        s = evaluate({"oracle": crowd_oracle(model), "expert": expert}, c).summary()["models"]
        gap[model] = s["expert"]["mean_nll"] - s["oracle"]["mean_nll"]
        assert s["oracle"]["mean_nll"] < s["expert"]["mean_nll"]
    assert gap["b"] > gap["a"] + 0.05, gap


def test_data_config_digest_and_build(tmp_path):
    import argparse

    from chatsearch.cli._common import data_args, data_config

    assert DataConfig().digest() == "d5ba77d22476"  # crowd "a" keeps the digest of data built before
    assert DataConfig(stage2_teacher="default").digest() == "596c534cdd48"
    assert DataConfig(train_regions_in_synthetic=False).digest() == "30300aec58d2"
    assert DataConfig(crowd_model="b").digest() not in ("d5ba77d22476",)
    ap = argparse.ArgumentParser()
    data_args(ap)
    assert data_config(ap.parse_args([])).crowd_model == "a"
    assert data_config(ap.parse_args(["--crowd-model", "b", "--small"])).crowd_model == "b"
    cfg = DataConfig(stage1_maps=1, stage2_maps=1, points_per_relation=2, crowd_train_per_relation=14,
                     crowd_test_per_relation=14, stage2_teacher="default", train_regions_in_synthetic=False,
                     crowd_model="b")
    paths = build_data(cfg, root=tmp_path / "d")
    crowd = load_crowd_csv(paths.crowd_test)
    assert all(str(w).startswith("simb-w") for w in crowd.worker)
    assert "B" in paths.meta.read_text() and "not human data" in paths.meta.read_text()
    with pytest.raises(ValueError, match="crowd_model"):
        build_data(DataConfig(crowd_model="z"), root=tmp_path / "z")
