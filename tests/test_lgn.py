"""FP-LGN / C-LGN: shapes, gradients, the split head, a tiny training run, weight files, grounder."""


import numpy as np
import pytest
import torch

from chatsearch.cache import MapLRU
from chatsearch.ground.base import GrounderUnavailable, get_grounder
from chatsearch.lab.data import DataConfig, build_data
from chatsearch.ground.fplgn import LGNGrounder, MapTooSmall, load_weights, save_weights
from chatsearch.ground.lgn import LGNConfig, build_lgn
from chatsearch.lab.train import StageConfig, TrainConfig, train
from chatsearch.ground.window import landmark_window, to_window_px
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.ascii import parse_ascii_map
from chatsearch.world.regions import load_map
from chatsearch.world.types import Grid

pytestmark = [pytest.mark.torch]

TINY = LGNConfig(widths=(4, 8, 8, 8), fpn_channels=4, map_embed=16, rel_embed=8, head_hidden=16)


@pytest.mark.parametrize("cfg", [TINY, LGNConfig(arch="clgn", map_embed=16, rel_embed=8, head_hidden=16)])
def test_shapes_and_gradients(cfg):
    torch.manual_seed(0)
    net = build_lgn(cfg)
    S = cfg.window_px
    maps = torch.rand(2, cfg.in_channels, S, S).round()
    bi = torch.tensor([0, 0, 1])
    q = torch.tensor([[10.0, 20.0], [48.0, 48.0], [90.0, 5.0]])
    rel = torch.tensor([0, 5, 13])
    out = net(maps, bi, q, rel)
    assert out.shape == (3,) and torch.isfinite(out).all()
    out.sum().backward()
    grads = [p.grad for p in net.parameters() if p.requires_grad]
    assert all(g is not None for g in grads) and any(float(g.abs().sum()) > 0 for g in grads)


def test_split_head_equals_concatenation():
    """W[m; r] = W_m m + W_r r: the cached half plus the relation half is the dense layer."""
    torch.manual_seed(0)
    net = build_lgn(TINY).eval()
    m = torch.randn(5, TINY.map_embed)
    r = torch.randn(5, TINY.rel_embed)
    W = torch.cat([net.head_map.weight, net.head_rel.weight], 1)
    dense = torch.cat([m, r], 1) @ W.T + net.head_map.bias
    np.testing.assert_allclose((net.head_map(m) + net.head_rel(r)).detach(), dense.detach(), atol=1e-5)


def test_output_depends_on_relation_and_location():
    torch.manual_seed(0)
    net = build_lgn(TINY).eval()
    maps = torch.rand(1, TINY.in_channels, 96, 96).round()
    q = torch.tensor([[30.0, 30.0]] * 2)
    a = net(maps, torch.zeros(2), q, torch.tensor([0, 1]))
    b = net(maps, torch.zeros(2), torch.tensor([[30.0, 30.0], [70.0, 60.0]]), torch.tensor([0, 0]))
    assert a[0] != a[1] and b[0] != b[1]


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    cfg = DataConfig(stage1_maps=4, stage2_maps=4, points_per_relation=12, crowd_train_per_relation=84,
                     crowd_test_per_relation=28)
    return build_data(cfg, root=tmp_path_factory.mktemp("d"))


def test_tiny_training_loss_falls(tiny_data):
    tcfg = TrainConfig(stages=(1,), stage={1: StageConfig(8, 3e-3)}, batch_images=4, seed=0, max_images=8)
    events = list(train(tiny_data, tcfg, TINY))
    epochs = [e for e in events if e["event"] == "epoch"]
    assert len(epochs) == 8
    assert epochs[-1]["train_nll"] < epochs[0]["train_nll"] * 0.9
    assert events[-1]["event"] == "done" and events[-1]["history"]


def test_curriculum_runs_all_stages(tiny_data):
    tcfg = TrainConfig(stages=(1, 2, 3), stage={k: StageConfig(1, 1e-3) for k in (1, 2, 3)}, batch_images=4,
                       max_images=4)
    stages = [e["stage"] for e in train(tiny_data, tcfg, TINY) if e["event"] == "stage"]
    assert stages == [1, 2, 3]


def test_weights_round_trip_and_errors(tmp_path):
    torch.manual_seed(0)
    net = build_lgn(TINY)
    p = save_weights(net, tmp_path / "fplgn.safetensors", {"seed": 0, "data_digest": "abc"})
    net2, meta = load_weights(p, "fplgn")
    assert meta["seed"] == 0 and meta["config"]["widths"] == [4, 8, 8, 8]
    for (k, a), (_, b) in zip(net.state_dict().items(), net2.state_dict().items()):
        assert torch.equal(a, b), k
    with pytest.raises(GrounderUnavailable, match="no weights file; regenerate it with `chatsearch train --arch fplgn`"):
        load_weights(tmp_path / "none.safetensors", "fplgn")
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json}")
    with pytest.raises(GrounderUnavailable, match="corrupt weights file"):
        load_weights(bad, "fplgn")
    with pytest.raises(GrounderUnavailable, match="holds fplgn weights, not clgn"):
        load_weights(p, "clgn")
    half = save_weights(net, tmp_path / "h.safetensors", {}, half=True)
    net3, meta3 = load_weights(half)
    assert meta3["dtype"] == "float16"


def test_grounder_grid_equals_points_and_is_cached():
    torch.manual_seed(0)
    g = LGNGrounder(build_lgn(TINY).eval())
    m = load_map()
    grid = Grid.for_map(m, 5.0)
    p = g.likelihood(Observation("bag", "near", "building 3"), m, grid)
    X, Y = grid.centers()
    q = g.likelihood_at("near", "building 3", m, X.ravel(), Y.ravel()).reshape(grid.shape)
    assert p.shape == grid.shape and 0 < p.min() and p.max() < 1
    np.testing.assert_allclose(p, q, atol=1e-6)
    assert len(g._grid_cache) == 1  # the full-grid head input, cached by the grounder (not on the map)
    p2 = g.likelihood(Observation("bag", "far from", "building 3"), m, grid)
    assert not np.allclose(p, p2)


def test_grounder_learns_a_landmark_for_every_relation_within_its_budget():
    torch.manual_seed(0)
    g = LGNGrounder(build_lgn(TINY).eval())
    g._lik_cache = MapLRU(1 << 20, max_bytes=2 * len(RELATIONS) * 4 * 40 * 40)  # room for two landmarks
    m = load_map()
    grid = Grid.for_map(m, 5.0)
    assert grid.shape == (40, 40) and not g.holds(m, grid, "building 3")
    g.learn(m, grid, "building 3")
    assert g.holds(m, grid, "building 3") and len(g._lik_cache) == len(RELATIONS)
    for r in ("behind", "far from"):  # what it keeps is what it computes
        kept = g.likelihood(Observation("bag", r, "building 3"), m, grid)
        fresh = g._head(g._grid_pre(m, "building 3", grid), r).reshape(grid.shape)
        np.testing.assert_allclose(kept, fresh, rtol=1e-7, atol=0)  # kept as float32
        kept[:] = 0  # a copy: the cache keeps its own
    assert g.likelihood(Observation("bag", "far from", "building 3"), m, grid).max() > 0
    g.learn(m, grid, "building 4")
    g.learn(m, grid, "building 5")  # the least recently used landmark goes
    assert g.holds(m, grid, "building 5") and g.holds(m, grid, "building 4") and not g.holds(m, grid, "building 3")
    assert g._lik_cache.nbytes <= g._lik_cache.max_bytes


def test_window_is_landmark_centred():
    m = load_map()
    w = landmark_window(m, "building 3", TINY)
    c = m.building("building 3").footprint.centroid
    px = to_window_px(w, [c.x], [c.y])[0]
    np.testing.assert_allclose(px, [48.0, 48.0])


def test_map_too_small():
    g = LGNGrounder(build_lgn(TINY).eval())
    m = parse_ascii_map("A A .\n. . .")
    with pytest.raises(MapTooSmall, match="too small for fplgn"):
        g.likelihood(Observation("bag", "near", "building 1"), m, Grid.for_map(m))


def test_missing_weights_via_registry(tmp_path, monkeypatch):
    monkeypatch.setenv("CHATSEARCH_MODELS", str(tmp_path))
    with pytest.raises(GrounderUnavailable, match="clgn.safetensors: no weights file"):
        get_grounder("clgn")


def test_cli_reports_weight_problems(tmp_path, monkeypatch, capsys):
    from chatsearch.cli import main

    monkeypatch.setenv("CHATSEARCH_MODELS", str(tmp_path))
    assert main(["ground", "--landmark", "building 1", "--relation", "near", "--grounder", "fplgn"]) == 2
    err = capsys.readouterr().err
    assert "fplgn.safetensors: no weights file" in err and "chatsearch train --arch fplgn" in err
    (tmp_path / "clgn.safetensors").write_bytes(b"garbage")
    assert main(["ground", "--landmark", "building 1", "--relation", "near", "--grounder", "clgn"]) == 2
    assert "corrupt weights file" in capsys.readouterr().err
    m = parse_ascii_map("A A .\n. . .")
    from chatsearch.world.geojson import save_geojson
    save_geojson(m, tmp_path / "tiny.geojson")
    torch.manual_seed(0)
    save_weights(build_lgn(TINY), tmp_path / "fplgn.safetensors", {})
    assert main(["ground", "--map", str(tmp_path / "tiny.geojson"), "--landmark", "building 1", "--relation", "near",
                 "--grounder", "fplgn"]) == 2
    assert "too small for fplgn" in capsys.readouterr().err


@pytest.mark.parametrize("arch", ["fplgn", "clgn"])
def test_shipped_weights_ground_a_real_map(arch):
    """The real thing: the shipped FP-LGN and C-LGN (C-LGN is float16 on disk) on a bundled region."""
    from chatsearch.paths import models_dir

    g = LGNGrounder.load(arch, models_dir() / f"{arch}.safetensors")
    assert g.meta["arch"] == arch and g.meta["data_digest"]
    # the whole curriculum, or (FP-LGN of 0.3.0) fine-tuned on every kind from weights that had it,
    # with the expert prior (the expert it mixes in riding in its metadata)
    assert g.meta["stages"] == [1, 2, 3] or (g.meta["stages"] in ([2, 3], [3]) and g.meta["init"] and "street" in g.kinds)
    if g.net.cfg.expert_prior:
        assert g._prior is not None and g._prior.kind_params
    m = load_map()
    grid = Grid.for_map(m, 4.0)
    near = g.likelihood(Observation("bag", "near", "building 3"), m, grid)
    far = g.likelihood(Observation("bag", "far from", "building 3"), m, grid)
    assert near.shape == grid.shape and 0 < near.min() and near.max() < 1
    c = m.building("building 3").footprint.centroid
    r, col = grid.world_to_cell(c.x + 15, c.y)
    assert near[r, col] > far[r, col]  # 15 m from the building: near, not far


def test_pose_channels_follow_the_landmark_axes():
    from chatsearch.ground.window import landmark_axes, lgn_input, pose_channels
    from chatsearch.world.raster import DISTANCE_SCALE_M

    m = load_map()
    with_ent = next(b for b in m.buildings if len(b.entrances) == 1)
    bare = next(b for b in m.buildings if not b.entrances)
    ax = landmark_axes(m, with_ent.id)
    np.testing.assert_allclose(np.hypot(*ax.T), 1.0)
    np.testing.assert_allclose(landmark_axes(m, bare.id)[0], landmark_axes(m, bare.id)[1])  # no entrance: street side
    grid = landmark_window(m, with_ent.id, LGNConfig())
    pose = pose_channels(m, with_ent.id, grid) * DISTANCE_SCALE_M
    c = np.array(with_ent.footprint.centroid.coords[0])
    e = np.array(with_ent.entrances[0])
    for p in (c + 20 * ax[0], c - 20 * ax[0], c + 15 * np.array([-ax[0][1], ax[0][0]])):
        r, col = grid.world_to_cell(*p)
        cell = np.array(grid.cell_to_world(r, col))
        want = [(cell - c) @ ax[0], (cell - c) @ [-ax[0][1], ax[0][0]], (cell - c) @ ax[1], (cell - c) @ [-ax[1][1], ax[1][0]]]
        np.testing.assert_allclose(pose[:, r, col], want, atol=1e-3)
    # the entrance side faces out of the wall the entrance is on: out there it is positive
    r, col = grid.world_to_cell(*(e + 8 * ax[0]))
    assert pose[0, r, col] > 0
    x = lgn_input(m, with_ent.id, LGNConfig())
    assert x.shape == (25, 96, 96) and np.isfinite(x).all()
    for c in (14, 19):
        assert lgn_input(m, with_ent.id, LGNConfig(in_channels=c)).shape == (c, 96, 96)
    with pytest.raises(ValueError, match="in_channels"):
        lgn_input(m, with_ent.id, LGNConfig(in_channels=6))


def test_facing_channels_are_the_semantics_coordinates():
    """The facing channels hold the (u, v) the directional semantics use: the entrance cone of
    "in front of" (entrance reading), the street face (street reading) and "across from"; the
    compass channels those of the four compass relations."""
    from chatsearch.ground.geometry import LandmarkFeatures
    from chatsearch.ground.semantics import directional_uv
    from chatsearch.ground.window import compass_channels, facing_channels
    from chatsearch.world.raster import DISTANCE_CLIP, DISTANCE_SCALE_M

    m = load_map()
    for b in (next(b for b in m.buildings if len(b.entrances) == 1), next(b for b in m.buildings if not b.entrances)):
        grid = landmark_window(m, b.id, LGNConfig())
        got = facing_channels(m, b.id, grid).reshape(5, -1)
        X, Y = grid.centers()
        f = LandmarkFeatures(m, b, X, Y)
        lim = DISTANCE_CLIP * DISTANCE_SCALE_M
        for chans, rel, mode in (((0, 1), "in front of", "entrance"), ((2, 3), "in front of", "street"),
                                 ((4, 3), "across from", "entrance")):
            (u, v), = directional_uv(rel, f, mode)
            for c, want in zip(chans, (u, v)):
                np.testing.assert_allclose(got[c] * DISTANCE_SCALE_M, np.clip(want, -lim, lim), atol=1e-3)
        compass = compass_channels(m, b.id, grid).reshape(6, -1) * DISTANCE_SCALE_M
        for chans, rel in (((0, 4), "north of"), ((1, 5), "east of"), ((2, 4), "south of"), ((3, 5), "west of")):
            (u, v), = directional_uv(rel, f, "entrance")
            for c, want in zip(chans, (u, v)):
                np.testing.assert_allclose(compass[c], np.clip(want, -lim, lim), atol=1e-3)


def test_query_sample_reads_the_input_at_the_query():
    net = build_lgn(TINY)
    assert TINY.query_sample
    maps = torch.zeros(2, TINY.in_channels, 96, 96)
    maps[1, 2, 40:45, 60:65] = 3.0  # rows 40-44 (py), columns 60-64 (px)
    feats = net.features(maps)
    q = torch.tensor([[62.5, 42.5], [62.5, 42.5], [10.5, 10.5]])
    s = net.query_sample(feats, torch.tensor([1, 0, 1]), q)
    assert s.shape == (3, TINY.in_channels)
    assert float(s[0, 2]) == pytest.approx(3.0) and float(s[0].sum()) == pytest.approx(3.0)
    assert float(s[1].abs().sum()) == 0.0 and float(s[2].abs().sum()) == 0.0


def test_files_without_query_sample_still_load(tmp_path):
    """A weights file written before the option existed (its config has no query_sample) loads as such."""
    old = LGNConfig(**{**TINY.to_dict(), "query_sample": False, "in_channels": 8})
    net = build_lgn(old)
    path = save_weights(net, tmp_path / "old.safetensors", {"arch": "fplgn"})
    import json

    from safetensors import safe_open
    from safetensors.torch import save_file

    with safe_open(str(path), framework="pt") as f:
        meta = json.loads(f.metadata()["chatsearch"])
        state = {k: f.get_tensor(k) for k in f.keys()}
    del meta["config"]["query_sample"]
    save_file(state, str(path), metadata={"chatsearch": json.dumps(meta)})
    back, _ = load_weights(path, "fplgn")
    assert back.cfg.query_sample is False and back.cfg.in_channels == 8


@pytest.mark.parametrize("views", [2, 8])
def test_dihedral_views_average_the_turned_maps(views):
    """With views, the grounder's logit is the mean of the plain grounder's logits on the map
    and on the map turned / mirrored (``dihedral_map``, rasterised again), relation relabelled."""
    from scipy.special import logit

    from chatsearch.ground.dihedral import dihedral_map, dihedral_relation
    from chatsearch.ground.fplgn import DIHEDRAL_VIEWS

    torch.manual_seed(0)
    net = build_lgn(LGNConfig(widths=(4, 8, 8, 8), fpn_channels=4, map_embed=16, rel_embed=8, head_hidden=16)).eval()
    m = load_map()
    lm = next(b for b in m.buildings if len(b.entrances) == 1).id  # a landmark with a clear facing
    c = m.building(lm).footprint.centroid
    rng = np.random.default_rng(0)
    x, y = c.x + rng.uniform(-60, 60, 50), c.y + rng.uniform(-60, 60, 50)
    plain, avg = LGNGrounder(net, views=1), LGNGrounder(net, views=views)
    for rel in ("north of", "in front of", "near"):
        expect = [logit(plain.likelihood_at(rel, lm, m, x, y))]
        for kk, mi in DIHEDRAL_VIEWS[1:views]:
            turned, tf = dihedral_map(m, kk, mi)
            expect.append(logit(plain.likelihood_at(dihedral_relation(rel, kk, mi), lm, turned, *tf(x, y))))
        got = logit(avg.likelihood_at(rel, lm, m, x, y))
        np.testing.assert_allclose(got, np.mean(expect, axis=0), atol=2e-3)
