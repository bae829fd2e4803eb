"""One lazy registry for the pluggable parts: parsers and grounders.

A name maps to ``"module:factory"``; the module is imported only when that part is made, so
listing the names or making the expert never imports torch or llama.cpp. Other packages plug in
their own parts through entry points in the groups ``chatsearch.parsers`` and
``chatsearch.grounders`` (``name = "their.module:factory"``); a built-in name wins over a plug-in
of the same name.

A factory takes keyword options only; asking for an option it does not take is an error naming
the options it does take (``InvalidOption``), never silently ignored.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
from functools import lru_cache
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, Callable

from chatsearch.errors import ChatsearchError

BUILTIN: dict[str, dict[str, str]] = {
    "parser": {
        "llm": "chatsearch.parse.tuned:make",
        "llm-frontend": "chatsearch.parse.llm:make",
        "rules": "chatsearch.parse.rules:make",
    },
    "grounder": {
        "chance": "chatsearch.ground.chance:make",
        "expert": "chatsearch.ground.expert:make",
        "fplgn": "chatsearch.ground.fplgn:make_fplgn",
        "fplgn_stage3only": "chatsearch.ground.fplgn:make_fplgn_stage3only",
        "clgn": "chatsearch.ground.fplgn:make_clgn",
    },
}
GROUPS = {"parser": "chatsearch.parsers", "grounder": "chatsearch.grounders"}


class UnknownComponent(ChatsearchError):
    def __init__(self, kind: str, name: str, known: list[str]):
        self.kind, self.name, self.known = kind, name, known
        super().__init__(f"unknown {kind} {name!r}; use one of: {', '.join(known)}")


class UnknownGrounder(UnknownComponent):
    def __init__(self, name: str, known: list[str]):
        super().__init__("grounder", name, known)


class UnknownParser(UnknownComponent):
    def __init__(self, name: str, known: list[str]):
        super().__init__("parser", name, known)


class InvalidOption(ChatsearchError):
    pass


_UNKNOWN = {"parser": UnknownParser, "grounder": UnknownGrounder}


@lru_cache(maxsize=None)
def _table(kind: str) -> dict[str, str]:
    if kind not in BUILTIN:
        raise ValueError(f"kind must be one of {sorted(BUILTIN)}, not {kind!r}")
    table = {}
    for ep in entry_points(group=GROUPS[kind]):
        table[ep.name] = ep.value
    table.update(BUILTIN[kind])
    return table


def names(kind: str) -> list[str]:
    """Every registered name of ``kind`` ("parser" or "grounder"), built-in and plugged in."""
    return sorted(_table(kind))


def factory(kind: str, name: str) -> Callable[..., Any]:
    """The factory of ``name``, imported now; ``UnknownParser`` / ``UnknownGrounder`` otherwise."""
    table = _table(kind)
    if name not in table:
        raise _UNKNOWN[kind](name, sorted(table))
    module, _, attr = table[name].partition(":")
    return getattr(importlib.import_module(module), attr)


def options(kind: str, name: str) -> tuple[str, ...]:
    """The keyword options ``name``'s factory takes."""
    sig = inspect.signature(factory(kind, name))
    return tuple(p.name for p in sig.parameters.values() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))


def create(kind: str, name: str, **opts):
    """Make the part ``name`` with ``opts``; ``InvalidOption`` for an option its factory does not take."""
    make = factory(kind, name)
    taken = options(kind, name)
    bad = [k for k in opts if k not in taken]
    if bad:
        raise InvalidOption(f"{kind} {name!r} takes no option {', '.join(map(repr, bad))}; "
                            f"it takes: {', '.join(taken) or 'none'}")
    return make(**opts)


def supported(kind: str, name: str, **opts) -> dict:
    """The subset of ``opts`` that ``name``'s factory takes (for callers that offer an option,
    such as a thread count, to whichever part was chosen)."""
    taken = options(kind, name)
    return {k: v for k, v in opts.items() if k in taken}


def file_digest(path: str | Path | None) -> str | None:
    """sha256 of a file's bytes (first 16 hex digits), or None when there is no such file."""
    if not path:
        return None
    p = Path(path)
    if not p.is_file():
        return None
    h = hashlib.sha256()
    with p.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


@lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 over the package's Python sources: any code change gives a new digest."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def fingerprint(part) -> dict:
    """Everything about a made part that changes its results: its name, the digests of the files
    it loaded (``part.fingerprint()`` where it has one) and the code version."""
    from chatsearch import __version__

    own = part.fingerprint() if hasattr(part, "fingerprint") else {}
    return {"name": getattr(part, "name", type(part).__name__), "version": __version__, "code": code_digest(), **own}
