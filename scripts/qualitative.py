"""The paper's qualitative check: likelihood maps of at / near / far from / in front of for a
small concave building and a building with several entrances (held-out regions), for every
available grounder and for the simulated crowd's own semantics.

    .venv/bin/python scripts/qualitative.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
from pathlib import Path


from chatsearch.errors import ChatsearchError
from chatsearch.ground.base import get_grounder
from chatsearch.lab.crowd import CrowdOracle
from chatsearch.ui.figures import grid_panel_png
from chatsearch.vocab import Observation
from chatsearch.world.regions import load_region
from chatsearch.world.types import Grid

CASES = [("concave", "helsinki-aleksanterinkatu", "building 2"),
         ("entrances", "helsinki-mikonkatu", "building 2")]
RELS = ("at", "near", "far from", "in front of")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    models = []
    for name in ("fplgn", "clgn", "expert"):
        try:
            models.append((name, get_grounder(name)))
        except ChatsearchError as e:
            print(f"skipping {name}: {e}")
    oracle = CrowdOracle()
    for case, region, lm in CASES:
        m = load_region(region)
        grid = Grid.for_map(m, 1.0)
        X, Y = grid.centers()
        rows = [(name, [(r, g.likelihood(Observation("bag", r, lm), m, grid)) for r in RELS]) for name, g in models]
        rows.append(("simulated crowd", [(r, oracle.likelihood_at(r, lm, m, X.ravel(), Y.ravel()).reshape(grid.shape))
                                         for r in RELS]))
        b = m.building(lm).footprint.bounds
        zoom = (b[0] - 45, b[1] - 45, b[2] + 45, b[3] + 45)
        p = grid_panel_png(m, grid, rows, out / f"qualitative_{case}.png",
                           f"{region}, {lm} ({case}); rows: models and the SIMULATED crowd's mean semantics",
                           highlight=lm, zoom=zoom)
        print(p)


if __name__ == "__main__":
    main()
