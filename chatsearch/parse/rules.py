"""The rule-based parser: a lexicon of relation phrases, negation cues and landmark references
over normalised text, with fuzzy name matching (rapidfuzz). Deterministic; the baseline every
LLM figure is reported beside, and the fallback when no GGUF can load.

Per sentence: normalise; apply corrections ("building 4, sorry, I mean 5" keeps 5); split into
clauses at "but", "and", ";", ","; in each clause find the longest relation phrase, a landmark
(``building N``, a known name, or a pronoun for the last landmark), a target and negation
("not", "no", "never", "nowhere near", "I do not see ..."). A clause with a relation but no
landmark of its own uses the last one; one with neither says nothing. A name the split would
cut (a corner, "a and b"; a name with a comma) is found before splitting; "on" before a street,
corner or place (never a building) reads as "at".
"""

from __future__ import annotations

import re

from rapidfuzz import fuzz, process

from chatsearch.errors import UnknownLandmark
from chatsearch.parse.base import ParseContext, check_length
from chatsearch.parse.normalize import KEYWORDS, apply_corrections, normalize
from chatsearch.vocab import SYNONYMS, Observation

PHRASES = sorted(SYNONYMS, key=lambda p: -len(p))
PHRASE_RE = re.compile(r"\b(" + "|".join(re.escape(p) for p in PHRASES) + r")\b")
NEG_RE = re.compile(r"\b(not|no|never|nowhere|nothing|none|neither|nor|without)\b")
SPLIT_RE = re.compile(r"\s*(?:(?=\bnor\b)|\bbut\b|\band\b|\balso\b|\bwhile\b|;|,|\.|!|\?|:|\bthough\b|\bhowever\b)\s*")
EMPTY_RE = re.compile(r"\b(?:is|are|looks|seems|was)\s+(?:empty|clear)\b")


PRONOUNS = {"it", "there", "that", "that one", "this one", "the same building", "the building", "same building"}
BUILDING_RE = re.compile(r"\bbuilding (\d+)\b")
BARE_NUMBER_RE = re.compile(r"^(?:building )?(\d+)$")
ON_RE = re.compile(r"\bon\b")  # "on Paasivuorenkatu": at a street, corner or place (never a building)
HELD_RE = re.compile(r"\blmref(\d+)x\b")


def _text_form(name: str) -> str:
    """A name as ``normalize`` leaves it in a sentence (lower case, "&" and "/" as spaces,
    punctuation spaced out), for finding it before the sentence is split into clauses."""
    t = re.sub(r"[^\w\s'#.,;:!?-]", " ", name.lower())
    t = re.sub(r"([,;:!?])", r" \1 ", t)
    t = re.sub(r"\.(?=\s|$)", " . ", t)
    return " ".join(t.split())


def _hold_names(t: str, ctx: ParseContext) -> tuple[str, list[str]]:
    """(text, held): each name the clause split would cut ("corner of a and b", "a and b",
    "salon x, parturi") replaced by a token ``lmrefKx`` that stands for ``held[K]``."""
    held: list[str] = []
    forms = sorted(((_text_form(n), n) for n in ctx.landmarks if not n.startswith("building ")),
                   key=lambda x: -len(x[0]))
    for form, name in forms:
        if not form or not (SPLIT_RE.search(form) or form != name):
            continue
        pat = re.compile(r"(?<![\w-])" + re.escape(form) + r"(?![\w-])")
        if pat.search(t):
            t = pat.sub(f"lmref{len(held)}x", t)
            held.append(name)
    return t, held


def _find_name(clause: str, ctx: ParseContext) -> str | None:
    """A known non-id landmark name in the clause (exact, else fuzzy >= 88)."""
    names = [n for n in ctx.landmarks if not n.startswith("building ")]
    for n in sorted(names, key=len, reverse=True):
        if re.search(r"\b" + re.escape(n) + r"\b", clause):
            return n
    words = clause.split()
    best = None
    for n in names:
        k = len(n.split())
        for i in range(len(words) - k + 1):
            cand = " ".join(words[i:i + k])
            score = fuzz.ratio(cand, n)
            if score >= 88 and (best is None or score > best[1]):
                best = (n, score)
    return best[0] if best else None


class RuleParser:
    name = "rules"

    def parse(self, text: str, context: ParseContext) -> list[Observation]:
        check_length(text)
        t = normalize(text, context.landmarks + context.targets)
        t = apply_corrections(t)
        t, held = _hold_names(t, context)
        clauses = [c for c in SPLIT_RE.split(t) if c.strip()]
        out: list[Observation] = []
        last_lm: str | None = None
        target = context.targets[0]
        for c in clauses:
            tgt = next((tg for tg in context.targets if re.search(r"\b" + re.escape(tg) + r"s?\b", c)), None)
            if tgt:
                target = tgt
            m = PHRASE_RE.search(c)
            lm = self._landmark(c, context, held)
            if lm is None and m is not None:
                after = c[m.end():].split()
                if after and after[0] in ("it", "there", "that", "this", "the", "same", "one"):
                    rest = [w for w in after if w not in ("the", "a", "an", "same", "one", "that", "this", "it",
                                                          "there", "building", "place", "spot", "thing")]
                    if not rest:
                        lm = last_lm
                    else:
                        self._unknown(" ".join(after[:4]), context)
                elif after and after[0] not in KEYWORDS and re.match(r"[a-z]", after[0]):
                    self._unknown(" ".join(after[:4]), context)
            if m is None and lm is not None and context.kind(lm) != "building" and ON_RE.search(c):
                on = ON_RE.search(c)  # "it's on Paasivuorenkatu": at the street
                out.append(Observation(target, "at", lm, bool(NEG_RE.search(c[:on.start()]) or
                                                              EMPTY_RE.search(c[on.end():]))))
                last_lm = lm
                continue
            if m is None:
                if lm is not None and out and re.fullmatch(r"(?:(?:not|nor|or)\s+)?(?:the\s+)?building \d+|"
                                                           r"(?:(?:not|nor|or)\s+)?(?:the\s+)?(?:"
                                                           + re.escape(lm) + r"|lmref\d+x)", c.strip()):
                    # "near building 3 and building 4": the landmark alone shares the last relation
                    prev = out[-1]
                    neg = prev.negated or bool(re.match(r"(not|nor)\b", c.strip()))
                    out.append(Observation(target, prev.relation, lm, neg))
                if lm is not None:
                    last_lm = lm
                continue
            lm = lm or last_lm
            if lm is None:
                continue
            rel, neg = SYNONYMS[m.group(1)]
            cue = NEG_RE.search(c[:m.start()]) or EMPTY_RE.search(c[m.end():])  # "not near", "... is empty"
            negated = neg != bool(cue)
            out.append(Observation(target, rel, lm, negated))
            last_lm = lm
        return out

    @staticmethod
    def _unknown(phrase: str, ctx: ParseContext) -> None:
        """A relation followed by a name that is not on the map: raise with the closest names."""
        phrase = re.sub(r"^(the|a|an)\s+", "", phrase)
        close = process.extract(phrase, list(ctx.landmarks), scorer=fuzz.WRatio, limit=3)
        raise UnknownLandmark(phrase, [c[0] for c in close])

    @staticmethod
    def _landmark(clause: str, ctx: ParseContext, held=()) -> str | None:
        m = BUILDING_RE.search(clause)
        if m:
            lm = f"building {int(m.group(1))}"
            if lm not in ctx.landmarks:
                ids = [n for n in ctx.landmarks if n.startswith("building ")]
                close = process.extract(lm, ids, scorer=fuzz.ratio, limit=3)
                raise UnknownLandmark(lm, [c[0] for c in close])
            return lm
        h = HELD_RE.search(clause)
        if h and int(h.group(1)) < len(held):
            return held[int(h.group(1))]
        return _find_name(clause, ctx)


def make() -> RuleParser:
    return RuleParser()
