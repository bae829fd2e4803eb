"""Per-relation validation NLL of an FP-LGN / C-LGN weights file (or per-stage checkpoint) on a
curriculum stage's validation images: the last 10 % of procedural towns (stages 1-2) or the 3
held-out training regions (stage 3). Prints figures; a development tool for the model card.

    .venv/bin/python scripts/val_per_relation.py runs/NAME.stage1.best.safetensors 1
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from chatsearch.lab.data import DataConfig, build_data
from chatsearch.ground.fplgn import load_weights
from chatsearch.lab.train import TrainConfig, collate, stage_data
from chatsearch.vocab import RELATIONS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights")
    ap.add_argument("stage", type=int, choices=[1, 2, 3])
    ap.add_argument("--stage2-teacher", choices=["fitted", "default"], default="fitted")
    args = ap.parse_args()
    net, _ = load_weights(args.weights)
    paths = build_data(DataConfig(stage2_teacher=args.stage2_teacher))
    _, val = stage_data(args.stage, paths, net.cfg, TrainConfig())
    tot, cnt = np.zeros(len(RELATIONS)), np.zeros(len(RELATIONS))
    with torch.no_grad():
        for k in range(0, len(val), 8):
            maps, bi, q, rel, pos, n = collate(val[k:k + 8], "cpu")
            loss = torch.nn.functional.binary_cross_entropy_with_logits(net(maps, bi, q, rel), pos / n, weight=n,
                                                                        reduction="none")
            np.add.at(tot, rel.numpy(), loss.numpy())
            np.add.at(cnt, rel.numpy(), n.numpy())
    print(f"{args.weights}, stage {args.stage} validation: {tot.sum() / cnt.sum():.4f} nats per judgement")
    for r, t, c in zip(RELATIONS, tot, cnt):
        print(f"  {r:12s} {t / c:.3f}")


if __name__ == "__main__":
    main()
