"""Print the facts of a shipped weights file (from its own metadata) as Markdown, for the model card.

    .venv/bin/python scripts/model_card.py chatsearch/assets/models/fplgn.safetensors
"""

from __future__ import annotations

import sys
from pathlib import Path

from chatsearch.ground.fplgn import load_weights


def main() -> None:
    for arg in sys.argv[1:]:
        net, meta = load_weights(Path(arg))
        n_params = sum(p.numel() for p in net.parameters())
        print(f"### {meta.get('name', net.cfg.arch)} (`{arg}`, {Path(arg).stat().st_size / 1e6:.1f} MB, "
              f"{meta['dtype']}, {n_params / 1e6:.2f} M parameters)\n")
        print(f"- command: `{meta['command']}`")
        print(f"- stages: {meta['stages']}, seed {meta['seed']}, data `{meta['data_digest']}`, device {meta['device']}")
        print(f"- wall time: {meta['wall_time_s'] / 60:.1f} min")
        for st in meta["stages"]:
            rows = [h for h in meta["history"] if h["stage"] == st]
            if rows:
                best = min(rows, key=lambda h: h["val_nll"])
                sc = meta["train_config"]["stage"][str(st)]
                print(f"- stage {st}: {len(rows)} epochs (cap {sc['epochs']}, lr {sc['lr']:g}, StepLR {sc['step']}/"
                      f"{sc['gamma']}, patience {sc['patience']}); best validation NLL {best['val_nll']:.4f} "
                      f"at epoch {best['epoch']}")
        print()


if __name__ == "__main__":
    main()
