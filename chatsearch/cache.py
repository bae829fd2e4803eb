"""A small bounded cache for per-map results, owned by whoever computes them."""

from __future__ import annotations

from collections import OrderedDict
from typing import Callable, Hashable


class MapLRU:
    """Least-recently-used cache of values computed for a map: ``get(m, key, make)``.

    Entries are keyed by the map object's identity and ``key``; each entry holds a reference to
    its map, so an identity is never reused while it is cached. At most ``maxsize`` entries.
    """

    def __init__(self, maxsize: int):
        if maxsize < 1:
            raise ValueError("maxsize must be at least 1")
        self.maxsize = maxsize
        self._d: OrderedDict = OrderedDict()

    def get(self, m, key: Hashable, make: Callable[[], object]):
        k = (id(m), key)
        hit = self._d.get(k)
        if hit is not None and hit[0] is m:
            self._d.move_to_end(k)
            return hit[1]
        value = make()
        self._d[k] = (m, value)
        self._d.move_to_end(k)
        while len(self._d) > self.maxsize:
            self._d.popitem(last=False)
        return value

    def __len__(self) -> int:
        return len(self._d)

    def clear(self) -> None:
        self._d.clear()
