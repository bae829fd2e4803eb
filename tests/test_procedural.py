from collections import Counter

import pytest
import shapely

from chatsearch.world.procedural import SHAPES, _unit_shape, procedural_map


def test_seeded_and_deterministic():
    assert procedural_map(7) == procedural_map(7)
    assert procedural_map(7) != procedural_map(8)


@pytest.mark.parametrize("seed", range(6))
def test_valid_town(seed):
    m = procedural_map(seed)
    assert 5 <= len(m.buildings) and len(m.roads) >= 2
    frame = shapely.box(*m.bounds)
    fps = [b.footprint for b in m.buildings]
    assert all(frame.contains(f) and f.is_valid for f in fps)
    assert shapely.union_all(fps).area == pytest.approx(sum(f.area for f in fps))  # no overlaps
    streets = shapely.union_all([r.centerline.buffer(r.width / 2) for r in m.roads])
    assert not any(f.intersects(streets) for f in fps)  # nothing built on a street
    for b in m.buildings:
        assert 1 <= len(b.entrances) <= 3
        assert all(b.footprint.exterior.distance(shapely.Point(p)) < 1e-2 for p in b.entrances)
    names = [b.name for b in m.buildings if b.name]
    assert len(names) == len(set(names))


def test_all_shapes_occur_and_have_their_topology():
    seen = Counter()
    for seed in range(30):
        for b in procedural_map(seed).buildings:
            fp = b.footprint
            seen["courtyard" if len(fp.interiors) else ("convex" if fp.convex_hull.area - fp.area < 1e-6 else "concave")] += 1
    assert seen["courtyard"] > 0 and seen["concave"] > 0 and seen["convex"] > 0
    import numpy as np
    rng = np.random.default_rng(0)
    vertices = {k: len(_unit_shape(k, rng).exterior.coords) - 1 for k in SHAPES}
    assert vertices["rect"] == 4 and vertices["L"] == 6 and vertices["T"] == 8 and vertices["U"] == 8
    assert len(_unit_shape("courtyard", rng).interiors) == 1 and vertices["wings"] >= 12


def test_larger_map():
    m = procedural_map(1, size=(500.0, 500.0))
    assert m.bounds == (0.0, 0.0, 500.0, 500.0) and len(m.buildings) > 50
