"""The ``Parser`` protocol, the parse context, parsers are made by name through ``chatsearch.registry``.

A parser turns one typed sentence into ``list[Observation]``; landmarks in the output are
names from the context (canonical ids such as ``building 5``, or an alias such as ``kiasma``),
targets are the context's targets. A landmark that is not in the context raises
``UnknownLandmark`` with the closest known names; a sentence with no location information
gives ``[]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from chatsearch.errors import ChatsearchError
from chatsearch.registry import UnknownParser  # noqa: F401  (re-exported)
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
    kinds: dict = field(default_factory=dict, compare=False, hash=False)  # canonical id -> landmark kind
    #: what the chat holds from the line before (a correction corrects it; the tuned model reads it)
    before: tuple = field(default=(), compare=False, hash=False)

    @classmethod
    def from_map(cls, m, targets=DEFAULT_TARGETS, kinds=None) -> "ParseContext":
        """Every name of every kind of landmark on ``m`` (``Map.all_landmark_names``: building ids,
        OSM names and aliases, streets, the phrasings of each corner, places), each with its
        canonical id; ``kinds=("building",)`` offers the buildings' ids and OSM names only
        (``Map.landmark_names``)."""
        if kinds is not None and tuple(kinds) == ("building",):
            names = m.landmark_names()
            kind_of = {v: "building" for v in names.values()}
        else:
            names = {k: v for k, v in m.all_landmark_names().items()}
            kind_of = {lm.id: lm.kind for lm in m.landmarks()}
            if kinds is not None:
                names = {k: v for k, v in names.items() if kind_of.get(v) in tuple(kinds)}
        return cls(tuple(names), tuple(targets), {k: v for k, v in names.items() if k != v},
                   kinds={v: kind_of.get(v, "building") for v in names.values()})

    def canonical(self, name: str) -> str:
        return self.aliases.get(name, name)

    def kind(self, name: str) -> str:
        """The kind of landmark a name (or canonical id) is: ``building`` unless the map said otherwise."""
        return self.kinds.get(self.canonical(name), "building")

    def canonical_observations(self, obs) -> list[Observation]:
        """``obs`` with every landmark alias replaced by its canonical id (``building 5``)."""
        return [Observation(o.target, o.relation, self.canonical(o.landmark), o.negated) for o in obs]


class Parser(Protocol):
    name: str

    def parse(self, text: str, context: ParseContext) -> list[Observation]:
        ...




def parser_names() -> list[str]:
    """Every registered parser (``chatsearch.registry``)."""
    from chatsearch import registry

    return registry.names("parser")


def get_parser(name: str, **options) -> Parser:
    """A parser by name (``chatsearch.registry.create``); ``UnknownParser`` lists the valid names."""
    from chatsearch import registry

    return registry.create("parser", name, **options)


def check_length(text: str) -> str:
    if len(text) > MAX_CHARS:
        raise InputTooLong(f"input is {len(text)} characters; the limit is {MAX_CHARS} "
                           "(one observation sentence at a time)")
    return text


def landmark_names(spec: str) -> tuple[str, ...]:
    """--landmarks: comma-separated names, or a JSON file (a list, or an object with "landmarks",
    such as one benchmark record)."""
    import json as _json
    from pathlib import Path

    from chatsearch.errors import InvalidInput

    if spec.endswith(".json"):
        p = Path(spec)
        if not p.is_file():
            raise InvalidInput(f"--landmarks {spec}: no such file; give 'a,b,c' or a JSON file of names")
        try:
            d = _json.loads(p.read_text(encoding="utf-8"))
        except (_json.JSONDecodeError, UnicodeDecodeError) as e:
            raise InvalidInput(f"--landmarks {spec}: not JSON ({e})") from None
        names = d.get("landmarks") if isinstance(d, dict) else d
        if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
            raise InvalidInput(f"--landmarks {spec}: expected a list of names or {{\"landmarks\": [...]}}")
    else:
        names = spec.split(",")
    names = [" ".join(x.lower().split()) for x in names if x.strip()]
    if not names:
        raise InvalidInput("--landmarks: no names given; use 'building 1,city library,...'")
    return tuple(dict.fromkeys(names))


def context_from_names(spec: str, targets: tuple[str, ...] | None = None) -> ParseContext:
    """The context of ``--landmarks``: ``landmark_names(spec)``, with ``targets``, else the
    targets a JSON record names (``"targets": [...]``), else the default targets."""
    import json as _json
    from pathlib import Path

    names = landmark_names(spec)
    if targets is None and spec.endswith(".json"):
        d = _json.loads(Path(spec).read_text(encoding="utf-8"))
        if isinstance(d, dict) and isinstance(d.get("targets"), list) and d["targets"]:
            targets = tuple(str(t).lower() for t in d["targets"])
    return ParseContext(names, tuple(targets or DEFAULT_TARGETS))
