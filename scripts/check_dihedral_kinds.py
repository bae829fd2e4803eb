"""Is a turned or mirrored window the same picture as the turned map rasterised again, for every
kind of landmark? Training augments and FP-LGN averages its views with the cheap path
(``dihedral.dihedral_window``), which is exact only where the input channels turn with the map.

For each kind of landmark on a region, prints per channel group the largest difference between
the two paths over the 7 non-trivial dihedral views, and the share of cells off by more than
0.05 (channels are metres / 32, clipped at 4). Prints figures; changes nothing.

    .venv/bin/python scripts/check_dihedral_kinds.py [--region helsinki-paasivuorenkatu]
"""

from __future__ import annotations

import argparse

import numpy as np

from chatsearch.ground.dihedral import dihedral_map, dihedral_window
from chatsearch.ground.lgn import LGNConfig
from chatsearch.ground.window import landmark_window, lgn_input
from chatsearch.world.regions import load_region

GROUPS = {"map 0-3": range(0, 4), "distance 4-7": range(4, 8), "reference 8-9": range(8, 10),
          "pose 10-13": range(10, 14), "facing 14-18": range(14, 19), "compass 19-24": range(19, 25)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--region", default="helsinki-paasivuorenkatu")
    args = ap.parse_args()
    m, cfg = load_region(args.region), LGNConfig()
    views = [(k, mi) for mi in (False, True) for k in range(4) if k or mi]
    turned = {v: dihedral_map(m, *v)[0] for v in views}
    for lm in [b.id for b in m.buildings[:3]] + [s.id for s in m.streets] + [c.id for c in m.intersections] + \
            [p.id for p in m.places[:3]]:
        kind = m.landmark(lm).kind
        x = lgn_input(m, lm, cfg)
        worst = {g: (0.0, 0.0) for g in GROUPS}
        for v in views:
            fast = dihedral_window(x, np.zeros((0, 2), np.float32), *v)[0]
            m2 = turned[v]
            slow = lgn_input(m2, lm, cfg, landmark_window(m2, lm, cfg))
            d = np.abs(fast - slow)
            for g, ch in GROUPS.items():
                dg = d[list(ch)]
                worst[g] = (max(worst[g][0], float(dg.max())), max(worst[g][1], float((dg > 0.05).mean())))
        print(f"{kind:12s} {lm[:40]:40s} " + "  ".join(f"{g}: {a:.2f} ({100 * b:.1f} %)" for g, (a, b) in worst.items()))


if __name__ == "__main__":
    main()
