"""Belief filter and sensor models, with hypothesis property tests: no NaN, no negative mass."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from chatsearch.fusion.belief import (Belief, ZeroEvidence, entropy, human_likelihood, map_estimate, normalize,
                                      predict, update)
from chatsearch.fusion.detector import Detector, visibility
from chatsearch.world.ascii import parse_ascii_map
from chatsearch.world.raster import building_index
from chatsearch.world.types import Grid

probs = arrays(np.float64, (6, 7), elements=st.floats(0.0, 1.0, allow_nan=False))


@given(probs, probs)
@settings(max_examples=200, deadline=None)
def test_update_is_a_distribution_or_raises(prior, like):
    if prior.sum() == 0:
        return
    prior = normalize(prior)
    try:
        post = update(prior, like)
    except ZeroEvidence:
        assert (prior * like).sum() == 0
        return
    assert np.isfinite(post).all() and (post >= 0).all()
    assert post.sum() == pytest.approx(1.0)


@given(probs, st.lists(probs, min_size=1, max_size=4), st.floats(0.001, 0.5))
@settings(max_examples=150, deadline=None)
def test_human_update_never_zeroes_a_cell(prior, likes, eps):
    prior = prior + 1e-3
    b = Belief(np.ones(prior.shape, bool), normalize(prior))
    b.human_update(likes, epsilon=eps)
    assert (b.posterior > 0).all() and np.isfinite(b.posterior).all()
    assert b.posterior.sum() == pytest.approx(1.0)


def test_zero_evidence_leaves_belief_unchanged():
    free = np.ones((3, 3), bool)
    b = Belief(free)
    b.update(np.eye(3))
    before = b.posterior.copy()
    with pytest.raises(ZeroEvidence, match="no possible location"):
        b.update(1 - np.eye(3))
    np.testing.assert_array_equal(b.posterior, before)
    assert b.updates == 1


def test_bad_likelihoods_rejected():
    b = Belief(np.ones((2, 2), bool))
    with pytest.raises(ValueError, match="finite and non-negative"):
        b.update(np.array([[np.nan, 1], [1, 1]]))
    with pytest.raises(ValueError, match="shape"):
        b.update(np.ones((3, 3)))
    with pytest.raises(ValueError, match="at least one observation"):
        human_likelihood([])


def test_buildings_hold_no_mass_and_epsilon_mixing():
    free = np.array([[True, False], [True, True]])
    b = Belief(free)
    assert b.posterior[0, 1] == 0 and b.posterior.sum() == pytest.approx(1.0)
    L = np.array([[1.0, 1.0], [0.0, 0.0]])
    mixed = human_likelihood([L], epsilon=0.1)
    np.testing.assert_allclose(mixed, [[0.95, 0.95], [0.05, 0.05]])
    np.testing.assert_allclose(human_likelihood([L, L], 0.1), mixed ** 2)  # one sentence: multiplied
    b.human_update([L], epsilon=0.1)
    assert b.map_estimate() == (0, 0) and b.posterior[0, 1] == 0


@given(arrays(np.float64, (5, 5), elements=st.floats(0.0, 1.0)), st.floats(0.01, 1.0))
@settings(max_examples=100, deadline=None)
def test_predict_conserves_mass_on_free_cells(p, q):
    free = np.ones((5, 5), bool)
    free[2, 2] = False
    p = p * free
    if p.sum() == 0:
        return
    p = normalize(p)
    out = predict(p, free, q)
    assert out.sum() == pytest.approx(1.0) and (out >= 0).all() and out[2, 2] == 0


def test_static_predict_is_identity_and_entropy():
    p = normalize(np.arange(1.0, 10.0).reshape(3, 3))
    np.testing.assert_array_equal(predict(p), p)
    assert entropy(np.full((4, 4), 1 / 16)) == pytest.approx(4.0)
    assert entropy(np.eye(1)) == 0.0
    assert map_estimate(p) == (2, 2)


def test_detector_likelihoods_and_reading():
    d = Detector()
    view = np.array([[True, False]])
    np.testing.assert_allclose(d.likelihood(True, view), [[0.8, 0.2]])
    np.testing.assert_allclose(d.likelihood(False, view), [[0.2, 0.8]])
    rng = np.random.default_rng(0)
    hits = np.mean([d.read(True, rng) for _ in range(4000)])
    false_alarms = np.mean([d.read(False, rng) for _ in range(4000)])
    assert abs(hits - 0.8) < 0.03 and abs(false_alarms - 0.2) < 0.03
    with pytest.raises(ValueError, match="tpr"):
        Detector(tpr=1.0)


WALL = """
. . . . . . . . . .
. . . . A . . . . .
. . . . A . . . . .
. . . . A . . . . .
. . . . . . . . . .
"""


def slow_visible(grid, origin, rng_m, blocked, cell_r, cell_c):
    x, y = grid.cell_to_world(cell_r, cell_c)
    if (x - origin[0]) ** 2 + (y - origin[1]) ** 2 > rng_m ** 2:
        return False
    for t in np.linspace(0, 1, 200)[1:-1]:
        r, c = grid.world_to_cell(origin[0] + t * (x - origin[0]), origin[1] + t * (y - origin[1]))
        if (r, c) != (cell_r, cell_c) and blocked[r, c]:
            return False
    return True


def test_visibility_range_fov_and_occlusion():
    m = parse_ascii_map(WALL)
    grid = Grid.for_map(m, 1.0)
    blocked = building_index(m, grid) > 0
    eye = (1.5, 2.5)  # west of the wall, middle row
    v = visibility(grid, eye, 25.0)
    assert v.all()
    occ = visibility(grid, eye, 25.0, blocked)
    assert not occ[2, 8] and not occ[4, 8] and occ[2, 2] and occ[2, 4]  # the wall hides the east; its face is seen
    top = visibility(grid, (1.5, 4.5), 25.0, blocked)
    assert top[4, 8] and not top[1, 8]  # along the free top row: seen; behind the wall: not
    for r in range(grid.shape[0]):
        for c in range(grid.shape[1]):
            assert occ[r, c] == slow_visible(grid, eye, 25.0, blocked, r, c), (r, c)
    cone = visibility(grid, eye, 25.0, heading_deg=0.0, fov_deg=45.0)
    assert cone[2, 6] and not cone[4, 2] and not cone[2, 0]
    short = visibility(grid, eye, 2.0)
    assert short[2, 2] and not short[2, 5]


def test_ray_table_equals_visibility():
    from chatsearch.fusion.detector import RayTable
    from chatsearch.world.regions import load_map

    m = load_map()
    grid = Grid.for_map(m, 1.0)
    blocked = building_index(m, grid) > 0
    table = RayTable(1.0, 25.0)
    rng = np.random.default_rng(0)
    diff = total = 0
    for _ in range(20):
        r, c = int(rng.integers(200)), int(rng.integers(200))
        a = table.view(blocked, r, c)
        b = visibility(grid, grid.cell_to_world(r, c), 25.0, blocked)
        diff += int((a != b).sum())
        total += int(b.sum())
    assert total > 0 and diff <= 0.002 * total  # the same rays; a sample may land on a cell edge
