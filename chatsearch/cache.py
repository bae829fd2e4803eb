"""A small bounded cache for per-map results, owned by whoever computes them."""

from __future__ import annotations

from collections import OrderedDict
from typing import Callable, Hashable


class MapLRU:
    """Least-recently-used cache of values computed for a map: ``get(m, key, make)``.

    Entries are keyed by the map object's identity and ``key``; each entry holds a reference to
    its map, so an identity is never reused while it is cached. At most ``maxsize`` entries and,
    with ``max_bytes``, at most that many bytes of values (a value's ``nbytes``, 0 without one;
    the newest entry is kept even when it alone is larger).
    """

    def __init__(self, maxsize: int, max_bytes: int | None = None):
        if maxsize < 1:
            raise ValueError("maxsize must be at least 1")
        self.maxsize, self.max_bytes = maxsize, max_bytes
        self.nbytes = 0
        self._d: OrderedDict = OrderedDict()

    def get(self, m, key: Hashable, make: Callable[[], object]):
        k = (id(m), key)
        hit = self._d.get(k)
        if hit is not None and hit[0] is m:
            self._d.move_to_end(k)
            return hit[1]
        value = make()
        self.put(m, key, value)
        return value

    def put(self, m, key: Hashable, value) -> None:
        """Store ``value`` as the newest entry (replacing one under the same key)."""
        k = (id(m), key)
        old = self._d.pop(k, None)
        if old is not None:
            self.nbytes -= int(getattr(old[1], "nbytes", 0))
        self._d[k] = (m, value)
        self.nbytes += int(getattr(value, "nbytes", 0))
        while len(self._d) > self.maxsize or (self.max_bytes is not None and self.nbytes > self.max_bytes
                                              and len(self._d) > 1):
            _, (_, v) = self._d.popitem(last=False)
            self.nbytes -= int(getattr(v, "nbytes", 0))

    def __contains__(self, mk) -> bool:
        """``(m, key) in cache``: held, without counting as a use."""
        m, key = mk
        hit = self._d.get((id(m), key))
        return hit is not None and hit[0] is m

    def __len__(self) -> int:
        return len(self._d)

    def clear(self) -> None:
        self._d.clear()
        self.nbytes = 0
