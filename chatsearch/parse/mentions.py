"""The slots of a normalised sentence: what the LLM parser's per-sentence grammar lets the model
write, one fact per slot.

``find_mentions(text, ctx)`` reads canonical text (``llm.prepare``) clause by clause (clauses end
at but, and, or, nor, commas, dashes and sentence marks) and makes one ``Slot`` per relation
phrase, in order:

- its relation and polarity: a negation cue before the phrase in its clause (not, no, never,
  nowhere, nothing, none, neither, nor, without, doubt), or "... is empty" after it, negates
  it; an "or" clause with no verb of its own carries the last negation on ("not in front of
  building 7 or behind it"); "checked behind building 8, no bag there" negates what the
  sentence had just placed;
- its place: the map name after the phrase in its clause, else an unknown place named there
  ("the fountain", "building 20" on a 14-building map: choosing it raises ``UnknownLandmark``),
  else a name before it in the clause; with none of these (a reference, "in front of it") the
  places named so far are the model's choice;
- its targets: the target its clause names, else the targets named so far (the model resolves
  "it").

Clauses without a relation phrase: a place with unknown wording before it ("a stone's throw
from building 5") is an open slot (``OPEN``: the model picks the relation); a bare place ("...,
not building 4") repeats the last relation; another target with "not" / "too" / a bare "is"
("but the backpack is not") repeats it for that target; "there is a bag and a backpack behind
building 7" gives both targets the relation.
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
SPLIT_RE = re.compile(r"\s*(?:(?=\bnor\b)|(?<=\s)-(?=\s)|\bbut\b|\band\b|\bor\b|\balso\b|\bwhile\b|;|,|\.|!|\?|:|\bthough\b|"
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
class Slot:
    """One fact of the answer: its relation (with polarity; ``OPEN`` for any) and the targets
    and places the model may give it. A place or target the slot's own clause names is its
    only choice; otherwise the model resolves the reference ("it", "there", an elliptic "the
    backpack is not") among those named before."""

    relation: str
    targets: tuple[str, ...]
    places: tuple[str, ...]


@dataclass(frozen=True)
class Mentions:
    slots: tuple[Slot, ...]
    landmarks: tuple[str, ...]  # known places the sentence names
    unknown: tuple[str, ...]    # places it names that are not on the map
    targets: tuple[str, ...]    # targets it names, the default (first) one always

    @property
    def relations(self) -> tuple[str, ...]:
        return tuple(s.relation for s in self.slots)

    @property
    def empty(self) -> bool:
        """Nothing to ground: no relation, or no place at all."""
        return not self.slots or not (self.landmarks or self.unknown)


def _names(t: str, ctx: ParseContext) -> list[tuple[int, str]]:
    """(position, name) of every map name in ``t`` (named landmarks exact; the normaliser has
    already corrected their typos)."""
    hits = [(m.start(), f"building {int(m.group(1))}") for m in BUILDING_RE.finditer(t)]
    for n in ctx.landmarks:
        if not n.startswith("building "):
            hits += [(m.start(), n) for m in re.finditer(r"\b" + re.escape(n) + r"\b", t)]
    return sorted(hits)


def _unknown_after(rest: str, ctx: ParseContext) -> str | None:
    """The unknown place right after a relation phrase ("the fountain"), if that is what follows."""
    after = CLAUSE_END.split(rest, maxsplit=1)[0].split()
    if not after or _names(" ".join(after), ctx):  # a map name follows ("by the entrance of building 4")
        return None
    words = [w for w in after if w not in ANAPHORA and w not in ("of", "from", "to")]
    if not words or words[0] in KEYWORDS or REL_RE.match(" ".join(words)) or not re.match(r"[^\W\d]", words[0]):
        return None  # "in front of it", "near the same building", nothing place-like
    return " ".join(words[:3])


NOTHING_RE = re.compile(r"^(?:(?:but|and|so)\s+)?(?:there\s+(?:is|was)\s+)?(?:no|nothing|not)\b(?:\s+(?:bag|backpack|person|"
                        r"sign|trace|one|there|here|of|it|at all|found|seen|visible|anywhere))*\s*$")
VERB_RE = re.compile(r"\b(?:is|are|was|were|be|been|see|saw|seen|looks?|seems?|try|check)\b")


def _clauses(t: str):
    """(the word or mark that opened the clause, the clause) for each clause of ``t``."""
    pos, delim = 0, ""
    for m in SPLIT_RE.finditer(t):
        if m.start() > pos or m.end() > m.start():
            c = t[pos:m.start()]
            if c.strip():
                yield delim, c
            delim, pos = m.group(0).strip(), m.end()
    if t[pos:].strip():
        yield delim, t[pos:]


def _target_in(c: str, ctx: ParseContext) -> str | None:
    return next((x for x in ctx.targets if re.search(r"\b" + re.escape(x) + r"s?\b", c)), None)


def find_mentions(t: str, ctx: ParseContext) -> Mentions:
    """The answer's slots and the candidates in normalised, canonical text ``t``."""
    everywhere = [n for _, n in _names(t, ctx)]
    slots: list[Slot] = []
    seen_places: list[str] = []  # places named so far, known or not
    seen_targets: list[str] = [ctx.targets[0]]
    last: Slot | None = None
    pending: list[str] = []  # targets of a clause that has no relation yet
    sentence_starts = [0]  # slot index where each sentence begins
    for delim, c in _clauses(t):
        found = list(REL_RE.finditer(c))
        names = _names(c, ctx)
        tg_here = _target_in(c, ctx)
        tgs = (tg_here,) if tg_here else tuple(dict.fromkeys(reversed(seen_targets)))
        new: list[Slot] = []
        if not found and names and _unread(c, ctx):
            # a place with words around it that name no known relation ("a stone's throw from
            # building 5"): an open slot, the model picks the relation
            neg = "not " if NEG_RE.search(c[:names[0][0]]) else ""
            new.append(Slot(neg + OPEN, tgs, (names[0][1],)))
        elif not found and last and names:  # "..., not building 4": the last relation again
            neg = last.relation.startswith("not ") or bool(re.match(r"(not|nor)\b", c.strip()))
            new += [Slot(("not " if neg else "") + last.relation.removeprefix("not "), tgs, (n,)) for _, n in names]
        elif not found and last and tg_here not in (None, last.targets[0] if len(last.targets) == 1 else None):
            # "the bag is by building 5 but the backpack is not / the bag is / the person too"
            neg = bool(NEG_RE.search(c))
            if neg or re.search(r"\b(too|also|as well)\b|\b(is|was|are|does)\s*$", c):
                new.append(Slot(("not " if neg else "") + last.relation.removeprefix("not "), tgs, last.places))
        for k, m in enumerate(found):
            neg = "not " if (NEG_RE.search(c[:m.start()]) or EMPTY_RE.search(c[m.end():])) else ""
            if (not neg and k == 0 and delim == "or" and last and last.relation.startswith("not ")
                    and not VERB_RE.search(c[:m.start()])):
                neg = "not "  # "not in front of building 7 or behind it": the negation goes on
            end = found[k + 1].start() if k + 1 < len(found) else len(c)
            after = [n for p, n in names if m.end() <= p < end]
            before = [n for p, n in names if p < m.start()]
            unknown = _unknown_after(c[m.end():end], ctx)
            if after:
                places = (after[0],)
            elif unknown:
                places = (unknown,)
            elif before:
                places = (before[-1],)
            else:  # a reference: the model picks among the places named so far (else any named)
                places = tuple(dict.fromkeys(reversed(seen_places))) or tuple(dict.fromkeys(everywhere))
            new.append(Slot(neg + m.group(1), tgs, places))
        if (not found and not names and NOTHING_RE.match(c.strip()) and slots and not new
                and (tg_here is None or tg_here in slots[-1].targets)):
            # "checked behind building 8 , no bag there": what was just searched is empty
            start = sentence_starts[-1]
            slots[start:] = [Slot(sl.relation if sl.relation.startswith("not ") else "not " + sl.relation,
                                  sl.targets, sl.places) for sl in slots[start:]]
        if pending and new and delim == "and" and tg_here and tg_here not in pending:
            # "there is a bag and a backpack behind building 7": both targets
            new = [Slot(sl.relation, (tg,), sl.places) for tg in pending for sl in new] + new
        pending = [tg_here] if not found and not names and tg_here and not new and last is None else []
        if delim in (".", "!", "?", ";"):
            sentence_starts.append(len(slots))
        for sl in new:
            seen_places += [p for p in sl.places if len(sl.places) == 1]
        seen_places += [n for _, n in names]
        if tg_here:
            seen_targets.append(tg_here)
        slots += new
        last = new[-1] if new else last
    slots = [sl for sl in slots if sl.places][:MAX_FACTS]
    lms = [n for n in everywhere if n in ctx.landmarks]
    unknown = [n for n in everywhere if n not in ctx.landmarks] + [p for sl in slots for p in sl.places
                                                                   if p not in ctx.landmarks and p not in everywhere]
    uniq = lambda xs: tuple(dict.fromkeys(xs))  # noqa: E731 (order kept, duplicates dropped)
    tg = [ctx.targets[0]] + [x for x in ctx.targets[1:] if re.search(r"\b" + re.escape(x) + r"s?\b", t)]
    return Mentions(tuple(slots), uniq(lms), uniq(unknown), uniq(tg))
