"""Simulated crowd, crowd CSV loader, curriculum data, augmentation."""

import numpy as np
import pytest
import shapely

from chatsearch.lab.crowd import population, small_concave
from chatsearch.ground.dihedral import dihedral_map, dihedral_relation
from chatsearch.lab.data import (CSV_COLUMNS, CrowdFileError, DataConfig, PointSet, build_data, crowd_split,
                                 load_crowd_csv, resolve_map, sample_points, simulate_crowd, synthetic_stage)
from chatsearch.ground.expert import ExpertGrounder
from chatsearch.ground.geometry import LandmarkFeatures
from chatsearch.vocab import RELATIONS
from chatsearch.world.regions import list_regions, load_map, load_region



def test_split_is_21_14_disjoint_and_real():
    train, test = crowd_split()
    assert len(train) == 21 and len(test) == 14 and not set(train) & set(test)
    assert set(train) | set(test) <= set(list_regions())
    assert crowd_split() == (train, test)


def test_population_is_seeded_and_varied():
    a, b = population(56, seed=0), population(56, seed=0)
    assert all(x.worker == y.worker and x.front_mode == y.front_mode and x.lapse == y.lapse
               and all(np.array_equal(x.params[r], y.params[r]) for r in RELATIONS) for x, y in zip(a, b))
    modes = {x.front_mode for x in a}
    assert modes == {"entrance", "street"} and len({x.worker for x in a}) == 56
    assert 0 < np.mean([x.lapse for x in a]) < 0.1
    assert len({round(float(x.params["near"][0]), 3) for x in a}) > 40


def test_hull_behaviour_on_small_concave_building():
    from chatsearch.world.ascii import parse_ascii_map
    m = parse_ascii_map("C C C C\nC . . C\nC . . C\n. . . .\n. . D .", cell=5.0)
    c = m.building("C")
    assert small_concave(c) and not small_concave(m.building("D"))
    ann = next(a for a in population() if a.follows_hull)
    notch = ([10.0], [15.0])  # in the U's notch: outside the silhouette, inside the hull
    sil = LandmarkFeatures(m, c, *notch)
    hull = LandmarkFeatures(m, c, *notch, hull=True)
    assert sil.d_out[0] > 0 and hull.d_out[0] == 0
    assert ann.probability("inside", sil, hull)[0] > 0.5 > ann.probability("inside", sil, None)[0]


def test_sample_points_avoid_other_buildings():
    m = load_region("kotka-rauduskatu")
    b = m.buildings[3]
    x, y = sample_points(m, b, 300, np.random.default_rng(0))
    others = shapely.union_all([o.footprint for o in m.buildings if o.id != b.id])
    assert not shapely.contains_xy(others, x, y).any()
    assert (x >= 0).all() and (x <= 200).all() and (y >= 0).all() and (y <= 200).all()


def test_simulated_crowd_rows_and_csv_round_trip(tmp_path):
    train, _ = crowd_split()
    c = simulate_crowd(train[:2], per_relation=20, workers_per_location=3, seed=5)
    assert len(c) == 14 * 20 * 3 and set(c.relation) == set(RELATIONS)
    assert set(np.unique(c.label)) <= {0, 1} and 0.05 < c.label.mean() < 0.6
    p = tmp_path / "crowd.csv"
    c.write_csv(p)
    assert p.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)
    back = load_crowd_csv(p)
    assert len(back) == len(c) and (back.label == c.label).all() and list(back.worker) == list(c.worker)
    assert np.allclose(back.x, c.x, atol=0.005)
    # reproducible
    again = simulate_crowd(train[:2], per_relation=20, workers_per_location=3, seed=5)
    assert (again.label == c.label).all() and np.allclose(again.x, c.x)


def test_simulated_labels_follow_semantics():
    """A location inside the landmark gets far more 'inside' votes than one 60 m away."""
    train, _ = crowd_split()
    c = simulate_crowd(train[:4], per_relation=200, seed=1)
    m_cache = {}
    ins, far = [], []
    for (region, lm, rel), idx in c.groups():
        if rel != "inside":
            continue
        m = m_cache.setdefault(region, load_region(region))
        d = LandmarkFeatures(m, m.building(lm), c.x[idx], c.y[idx]).d_out
        ins += list(c.label[idx][d == 0]); far += list(c.label[idx][d > 30])
    assert np.mean(ins) > 0.8 and np.mean(far) < 0.1


HEADER = ",".join(CSV_COLUMNS)


@pytest.mark.parametrize("body, msg", [
    ("region,landmark,x,y,relation,worker\n", "missing column\\(s\\) label"),
    (HEADER + "\nhelsinki-paasivuorenkatu,building 1,10,10,near,w1,2\n", "row 2: label must be 0 or 1"),
    (HEADER + "\nhelsinki-paasivuorenkatu,building 1,10,10,near,w1,1\nhelsinki-paasivuorenkatu,building 1,10,999,near,w1,0\n",
     "row 3: \\(10.0, 999.0\\) lies outside region"),
    (HEADER + "\nhelsinki-paasivuorenkatu,building 77,10,10,near,w1,1\n", "row 2: no landmark 'building 77'"),
    (HEADER + "\nhelsinki-paasivuorenkatu,building 1,10,10,underneath,w1,1\n", "row 2: unknown relation 'underneath'"),
    (HEADER + "\nnowhere,building 1,10,10,near,w1,1\n", "row 2: unknown map 'nowhere'"),
    (HEADER + "\nhelsinki-paasivuorenkatu,building 1,ten,10,near,w1,1\n", "row 2: x and y must be numbers"),
    (HEADER + "\n", "no judgements"),
])
def test_malformed_crowd_csv(tmp_path, body, msg):
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with pytest.raises(CrowdFileError, match=msg):
        load_crowd_csv(p)


def test_missing_crowd_csv(tmp_path):
    with pytest.raises(CrowdFileError, match="no such file"):
        load_crowd_csv(tmp_path / "none.csv")


def test_stage1_hard_labels_are_the_expert_boundary():
    s = synthetic_stage(1, range(2), points_per_relation=10)
    assert set(np.unique(s.pos)) <= {0, 1} and (s.n == 1).all()
    ex = ExpertGrounder()
    for i in range(0, len(s), 37):
        m = resolve_map(s.maps[s.map_idx[i]])
        rel = RELATIONS[s.relation[i]]
        p = ex.likelihood_at(rel, s.landmark[i], m, np.array([s.x[i]]), np.array([s.y[i]]))[0]
        assert int(p > 0.5) == s.pos[i]


def test_stage2_soft_labels_have_repeated_draws(tmp_path):
    s = synthetic_stage(2, range(2), points_per_relation=10, trials=10)
    frac = s.pos / s.n
    assert (s.n == 10).all() and ((frac > 0) & (frac < 1)).mean() > 0.1
    s.save(tmp_path / "s2.npz")
    back = PointSet.load(tmp_path / "s2.npz")
    assert back.maps == s.maps and (back.pos == s.pos).all() and back.meta == {"stage": 2}


def test_synthetic_stage_on_a_training_region_labels_every_building():
    train, test = crowd_split()
    s = synthetic_stage(1, [train[0], 3], points_per_relation=8, landmarks_per_map=4)
    assert s.maps == [train[0], "procedural:3"]
    region = load_region(train[0])
    on_region = s.map_idx == 0
    assert set(s.landmark[on_region]) == {b.id for b in region.buildings}
    # the same density of points per landmark as on a procedural map (8 per relation over 4 landmarks)
    assert on_region.sum() == len(RELATIONS) * round(8 * len(region.buildings) / 4)
    ex = ExpertGrounder()
    for i in np.flatnonzero(on_region)[::29]:
        p = ex.likelihood_at(RELATIONS[s.relation[i]], s.landmark[i], region, s.x[i:i + 1], s.y[i:i + 1])
        assert int(p[0] > 0.5) == s.pos[i]


def test_pointset_from_crowd_pools_judgements():
    train, _ = crowd_split()
    c = simulate_crowd(train[:1], per_relation=10, workers_per_location=3, seed=2)
    ps = PointSet.from_crowd(c)
    assert int(ps.n.sum()) == len(c) and int(ps.pos.sum()) == int(c.label.sum())
    assert (ps.n == 3).mean() > 0.9


def test_dihedral_augmentation_relabels_compass():
    assert dihedral_relation("north of", 1, False) == "west of"
    assert dihedral_relation("east of", 0, True) == "west of"
    assert dihedral_relation("near", 3, True) == "near"
    m = load_map()
    ex = ExpertGrounder()
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0, 200, 50), rng.uniform(0, 200, 50)
    for k in range(4):
        for mirror in (False, True):
            m2, tf = dihedral_map(m, k, mirror)
            x2, y2 = tf(x, y)
            for rel in ("north of", "near", "inside", "east of"):
                a = ex.likelihood_at(rel, "building 3", m, x, y)
                b = ex.likelihood_at(dihedral_relation(rel, k, mirror), "building 3", m2, x2, y2)
                np.testing.assert_allclose(a, b, atol=1e-6)


@pytest.mark.slow
def test_build_data_small_and_cached(tmp_path):
    cfg = DataConfig(stage1_maps=2, stage2_maps=2, points_per_relation=4, crowd_train_per_relation=21,
                     crowd_test_per_relation=14)
    paths = build_data(cfg, root=tmp_path / "d")
    for p in (paths.stage1, paths.stage2, paths.crowd_train, paths.crowd_test, paths.meta):
        assert p.exists()
    stamp = paths.stage1.stat().st_mtime_ns
    assert build_data(cfg, root=tmp_path / "d").stage1.stat().st_mtime_ns == stamp  # reused
    assert "simulated" in paths.meta.read_text()
    # stages 1-2 also label the crowd's training regions, never a test region, and their
    # validation maps (the last 10 %) stay procedural
    train, test = crowd_split()
    for stage in (paths.stage1, paths.stage2):
        maps = PointSet.load(stage).maps
        assert maps[:len(train)] == train and not set(maps) & set(test)
        assert all(k.startswith("procedural:") for k in maps[len(maps) - len(maps) // 10:])
    assert DataConfig(train_regions_in_synthetic=False).digest() == "30300aec58d2"  # data built before the option


@pytest.mark.slow
def test_stage2_teacher_fitted_on_the_training_crowd(tmp_path):
    import json

    small = dict(stage1_maps=2, stage2_maps=2, points_per_relation=4, crowd_train_per_relation=42,
                 crowd_test_per_relation=14)
    plain, fitted = DataConfig(**small, stage2_teacher="default"), DataConfig(**small)
    assert fitted.stage2_teacher == "fitted"
    assert plain.digest() != fitted.digest()
    a, b = build_data(plain, root=tmp_path / "a"), build_data(fitted, root=tmp_path / "b")
    meta = json.loads(b.meta.read_text())
    assert json.loads(a.meta.read_text())["stage2_teacher"] is None
    assert set(meta["stage2_teacher"]) == set(RELATIONS)
    s1a, s1b, s2a, s2b = (PointSet.load(p) for p in (a.stage1, b.stage1, a.stage2, b.stage2))
    np.testing.assert_array_equal(s1a.pos, s1b.pos)  # stage 1 and the points are the same ...
    np.testing.assert_array_equal(s2a.x, s2b.x)
    assert (s2a.pos != s2b.pos).any()  # ... stage 2's labels come from another teacher
    with pytest.raises(ValueError, match="stage2_teacher"):
        build_data(DataConfig(**small, stage2_teacher="oracle"), root=tmp_path / "c")


def test_crowd_oracle_is_the_floor():
    from chatsearch.ground.chance import ChanceGrounder
    from chatsearch.lab.crowd import CrowdOracle
    from chatsearch.lab.evaluate import evaluate

    train, _ = crowd_split()
    c = simulate_crowd(train[:1], per_relation=30, seed=4)
    ev = evaluate({"oracle": CrowdOracle(), "defaults": ExpertGrounder(), "chance": ChanceGrounder()}, c)
    m = ev.summary()["models"]
    assert m["oracle"]["mean_nll"] < m["chance"]["mean_nll"]
    assert m["oracle"]["mean_nll"] < m["defaults"]["mean_nll"] + 0.05


@pytest.mark.slow
def test_dihedral_image_equals_rasterising_the_turned_map():
    """The training augmentation flips/turns the rasterised window; that must be the window of
    the mirrored/turned map (``dihedral_map``), with the same queries and relabelled compass."""
    from chatsearch.ground.geometry import LandmarkFeatures
    from chatsearch.ground.lgn import LGNConfig
    from chatsearch.lab.train import dihedral_image, images_from

    cfg = LGNConfig()
    ps = synthetic_stage(1, [5, 7], 6, landmarks_per_map=2)
    keys = sorted(set(zip(ps.map_idx.tolist(), ps.landmark.tolist())), key=lambda k: (k[0], int(k[1].split()[1])))
    # where a landmark's entrance normals cancel, its facing is a convention, not a direction
    clear = []
    for mi, lm in keys:
        m = resolve_map(ps.maps[mi])
        b = m.building(lm)
        f = LandmarkFeatures(m, b, np.zeros(0), np.zeros(0))
        clear.append(np.hypot(*f.front("entrance").normals.mean(axis=0)) > 0.3)
    assert any(clear)
    base = images_from(ps, cfg)
    for k in range(4):
        for mirror in (False, True):
            slow = images_from(ps, cfg, dihedral=(k, mirror))
            for ok, a, b in zip(clear, base, slow):
                fast = dihedral_image(a, k, mirror)
                np.testing.assert_allclose(fast.q, b.q, atol=1e-4)
                assert (fast.rel == b.rel).all()
                chans = slice(None) if ok else [c for c in range(cfg.in_channels) if c not in (10, 11)]
                np.testing.assert_allclose(fast.raster[chans].astype(np.float32), b.raster[chans].astype(np.float32),
                                           atol=2e-3)
