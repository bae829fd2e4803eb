"""The Chance baseline: for each query, a likelihood drawn uniformly from (0, 1). It ignores the
landmark, so it takes every kind; a relation that means nothing for the landmark's kind
("inside" a street) is refused as by the expert (``semantics.check_relation``)."""

from __future__ import annotations

import numpy as np

from chatsearch.ground.base import clip
from chatsearch.ground.semantics import check_relation
from chatsearch.vocab import Observation
from chatsearch.world.types import Grid, Map


class ChanceGrounder:
    """Uniform random likelihoods, one independent draw per point (seeded)."""

    name = "chance"
    kinds = ("building", "street", "intersection", "place")

    def __init__(self, seed: int = 0):
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def fingerprint(self) -> dict:
        return {"seed": self.seed}

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        check_relation(obs.relation, m, m.landmark(obs.landmark))
        return clip(self.rng.random(grid.shape))

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        check_relation(relation, m, m.landmark(landmark))
        return clip(self.rng.random(np.asarray(x).shape))


def make(seed: int = 0) -> ChanceGrounder:
    return ChanceGrounder(seed)
