"""FP-LGN with the expert prior: the network's logit mixed with the expert's, a weight pair per
kind of landmark and group of relations learnt with the network (``LGNConfig.expert_prior``)."""

import numpy as np
import pytest
import torch

from chatsearch.cli import main
from chatsearch.ground.base import GrounderUnavailable
from chatsearch.ground.expert import ExpertGrounder, expert_logits, make
from chatsearch.ground.fplgn import LGNGrounder, load_weights, save_weights
from chatsearch.ground.lgn import PRIOR_GROUPS, LGNConfig, build_lgn
from chatsearch.lab.data import PointSet, simulate_kinds
from chatsearch.lab.train import TrainConfig, StageConfig, collate, dihedral_image, images_from, train
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.regions import load_region
from chatsearch.world.types import LANDMARK_KINDS, Grid

REGION = "helsinki-paasivuorenkatu"
STREET, CORNER = "Paasivuorenkatu", "corner of Paasivuorenkatu and Saariniemenkatu"
POINTS = (np.array([12.0, 55.0, 91.0, 140.0]), np.array([20.0, 64.0, 101.0, 33.0]))


@pytest.fixture(scope="module")
def m():
    return load_region(REGION)


@pytest.fixture(scope="module")
def nets():
    """A small random FP-LGN without the prior, and the same weights with it (mix at its start)."""
    torch.manual_seed(0)
    cfg = LGNConfig(widths=(8, 8, 8, 8), fpn_channels=8)
    plain = build_lgn(cfg).eval()
    mixed = build_lgn(LGNConfig(**{**cfg.to_dict(), "expert_prior": True})).eval()
    state = plain.state_dict()
    state["prior_mix"] = mixed.prior_mix.detach().clone()
    mixed.load_state_dict(state)
    return plain, mixed


def test_prior_starts_as_the_network_alone(m, nets):
    plain, mixed = nets
    ex = make()
    a, b = LGNGrounder(plain, {"kinds": list(LANDMARK_KINDS)}, views=2), \
        LGNGrounder(mixed, {"kinds": list(LANDMARK_KINDS), "expert": ex.to_dict()}, views=2)
    grid = Grid.for_map(m, 4.0)
    for name, rel in ((STREET, "near"), ("building 3", "north of"), (CORNER, "at")):
        o = Observation("bag", rel, name)
        np.testing.assert_allclose(a.likelihood(o, m, grid), b.likelihood(o, m, grid), rtol=1e-6)
    rels = ["near", "north of", "by", "far from"]
    np.testing.assert_allclose(a.likelihood_many(rels, STREET, m, *POINTS), b.likelihood_many(rels, STREET, m, *POINTS),
                               rtol=1e-6)


def test_expert_weight_alone_is_the_expert(m, nets):
    _, mixed = nets
    net = build_lgn(mixed.cfg).eval()
    net.load_state_dict(mixed.state_dict())
    with torch.no_grad():
        net.prior_mix[..., 0] = 0.0
        net.prior_mix[..., 1] = 1.0
    ex = make()
    g = LGNGrounder(net, {"kinds": list(LANDMARK_KINDS), "expert": ex.to_dict()}, views=1)
    grid = Grid.for_map(m, 4.0)
    o = Observation("bag", "west of", STREET)
    np.testing.assert_allclose(g.likelihood(o, m, grid), ex.likelihood(o, m, grid), rtol=1e-5)
    rels = ["near", "north of", "by", "far from"]
    want = [ex.likelihood_at(r, STREET, m, POINTS[0][i:i + 1], POINTS[1][i:i + 1])[0] for i, r in enumerate(rels)]
    np.testing.assert_allclose(g.likelihood_many(rels, STREET, m, *POINTS), want, rtol=1e-5)
    np.testing.assert_allclose(g.likelihood_at("near", STREET, m, *POINTS), ex.likelihood_at("near", STREET, m, *POINTS),
                               rtol=1e-5)


def test_weight_pairs_per_kind_and_group(nets, m):
    _, mixed = nets
    assert mixed.prior_mix.shape == (len(LANDMARK_KINDS), len(PRIOR_GROUPS), 2)
    assert len(PRIOR_GROUPS) == len(RELATIONS) - 3  # the four compass relations share one pair
    with torch.no_grad():
        mixed.prior_mix[LANDMARK_KINDS.index("street"), PRIOR_GROUPS.index("near")] = torch.tensor([0.0, 2.0])
    try:
        r = torch.tensor([RELATIONS.index("near"), RELATIONS.index("near"), RELATIONS.index("by")])
        k = torch.tensor([LANDMARK_KINDS.index("street"), 0, LANDMARK_KINDS.index("street")])
        out = mixed.mix(torch.tensor([5.0, 5.0, 5.0]), r, k, torch.tensor([1.5, 1.5, 1.5]))
        np.testing.assert_allclose(out.detach().numpy(), [3.0, 5.0, 5.0])
    finally:
        with torch.no_grad():
            mixed.prior_mix[LANDMARK_KINDS.index("street"), PRIOR_GROUPS.index("near")] = torch.tensor([1.0, 0.0])


def test_weights_round_trip_with_the_expert(tmp_path, m, nets):
    _, mixed = nets
    ex = make()
    path = save_weights(mixed, tmp_path / "fplgn.safetensors", {"kinds": list(LANDMARK_KINDS), "expert": ex.to_dict()})
    net, meta = load_weights(path)
    assert net.cfg.expert_prior and torch.equal(net.prior_mix, mixed.prior_mix)
    g = LGNGrounder.load("fplgn", path, views=1)
    assert g._prior.fingerprint() == ex.fingerprint()
    bare = save_weights(mixed, tmp_path / "bare.safetensors", {"kinds": list(LANDMARK_KINDS)})
    with pytest.raises(GrounderUnavailable, match="expert"):
        LGNGrounder.load("fplgn", bare)


def test_expert_dict_round_trip():
    ex = make()
    back = ExpertGrounder.from_dict(ex.to_dict())
    assert back.fingerprint() == ex.fingerprint() and back.kind_params.keys() == ex.kind_params.keys()


def test_images_carry_the_prior_through_a_turn(m):
    crowd = simulate_kinds([REGION], 30, seed=4)
    ps = PointSet.from_crowd(crowd)
    cfg = LGNConfig(expert_prior=True)
    with pytest.raises(ValueError, match="expert"):
        images_from(ps, cfg, {0})
    ex = make()
    imgs = images_from(ps, cfg, {0}, expert=ex)
    by_kind = {LANDMARK_KINDS[im.kind] for im in imgs}
    assert by_kind <= set(LANDMARK_KINDS) and "street" in by_kind
    im = next(i for i in imgs if LANDMARK_KINDS[i.kind] == "street")
    assert im.prior.shape == im.pos.shape and np.isfinite(im.prior).all()
    turned = dihedral_image(im, 1, True)
    np.testing.assert_array_equal(turned.prior, im.prior)
    assert turned.kind == im.kind
    *_, kind, prior = collate([im, turned], "cpu")
    assert len(prior) == 2 * len(im.q) and set(kind.tolist()) == {im.kind}


def test_expert_logits_are_the_experts(m):
    ex = make()
    rels = ["near", "north of", "near", "by"]
    got = expert_logits(ex, m, STREET, rels, *POINTS)
    for i, r in enumerate(rels):
        p = ex.likelihood_at(r, STREET, m, POINTS[0][i:i + 1], POINTS[1][i:i + 1])[0]
        assert got[i] == pytest.approx(np.log(p / (1 - p)), rel=1e-5)


def test_training_with_the_prior_moves_the_mix(tmp_path, nets):
    plain, _ = nets
    crowd = simulate_kinds([REGION, "helsinki-bulevardi"], 40, seed=5)
    tcfg = TrainConfig(stages=(3,), stage={3: StageConfig(2, 5e-2, batch_images=2)}, max_images=6,
                       val_regions=1, expert=make().to_dict())
    lcfg = LGNConfig(**{**plain.cfg.to_dict(), "expert_prior": True})
    events = list(train(None, tcfg, lcfg, init_state=plain.state_dict(), crowd=crowd))
    net = events[-1]["model"]
    mix = [e for e in events if e["event"] == "mix"]
    assert len(mix) == 1 and np.isfinite(mix[0]["train_nll"])
    assert net.cfg.expert_prior
    start = torch.zeros_like(net.prior_mix)
    start[..., 0] = 1.0
    assert not torch.equal(net.prior_mix.detach(), start)  # the weights it was given lacked the mix: it learnt one
    assert tcfg.to_dict()["expert"] is True


def test_fitted_mix_is_no_worse_than_the_head_alone(nets):
    from chatsearch.lab.train import evaluate_images, fit_prior_mix

    plain, mixed = nets
    net = build_lgn(mixed.cfg)
    net.load_state_dict(mixed.state_dict())
    imgs = images_from(PointSet.from_crowd(simulate_kinds([REGION], 30, seed=6)), net.cfg, expert=make())[:6]
    before = evaluate_images(net, imgs, "cpu", 4)
    after = fit_prior_mix(net, imgs, "cpu", 4)
    assert after < before and evaluate_images(net, imgs, "cpu", 4) == pytest.approx(after, rel=1e-4)
    assert torch.equal(net.head_rel.weight, plain.head_rel.weight)  # the network itself unchanged


def test_network_with_the_prior_needs_its_inputs(nets):
    _, mixed = nets
    S = mixed.cfg.window_px
    with pytest.raises(ValueError, match="expert"):
        mixed(torch.zeros(1, mixed.cfg.in_channels, S, S), torch.zeros(1), torch.full((1, 2), S / 2.0), torch.zeros(1))


def test_cli_expert_prior_is_for_the_networks(capsys):
    assert main(["train", "--arch", "expert", "--expert-prior"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--expert-prior is for" in err and len(err.splitlines()) == 1


def test_fine_tuning_weights_with_the_prior_keeps_it_and_its_expert(nets):
    import argparse

    from chatsearch.cli.train import _init_state

    plain, mixed = nets
    args = argparse.Namespace()
    expert = make().to_dict()
    assert torch.equal(_init_state(args, mixed, {"expert": expert})["prior_mix"], mixed.prior_mix)
    assert args.expert_prior and args.prior_expert == expert
    other = argparse.Namespace()
    assert "prior_mix" not in _init_state(other, plain, {})
    assert not getattr(other, "expert_prior", False)
