"""The ``Grounder`` protocol, the shared negation helper, and the registry of grounders.

A grounder answers ``p(relation holds | x, landmark, map)`` in (0, 1), ignoring negation;
``negate`` is the one place where ``p(not R | x) = 1 - p(R | x)`` is applied.
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from chatsearch.errors import ChatsearchError
from chatsearch.vocab import Observation
from chatsearch.world.types import Grid, Map

#: Outputs are clipped to [P_MIN, 1 - P_MIN] so a likelihood is never exactly 0 or 1.
P_MIN = 1e-4


class Grounder(Protocol):
    name: str

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        """float64 [H, W]: the probability that ``obs.relation`` holds at each cell centre
        with respect to ``obs.landmark`` (``obs.negated`` is ignored: see ``negate``)."""

    def likelihood_at(self, relation: str, landmark: str, m: Map, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """float64 (N,): the same probability at arbitrary points (metres, map frame)."""


class UnknownGrounder(ChatsearchError):
    def __init__(self, name: str, known: list[str]):
        super().__init__(f"unknown grounder {name!r}; use one of: {', '.join(known)}")


class GrounderUnavailable(ChatsearchError):
    """A grounder whose weights or parameters are not there; the message says how to make them."""


def clip(p: np.ndarray) -> np.ndarray:
    return np.clip(p, P_MIN, 1.0 - P_MIN)


def negate(p: np.ndarray, negated: bool) -> np.ndarray:
    """``1 - p`` for a negated observation, ``p`` otherwise: the only place negation happens."""
    return 1.0 - p if negated else p


def observation_likelihood(g: Grounder, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
    """The likelihood of one observation over ``grid``, negation applied."""
    return negate(g.likelihood(obs, m, grid), obs.negated)


_REGISTRY: dict[str, Callable[..., Grounder]] = {}


def register(name: str):
    def deco(factory):
        _REGISTRY[name] = factory
        return factory
    return deco


def grounder_names() -> list[str]:
    _load_builtin()
    return sorted(_REGISTRY)


def get_grounder(name: str, **kwargs) -> Grounder:
    """A grounder by name; raises ``UnknownGrounder`` listing the valid names, or
    ``GrounderUnavailable`` when its weights are missing."""
    _load_builtin()
    if name not in _REGISTRY:
        raise UnknownGrounder(name, sorted(_REGISTRY))
    return _REGISTRY[name](**kwargs)


def _load_builtin() -> None:
    import chatsearch.ground.chance  # noqa: F401
    import chatsearch.ground.expert  # noqa: F401
    import chatsearch.ground.fplgn  # noqa: F401
