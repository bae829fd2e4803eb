"""A street seen in windows along it (``LGNConfig.follow_m``): one window per stretch, each point
in its stretch's window, in training and in grounding; other kinds keep their one window."""

import numpy as np
import pytest
import shapely
import torch

from chatsearch.cli import main
from chatsearch.ground.fplgn import LGNGrounder
from chatsearch.ground.lgn import LGNConfig, build_lgn
from chatsearch.ground.window import anchor_of, landmark_window, street_anchors
from chatsearch.lab.data import PointSet, simulate_kinds
from chatsearch.lab.train import images_from
from chatsearch.vocab import Observation
from chatsearch.world.regions import load_region
from chatsearch.world.types import LANDMARK_KINDS, Grid

REGION, STREET = "helsinki-paasivuorenkatu", "Paasivuorenkatu"
FOLLOW = LGNConfig(widths=(8, 8, 8, 8), fpn_channels=8, follow_m=96.0)


@pytest.fixture(scope="module")
def m():
    return load_region(REGION)


@pytest.fixture(scope="module")
def nets():
    torch.manual_seed(0)
    follow = build_lgn(FOLLOW).eval()
    plain = build_lgn(LGNConfig(**{**FOLLOW.to_dict(), "follow_m": 0.0})).eval()
    plain.load_state_dict(follow.state_dict())
    return plain, follow


def test_anchors_along_a_street(m):
    st = m.landmark(STREET)
    a = street_anchors(m, STREET, FOLLOW)
    assert len(a) == int(np.ceil(st.geometry.length / 96.0)) > 1
    assert (shapely.distance(st.geometry, shapely.points(a)) < 1e-6).all()  # on the street
    assert street_anchors(m, "building 3", FOLLOW) is None
    assert street_anchors(m, STREET, LGNConfig()) is None
    # a point on the street beside an anchor is seen in that anchor's window
    which = anchor_of(m, STREET, FOLLOW, a[:, 0] + 0.01, a[:, 1])
    assert list(which) == list(range(len(a)))
    w = landmark_window(m, STREET, FOLLOW, a[1])
    assert w.origin == pytest.approx((a[1][0] - 96.0, a[1][1] - 96.0))


def test_grounding_follows_the_street_and_leaves_other_kinds(m, nets):
    plain, follow = nets
    kinds = {"kinds": list(LANDMARK_KINDS)}
    gp, gf = LGNGrounder(plain, kinds, views=2), LGNGrounder(follow, kinds, views=2)
    grid = Grid.for_map(m, 4.0)
    for name in ("building 3", "corner of Paasivuorenkatu and Saariniemenkatu"):
        o = Observation("bag", "near", name)
        np.testing.assert_array_equal(gp.likelihood(o, m, grid), gf.likelihood(o, m, grid))
    o = Observation("bag", "near", STREET)
    p = gf.likelihood(o, m, grid)
    assert p.shape == grid.shape and np.isfinite(p).all() and (0 < p).all() and (p < 1).all()
    assert np.abs(p - gp.likelihood(o, m, grid)).max() > 1e-4  # other windows, another picture
    X, Y = grid.centers()
    idx = np.array([5, 1000, 2000, 2400])
    x, y = X.ravel()[idx], Y.ravel()[idx]
    np.testing.assert_allclose(gf.likelihood_at("near", STREET, m, x, y), p.ravel()[idx], rtol=1e-5)
    np.testing.assert_allclose(gf.likelihood_many(["near"] * 4, STREET, m, x, y), p.ravel()[idx], rtol=1e-5)


def test_training_images_one_per_stretch(m):
    ps = PointSet.from_crowd(simulate_kinds([REGION], 30, seed=7))
    plain = images_from(ps, LGNConfig())
    follow = images_from(ps, FOLLOW)
    assert sum(len(i.q) for i in plain) == sum(len(i.q) for i in follow) == len(ps.x)
    n_streets = len({str(lm) for lm in ps.landmark if m.landmark(str(lm)).kind == "street"})
    assert len(follow) > len(plain) and len(plain) - n_streets < len(follow)
    w = FOLLOW.window_px

    def inside(images):  # the share of street points inside their window
        q = np.concatenate([im.q for im in images if LANDMARK_KINDS[im.kind] == "street"])
        return float(((q >= 0) & (q <= w)).all(axis=1).mean())

    assert inside(follow) > inside(plain)


@pytest.mark.parametrize("argv", [["train", "--arch", "fplgn", "--follow-street", "5"],
                                  ["train", "--arch", "expert", "--follow-street", "96"]])
def test_cli_follow_street_refuses_in_one_line(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "--follow-street" in err and len(err.splitlines()) == 1
