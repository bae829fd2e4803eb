"""From the words an operator used for a place to the landmark on the map.

``resolve(phrase, landmarks)`` answers one of three ways:

- ``Resolved(landmark)``: exactly one place fits ("the library" -> *city library*, "johnson hall"
  -> *claudia taylor johnson hall*, "mannerheim" -> *mannerheimintie* when no other name starts
  so, "bldg 12" / "#12" / "twelve" -> *building 12*, "6th and lavaca" -> *6th street & lavaca
  street*);
- ``Ambiguous(phrase, candidates)``: several fit equally well (the caller asks which one; it never
  picks silently);
- ``NotOnMap(phrase)``: nothing fits (the caller says so and keeps the sentence's other facts).

Names are compared word by word after folding case, accents, punctuation and possessives
("St. Mary's" = "st marys"), with street and place words taken as equal to their short forms
(street / st, avenue / ave, saint / st) and Finnish place words glossed in English (talo =
house, kirkko = church, katu = street ...), so "kiseleff house" finds *kiseleffin talo*. A
phrase's own words are never rewritten into other words: only the comparison folds them.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from functools import lru_cache

from rapidfuzz import fuzz
from rapidfuzz.distance import DamerauLevenshtein

NUMBER_WORDS = {w: i for i, w in enumerate(
    "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen sixteen "
    "seventeen eighteen nineteen".split())}
TENS = {"twenty": 20, "thirty": 30, "forty": 40, "fifty": 50, "sixty": 60, "seventy": 70, "eighty": 80, "ninety": 90}
BUILDING_WORDS = {"building", "bldg", "blg", "bld", "bdg", "bldng", "b", "house", "block", "no", "number", "nr", "num",
                  "structure", "the", "warehouse", "hangar", "dorm"}
#: short forms people use for the same word
FOLD = {"st": "street", "str": "street", "ave": "avenue", "av": "avenue", "rd": "road", "ln": "lane",
        "blvd": "boulevard", "dr": "drive", "pl": "place", "ct": "court", "sq": "square", "hwy": "highway",
        "saint": "st.", "mt": "mount", "ctr": "center", "centre": "center", "theatre": "theater", "apts": "apartments",
        "apt": "apartments", "harbour": "harbor", "colour": "color", "univ": "university", "uni": "university",
        "hosp": "hospital", "lib": "library", "stn": "station", "intl": "international", "natl": "national", "cafe": "cafe",
        "café": "cafe", "&": "and", "bldg": "building", "bld": "building", "blg": "building", "bldng": "building"}
#: Finnish place words, so the English a visitor uses finds the Finnish name
GLOSS = {"talo": "house", "kirkko": "church", "tuomiokirkko": "cathedral", "kappeli": "chapel", "pankki": "bank",
         "katu": "street", "tie": "road", "kuja": "lane", "tori": "market", "aukio": "square", "asema": "station",
         "rautatieasema": "railway station", "kirjasto": "library", "museo": "museum", "teatteri": "theater",
         "sairaala": "hospital", "koulu": "school", "yliopisto": "university", "palatsi": "palace", "lasi": "glass",
         "vanha": "old", "uusi": "new", "pieni": "small", "iso": "big", "suomen": "finland", "suomi": "finland",
         "helsingin": "helsinki", "kansallis": "national", "kansallinen": "national", "kaupungin": "city",
         "satama": "harbor", "silta": "bridge", "ranta": "shore", "linna": "castle", "kauppa": "market",
         "hallitus": "government", "ministeriö": "ministry", "arkisto": "archive", "kasvi": "plant",
         "ylioppilastalo": "student house", "ylioppilas": "student", "paloasema": "fire station", "palo": "fire",
         "puisto": "park", "puistikko": "park", "piha": "yard", "kaari": "arc", "käytävä": "passage",
         "tunneli": "tunnel", "hotelli": "hotel", "ravintola": "restaurant", "kahvila": "cafe", "kirja": "book",
         "rauta": "iron", "hopea": "silver", "kulta": "gold", "kivi": "stone", "torni": "tower", "pyhän": "holy",
         "kolminaisuuden": "trinity", "oikeus": "court", "korkein": "supreme", "hallinto": "administrative"}
#: what Helsinki people call some streets and places: the nickname stands for the name's word
NICKNAMES = {"mansku": "mannerheimintie", "aleksi": "aleksanterinkatu", "espa": "esplanadi",
             "stokkari": "stockmann", "stocka": "stockmann", "stokka": "stockmann", "rautsikka": "rautatientori",
             "kaivari": "kaivopuisto", "hesari": "helsinginkatu", "steissi": "rautatieasema"}
#: words that say what kind of place, not which one: alone they fit every place of that kind
GENERIC = {"street", "avenue", "road", "lane", "boulevard", "drive", "way", "place", "court", "square", "highway",
           "hall", "house", "tower", "building", "block", "center", "church", "chapel", "cathedral", "library",
           "museum", "school", "hotel", "hospital", "station", "shop", "store", "cafe", "bar", "pub", "restaurant",
           "bank", "park", "plaza", "market", "office", "garage", "mall", "theater", "academy", "college", "institute",
           "clinic", "complex", "lodge", "pavilion", "annex", "terminal", "warehouse", "depot", "gym", "arena",
           "apartments", "university", "palace", "bridge", "yard", "passage", "tunnel", "shore", "lab", "and", "of",
           "courtyard", "lot", "parking", "lobby", "entrance", "steps", "grounds", "campus", "stadium", "field",
           "churchyard", "boat", "ship", "compound"}
#: words after a name that say a part of the place or the ground round it: the place itself
#: ("the west mall area", "the shop bit")
PART_WORDS = {"area", "bit", "part", "premises", "site", "surroundings", "lobby", "foyer", "reception", "entrance",
              "basement", "roof", "rooftop", "stairwell", "stairs", "level", "floor", "wing", "corridor", "hallway",
              "atrium", "doorway"}
#: words that say where in a place, not which place ("the east wing", "the top floor")
_WHERE_ON = {"north", "south", "east", "west", "top", "bottom", "upper", "lower", "ground", "first", "second", "third",
             "main", "back", "front", "side", "left", "right", "middle", "far", "near", "inner", "outer", "rear"}
#: a phrase made only of these points back at a place already named
REFERENCE = {"it", "there", "that", "this", "same", "one", "building", "place", "spot", "here", "them", "its",
             "itself", "area", "that one", "bldg", "those", "these", "they", "where"}
STOP = {"the", "a", "an", "of", "at", "in", "on", "to"}
#: a phrase off the map that names people, not a place ("the police officer", "mall security",
#: "her mother"), or a radio call sign or word ("unit 12", "bravo 1", "roger"): no place was said
_PERSON = re.compile(r"^((the|a|an|our|my|his|her|their|your|some|that|this)\s+)?([\w'-]+\s+){0,2}"
                     r"(officers?|police|cops?|security|guards?|suspects?|mother|mum|mom|father|dad|husband|wife|"
                     r"brother|sister|son|daughter|boy|girl|man|woman|lady|guy|kid|driver|staff|friend|colleague|"
                     r"owner|witness|nurse|vicar|landlord|teacher|people|animal)$")
_CALL_SIGN = re.compile(r"^(unit|steward|alpha|bravo|charlie|delta|echo|foxtrot|team|patrol|squad|mobile)\s+\w+$|"
                        r"^(roger|copy|over|base|control|dispatch)$")


def names_no_place(phrase: str) -> bool:
    """Whether a phrase that is not on the map names people or is radio talk, not a place."""
    p = " ".join(phrase.lower().split())
    return bool(_PERSON.match(p) or _CALL_SIGN.match(p))


@dataclass(frozen=True)
class Resolved:
    landmark: str


@dataclass(frozen=True)
class Ambiguous:
    phrase: str
    candidates: tuple[str, ...]


@dataclass(frozen=True)
class NotOnMap:
    phrase: str


@dataclass(frozen=True)
class Reference:
    """The phrase points back ("it", "there", "the same building")."""
    phrase: str


def fold(text: str) -> list[str]:
    """Words for comparison: lower case, accents off, possessives and punctuation dropped, short
    forms expanded ("St. Mary's" -> ["st.", "marys"]; "Lavaca St" -> ["lavaca", "street"])."""
    t = unicodedata.normalize("NFKC", text).lower().replace("\u2019", "'")
    t = re.sub(r"'s\b", "s", t).replace("'", "")
    t = re.sub(r"\bst\.?\s+(?=[a-z])(?!(?:and|&)\b)", "st. ", t)  # "st mary" / "st. mary": saint
    out = []
    for w in re.findall(r"[\w&]+\.?", t):
        w = w.rstrip(".") if w != "st." else w
        w = FOLD.get(w, w)
        out += w.split()
    return [_deaccent(w) for w in out if w not in ("the", "a", "an")]


def _deaccent(w: str) -> str:
    return "".join(c for c in unicodedata.normalize("NFKD", w) if not unicodedata.combining(c))


def split_compounds(words: list[str]) -> list[str]:
    """Finnish compounds split at a place word ("tuomiokirkko" -> tuomio kirkko)."""
    out = []
    keys = sorted((_deaccent(k) for k in GLOSS), key=len, reverse=True)
    for w in words:
        k = next((k for k in keys if len(w) > len(k) + 2 and w.endswith(k)), None)
        out += [w[: -len(k)], k] if k else [w]
    return out


def digits(words: list[str]) -> list[str]:
    """Number words as digits ("seven eleven" -> 7 11), for comparison only."""
    return [str(NUMBER_WORDS[w]) if w in NUMBER_WORDS else w for w in words]


def gloss(words: list[str]) -> list[str]:
    """Finnish place words in English, compounds split ("lasipalatsi" -> glass palace)."""
    out = []
    dg = {_deaccent(k): v for k, v in GLOSS.items()}
    for w in words:
        if w in dg:
            out += dg[w].split()
            continue
        done = False
        for k in sorted(dg, key=len, reverse=True):
            if len(w) > len(k) + 2 and w.endswith(k):
                head = w[: -len(k)]
                out += (dg[head].split() if head in dg else [head]) + dg[k].split()
                done = True
                break
        if not done:
            out.append(w)
    return out


def building_number(words: list[str], raw: str) -> int | None:
    """The number of "building 12", "bldg 12", "#12", "b12", "no. 12", "twelve", "one seven",
    "the 12 building" (typos of "building" allowed); None otherwise."""
    t = re.sub(r"'s\b|\u2019s\b", "", raw.lower()).replace("#", " ").replace("no.", "no ")
    t = re.sub(r"\bb(\d+)\b", r"b \1", t)
    ws = [w for w in re.findall(r"[a-z]+|\d+", t)]
    if not ws:
        return None
    nums = [w for w in ws if w.isdigit()]
    rest = [w for w in ws if not w.isdigit()]
    if len(nums) == 1:  # "buildings 8 and 9" read as "buildings 8": building 8
        if all(w in BUILDING_WORDS or w in ("buildings", "bldgs") or _typo_of_building(w) for w in rest):
            return int(nums[0])
        return None
    if nums:
        return None
    # numbers written as words
    if not all(w in NUMBER_WORDS or w in TENS or w in BUILDING_WORDS or _typo_of_building(w) for w in rest):
        return None
    vals = [w for w in rest if w in NUMBER_WORDS or w in TENS]
    if not vals:
        return None
    if len(vals) == 1:
        return NUMBER_WORDS.get(vals[0], TENS.get(vals[0]))
    if len(vals) == 2 and vals[0] in TENS and vals[1] in NUMBER_WORDS and NUMBER_WORDS[vals[1]] < 10:
        return TENS[vals[0]] + NUMBER_WORDS[vals[1]]
    if all(v in NUMBER_WORDS and NUMBER_WORDS[v] < 10 for v in vals):  # "one seven" on the radio
        return int("".join(str(NUMBER_WORDS[v]) for v in vals))
    return None


def _typo_of_building(w: str) -> bool:
    return len(w) >= 5 and w != "buildings" and DamerauLevenshtein.normalized_similarity(w, "building") >= 0.7


@lru_cache(maxsize=4096)
def _name_forms(name: str) -> tuple[tuple[str, ...], ...]:
    f = digits(fold(name))
    return tuple(dict.fromkeys((tuple(f), tuple(split_compounds(f)), tuple(gloss(f)))))


def _initials(name: str) -> str:
    return "".join(w[0] for w in fold(name) if w and w[0].isalnum())


def _word_fits(m: str, n: str) -> int:
    """How well mention word ``m`` fits name word ``n``: 3 equal, 2 a clear stem or prefix
    ("mannerheim" / "mannerheimintie", "unionink" / "unioninkatu"), 1 a typo, 0 not."""
    if m == n:
        return 3
    if len(m) >= 4 and len(n) >= 4 and (n.startswith(m) or m.startswith(n)) and min(len(m), len(n)) >= 0.5 * max(len(m), len(n)) - 1:
        return 2
    if len(m) >= 4 and n.startswith(m):
        return 2
    if len(m) >= 6 and n.endswith(m):  # "esplanadi" in "pohjoisesplanadi"
        return 2
    if len(m) >= 4 and len(n) >= 4 and fuzz.ratio(m, n) >= 84:
        return 1
    if len(m) >= 5 and len(n) >= 5 and DamerauLevenshtein.distance(m, n) <= 1:  # "kaisma" for kiasma
        return 1
    return 0


def _score(mw: list[str], name: str) -> float:
    """0 when the mention does not fit the name, else higher for a closer fit."""
    forms = _name_forms(name)
    mw = digits(mw)
    best = 0.0
    core = [w for w in mw if w not in GENERIC]
    if len(core) == 1 and 2 <= len(core[0]) <= 5 and core[0].isalpha() and len(fold(name)) >= 2 \
            and _initials(name).startswith(core[0]) and len(core[0]) >= min(3, len(_initials(name))):
        best = 60.0  # "wtc" (lobby) for world trade center helsinki
    for nw in forms:
        if not nw:
            continue
        if mw == list(nw):
            return 100.0
        distinct = [w for w in mw if w not in GENERIC]
        fits = [max((_word_fits(w, n) for n in nw), default=0) for w in mw]
        if len(mw) >= 2 and 0 in fits and any(f >= 2 for f in fits):
            # a word cut to three letters beside a word that fits ("sci library", "san jac"), never
            # alone ("the van" is no vanderbilt hall)
            fits = [f or (1 if len(w) == 3 and w.isalpha() and any(len(n) >= 5 and n.startswith(w) for n in nw) else 0)
                    for w, f in zip(mw, fits)]
        generic_ok = all(f > 0 for w, f in zip(mw, fits) if w in GENERIC)
        if distinct:
            df = [f for w, f in zip(mw, fits) if w not in GENERIC]
            if all(f > 0 for f in df) and generic_ok:
                covered = sum(1 for n in nw if any(_word_fits(w, n) for w in mw))
                s = 50 + 10 * sum(df) / len(df) + 10 * covered / len(nw) + (5 if generic_ok and len(mw) > len(distinct) else 0)
                best = max(best, s)
            elif all(f > 0 for f in df):  # "kiasma building": a kind word the name does not have
                best = max(best, 40 + 10 * sum(df) / len(df))
        elif generic_ok and mw:  # "the library": only kind words, all in the name; its head word
            # first ("the church" is holy trinity church rather than church lane)
            best = max(best, 30.0 + 10 * len(mw) / len(nw) + (10 if _word_fits(mw[-1], nw[-1]) else 0))
        whole = max(fuzz.ratio(" ".join(mw), " ".join(nw)), fuzz.ratio("".join(mw), "".join(nw)))
        if whole >= 85:  # typos, or words run together / apart ("sanoma talo", "pikku dami")
            best = max(best, whole - 20)
    return best


def resolve(phrase: str, landmarks: tuple[str, ...] | list[str]):
    """``Resolved``, ``Ambiguous``, ``NotOnMap`` or ``Reference`` for ``phrase`` (module doc).
    A phrase that fits nothing, or several places, and ends in words for a part of a place fits
    that place ("the west mall area", "taylor hall foyer", "market parking level 3"); a name that
    ends in such a word ("arts area") is found first."""
    res = _resolve(phrase, landmarks)
    words_ = phrase.split()

    def part_words(ws) -> int:  # how many last words say a part: "lobby" 1, "level 2" 2
        last = (fold(ws[-1]) or [""])[-1]
        if last in PART_WORDS:
            return 1
        before = (fold(ws[-2]) or [""])[-1] if len(ws) > 2 else ""
        return 2 if before in PART_WORDS and re.fullmatch(r"\d+", last) else 0

    while not isinstance(res, (Resolved, Reference)) and len(words_) > 1 and part_words(words_):
        words_ = words_[:-part_words(words_)]
        left = [w for w in fold(" ".join(words_)) if w not in STOP]
        if all(re.fullmatch(r"\d+(st|nd|rd|th)", w) or w in _WHERE_ON for w in left):
            break  # "the 6th floor", "the east wing", "the top floor": no name is left
        shorter = _resolve(" ".join(words_), landmarks)
        if isinstance(shorter, Resolved) or (isinstance(res, NotOnMap) and not isinstance(shorter, NotOnMap)):
            return shorter
    return res


def _resolve(phrase: str, landmarks: tuple[str, ...] | list[str]):
    raw = phrase.strip()
    mw = _nicknamed(fold(raw))
    while len(mw) > 1 and mw[0] in ("not", "no"):  # "not target, costco": the name is after the "not"
        mw = mw[1:]
        raw = raw.split(None, 1)[1] if " " in raw else raw
    if not mw:
        return NotOnMap(raw)
    lms = list(landmarks)
    exact = [x for x in lms if fold(x) == fold(raw) or fold(x.replace("&", " and ")) == fold(raw)]
    if len(exact) == 1:  # "warehouse 5" where the map has a warehouse 5; "h and m" for h&m
        return Resolved(exact[0])
    n = building_number(mw, raw)
    if n is not None:
        bid = f"building {n}"
        if bid in lms:
            return Resolved(bid)
        said = "".join(digits(mw))  # "711" for 7-eleven
        numbered = [x for x in lms if not re.fullmatch(r"building \d+", x) and "".join(digits(fold(x))) == said]
        return Resolved(numbered[0]) if len(numbered) == 1 else NotOnMap(bid)
    if all(w in REFERENCE for w in mw) or " ".join(mw) in REFERENCE:
        return Reference(raw)
    named = [x for x in lms if not re.fullmatch(r"building \d+", x)]
    inter = _intersection(raw, mw, named)
    if inter is not None:
        return inter
    scored = sorted(((s, x) for x in named if (s := _score(mw, x)) > 0), reverse=True)
    if not scored:  # the words run together: "7eleven" for 7-eleven, "citylibrary"; or cut short
        # together: "pohjois espa" for pohjoisesplanadi
        m = "".join(mw)
        joined = [x for x in named if "".join(fold(x)) == m]
        if not joined and len(m) >= 8:
            joined = [x for x in named if _clipped("".join(fold(x)), m)]
        return Resolved(joined[0]) if len(joined) == 1 else NotOnMap(raw)
    top = scored[0][0]
    tied = [x for s, x in scored if s >= top - 2.5]
    if len(tied) == 1:
        return Resolved(tied[0])
    return Ambiguous(raw, tuple(tied))


def _nicknamed(words: list[str]) -> list[str]:
    """A mention's words with Helsinki nicknames said in full ("mansku" -> mannerheimintie)."""
    out = []
    for w in words:  # "eteläespa": a nickname at the end of a word is said in full there too
        tail = next((k for k in NICKNAMES if len(w) >= len(k) + 3 and w.endswith(k)), None)
        out.append(NICKNAMES.get(w) or (w[: -len(tail)] + NICKNAMES[tail] if tail else w))
    return out


def _clipped(name: str, m: str) -> bool:
    """``m`` is ``name`` said short: most of it, its letters in order, its first six the same
    ("pohjoisespa" for pohjoisesplanadi)."""
    if len(m) < 0.6 * len(name) or m[:6] != name[:6]:
        return False
    it = iter(name)
    return all(c in it for c in m)


CORNER = "(?:corner|intersection|junction|crossing|crossroads)"  # words that say two streets meet


def _intersection(raw: str, mw: list[str], named: list[str]):
    """"6th and lavaca", "6th & lavaca", "6th/lavaca": the corner of two streets, when the map
    lists it (as "a & b")."""
    corners = [x for x in named if " & " in x]
    if not corners:
        return None
    bare = re.sub(rf"^(?:the\s+)?(?:street\s+)?{CORNER}\s+(?:of\s+)?", "", raw.lower().strip())  # "the corner of 6th and lavaca"
    bare = re.sub(rf"\s+{CORNER}$", "", bare)  # "rauhankatu snellmaninkatu corner"
    parts = re.split(r"\s*(?:\band\b|&|/|\+)\s*", bare)
    if len(parts) == 2 and all(parts):
        splits = [(_nicknamed(fold(parts[0])), _nicknamed(fold(parts[1])))]
    elif len(parts) == 1 and re.search(rf"\b{CORNER}\b", raw.lower()):
        ws = _nicknamed(fold(bare))  # two streets side by side, said to be a corner: every way to cut them in two
        splits = [(ws[:i], ws[i:]) for i in range(1, len(ws))]
    else:
        splits = []
    cands = []
    for pa, pb in splits:
        for c in corners:
            a, b = c.split(" & ", 1)
            s = max(min(_score(pa, a), _score(pb, b)), min(_score(pa, b), _score(pb, a)))
            if s > 0:
                cands.append((s, c))
    if not cands:
        return None
    cands.sort(reverse=True)
    tied = [c for s, c in cands if s >= cands[0][0] - 2.5]
    return Resolved(tied[0]) if len(tied) == 1 else Ambiguous(raw, tuple(tied))
