"""Deterministic text normalisation shared by the parsers: case, Unicode, contractions, numbers
written as words, building references ("bldg 12", "#12", "b12", "building no. 12"), and typo
correction of the words that carry meaning (relations, negation, "building", targets, names).
"""

from __future__ import annotations

import re
import unicodedata

from rapidfuzz import fuzz, process
from rapidfuzz.distance import DamerauLevenshtein

from chatsearch.vocab import SYNONYMS

UNITS = {w: i for i, w in enumerate("zero one two three four five six seven eight nine ten eleven twelve thirteen "
                                    "fourteen fifteen sixteen seventeen eighteen nineteen".split())}
TENS = {"twenty": 20, "thirty": 30, "forty": 40, "fifty": 50, "sixty": 60, "seventy": 70, "eighty": 80, "ninety": 90}
ORDINALS = {"first": 1, "second": 2, "third": 3, "fourth": 4, "fifth": 5, "sixth": 6, "seventh": 7, "eighth": 8,
            "ninth": 9, "tenth": 10}

NUMBER_WORDS = set(UNITS) | set(TENS) | set(ORDINALS)

#: "the bag's near" -> "the bag is near" (and not the possessive "building 5's door")
IS_CONTRACTION = (r"\b(\w+)'s\b(?=\s+(?:not|no|near|by|at|in|inside|outside|behind|next|far|around|across|opposite|beside|"
                  r"close|north|south|east|west|right|just|probably|maybe|definitely|somewhere|located|sitting|lying|left|"
                  r"placed|hidden|out|on|to|over|under|on|up|down|nowhere|kind|sort|somewhat|likely|adjacent|alongside|within|"
                  r"directly|a|an|the|possibly|still|actually|really|not))", r"\1 is")

CONTRACTIONS = [
    (r"\b(is|are|was|were|do|does|did|has|have|ca|wo|could|should|would)nt\b", r"\1n't"),  # "isnt" -> "isn't"
    (r"\bdont\b", "don't"), (r"\bcant\b", "can't"), (r"\bno\.\s*(?=\d)", "number "), (r"\bnr\.\s*(?=\d)", "number "),
    (r"\b(bldg|blg|bld)\.\s*", r"\1 "), (r"\b(bldg|blg|bld|building|b)\s*#\s*(?=\d)", r"\1 "),
    (r"\bcan't\b", "can not"), (r"\bcannot\b", "can not"), (r"\bwon't\b", "will not"), (r"\bain't\b", "is not"),
    (r"\b(\w+)n't\b", r"\1 not"), (r"\b(it|there|that|what|here|he|she)'s\b", r"\1 is"),
    IS_CONTRACTION,
    (r"\b(\w+)'re\b", r"\1 are"), (r"\b(\w+)'m\b", r"\1 am"), (r"\b(\w+)'ve\b", r"\1 have"),
    (r"\b(\w+)'ll\b", r"\1 will"), (r"\b(\w+)'d\b", r"\1 would"),
]

BUILDING_WORDS = ("building", "bldg", "bldg.", "blg", "bld", "bdg", "bulding", "buidling", "buildign", "biulding",
                  "builing", "buildng", "buliding", "bilding", "buiding", "buildin", "house", "block", "structure")

#: words whose typos are worth fixing (they carry relation, negation or reference)
KEYWORDS = sorted({w for phrase in SYNONYMS for w in phrase.split()} | {
    "building", "not", "no", "nowhere", "never", "near", "front", "behind", "inside", "outside", "across",
    "opposite", "north", "south", "east", "west", "next", "beside", "far", "around", "close", "away", "sorry",
    "mean", "meant", "actually", "there", "see", "bag", "street", "road", "from", "of", "side", "the",
    "somewhere", "definitely", "probably", "maybe", "think", "located", "seen", "spotted", "left", "near",
} - {"in", "at", "by", "to"})


RELATION_NUMBER = re.compile(r"\b(" + "|".join(re.escape(p) for p in sorted(SYNONYMS, key=len, reverse=True))
                             + r")\s+#?(\d+)\b")


def _number(words: list[str], k: int) -> tuple[int | None, int]:
    """A number written as words at ``words[k]``: (value, words used) or (None, 0)."""
    w = words[k]
    if w in TENS:
        if k + 1 < len(words) and words[k + 1] in UNITS and 0 < UNITS[words[k + 1]] < 10:
            return TENS[w] + UNITS[words[k + 1]], 2
        return TENS[w], 1
    m = re.fullmatch(r"(twenty|thirty|forty|fifty|sixty|seventy|eighty|ninety)-(one|two|three|four|five|six|seven|"
                     r"eight|nine)", w)
    if m:
        return TENS[m.group(1)] + UNITS[m.group(2)], 1
    if w in UNITS:
        return UNITS[w], 1
    return None, 0


#: short or fused forms the fuzzy matcher cannot reach
MISSPELLINGS = {"infront": "in front", "frm": "from", "fom": "from", "nxt": "next", "ner": "near", "neer": "near", "nere": "near", "nr": "near", "bhind": "behind", "nearby": "near", "besides": "beside",
                "accross": "across", "opp": "opposite", "w/": "with", "thru": "through", "isnot": "is not"}


#: the head words of relation phrases: a word one edit away from one of these, right before
#: "of", "from", "to", "the", "it" or a building, is read as it ("eest of" -> "east of")
RELATION_HEADS = ("north", "south", "east", "west", "next", "near", "across", "behind", "inside", "outside",
                  "around", "beside", "opposite", "front", "far", "away", "close")
_HEAD_FOLLOWERS = {"of", "from", "to", "the", "it", "there", "building", "bldg", "a", "an"}
#: ordinary words close to a keyword ("least" / "east"), never corrected into one
COMMON_NEAR_HEADS = {"last", "best", "rest", "test", "fast", "past", "vast", "cast", "nest", "text", "neat", "hear",
                     "bear", "year", "wear", "dear", "gear", "tear", "fear", "wast", "went", "want", "wait", "beat",
                     "seat", "heat", "meat", "fat", "car", "bar", "jar", "war", "ear", "nearly", "farm", "fare",
                     "fire", "free", "clone", "front", "frost", "worth", "youth", "mouth", "least", "beast", "feast",
                     "yeast", "rear", "earth", "ahead", "aside", "along", "among", "inner", "insight"}
_GLUE = {"to", "of", "from", "in", "at", "by", "is", "the", "a", "building"}  # parts of fused words


def _split_fused(w: str, vocab: set[str]) -> list[str] | None:
    """"nexto" -> ["next", "to"], "westof" -> ["west", "of"], "nearbuilding" -> ["near",
    "building"]: two known parts (the letter at the seam may be shared), one a relation head."""
    parts = vocab | _GLUE
    for i in range(2, len(w)):
        for a, b in ((w[:i], w[i:]), (w[:i], w[i - 1:])):
            if a in parts and b in parts and (a in RELATION_HEADS or b in RELATION_HEADS) and len(b) >= 2:
                return [a, b]
            if a in RELATION_HEADS and len(b) > 3:  # "infrontof" -> "in" + "frontof" -> ...
                rest = _split_fused(b, vocab)
                if rest:
                    return [a] + rest
    if w.startswith("in") and len(w) > 4:
        rest = _split_fused(w[2:], vocab)
        if rest:
            return ["in"] + rest
    return None


def fix_typos(words: list[str], extra: set[str]) -> list[str]:
    """Replace words that are close misspellings (rapidfuzz ratio >= 84) of a keyword or of a
    word of a known name, split fused relation words ("nexto"), and read a word one edit from a
    relation head as that head when a relation's object follows ("eest of"); short words and
    numbers are left alone."""
    vocab = sorted(set(KEYWORDS) | extra)  # what a typo may be corrected into
    vocab_set = set(vocab) | NUMBER_WORDS  # what is left alone
    out = []
    for k, w in enumerate(words):
        if w in MISSPELLINGS:
            out.extend(MISSPELLINGS[w].split())
            continue
        if len(w) < 4 or w in vocab_set or not w.isalpha() or w in COMMON_NEAR_HEADS:
            out.append(w)
            continue
        fused = _split_fused(w, vocab_set)
        if fused:
            out.extend(fused)
            continue
        hit = process.extractOne(w, vocab, scorer=fuzz.ratio, score_cutoff=84)
        if hit is None:  # one swapped pair of letters ("naer", "bheind")
            hit = next(((v,) for v in vocab if len(v) == len(w) and sorted(v) == sorted(w)
                        and DamerauLevenshtein.distance(v, w) == 1), None)
        if (hit is None and w not in COMMON_NEAR_HEADS and k + 1 < len(words)
                and (words[k + 1] in _HEAD_FOLLOWERS or words[k + 1][:1].isdigit())):
            heads = [h for h in RELATION_HEADS if DamerauLevenshtein.distance(h, w) == 1]
            if len(heads) > 1:  # "nexr to": next, as "next to" is a relation phrase and "near to" is not
                heads = [h for h in heads if any(p.startswith(f"{h} {words[k + 1]}") for p in SYNONYMS)] or heads
            if len(heads) > 1:  # "eest": east or west? keep the first letter
                heads = [h for h in heads if h[0] == w[0]]
            hit = (heads[0],) if len(heads) == 1 else None
        out.append(hit[0] if hit else w)
    return out


def normalize(text: str, names: tuple[str, ...] = ()) -> str:
    """Lower-cased, tidied text in which buildings read ``building N`` and typos are fixed."""
    t = unicodedata.normalize("NFKC", text)
    t = "".join(ch if ch.isprintable() or ch in "\t\n" else " " for ch in t)
    t = t.replace("’", "'").replace("‘", "'").replace("`", "'").lower()
    for pat, rep in CONTRACTIONS:
        t = re.sub(pat, rep, t)
    t = re.sub(r"[^\w\s'#.,;:!?-]", " ", t)
    t = re.sub(r"([,;:!?])", r" \1 ", t)
    t = re.sub(r"\.(?=\s|$)", " . ", t)
    words = t.split()
    extra = {w for n in names for w in n.split() if len(w) >= 4 and w.isalpha()}
    words = fix_typos(words, extra)
    out: list[str] = []
    k = 0
    while k < len(words):
        w = words[k]
        # building references: "building 12", "bldg 12", "building no. 12", "b12", "#12", "building twelve"
        if w in BUILDING_WORDS or w in ("building", "buildings"):
            j = k + 1
            if j < len(words) and words[j] in ("no", "no.", "number", "num", "nr", "nr.", "#"):
                j += 1
            if j < len(words):
                num, used = _number(words, j)
                if num is None and re.fullmatch(r"#?\d+", words[j]):
                    num, used = int(words[j].lstrip("#")), 1
                if num is not None:
                    out.append(f"building {num}")
                    k = j + used
                    continue
            out.append("building" if w in BUILDING_WORDS else w)
            k += 1
            continue
        m = re.fullmatch(r"(?:#|b|bldg|blg|no\.?)(\d+)", w)
        if m:
            out.append(f"building {int(m.group(1))}")
            k += 1
            continue
        if w in ("#", "b") and k + 1 < len(words) and words[k + 1].isdigit():
            out.append(f"building {int(words[k + 1])}")
            k += 2
            continue
        out.append(w)
        k += 1
    t = " ".join(out)
    t = re.sub(*IS_CONTRACTION, t)  # "bag's" before a word only now spelt right
    # a bare number right after a relation phrase is a building: "near 8" -> "near building 8"
    t = RELATION_NUMBER.sub(r"\1 building \2", t)
    # ... and one listed after a building: "by building 3 or 4" -> "by building 3 or building 4"
    while True:
        t2 = re.sub(r"(\bbuilding \d+\s*(?:,|or|and|nor|, or|, and)\s*)(\d+)\b", r"\1building \2", t)
        if t2 == t:
            return t
        t = t2


#: synonyms rewritten to the canonical words (longest first)
_REWRITE = sorted(((p, r, n) for p, (r, n) in SYNONYMS.items()), key=lambda x: -len(x[0]))  # canonical ones too,
# so that "in front of" is never read as "in" + "front of"
_REWRITE_RE = re.compile(r"\b(" + "|".join(re.escape(p) for p, _, _ in _REWRITE) + r")\b")
_REWRITE_MAP = {p: (r, n) for p, r, n in _REWRITE}


def canonical_words(t: str) -> str:
    """Relation synonyms rewritten to the canonical relation words: "beside" -> "next to",
    "outside" -> "not inside", "not far from" -> "near"; "not not" cancels."""
    def rep(m):
        rel, neg = _REWRITE_MAP[m.group(1)]
        return ("not " if neg else "") + rel
    t = _REWRITE_RE.sub(rep, t)
    return re.sub(r"\bnot not\b ?", "", t)


CORRECTION_RE = re.compile(r"(?:\b(?:sorry|oops|no wait|wait|i meant|i mean|correction|rather|scratch that|make that|"
                           r"actually|my mistake|my bad)\b|(?:[-,;]|\.\.+)\s*no\b\s*,?(?=\s*(?:building \d|\d)))"
                           r"[\s,.:;-]*(?:\bi meant\b|\bi mean\b)?[\s,:]*")
_RELATION_START = re.compile(r"\b(" + "|".join(re.escape(p) for p in sorted(SYNONYMS, key=len, reverse=True)) + r")\b")
_BUILDING_RE = re.compile(r"\bbuilding (\d+)\b")


def apply_corrections(t: str) -> str:
    """"... building 4 , sorry , i mean 5" -> "... building 5": the number after a correction
    marker replaces the last building number before it; a marker without one is dropped."""
    while True:
        m = CORRECTION_RE.search(t)
        if not m:
            return t
        head, tail = t[:m.start()], t[m.end():]
        num = re.match(r"\s*(?:building )?(\d+)\b(.*)", tail)
        last = list(_BUILDING_RE.finditer(head))
        rels_head, rel_tail = list(_RELATION_START.finditer(head)), _RELATION_START.match(re.sub(r"^(?:not|no)\s+", "", tail.strip()))
        if num and last:
            lb = last[-1]
            head = head[:lb.start()] + f"building {num.group(1)}" + head[lb.end():]
            t = head.rstrip(" ,.-") + num.group(2)
        elif rels_head and rel_tail:  # "in front of building 11, correction, behind building 11"
            cut = head[:rels_head[-1].start()]
            if re.match(r"(?:not|no)\b", tail.strip()):  # "not by 6, i mean not by 8": one negation
                cut = re.sub(r"\b(?:not|no)\s*$", "", cut)
            t = cut + tail.strip()
        else:
            t = head.rstrip(" ,.-") + " " + tail
