"""The ``Grounder`` protocol and the shared negation helper; grounders are made by name through
``chatsearch.registry``.

A grounder answers ``p(relation holds | x, landmark, map)`` in (0, 1), ignoring negation;
``negate`` is the one place where ``p(not R | x) = 1 - p(R | x)`` is applied.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from chatsearch.errors import ChatsearchError, KindNotSupported, NotABuilding
from chatsearch.registry import UnknownGrounder  # noqa: F401  (re-exported)
from chatsearch.vocab import Observation
from chatsearch.world.types import Building, Grid, Map

#: Outputs are clipped to [P_MIN, 1 - P_MIN] so a likelihood is never exactly 0 or 1.
P_MIN = 1e-4


class Grounder(Protocol):
    name: str

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        """float64 [H, W]: the probability that ``obs.relation`` holds at each cell centre
        with respect to ``obs.landmark`` (``obs.negated`` is ignored: see ``negate``)."""

    def likelihood_at(self, relation: str, landmark: str, m: Map, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """float64 (N,): the same probability at arbitrary points (metres, map frame)."""




class GrounderUnavailable(ChatsearchError):
    """A grounder whose weights or parameters are not there; the message says how to make them."""


def building_for(grounder: str, m: Map, name: str) -> Building:
    """``m.building(name)`` for a grounder that takes buildings only: a street, intersection or
    place raises ``KindNotSupported`` naming ``grounder`` and the expert, which takes every kind."""
    try:
        return m.building(name)
    except KindNotSupported:
        raise
    except NotABuilding as e:
        raise KindNotSupported(grounder, e.name, e.kind, e.landmark_id) from None


#: the shipped weights file of each learned grounder (in ``paths.models_dir()``)
WEIGHT_FILES = {"fplgn": "fplgn.safetensors", "clgn": "clgn.safetensors",
                "fplgn_stage3only": "fplgn_stage3only.safetensors"}


def weights_kinds(name: str, path=None) -> tuple[str, ...] | None:
    """The kinds of landmark the weights of learned grounder ``name`` (its shipped file, or
    ``path``) were trained on, read from the file's header alone (no torch); weights without the
    entry take buildings only; None when there is no such file or its header cannot be read."""
    import json
    import struct
    from pathlib import Path

    from chatsearch.paths import models_dir

    if path is None and name not in WEIGHT_FILES:
        return None
    path = Path(path) if path else models_dir() / WEIGHT_FILES[name]
    try:
        with path.open("rb") as f:
            (n,) = struct.unpack("<Q", f.read(8))
            header = json.loads(f.read(n))
        meta = json.loads(header.get("__metadata__", {}).get("chatsearch", "{}"))
    except (OSError, ValueError, struct.error):
        return None
    return tuple(meta.get("kinds", ("building",)))


def grounds_kind(g, kind: str) -> bool:
    """Whether grounder ``g`` takes landmarks of ``kind``: its ``kinds`` where it declares them,
    else every kind (one that does not raises ``KindNotSupported`` when asked)."""
    kinds = getattr(g, "kinds", None)
    return kinds is None or kind in kinds


def clip(p: np.ndarray) -> np.ndarray:
    return np.clip(p, P_MIN, 1.0 - P_MIN)


def negate(p: np.ndarray, negated: bool) -> np.ndarray:
    """``1 - p`` for a negated observation, ``p`` otherwise: the only place negation happens."""
    return 1.0 - p if negated else p


def observation_likelihood(g: Grounder, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
    """The likelihood of one observation over ``grid``, negation applied."""
    return negate(g.likelihood(obs, m, grid), obs.negated)


def grounder_names() -> list[str]:
    """Every registered grounder (``chatsearch.registry``)."""
    from chatsearch import registry

    return registry.names("grounder")


def get_grounder(name: str, **options) -> Grounder:
    """A grounder by name (``chatsearch.registry.create``); raises ``UnknownGrounder`` listing the
    valid names, or ``GrounderUnavailable`` when its weights or parameters are missing."""
    from chatsearch import registry

    return registry.create("grounder", name, **options)
