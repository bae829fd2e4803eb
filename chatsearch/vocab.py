"""The shared vocabulary: canonical relations, their phrase synonyms, default targets, and the
``Observation`` every stage passes on. Parsing and grounding both import from here."""

from __future__ import annotations

import re
from dataclasses import dataclass

from chatsearch.errors import InvalidInput

#: The 14 canonical spatial relations (exact strings), in the paper's order.
RELATIONS: tuple[str, ...] = (
    "at",
    "by",
    "near",
    "next to",
    "far from",
    "in front of",
    "behind",
    "inside",
    "around",
    "across from",
    "north of",
    "south of",
    "east of",
    "west of",
)

#: Phrase -> (canonical relation, negated). Canonical names map to themselves, un-negated.
#: "outside X" is "inside X" negated; "not far from" is "near" (docs/architecture.md, vocabulary).
SYNONYMS: dict[str, tuple[str, bool]] = {
    **{r: (r, False) for r in RELATIONS},
    "close to": ("near", False),
    "nearby": ("near", False),
    "in the vicinity of": ("near", False),
    "not far from": ("near", False),
    "beside": ("next to", False),
    "alongside": ("next to", False),
    "adjacent to": ("next to", False),
    "right next to": ("next to", False),
    "within": ("inside", False),
    "in": ("inside", False),
    "inside of": ("inside", False),
    "outside": ("inside", True),
    "outside of": ("inside", True),
    "opposite": ("across from", False),
    "opposite to": ("across from", False),
    "across the street from": ("across from", False),
    "across the road from": ("across from", False),
    "away from": ("far from", False),
    "a long way from": ("far from", False),
    "in back of": ("behind", False),
    "at the back of": ("behind", False),
    "at the front of": ("in front of", False),
    "around the corner from": ("around", False),
    "all around": ("around", False),
    "north from": ("north of", False),
    "south from": ("south of", False),
    "east from": ("east of", False),
    "west from": ("west of", False),
    "to the north of": ("north of", False),
    "to the south of": ("south of", False),
    "to the east of": ("east of", False),
    "to the west of": ("west of", False),
}

#: Targets a scenario offers when it names none.
DEFAULT_TARGETS: tuple[str, ...] = ("bag",)

_BUILDING_ID = re.compile(r"building [1-9][0-9]*")


def is_building_id(text: str) -> bool:
    """True for a canonical landmark id, ``building N`` (lower case, N >= 1)."""
    return _BUILDING_ID.fullmatch(text) is not None


def canonical_relation(phrase: str) -> tuple[str, bool]:
    """Map a relation phrase to ``(canonical relation, negated)``; raises ``InvalidInput``."""
    key = " ".join(phrase.lower().split())
    try:
        return SYNONYMS[key]
    except KeyError:
        raise InvalidInput(
            f"unknown relation {phrase!r}; use one of: {', '.join(RELATIONS)}"
        ) from None


@dataclass(frozen=True)
class Observation:
    """One spatial statement: ``target`` is (``negated``: not) ``relation`` ``landmark``.

    ``landmark`` is the canonical id on the map (``building 5``) or, before resolution, a name.
    """

    target: str
    relation: str
    landmark: str
    negated: bool = False

    def __post_init__(self) -> None:
        for field_name in ("target", "relation", "landmark"):
            value = getattr(self, field_name)
            if not isinstance(value, str) or not value.strip():
                raise InvalidInput(
                    f"Observation.{field_name} must be a non-empty string, got {value!r}"
                )
        if self.relation not in RELATIONS:
            raise InvalidInput(
                f"Observation.relation {self.relation!r} is not canonical; use one of: "
                f"{', '.join(RELATIONS)} (map phrases with vocab.canonical_relation)"
            )
        if not isinstance(self.negated, bool):
            raise InvalidInput(f"Observation.negated must be True or False, got {self.negated!r}")

    def __str__(self) -> str:
        neg = "not " if self.negated else ""
        return f"{self.target} is {neg}{self.relation} {self.landmark}"

    def to_dict(self) -> dict:
        return {
            "target": self.target,
            "relation": self.relation,
            "landmark": self.landmark,
            "negated": self.negated,
        }

    @classmethod
    def from_dict(cls, d: dict) -> "Observation":
        try:
            return cls(d["target"], d["relation"], d["landmark"], bool(d.get("negated", False)))
        except (KeyError, TypeError) as e:
            raise InvalidInput(
                f"an observation needs target, relation, landmark (and negated): {e}"
            ) from None
