"""The grid belief over the target's location: pure functions plus a thin stateful ``Belief``.

State: ``p[i, j]`` = P(target in cell (i, j)), row 0 = south (``chatsearch.world.types.Grid``).
The target is an object on the ground, so cells inside buildings hold **zero** probability:
the prior is uniform over free cells, and every update keeps that support.

- predict (static target): identity; with ``diffusion = q > 0`` a random walk: each step a
  fraction ``q`` of every free cell's mass spreads evenly to its free 8-neighbours.
- update: ``p'(x) ∝ p(x) L(x)``; a product that sums to zero (contradictory evidence) raises
  ``ZeroEvidence`` and changes nothing.
- human update: each observation's likelihood ``L`` (negation already applied) is mixed with the
  human reliability ``epsilon``: ``L' = (1 - epsilon) L + epsilon / 2`` (docs/architecture.md), so one
  wrong sentence can never zero out the true cell; the observations of one sentence multiply.
- entropy in bits; MAP estimate = the most probable cell.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import convolve

from chatsearch.errors import ChatsearchError

DEFAULT_EPSILON = 0.05


class ZeroEvidence(ChatsearchError):
    """An update whose product with the belief is zero everywhere: the evidence contradicts it."""


def normalize(p: np.ndarray) -> np.ndarray:
    """``p / sum(p)``; raises ``ZeroEvidence`` for a non-positive or non-finite total."""
    total = float(np.sum(p))
    if not np.isfinite(total) or total <= 0.0:
        raise ZeroEvidence("the evidence leaves no possible location (the product is zero everywhere); "
                           "undo the last observation or check it for a contradiction")
    return p / total


def _check_likelihood(L: np.ndarray, shape) -> np.ndarray:
    L = np.asarray(L, dtype=float)
    if L.shape != tuple(shape):
        raise ValueError(f"likelihood shape {L.shape} does not match the belief {tuple(shape)}")
    if not np.all(np.isfinite(L)) or np.any(L < 0):
        raise ValueError("a likelihood must be finite and non-negative everywhere")
    return L


def update(prior: np.ndarray, likelihood: np.ndarray) -> np.ndarray:
    """Bayes: ``normalize(prior * likelihood)``."""
    return normalize(prior * _check_likelihood(likelihood, prior.shape))


def human_likelihood(likelihoods: list[np.ndarray], epsilon: float = DEFAULT_EPSILON) -> np.ndarray:
    """The joint likelihood of one sentence's observations, each mixed with ``epsilon``."""
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must lie in [0, 1], got {epsilon}")
    out = None
    for L in likelihoods:
        L = np.clip(np.asarray(L, dtype=float), 0.0, 1.0)
        mixed = (1.0 - epsilon) * L + epsilon / 2.0
        out = mixed if out is None else out * mixed
    if out is None:
        raise ValueError("a human update needs at least one observation")
    return out


_KERNEL = np.ones((3, 3))
_KERNEL[1, 1] = 0.0


def predict(p: np.ndarray, free: np.ndarray | None = None, diffusion: float = 0.0) -> np.ndarray:
    """Motion model: identity for a static target; else a random walk of rate ``diffusion``
    over the free cells (mass is conserved: a cell keeps what it cannot give away)."""
    if diffusion <= 0.0:
        return p.copy()
    if not 0.0 < diffusion <= 1.0:
        raise ValueError(f"diffusion must lie in (0, 1], got {diffusion}")
    free = np.ones(p.shape, bool) if free is None else free
    nbrs = convolve(free.astype(float), _KERNEL, mode="constant")  # free neighbours per cell
    share = np.where(nbrs > 0, diffusion * p / np.maximum(nbrs, 1.0), 0.0)
    given = np.where(nbrs > 0, diffusion * p, 0.0)
    received = convolve(share, _KERNEL, mode="constant") * free
    out = p - given + received
    return np.clip(out, 0.0, None)


def entropy(p: np.ndarray) -> float:
    """Shannon entropy in bits."""
    q = p[p > 0]
    return float(-(q * np.log2(q)).sum())


def map_estimate(p: np.ndarray) -> tuple[int, int]:
    """(row, col) of the most probable cell (the first, in row-major order, on ties)."""
    return tuple(int(v) for v in np.unravel_index(int(np.argmax(p)), p.shape))


@dataclass
class Belief:
    """Prior and posterior over ``free`` cells (bool [H, W], True = the target may be there)."""

    free: np.ndarray
    posterior: np.ndarray = field(default=None)
    prior: np.ndarray = field(default=None)
    updates: int = 0

    def __post_init__(self):
        self.free = np.asarray(self.free, dtype=bool)
        if not self.free.any():
            raise ValueError("a belief needs at least one free cell")
        if self.posterior is None:
            self.posterior = normalize(self.free.astype(float))
        self.prior = self.posterior.copy() if self.prior is None else self.prior

    @classmethod
    def uniform(cls, free: np.ndarray) -> "Belief":
        return cls(free)

    def predict(self, diffusion: float = 0.0) -> None:
        self.prior = predict(self.posterior, self.free, diffusion)
        self.posterior = self.prior.copy()

    def update(self, likelihood: np.ndarray) -> None:
        """Fuse one likelihood; on ``ZeroEvidence`` the belief is left exactly as it was."""
        post = update(self.posterior, likelihood)  # raises before anything changes
        self.prior, self.posterior = self.posterior, post
        self.updates += 1

    def human_update(self, likelihoods: list[np.ndarray], epsilon: float = DEFAULT_EPSILON) -> None:
        self.update(human_likelihood(likelihoods, epsilon))

    def entropy(self) -> float:
        return entropy(self.posterior)

    def map_estimate(self) -> tuple[int, int]:
        return map_estimate(self.posterior)

    def copy(self) -> "Belief":
        return Belief(self.free.copy(), self.posterior.copy(), self.prior.copy(), self.updates)
