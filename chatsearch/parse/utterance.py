"""What one typed line is: its kind, what to fuse, and what could not be used.

An ``Utterance`` is the parser's whole answer. Only ``observation`` s and ``correction`` s change
the belief; a ``question``, ``command`` or ``other`` line (about the robot, other people,
chit-chat) never does, and ``about`` keeps what it asked or ordered for the conversation.
Places the line names that are not on the map (``unknown``) or that fit several places
(``ambiguous``) are reported and left out; the line's other facts still count.

A correction line changes the facts of the line before it (``apply_correction``): "sorry, I meant
5" replaces the place of the last fact, "west, not east" its relation, "sorry, meant the blue
car" its target, "sorry, outside" (the target not inside the same place) its relation and
polarity, "actually it's behind 11" the whole fact, "taylor hall, not johnson" the fact about
*johnson hall*; "forget the park bit" drops the fact about the park, "scratch that" them all.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from chatsearch.vocab import Observation

KINDS = ("observation", "question", "command", "correction", "other")
POINTERS = {"it", "there", "that", "this", "that one", "here", "the same building", "same building", "the same place"}
SAME = "same"


@dataclass(frozen=True)
class Fact:
    """A fact as read: relation and place may be ``same`` in a correction."""
    target: str
    relation: str
    place: str
    negated: bool = False


@dataclass(frozen=True)
class Ambiguity:
    phrase: str
    candidates: tuple[str, ...]   # canonical ids
    names: tuple[str, ...] = ()   # as the map names them

    def question(self) -> str:
        shown = self.names or self.candidates
        return f"which one do you mean by {self.phrase!r}: " + ", ".join(shown[:-1]) + f" or {shown[-1]}?"


@dataclass
class Utterance:
    text: str
    kind: str = "observation"
    observations: list[Observation] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)
    ambiguous: list[Ambiguity] = field(default_factory=list)
    about: list[Observation] = field(default_factory=list)
    corrections: list[Fact] = field(default_factory=list)
    raw: str = ""
    retract: bool = False  # a correction with no facts at all ("scratch that"): drop the line before
    swap: bool = False  # "the other way round": the line before's two targets change places
    #: facts the parser read but is not sure of (whether the target is or is not there): never
    #: fused; the operator is told and may say them again
    held: list[Observation] = field(default_factory=list)
    kind_share: dict[str, float] = field(default_factory=dict)  # the model's weight of each kind
    doubt: dict[str, float] = field(default_factory=dict)  # per fact read (str of it): its polarity doubt

    def fusable(self, previous: list[Observation] | None = None) -> list[Observation]:
        """What to fuse: the observations; for a correction, the previous line's facts as
        corrected (or the correction's own full facts when there is nothing before)."""
        if self.kind == "observation":
            return list(self.observations)
        if self.kind == "correction":
            if self.swap:
                return swap_targets(list(previous or []))
            if self.retract:
                return []
            if not self.corrections:  # its places could not be used: nothing changes
                return list(previous or [])
            return apply_correction(list(previous or []), self.corrections)
        return []

    def notes(self) -> list[str]:
        """One line for each thing the operator should know was not used."""
        out = []
        if self.kind in ("question", "command"):
            out.append(f"that is a {self.kind}, not a report: nothing fused")
        elif self.kind == "other":
            out.append("that is not about where the target is: nothing fused")
        for u in self.unknown:
            if u in POINTERS:
                out.append(f"{u!r} points at no place named so far: ignored")
            else:
                out.append(f"{u!r} is not on the map: ignored")
        for a in self.ambiguous:
            out.append(a.question())
        for o in dict.fromkeys((o.target, o.relation, o.landmark) for o in self.held):
            out.append(f"not sure whether you said the {o[0]} is or is not {o[1]} {o[2]}: "
                       "not fused; say it again in other words")
        return out

    def to_dict(self) -> dict:
        return {"kind": self.kind, "observations": [o.to_dict() for o in self.observations],
                "unknown": list(self.unknown),
                "ambiguous": [{"phrase": a.phrase, "candidates": list(a.candidates)} for a in self.ambiguous],
                "about": [o.to_dict() for o in self.about],
                "corrections": [{"target": f.target, "relation": f.relation, "landmark": f.place,
                                 "negated": f.negated} for f in self.corrections],
                "held": [o.to_dict() for o in self.held], "doubt": dict(self.doubt),
                "kind_share": dict(self.kind_share)}


#: a direction between two of the four: both facts ("sw of building 4": south of it and west of it)
COMPASS_PAIRS = {"north-east": ("north of", "east of"), "northeast": ("north of", "east of"),
                 "north-west": ("north of", "west of"), "northwest": ("north of", "west of"),
                 "south-east": ("south of", "east of"), "southeast": ("south of", "east of"),
                 "south-west": ("south of", "west of"), "southwest": ("south of", "west of"),
                 "ne": ("north of", "east of"), "nw": ("north of", "west of"), "se": ("south of", "east of"),
                 "sw": ("south of", "west of"), "n.e.": ("north of", "east of")}
#: the words for a direction between two that the parser reads (the corpus's and a few more)
PAIR_WORDS = {**COMPASS_PAIRS, "n.w.": ("north of", "west of"), "s.e.": ("south of", "east of"),
              "s.w.": ("south of", "west of"), "north east": ("north of", "east of"),
              "north west": ("north of", "west of"), "south east": ("south of", "east of"),
              "south west": ("south of", "west of"), "top left": ("north of", "west of"),
              "top right": ("north of", "east of"), "bottom left": ("south of", "west of"),
              "bottom right": ("south of", "east of"), "upper left": ("north of", "west of"),
              "upper right": ("north of", "east of"), "lower left": ("south of", "west of"),
              "lower right": ("south of", "east of")}
_PAIR = "|".join(sorted(map(re.escape, PAIR_WORDS), key=len, reverse=True))


def with_compass_pairs(text: str, facts: list[Fact], same_place=None) -> list[Fact]:
    """``facts`` with the other half of a direction between two that the sentence says of a
    place ("dog se of 8" read as *south of 8* alone gains *east of 8*), where no fact about
    that place has the other half yet (with either polarity, for any target).
    ``same_place(a, b)`` says whether two place phrases are one place (default: equal)."""
    low = text.lower()
    out = list(facts)
    if not re.search(rf"(?<![\w.])({_PAIR})(?![\w-])", low):
        return out
    same_place = same_place or (lambda a, b: a == b)
    for f in facts:
        if f.place == SAME:
            continue
        for m in re.finditer(rf"(?<![\w.])({_PAIR})(?![\w-])\W*(?:(?:side\s+)?(?:of|from)\s+)?(?:the\s+)?"
                             rf"{re.escape(f.place.lower())}(?!\w)", low):
            pair = PAIR_WORDS[m.group(1)]
            if f.relation not in pair:
                continue
            other = pair[1] if f.relation == pair[0] else pair[0]
            if not any(g.relation == other and same_place(g.place, f.place) for g in out):
                out.insert(out.index(f) + 1, Fact(f.target, other, f.place, f.negated))
    return out


#: words that say a relation, for reading "not <relation>" in a line
_REL_WORDS = {**PAIR_WORDS, "north": ("north of",), "south": ("south of",), "east": ("east of",), "west": ("west of",),
              "in front": ("in front of",), "at the front": ("in front of",), "behind": ("behind",),
              "round the back": ("behind",), "inside": ("inside",), "near": ("near",), "next to": ("next to",),
              "beside": ("next to",), "across from": ("across from",), "opposite": ("across from",)}
_REL = "|".join(sorted(map(re.escape, _REL_WORDS), key=len, reverse=True))


def denied_as_said(text: str, facts: list[Fact], same_place=None, correction: bool = False) -> list[Fact]:
    """``facts`` with a fact the line says "not" of made negated, where the model wrote it as
    asserted beside another asserted fact about the same place: "south of 6, not north" read as
    *south of 6* and *north of 6* is *south of 6* and *not north of 6* ("north-east of 12, not
    north-west": *not west of 12*). A relation the line also says without "not" is left alone.
    In a correction the denied fact names what was wrong (*not north of @ same*)."""
    low = text.lower()
    if not re.search(r"\bnot\b", low):
        return facts
    said, denied = set(), set()
    for m in re.finditer(rf"(\bnot\s+(?:the\s+)?)?(?<![\w.-])({_REL})(?![\w-])", low):
        (denied if m.group(1) else said).update(_REL_WORDS[m.group(2)])
    only_denied = denied - said
    if not only_denied:
        return facts
    same_place = same_place or (lambda a, b: a == b)
    out = list(facts)
    for i, f in enumerate(facts):
        if (not f.negated and f.relation in only_denied and f.place != SAME
                and any(g is not f and not g.negated and g.relation not in only_denied and g.relation != SAME
                        and same_place(g.place, f.place) for g in facts)):
            out[i] = Fact(f.target, f.relation, SAME if correction else f.place, True)
    return out


def at_corners(text: str, obs: list[Observation], corners: dict) -> list[Observation]:
    """``obs`` with two facts about two streets that meet read as the corner the line names
    ("the corner of sofiankatu and aleksanterinkatu" read as *across from* each street is *at
    sofiankatu & aleksanterinkatu*; "on snellmaninkatu, at the corner with rauhankatu" keeps *at
    snellmaninkatu* and reads the other as the corner). Only where the line says "corner" and
    the map has that intersection: ``corners`` maps the two streets (a frozenset) to it)."""
    if not corners or not re.search(r"\bcorner\b", text.lower()):
        return obs
    out = list(obs)
    for a in obs:
        for b in obs:
            if a is b or a not in out or b not in out or a.target != b.target or a.negated != b.negated:
                continue
            corner = corners.get(frozenset((a.landmark, b.landmark)))
            if corner is None or b.relation == "at" and a.relation != "at":
                continue
            at = Observation(a.target, "at", corner, a.negated)
            i = out.index(b)
            if a.relation == "at":  # "on A, at the corner with B": on A, at the corner
                out[i:i + 1] = [] if at in out else [at]
            else:  # both read as something else of each street: the corner alone
                j = out.index(a)
                out[min(i, j)] = at
                del out[max(i, j)]
                if out.count(at) > 1:
                    out.remove(at)
    return out


#: a line that says the two targets of the line before are the other way round
SWAP = re.compile(r"\b(other way (a)?round|the other way around|vice versa|swap (them|those|the two))\b", re.I)
#: words that make such a line a question or a guess, not a correction
_NOT_SURE = re.compile(r"\?|\b(maybe|perhaps|might|could|not sure|no idea|is it|are they|do you|did|can't|cannot)\b", re.I)


def says_swap(text: str) -> bool:
    """Whether a line says "the other way round" as a correction ("wait, other way round"),
    not asks or guesses it ("maybe it's the other way round?")."""
    return bool(SWAP.search(text)) and not _NOT_SURE.search(text) and len(text.split()) <= 10


def swap_targets(previous: list[Observation]) -> list[Observation]:
    """The facts of a line about two targets with the targets changed round ("red car on oak
    street, blue car behind 4" -> the blue car on oak street, the red one behind 4); other lines
    unchanged."""
    both = list(dict.fromkeys(o.target for o in previous))
    if len(both) != 2:
        return previous
    other = {both[0]: both[1], both[1]: both[0]}
    return [Observation(other[o.target], o.relation, o.landmark, o.negated) for o in previous]


def said_before(facts) -> str:
    """The facts of the line before as the tuned model reads them: "bag near building 4; bag
    not inside kiasma" (``Observation`` s, or (target, relation, place, negated) tuples)."""
    out = []
    for f in facts:
        t, rel, place, neg = (f.target, f.relation, f.landmark, f.negated) if isinstance(f, Observation) else f
        out.append(f"{t} {'not ' if neg else ''}{rel} {place}")
    return "; ".join(out)


def target_of(fact: str, targets) -> str | None:
    """The target a written fact starts with ("red car not near @ 4": *red car*), or None."""
    return next((t for t in sorted(targets, key=len, reverse=True) if fact.startswith(t + " ")), None)


def apply_correction(previous: list[Observation], corr: list[Fact]) -> list[Observation]:
    """``previous`` as ``corr`` corrects it (module docstring)."""
    if not corr:
        return []
    out = list(previous)
    wrong = [f for f in corr if f.negated and (f.relation == SAME or f.place == SAME)]
    right = [f for f in corr if f not in wrong]
    if not right:  # "sorry, outside" (bag not inside @ same) alone: the fact it names, negated;
        right = [f for f in wrong if f.relation != SAME]  # "forget the park bit" (bag not same @ park): it goes
        drop = [f for f in wrong if f.relation == SAME]
        out = [o for o in out if not any(o.target == f.target and o.landmark == f.place for f in drop)]
        wrong = []

    used: set[int] = set()  # facts already corrected by this correction

    def pick(f: Fact) -> int | None:
        """The index of the fact ``f`` corrects: the one named wrong, else the one with the same
        place (a new relation), else the last about the same target, else the last; None when
        a full fact finds nothing left to correct (it is added)."""
        for w in wrong:
            for i in range(len(out) - 1, -1, -1):
                o = out[i]
                if i not in used and o.target == w.target and (
                        (w.relation == SAME and o.landmark == w.place) or (w.place == SAME and o.relation == w.relation)):
                    return i
        free = [i for i in range(len(out)) if i not in used]
        if f.place != SAME and f.relation != SAME:
            same_place = [i for i in free if out[i].landmark == f.place and out[i].target == f.target]
            if same_place:
                return same_place[-1]
        mine = [i for i in free if out[i].target == f.target]
        if mine:
            return mine[-1]
        if f.place != SAME and f.relation != SAME and used:
            return None
        return free[-1] if free else None

    for f in right:
        if f.relation == SAME and f.place == SAME:  # only the target: "sorry, meant the blue car"
            other = [i for i in range(len(out)) if i not in used and out[i].target != f.target]
            if other:
                i = other[-1]
                used.add(i)
                out[i] = Observation(f.target, out[i].relation, out[i].landmark, out[i].negated)
            continue
        i = pick(f)
        if i is None:  # nothing (left) to correct: a full fact stands on its own
            if f.relation != SAME and f.place != SAME:
                out.append(Observation(f.target, f.relation, f.place, f.negated))
                used.add(len(out) - 1)
            continue
        used.add(i)
        o = out[i]
        if f.relation == SAME:
            out[i] = Observation(o.target, o.relation, f.place, o.negated)
        elif f.place == SAME:  # a new relation keeps the polarity unless it names one ("outside", "it IS in")
            neg = f.negated if (f.negated or f.relation == o.relation) else o.negated
            out[i] = Observation(o.target, f.relation, o.landmark, neg)
        else:
            out[i] = Observation(f.target, f.relation, f.place, f.negated)
    dedup: list[Observation] = []
    for o in out:
        if o not in dedup:
            dedup.append(o)
    return dedup


#: a line that says what it saw is not the target: "..., not ours", "not our suspect", "but
#: it's the wrong one", "ours is black" (but not "ours is behind 6", which is a report)
_PLACE_WORD = (r"by|near|at|in|on|behind|next|inside|outside|north|south|east|west|across|around|opposite|still|"
               r"missing|lost|somewhere|probably|maybe|not|over|up|down|round|beside|under|close|there|the|this|that")
_OURS_IS = re.compile(r"(\bbut|\band|,)\s*ours (is|was|has) (a |an )?(?!(" + _PLACE_WORD + r")\b)\w+", re.I)
_NOT_OURS = re.compile(r"\b(not ours|isn'?t ours|not the one we('re| are)? (want|after|looking for)|"
                       r"(but|,|-) (it'?s |its |that'?s )?(the )?wrong one|(but|,|-) (it'?s |its )?a different one)", re.I)
_PEOPLE_WORDS = ("one", "target", "suspect", "guy", "man", "woman", "kid", "child", "boy", "girl")


def not_ours_at(text: str, targets=()) -> int | None:
    """Where a line starts to say that what it saw is not the target ("a dog near 4 but it's
    not ours", "loitering by kaivopiha, not our suspect", "a bike on postikuja but it's a red
    one, ours is black"), or None. A line about the writer's own ("our dog is behind 6, ours is
    the black lab") is a report."""
    low = text.lower()
    names = {w for t in targets for w in target_words(t)} | set(_PEOPLE_WORDS)
    cuts = [m.start() for m in _NOT_OURS.finditer(low)]
    cuts += [m.start() for m in re.finditer(r"\bnot our (\w+)", low) if m.group(1) in names]
    cuts += [m.start() for m in _OURS_IS.finditer(low)
             if not re.search(r"\b(our|my) (\w+ )?(" + "|".join(map(re.escape, names)) + r")\b", low[:m.start()])]
    return min(cuts) if cuts else None


def said_after(text: str, place: str, cut: int) -> bool:
    """Whether the line says ``place`` (a run of its words) anywhere after character ``cut``."""
    from chatsearch.parse.spans import words

    ws, ps = words(text), place.lower().split()
    first = len(words(text[:cut]))
    return any(ws[i:i + len(ps)] == ps for i in range(first, len(ws) - len(ps) + 1))


#: units after a number that make it a measure, not a building: "10 mins ago", "20 m", "100%"
_UNIT = (r"\s*(%|percent\b|mins?\b|minutes?\b|m\b|meters?\b|metres?\b|yards?\b|yds\b|ft\b|feet\b|km\b|secs?\b|"
         r"seconds?\b|hours?\b|hrs?\b|years?\b|yrs?\b|yo\b|pm\b|am\b|o'?clock\b)")
_AGE = r"\b(age|aged|he'?s|she'?s|hes|shes)\s+"


def number_not_place(text: str, place: str) -> bool:
    """Whether a place the model read is a bare number that the line only says as a measure,
    a time or an age ("about 10 mins ago", "not 100%", "hes 6, red swim shorts")."""
    p = place.strip().lower()
    if not p.isdigit():
        return False
    low = text.lower()
    said = list(re.finditer(rf"(?<![\w.]){p}(?![\w.])", low))
    return bool(said) and all(re.match(_UNIT, low[m.end():]) or re.search(_AGE + r"$", low[:m.start()]) for m in said)


#: words of a target that people use for it: a place phrase made of them names the target
TARGET_WORDS = {"bicycle": ("bike", "bicycle", "cycle"), "child": ("kid", "child", "boy", "girl", "son", "daughter"),
                "dog": ("dog", "pup", "puppy"), "person": ("man", "woman", "guy", "person", "suspect"),
                "suitcase": ("suitcase", "case", "luggage"), "laptop": ("laptop", "computer")}
_PEOPLE = ("person", "child", "man", "woman", "boy", "girl", "kid", "suspect")


def target_words(target: str) -> set[str]:
    """The words a line may call a target by: its own ("red", "car") and those people use for
    its kind ("bike" for a bicycle)."""
    return set(target.split()) | set(TARGET_WORDS.get(target.split()[-1], ()))
_PRONOUN = re.compile(r"^(him|her|them)$")
#: relations that say a target is with the other ("the bag is with him", "next to the bike")
WITH = ("next to", "by", "at", "near")


def names_target(phrase: str, target: str) -> bool:
    """Whether a place phrase the model read is the target itself ("bag next to @ him" when the
    other target is a person, "backpack next to @ bike" when it is the bicycle)."""
    p = " ".join(re.sub(r"^(the|a|an|our|my)\s+", "", phrase.lower()).split())
    if any(w in target for w in _PEOPLE) and _PRONOUN.match(p):
        return True
    words = set(TARGET_WORDS.get(target.split()[-1], ())) | {target, target.split()[-1]}
    return p in words or (p.split() or [""])[-1] in words and len(p.split()) <= 2


#: a line that says a target is missing says nothing about where it is not
MISSING = re.compile(r"('s|\bis|\bare)? (still )?(missing|unaccounted for|lost)\b", re.I)
_NEGATION = re.compile(r"\b(not|no|nothing|nowhere|never|none|nobody|isn'?t|aren'?t|wasn'?t|doesn'?t|cannot|can'?t)\b|n't\b",
                       re.I)
#: "both" of the two targets (not "both sides")
BOTH = re.compile(r"\b(both of them|them both|the two of them|(they'?re|they are|theyre|were|are) both|"
                  r"both (are|were|still|seen|found|now|together|behind|by|near|at|in|inside|next|north|south|east|"
                  r"west|across|around|outside|on|over|up|down|close|beside|opposite))\b", re.I)
#: a correction line that takes the line before back
RETRACT = re.compile(r"\b(scratch|disregard|ignore|forget|different|wrong one|false alarm|never mind|cancel)\b", re.I)


def tidy(text: str, obs: list[Observation], targets) -> list[Observation]:
    """The observations of one line as people mean them: *at X* beside another relation to X
    ("sitting in front of the pond café" read as in front of and at) goes; a target said to be
    "missing" while the other is at X is not denied at X ("person is in the student union, bag's
    still missing"); "both" of two targets gives each the facts written for one."""
    out = [o for o in obs if not (o.relation == "at" and not o.negated and any(
        p.target == o.target and p.landmark == o.landmark and not p.negated and p.relation != "at" for p in obs))]
    if not _NEGATION.search(text):  # "bag's still missing": the model's denial is not the line's
        def missing(t):
            said = target_words(t) | {"it", "he", "she", "they"}
            return any(re.search(r"\b" + re.escape(w) + MISSING.pattern, text.lower()) for w in said)
        out = [o for o in out if not (o.negated and missing(o.target) and any(
            p.target != o.target and p.landmark == o.landmark and not p.negated for p in out))]
    named = {o.target for o in out}
    both = BOTH.search(text)
    if len(targets) == 2 and len(named) == 1 and both and not set(re.findall(r"[a-z]+", text[both.end():].lower())) & (
            target_words(next(iter(named)))):
        # (not "both vans gone from the compound, red one last seen on elm st": that is the red one's)
        other = next(t for t in targets if t not in named)
        out += [Observation(other, o.relation, o.landmark, o.negated) for o in out
                if Observation(other, o.relation, o.landmark, o.negated) not in out]
    return out


#: the words a line can say one of the four directions with (on a map: "above", "to the right of")
DIRECTION_WORDS = {"north of": {"north", "n", "northern", "northward", "northwards", "northbound", "above", "top",
                                "upper", "up", "northside"},
                   "south of": {"south", "s", "southern", "southward", "southwards", "southbound", "below", "bottom",
                                "lower", "down", "beneath", "under", "southside"},
                   "east of": {"east", "e", "eastern", "eastward", "eastwards", "eastbound", "right", "eastside"},
                   "west of": {"west", "w", "western", "westward", "westwards", "westbound", "left", "westside"}}


def said_directions(text: str, facts: list[Fact], same_place=None) -> list[Fact]:
    """``facts`` without a direction the line does not say, where the model wrote it beside
    another direction of the same target and place that the line does say ("directly below
    building 14" read as south of and east of 14 is south of 14). A line that says a direction
    between two ("se of 8", "top left of 17") keeps both."""
    low = text.lower()
    if re.search(rf"(?<![\w.])({_PAIR})(?![\w-])", low):
        return facts
    said = set(re.findall(r"[a-z]+", low))
    same_place = same_place or (lambda a, b: a == b)
    from rapidfuzz.distance import DamerauLevenshtein

    def says(rel):  # also as typed ("noth", "nrth", "nth", "sth", "wst")
        base = rel.split()[0]
        return bool(DIRECTION_WORDS[rel] & said) or any(
            (len(w) >= 4 and DamerauLevenshtein.distance(w, base) <= 1) or
            (len(w) == 3 and w[0] == base[0] and w[-1] == base[-1]) for w in said)

    return [f for f in facts if not (
        f.relation in DIRECTION_WORDS and not says(f.relation) and any(
            g is not f and g.target == f.target and g.relation in DIRECTION_WORDS and g.relation != f.relation
            and says(g.relation) and same_place(g.place, f.place) for g in facts))]


def place_without_measure(text: str, place: str) -> str:
    """A place the model read with a number the line says as a measure or a time after it
    ("the quad 10 min ago" read as *quad 10*, "costa 0215"): the place without that number."""
    m = re.fullmatch(r"(.+?)\s+(\d+)", place.strip())
    if not m:
        return place
    head, n = m.groups()
    low = text.lower()
    if number_not_place(text, n) or (len(n) == 4 and int(n[:2]) < 24 and int(n[2:]) < 60
                                     and re.search(rf"(?<!\w){n}\s*(h|hrs|hours)?\W*$", low)):
        return head
    return place
