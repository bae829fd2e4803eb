import numpy as np
import pytest
from shapely.geometry import Point

from chatsearch.errors import UnknownLandmark
from chatsearch.world.procedural import procedural_map
from chatsearch.world.raster import CHANNELS, ENTRANCE_RADIUS_M, rasterize
from chatsearch.world.regions import load_map
from chatsearch.world.types import Grid


def slow_rasterize(m, reference, grid):
    """Per-cell reference twin: one shapely predicate per cell centre."""
    ref = m.building(reference)
    out = np.zeros((4,) + grid.shape, dtype=np.float32)
    for i, y in enumerate(grid.ys()):
        for j, x in enumerate(grid.xs()):
            p = Point(x, y)
            inside = [b for b in m.buildings if b.footprint.contains(p)]
            out[0, i, j] = any(b.id == ref.id for b in inside)
            out[1, i, j] = any(b.id != ref.id for b in inside) and not out[0, i, j]
            r = max(ENTRANCE_RADIUS_M, grid.cell / 2)
            out[2, i, j] = any(Point(e.x, e.y).distance(p) < r for e in m.entrances)
            out[3, i, j] = any(rd.centerline.distance(p) < max(rd.width / 2, grid.cell / 2) for rd in m.roads)
    return out


@pytest.mark.parametrize("make, ref, cell", [
    (lambda: procedural_map(2, size=(120.0, 90.0), block=40.0), "building 2", 1.0),
    (lambda: load_map("helsinki-paasivuorenkatu"), "building 3", 4.0),
])
def test_matches_slow_reference(make, ref, cell):
    m = make()
    grid = Grid.for_map(m, cell)
    fast, slow = rasterize(m, ref, grid), slow_rasterize(m, ref, grid)
    assert fast.dtype == np.float32 and fast.shape == (len(CHANNELS),) + grid.shape
    # buffered circles are polygons: allow disagreement only in cells right on a buffer's rim
    for c in range(4):
        diff = np.abs(fast[c] - slow[c]).sum()
        assert diff <= (0 if c < 2 else 0.01 * grid.shape[0] * grid.shape[1]), CHANNELS[c]


def test_channels_on_fixture(two_blocks):
    grid = Grid.for_map(two_blocks, 2.0)  # one raster cell per ASCII cell
    r = rasterize(two_blocks, "A", grid)
    north_up = r[:, ::-1]  # rows to ASCII order
    assert north_up[0].astype(int).tolist()[1] == [0, 1, 1, 1, 0, 0, 0, 0, 0, 0]
    assert north_up[1].astype(int).tolist()[1] == [0, 0, 0, 0, 0, 0, 1, 1, 1, 0]
    assert north_up[3].astype(int).tolist()[5] == [1] * 10  # the road row
    assert north_up[2, 4, 2] == 1 and north_up[2].sum() <= 4  # around the entrance only
    assert r[0].sum() == 9 and r[1].sum() == 9
    b = rasterize(two_blocks, "building 2", grid)
    assert (b[0] == r[1]).all() and (b[1] == r[0]).all() and (b[2:] == r[2:]).all()


def test_unknown_reference(two_blocks):
    with pytest.raises(UnknownLandmark):
        rasterize(two_blocks, "building 9", Grid.for_map(two_blocks))


def test_cached_layers_are_read_only(two_blocks):
    grid = Grid.for_map(two_blocks, 1.0)
    r = rasterize(two_blocks, "A", grid)
    r[:] = 0  # the caller's copy is theirs
    assert rasterize(two_blocks, "A", grid).sum() > 0


def test_distance_channels_match_brute_force(two_blocks):
    from chatsearch.world.raster import DISTANCE_CLIP, DISTANCE_SCALE_M, distance_channels

    grid = Grid.for_map(two_blocks, 1.0)
    binary = rasterize(two_blocks, "A", grid)
    d = distance_channels(two_blocks, "A", grid, binary) * DISTANCE_SCALE_M
    fp = two_blocks.building("A").footprint
    X, Y = grid.centers()
    for i in range(grid.shape[0]):
        for j in range(grid.shape[1]):
            p = Point(X[i, j], Y[i, j])
            want = -fp.boundary.distance(p) if fp.contains(p) else fp.distance(p)
            assert d[0, i, j] == pytest.approx(want, abs=1e-3)
            for k in (1, 2, 3):  # nearest cell of channel k, cell-centre to cell-centre
                rr, cc = np.nonzero(binary[k])
                want_k = np.sqrt((rr - i) ** 2 + (cc - j) ** 2).min() * grid.cell if len(rr) else DISTANCE_CLIP * DISTANCE_SCALE_M
                assert d[k, i, j] == pytest.approx(min(want_k, DISTANCE_CLIP * DISTANCE_SCALE_M), abs=1e-3)


def test_reference_channels_name_its_own_entrances_and_front_road():
    from chatsearch.world.raster import DISTANCE_CLIP, DISTANCE_SCALE_M, front_road, reference_channels

    m = load_map("helsinki-paasivuorenkatu")
    grid = Grid.for_map(m, 4.0)
    X, Y = grid.centers()
    with_ent = [b for b in m.buildings if b.entrances]
    assert with_ent and m.roads
    for b in with_ent[:3]:
        d = reference_channels(m, b.id, grid) * DISTANCE_SCALE_M
        road = front_road(m, b)
        # the front road is the one whose centre line is nearest the footprint
        assert road.centerline.distance(b.footprint) == pytest.approx(min(r.centerline.distance(b.footprint) for r in m.roads))
        cap = DISTANCE_CLIP * DISTANCE_SCALE_M
        for i, j in [(0, 0), (10, 20), (25, 25), (grid.shape[0] - 1, grid.shape[1] - 1)]:
            p = Point(X[i, j], Y[i, j])
            want_e = min(Point(e).distance(p) for e in b.entrances)  # its own entrances, not the map's
            assert d[0, i, j] == pytest.approx(min(want_e, cap), abs=1e-3)
            assert d[1, i, j] == pytest.approx(min(road.centerline.distance(p), cap), abs=1e-3)


def test_reference_channels_without_entrances_or_roads(two_blocks):
    from chatsearch.world.raster import DISTANCE_CLIP, reference_channels

    from dataclasses import replace

    bare = replace(two_blocks, buildings=tuple(replace(b, entrances=()) for b in two_blocks.buildings), roads=(), _cache={})
    d = reference_channels(bare, "A", Grid.for_map(bare, 1.0))
    assert d.shape[0] == 2 and np.all(d == DISTANCE_CLIP)
