import numpy as np
import pytest
from shapely.geometry import LineString, Polygon, box

from chatsearch.errors import InvalidInput, UnknownLandmark
from chatsearch.world.types import Building, Grid, Map, Road, road_width


def test_grid_centres_and_round_trip():
    g = Grid((10.0, 20.0), 2.0, (3, 4))
    assert g.bounds == (10.0, 20.0, 18.0, 26.0)
    np.testing.assert_allclose(g.xs(), [11, 13, 15, 17])
    np.testing.assert_allclose(g.ys(), [21, 23, 25])
    X, Y = g.centers()
    assert X.shape == Y.shape == (3, 4) and Y[0, 0] == 21 and Y[2, 0] == 25  # row 0 is south
    assert g.world_to_cell(11.9, 25.5) == (2, 0)
    assert g.cell_to_world(2, 0) == (11.0, 25.0)
    rows, cols = g.world_to_cell(X, Y)
    assert (rows == np.arange(3)[:, None]).all() and (cols == np.arange(4)[None, :]).all()
    assert g.contains_cell(2, 3) and not g.contains_cell(3, 0) and not g.contains_cell(0, -1)


def test_grid_for_map_covers_bounds(two_blocks):
    g = Grid.for_map(two_blocks, cell=3.0)
    assert g.shape == (4, 7)  # 12 m x 20 m, rounded up
    assert g.bounds[2] >= two_blocks.bounds[2] and g.bounds[3] >= two_blocks.bounds[3]


@pytest.mark.parametrize("kw, msg", [
    (dict(origin=(0, 0), cell=0.0, shape=(2, 2)), "positive number of metres"),
    (dict(origin=(0, 0), cell=1.0, shape=(0, 2)), r"H, W >= 1"),
])
def test_grid_rejects(kw, msg):
    with pytest.raises(InvalidInput, match=msg):
        Grid(**kw)


def test_building_validation():
    with pytest.raises(InvalidInput, match="must look like 'building 7'"):
        Building("Building 1", box(0, 0, 1, 1))
    with pytest.raises(InvalidInput, match="non-empty Polygon"):
        Building("building 1", Polygon())
    bowtie = Polygon([(0, 0), (1, 1), (1, 0), (0, 1)])
    with pytest.raises(InvalidInput, match="not a valid polygon"):
        Building("building 1", bowtie)
    with pytest.raises(InvalidInput, match="name must be None or a non-empty"):
        Building("building 1", box(0, 0, 1, 1), name=" ")
    assert Building("building 3", box(0, 0, 1, 1)).number == 3


def test_road_width_by_class():
    assert Road(LineString([(0, 0), (1, 0)]), "primary").width == 10.0
    assert road_width("primary_link") == 10.0 and road_width("corridor") == 3.0
    with pytest.raises(InvalidInput, match="width must be positive"):
        Road(LineString([(0, 0), (1, 0)]), width=0.0)


def test_map_validation_and_lookup():
    b1 = Building("building 1", box(0, 0, 5, 5), name="Old Library", entrances=((5, 2),))
    b2 = Building("building 2", box(10, 0, 15, 5))
    m = Map("m", (0, 0, 20, 10), (b1, b2))
    assert m.building("BUILDING 2") is b2 and m.building("old library") is b1
    assert [e.building for e in m.entrances] == ["building 1"]
    with pytest.raises(UnknownLandmark) as e:
        m.building("building 22")
    assert "building 2" in e.value.closest
    with pytest.raises(InvalidInput, match="no buildings"):
        Map("m", (0, 0, 1, 1), ())
    with pytest.raises(InvalidInput, match="duplicate building ids: building 1"):
        Map("m", (0, 0, 20, 10), (b1, b1))
    with pytest.raises(InvalidInput, match="bounds"):
        Map("m", (0, 0, 0, 10), (b1,))
