import pytest

from chatsearch.errors import InvalidInput
from chatsearch.world.ascii import parse_ascii_map


def test_two_blocks(two_blocks):
    m = two_blocks
    assert [b.name for b in m.buildings] == ["A", "B"]  # reading order: west to east
    a = m.building("a")
    assert a.footprint.area == pytest.approx(3 * 3 * 4.0)  # 3x3 cells of 2 m
    assert a.entrances == ((5.0, 4.0),)  # on A's south wall, the edge shared with the 'e' cell
    assert len(m.roads) == 1 and m.roads[0].centerline.length == 20.0
    assert m.bounds == (0.0, 0.0, 20.0, 12.0)


def test_concave_footprint(l_and_square):
    c = l_and_square.building("C")
    assert c.footprint.area == 12.0 and c.footprint.convex_hull.area > c.footprint.area


@pytest.mark.parametrize("text, msg", [
    ("A A\nA", "row 2 has 1 cells, row 1 has 2"),
    ("A ?", "unknown cell '\\?'"),
    (". .\n. .", "no buildings"),
    ("", "empty"),
])
def test_rejects(text, msg):
    with pytest.raises(InvalidInput, match=msg):
        parse_ascii_map(text)
