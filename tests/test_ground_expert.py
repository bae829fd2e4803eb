"""Expert rules: every vectorised field against a slow per-point reference twin, and the
grid path against the per-point path."""

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Point

from chatsearch.errors import UnknownLandmark
from chatsearch.ground.base import P_MIN, get_grounder, negate, observation_likelihood
from chatsearch.ground.expert import ExpertGrounder, fit_relation
from chatsearch.ground.geometry import LandmarkFeatures, grid_boundary_distance
from chatsearch.ground.semantics import SPECS, default_params, field
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.regions import load_map
from chatsearch.world.types import Grid


def sig(z):
    return 1.0 / (1.0 + math.exp(-z))


def slow_field(rel, m, b, x, y, params, front_mode="entrance"):
    """Per-point reference: plain Python and shapely predicates, no numpy vectorisation."""
    fp = b.footprint
    p = Point(x, y)
    inside = fp.contains(p)
    d = 0.0 if inside else fp.distance(p)
    sd = -fp.boundary.distance(p) if inside else d
    size = math.sqrt(fp.area) / 10.0
    fam = SPECS[rel].family
    lapse = params[-1]
    if fam == "distance":
        t0, t1, s, k_in, _ = params
        g = sig((t0 + t1 * size - d) / s) * (1 - (1 - k_in) * sig(-sd / 0.5))
    elif fam == "far":
        t0, t1, s, _ = params
        g = sig((d - t0 - t1 * size) / s)
    elif fam == "inside":
        o, s, _ = params
        g = sig((o - sd) / s)
    else:
        a, R, mm, w, s, _ = params
        verts = list(fp.convex_hull.exterior.coords)

        def face(n):
            norm = math.hypot(n[0], n[1])
            n = (n[0] / norm, n[1] / norm)
            t = (-n[1], n[0])
            h = max(vx * n[0] + vy * n[1] for vx, vy in verts)
            proj = [vx * t[0] + vy * t[1] for vx, vy in verts]
            u = x * n[0] + y * n[1] - h
            v = abs(x * t[0] + y * t[1] - (max(proj) + min(proj)) / 2) - (max(proj) - min(proj)) / 2
            return u, v

        def cone(u, v):
            return sig((u + a) / s) * sig((R - u) / (0.2 * R + 1)) * sig((mm + w * max(u, 0) - v) / 2)

        f = LandmarkFeatures(m, b, [x], [y])  # only for the front/street references
        compass = {"north of": (0, 1), "south of": (0, -1), "east of": (1, 0), "west of": (-1, 0)}
        if rel in compass:
            g = cone(*face(compass[rel]))
        elif rel == "across from":
            n, dist, width = f.street
            u, v = face(n)
            g = cone(u - dist - width / 2, v)
        else:
            fr = f.front(front_mode)
            if rel == "behind":
                g = cone(*face(-fr.normals.mean(axis=0)))
            elif fr.face:
                g = cone(*face(fr.normals[0]))
            else:
                cones = []
                for (ox, oy), (nx, ny) in zip(fr.origins, fr.normals):
                    dx, dy = x - ox, y - oy
                    cones.append(cone(dx * nx + dy * ny, abs(-dx * ny + dy * nx)))
                g = max(cones)
        if rel != "across from":
            g *= 1 - sig(-sd / 0.5)
    return lapse / 2 + (1 - lapse) * g


@pytest.mark.parametrize("rel", RELATIONS)
def test_field_matches_slow_twin(rel):
    m = load_map("helsinki-paasivuorenkatu")
    rng = np.random.default_rng(1)
    params = default_params()[rel]
    for b in (m.building("building 3"), m.building("building 9")):  # with and without entrances
        x = rng.uniform(0, 200, 60)
        y = rng.uniform(0, 200, 60)
        fast = field(rel, LandmarkFeatures(m, b, x, y), params)
        slow = np.array([slow_field(rel, m, b, xi, yi, params) for xi, yi in zip(x, y)])
        np.testing.assert_allclose(fast, slow, atol=1e-9)


def test_grid_distance_matches_shapely():
    m = load_map("kotka-rauduskatu")
    g = Grid.for_map(m, 2.0)
    X, Y = g.centers()
    for b in m.buildings[:5]:
        ref = shapely.distance(b.footprint.boundary, shapely.points(X.ravel(), Y.ravel())).reshape(g.shape)
        np.testing.assert_allclose(grid_boundary_distance(g.xs(), g.ys(), b.footprint), ref, atol=1e-3)


@pytest.mark.parametrize("rel", RELATIONS)
def test_grid_path_equals_point_path(rel):
    m = load_map()
    grid = Grid.for_map(m, 4.0)
    ex = ExpertGrounder()
    full = ex.likelihood(Observation("bag", rel, "building 3"), m, grid)
    X, Y = grid.centers()
    pts = ex.likelihood_at(rel, "building 3", m, X.ravel(), Y.ravel()).reshape(grid.shape)
    assert full.shape == grid.shape
    np.testing.assert_allclose(full, pts, atol=1e-5)
    assert full.min() >= P_MIN and full.max() <= 1 - P_MIN


def test_semantics_are_sensible():
    m = load_map()
    grid = Grid.for_map(m, 2.0)
    ex = ExpertGrounder()
    b = m.building("building 9")
    c = shapely.centroid(b.footprint)
    r, col = grid.world_to_cell(c.x, c.y)
    p = {rel: ex.likelihood(Observation("bag", rel, b.id), m, grid) for rel in RELATIONS}
    assert p["inside"][r, col] > 0.9 and p["far from"][r, col] < 0.1
    assert p["near"][r, col + 8] > p["near"][r, col + 40]  # 16 m vs 80 m east
    assert p["north of"][r + 20, col] > 0.5 > p["north of"][r - 20, col]
    assert p["east of"][r, col + 20] > 0.5 > p["west of"][r, col + 20]


def test_negation_in_one_place():
    m = load_map()
    grid = Grid.for_map(m, 4.0)
    ex = ExpertGrounder()
    o = Observation("bag", "near", "building 2")
    p = observation_likelihood(ex, o, m, grid)
    q = observation_likelihood(ex, Observation("bag", "near", "building 2", negated=True), m, grid)
    np.testing.assert_allclose(p + q, 1.0)
    np.testing.assert_array_equal(negate(p, False), p)


def test_unknown_landmark_and_grounder():
    m = load_map()
    with pytest.raises(UnknownLandmark):
        ExpertGrounder().likelihood(Observation("bag", "near", "building 99"), m, Grid.for_map(m, 4.0))
    with pytest.raises(Exception, match="unknown grounder 'magic'; use one of: chance, clgn, expert, fplgn"):
        get_grounder("magic")


def test_fit_recovers_parameters():
    """MLE on labels drawn from known parameters gets close to them."""
    m = load_map()
    rng = np.random.default_rng(0)
    truth = np.array([12.0, 1.0, 3.0, 0.3, 0.05])
    groups = []
    for b in m.buildings[:6]:
        x, y = rng.uniform(0, 200, 400), rng.uniform(0, 200, 400)
        f = LandmarkFeatures(m, b, x, y)
        p = field("near", f, truth)
        groups.append((f, (rng.random(400) < p).astype(float), np.ones(400)))
    est, nll = fit_relation("near", groups, restarts=1)
    assert abs(est[0] + est[1] * 0 - truth[0]) < 4.0 and 0 < nll < 0.6
    # and the fit is no worse than the truth on its own data
    def total(th):
        return sum(-(pos * np.log(field("near", f, th)) + (n - pos) * np.log1p(-field("near", f, th))).sum()
                   for f, pos, n in groups)
    assert total(est) <= total(truth) + 1e-6
