"""The ``Parser`` protocol, the parse context, and the registry of parsers.

A parser turns one typed sentence into ``list[Observation]``; landmarks in the output are
names from the context (canonical ids such as ``building 5``, or an alias such as ``kiasma``),
targets are the context's targets. A landmark that is not in the context raises
``UnknownLandmark`` with the closest known names; a sentence with no location information
gives ``[]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol

from chatsearch.errors import ChatsearchError
from chatsearch.vocab import DEFAULT_TARGETS, Observation

MAX_CHARS = 2000  # longer input is refused with a message (a sentence, not a document)


class InputTooLong(ChatsearchError):
    pass


@dataclass(frozen=True)
class ParseContext:
    """What a sentence may name: landmark names (lower case) and targets."""

    landmarks: tuple[str, ...]
    targets: tuple[str, ...] = DEFAULT_TARGETS
    aliases: dict = field(default_factory=dict, compare=False, hash=False)  # alias -> canonical id
    last_landmark: str | None = field(default=None, compare=False, hash=False)  # what "it" / "there" may mean

    @classmethod
    def from_map(cls, m, targets=DEFAULT_TARGETS) -> "ParseContext":
        names = m.landmark_names()
        return cls(tuple(names), tuple(targets), {k: v for k, v in names.items() if k != v})

    def canonical(self, name: str) -> str:
        return self.aliases.get(name, name)


class Parser(Protocol):
    name: str

    def parse(self, text: str, context: ParseContext) -> list[Observation]:
        ...


class UnknownParser(ChatsearchError):
    def __init__(self, name: str, known: list[str]):
        super().__init__(f"unknown parser {name!r}; use one of: {', '.join(known)}")


_REGISTRY: dict[str, Callable[..., Parser]] = {}


def register(name: str):
    def deco(factory):
        _REGISTRY[name] = factory
        return factory
    return deco


def get_parser(name: str, **kwargs) -> Parser:
    import chatsearch.parse.llm  # noqa: F401
    import chatsearch.parse.rules  # noqa: F401
    import chatsearch.parse.tuned  # noqa: F401  (registers "llm", the default; the older one is "llm-frontend")

    if name not in _REGISTRY:
        raise UnknownParser(name, sorted(_REGISTRY))
    return _REGISTRY[name](**kwargs)


def check_length(text: str) -> str:
    if len(text) > MAX_CHARS:
        raise InputTooLong(f"input is {len(text)} characters; the limit is {MAX_CHARS} "
                           "(one observation sentence at a time)")
    return text
