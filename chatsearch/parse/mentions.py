"""What a normalised sentence mentions: the candidates the LLM parser's per-sentence grammar may
choose from.

The LLM decides which mentions make observations, their polarity, which landmark a relation
belongs to (pronouns included) and which target it is about; this module only lists what the
sentence names, so the grammar can refuse anything else:

- ``relations``: the relation phrases that occur (after ``canonical_words``), each with its
  polarity from the negation scope of its clause: ``"near"`` or ``"not near"``. A negation cue
  (not, no, never, nowhere, nothing, nor, neither, without, doubt) before the phrase in the same
  clause, or "... is empty" after it, negates it; clauses end at but, and, or, commas and
  sentence marks. A clause that names only a landmark ("..., not building 4") repeats the
  last relation;
- ``landmarks``: map names that occur (``building N`` ids and named landmarks);
- ``unknown``: what follows a relation phrase when it names nothing on the map ("the fountain",
  "building 20" on a 14-building map) -- choosing it raises ``UnknownLandmark``;
- ``targets``: the context's targets the sentence names, and always the default (first) one.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from chatsearch.parse.base import ParseContext
from chatsearch.parse.normalize import KEYWORDS
from chatsearch.vocab import RELATIONS

REL_RE = re.compile(r"\b(" + "|".join(re.escape(r) for r in sorted(RELATIONS, key=len, reverse=True)) + r")\b")
BUILDING_RE = re.compile(r"\bbuilding (\d+)\b")
CLAUSE_END = re.compile(r"\s*(?:\bbut\b|\band\b|\bor\b|;|,|\.|!|\?|:)\s*")
SPLIT_RE = re.compile(r"\s*(?:(?=\bnor\b)|\bbut\b|\band\b|\bor\b|\balso\b|\bwhile\b|;|,|\.|!|\?|:|\bthough\b|"
                      r"\bhowever\b)\s*")
NEG_RE = re.compile(r"\b(not|no|never|nowhere|nothing|none|neither|nor|without|doubt)\b")
EMPTY_RE = re.compile(r"\b(?:is|are|looks|seems|was)\s+(?:empty|clear)\b")
#: words after a relation that refer back to a landmark already named
ANAPHORA = {"it", "there", "that", "this", "the", "same", "one", "building", "place", "spot", "thing", "a", "an",
            "them", "its", "itself", "here"}


OPEN = "?"  # an open slot: any relation
MAX_FACTS = 8  # facts read from one sentence at most (the first ones); a sentence, not a report
#: words that say nothing about where: a clause of only these and a place repeats the last relation
FILLER = {"not", "nor", "or", "and", "the", "a", "an", "is", "was", "are", "it", "its", "there", "bag", "i", "think",
          "maybe", "probably", "definitely", "also", "too", "then", "try", "check", "look", "at", "one", "same",
          "so", "well", "perhaps", "possibly", "sure", "pretty", "am", "guess", "either", "neither", "just", "only",
          "that", "this", "of", "building", "please", "again", "instead", "what", "about", "how", "but", "no"}


def _unread(c: str, ctx: ParseContext) -> bool:
    """True when clause ``c`` (no relation phrase in it) has words before its first place that
    are neither filler nor targets: wording the relation table does not know."""
    first = _names(c, ctx)[0][0]
    words = [w for w in re.findall(r"[^\W\d]+", c[:first]) if w not in FILLER and w not in ctx.targets
             and w.rstrip("s") not in ctx.targets]
    return bool(words)


@dataclass(frozen=True)
class Mentions:
    relations: tuple[str, ...]  # one per relation phrase, in order, repeats kept: the answer's facts;
    # "?" / "not ?" is an open slot (any relation)
    landmarks: tuple[str, ...]
    unknown: tuple[str, ...]
    targets: tuple[str, ...]

    @property
    def empty(self) -> bool:
        """Nothing to ground: no relation, or no place at all."""
        return not self.relations or not (self.landmarks or self.unknown)


def _names(t: str, ctx: ParseContext) -> list[tuple[int, str]]:
    """(position, name) of every map name in ``t`` (named landmarks exact; the normaliser has
    already corrected their typos)."""
    hits = [(m.start(), f"building {int(m.group(1))}") for m in BUILDING_RE.finditer(t)]
    for n in ctx.landmarks:
        if not n.startswith("building "):
            hits += [(m.start(), n) for m in re.finditer(r"\b" + re.escape(n) + r"\b", t)]
    return sorted(hits)


def find_mentions(t: str, ctx: ParseContext) -> Mentions:
    """The candidates in normalised, canonical text ``t``."""
    rels, lms, unknown = [], [], []
    for _, n in _names(t, ctx):
        (lms if n in ctx.landmarks else unknown).append(n)
    last, tg_last, tg_here = None, ctx.targets[0], None
    for c in (c for c in SPLIT_RE.split(t) if c.strip()):
        found = list(REL_RE.finditer(c))
        tg_here = next((x for x in ctx.targets if re.search(r"\b" + re.escape(x) + r"s?\b", c)), None)
        names = _names(c, ctx)
        if not found and names and _unread(c, ctx):
            # a place with words around it that name no known relation ("a stone's throw from
            # building 5"): an open slot, the model picks the relation
            rels.append(("not " if NEG_RE.search(c[:names[0][0]]) else "") + OPEN)
        elif not found and last and names:
            neg = last.startswith("not ") or bool(re.match(r"(not|nor)\b", c.strip()))
            rels.append(("not " if neg else "") + last.removeprefix("not "))
        elif not found and last and tg_here not in (None, tg_last):
            # "the bag is by building 5 but the backpack is not": the last relation, another target
            neg = bool(NEG_RE.search(c))
            if neg or re.search(r"\b(too|also|as well)\b", c):
                rels.append(("not " if neg else "") + last.removeprefix("not "))
        for m in found:
            neg = bool(NEG_RE.search(c[:m.start()]) or EMPTY_RE.search(c[m.end():]))
            last = ("not " if neg else "") + m.group(1)
            rels.append(last)
        tg_last = tg_here or tg_last
    for m in REL_RE.finditer(t):
        after = CLAUSE_END.split(t[m.end():], maxsplit=1)[0].split()
        if not after or BUILDING_RE.match(" ".join(after)) or any(
                re.match(re.escape(n) + r"\b", " ".join(after)) for n in ctx.landmarks):
            continue
        words = [w for w in after if w not in ANAPHORA and w not in ("of", "from", "to")]
        if after[0] in ANAPHORA and not words:
            continue  # "in front of it", "near the same building"
        if words and words[0] not in KEYWORDS and not REL_RE.match(" ".join(words)) and re.match(r"[^\W\d]", words[0]):
            phrase = " ".join(words[:3])
            if not _names(" ".join(after), ctx):  # "by the entrance of building 4" names building 4
                unknown.append(phrase)
    tg = [ctx.targets[0]] + [x for x in ctx.targets[1:] if re.search(r"\b" + re.escape(x) + r"s?\b", t)]
    uniq = lambda xs: tuple(dict.fromkeys(xs))  # noqa: E731 (order kept, duplicates dropped)
    return Mentions(tuple(rels[:MAX_FACTS]), uniq(lms), uniq(unknown), uniq(tg))
