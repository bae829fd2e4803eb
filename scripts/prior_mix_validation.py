"""How much the expert prior's pairs help on the stage-3 validation regions, per kind of landmark.

Scores the simulated training crowd (buildings and every other kind) with the expert and an
FP-LGN without the prior (``--weights``, default the shipped every-kind network), splits it into training and validation regions as ``chatsearch train`` does (seed 0),
fits the pair (head weight, expert weight) per kind and group of relations on the training
regions (shrunk towards the expert alone by ``--shrink`` values), and prints the expert's and
the network's NLL on the training and the validation regions and each mix's on the validation
regions.

    .venv/bin/python scripts/prior_mix_validation.py [--weights FILE]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from chatsearch.ground.expert import make
from chatsearch.ground.fplgn import LGNGrounder
from chatsearch.ground.lgn import PRIOR_GROUP
from chatsearch.lab.data import CrowdData, build_data, load_crowd_csv
from chatsearch.lab.evaluate import evaluate, judgement_kinds
from chatsearch.vocab import RELATIONS
from chatsearch.world.types import LANDMARK_KINDS


def logits_from_nll(nll: np.ndarray, label: np.ndarray) -> np.ndarray:
    p = np.exp(-nll)
    p = np.clip(np.where(label == 1, p, 1 - p), 1e-7, 1 - 1e-7)
    return np.log(p / (1 - p))


def bce(z: np.ndarray, y: np.ndarray) -> float:
    return float(np.mean(np.logaddexp(0, z) - y * z))


def fit_pair(N, E, y, shrink: float) -> np.ndarray:
    X, t = torch.tensor(np.stack([N, E], 1)), torch.tensor(y)
    home = torch.tensor([0.0, 1.0], dtype=torch.float64)
    w = home.clone().requires_grad_(True)
    opt = torch.optim.LBFGS([w], max_iter=100, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(X @ w, t) + shrink * ((w - home) ** 2).sum()
        loss.backward()
        return loss

    opt.step(closure)
    return w.detach().numpy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default=None, help="FP-LGN weights without the expert prior (default: the shipped)")
    ap.add_argument("--shrink", type=float, nargs="*", default=[0.0, 1e-3, 1e-2, 1e-1])
    ap.add_argument("--val-regions", type=int, default=3)
    args = ap.parse_args()
    paths = build_data()
    crowd = CrowdData.concat([load_crowd_csv(paths.crowd_train), load_crowd_csv(paths.kinds_train)])
    g = LGNGrounder.load("fplgn", args.weights)  # None: the shipped weights
    if g.net.cfg.expert_prior:
        raise SystemExit(f"{args.weights}: already has the expert prior; give weights without it")
    ev = evaluate({"expert": make(), "network": g}, crowd)
    y = np.asarray(crowd.label, float)
    E, N = logits_from_nll(ev.nll["expert"], y), logits_from_nll(ev.nll["network"], y)
    kind = judgement_kinds(crowd).astype(str)
    region = np.asarray(crowd.region).astype(str)
    regions = sorted(set(region))  # as lab/train.py: stage_data picks stage 3's validation regions
    rng = np.random.default_rng([0, 3])
    val_names = [regions[i] for i in rng.choice(len(regions), size=args.val_regions, replace=False)]
    val = np.isin(region, val_names)
    grp = np.array([int(PRIOR_GROUP[RELATIONS.index(r)]) for r in crowd.relation])
    print(f"validation regions: {', '.join(val_names)} ({val.sum()} judgements)")
    for k in LANDMARK_KINDS:
        on = kind == k
        if not (on & val).any():
            continue
        cols = []
        for lam in args.shrink:
            z = np.empty(len(y))
            for gi in np.unique(grp[on]):
                tr, va = on & ~val & (grp == gi), on & val & (grp == gi)
                a, b = fit_pair(N[tr], E[tr], y[tr], lam)
                z[va] = a * N[va] + b * E[va]
            v = on & val
            cols.append(f"mix (shrink {lam:g}) {bce(z[v], y[v]):.4f}")
        v, t = on & val, on & ~val
        print(f"{k:12s} training regions: expert {bce(E[t], y[t]):.4f} network {bce(N[t], y[t]):.4f} | validation "
              f"(n {v.sum()}): expert {bce(E[v], y[v]):.4f} network {bce(N[v], y[v]):.4f}  " + "  ".join(cols))
    # streets on the training regions: inside and outside the network's window, by street length
    on = (kind == "street") & ~val
    inside, length = _window_and_length(crowd, on, g.net.cfg)
    nll_e, nll_n = ev.nll["expert"][on], ev.nll["network"][on]
    for name, sel in (("inside the window", inside), ("outside the window", ~inside), ("streets < 100 m", length < 100),
                      ("streets 100-200 m", (length >= 100) & (length < 200)), ("streets >= 200 m", length >= 200)):
        print(f"street, training regions, {name:20s} n {sel.sum():6d}  expert {nll_e[sel].mean():.4f}  "
              f"network {nll_n[sel].mean():.4f}")


def _window_and_length(crowd, on, cfg):
    """Per selected judgement: whether it lies inside its landmark's window, and the landmark's length."""
    from chatsearch.ground.window import landmark_window
    from chatsearch.world.regions import load_region

    reg, lm = np.asarray(crowd.region)[on], np.asarray(crowd.landmark)[on]
    x, y = np.asarray(crowd.x)[on], np.asarray(crowd.y)[on]
    inside, length = np.zeros(len(x), bool), np.zeros(len(x))
    for r, name in set(zip(reg, lm)):
        i = (reg == r) & (lm == name)
        m = load_region(str(r))
        w = landmark_window(m, str(name), cfg)
        x0, y0 = w.origin
        side = w.cell * w.shape[0]
        inside[i] = (x[i] >= x0) & (x[i] < x0 + side) & (y[i] >= y0) & (y[i] < y0 + side)
        length[i] = m.landmark(str(name)).geometry.length
    return inside, length


if __name__ == "__main__":
    main()
