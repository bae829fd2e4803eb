"""The training corpus of the tuned parser: generated operator lines with their answers.

``generate(n, seed)`` draws ``Example`` s: a sentence, the scenario's targets, and the answer the
model must write in the grammar of ``chatsearch.parse.tuned``::

    observation | bag not near @ building 4 | bag behind @ library
    question | bag behind @ 2
    correction | bag same @ 5
    other

The kind first (observation, question, command, correction, other), then one fact per place:
the target, "not" when the sentence says the target is not there, the relation (one of the 14,
or "same" in a correction that changes only the place), "@" and the place **exactly as the
sentence words it** (a span of its words, without a leading article). Place names come from the
real OpenStreetMap regions that ship with chatsearch (building names, streets) and from
compositional English names (halls, shops, churches, streets); the sentence shapes cover
hedges, every form of negation, relation paraphrases, distances, "between", compass
combinations, two targets, references back to a place, places not on any map, questions,
commands, statements about the robot or other people, corrections in the same line and on
their own line, radio chatter and typos.

The generator never sees any evaluation set; held-out sets are written elsewhere.
"""

from __future__ import annotations

import json
import random
import re
from dataclasses import dataclass
from functools import lru_cache

from chatsearch.parse.spans import strip_article, words
from chatsearch.parse.utterance import COMPASS_PAIRS, said_before, target_of

# --- what a place is called ---------------------------------------------------------------------

SURNAMES = ("johnson taylor smith garcia miller davis wilson anderson thomas moore jackson martin lee thompson white "
            "harris clark lewis robinson walker young allen king wright scott green baker adams nelson hill campbell "
            "mitchell roberts carter phillips evans turner torres parker collins edwards stewart morris murphy cook "
            "rogers morgan peterson cooper reed bailey bell gomez kelly howard ward cox diaz richardson wood watson "
            "brooks bennett gray james reyes cruz hughes price myers long foster sanders ross morales powell sullivan "
            "russell ortiz jenkins gutierrez perry butler barnes fisher henderson coleman simmons patterson jordan "
            "reynolds hamilton graham kim gonzales alexander ramos wallace griffin west cole hayes chavez gibson bryant "
            "ellis stevens murray ford marshall owens mcdonald harrison ruiz kennedy wells alvarez woods mendoza "
            "castillo olson webb washington tucker freeman burns henry vasquez snyder simpson crawford jimenez porter "
            "mason shaw gordon wagner hunter romero hicks dixon hunt palmer robertson black holmes stone meyer boyd "
            "mills warren fox rose rice moreno schmidt patel ferguson nichols herrera medina ryan fernandez weaver "
            "daniels stephens gardner payne kelley dunn pierce arnold tran spencer peters hawkins grant hansen castro "
            "hoffman hart elliott cunningham knight bradley barley nakamura okafor novak lindqvist virtanen korhonen "
            "mäkinen nieminen hämäläinen laine heikkinen koskinen järvinen lehtonen").split()
FIRST = ("claudia robert mary john james anne elizabeth george william thomas martin luther grace rosa albert marie "
         "frances henry edith alan ada nelson harriet").split()
SAINTS = "mary john peter paul james andrew luke mark michael george patrick joseph anne catherine nicholas".split()
ADJ = ("oak elm maple pine cedar willow birch red blue green white black golden silver old new north south east west "
       "royal grand central union liberty harbor river lake hill park garden market station bridge crown eagle lion "
       "rose sun moon star ocean bay forest meadow stone iron copper").split()
BUILDING_TYPES = ("hall", "house", "tower", "building", "centre", "center", "block", "library", "museum", "school",
                  "academy", "gym", "arena", "theatre", "theater", "hotel", "hospital", "clinic", "church", "chapel",
                  "cathedral", "court", "plaza", "lodge", "pavilion", "annex", "complex", "office", "station",
                  "terminal", "warehouse", "garage", "depot", "mall", "market", "college", "institute", "lab")
SHOPS = ("7-eleven", "starbucks", "mcdonald's", "subway", "walgreens", "cvs", "target", "whole foods", "trader joe's",
         "dunkin", "chipotle", "burger king", "wendy's", "kfc", "pizza hut", "domino's", "taco bell", "shell",
         "chase bank", "wells fargo", "bank of america", "post office", "fire station", "police station",
         "city hall", "the sushi place", "the pizza place", "the taco truck", "the coffee shop", "the bakery",
         "the pharmacy", "the bank", "the gas station", "the laundromat", "the bookstore", "the hardware store",
         "the barber", "the florist", "the supermarket", "the deli", "the pub", "the bar", "the diner", "the cafe",
         "the chinese restaurant", "the thai place", "the vet", "the dentist", "the daycare", "the parking garage",
         "r-kioski", "k-market", "s-market", "alepa", "stockmann", "sokos", "hesburger", "fazer cafe", "ravintola kappeli")
SHOP_KINDS = ("cafe", "café", "bakery", "pharmacy", "bank", "bar", "pub", "diner", "deli", "bistro", "grill",
              "pizzeria", "sushi", "noodle bar", "bookshop", "bookstore", "market", "grocery", "kiosk", "salon",
              "tavern", "brewery", "coffee", "tea room", "boutique", "gallery")
STREET_TYPES = ("street", "avenue", "road", "lane", "boulevard", "drive", "way", "place", "court", "square")
STREET_ABBR = {"street": "st", "avenue": "ave", "road": "rd", "boulevard": "blvd", "drive": "dr", "lane": "ln",
               "square": "sq", "place": "pl", "court": "ct"}
ORDINAL_STREETS = ("1st 2nd 3rd 4th 5th 6th 7th 8th 9th 10th 11th 12th 14th 15th 21st 23rd 42nd").split()
#: things people name that are on no map (the parser must say so and keep the rest)
UNKNOWN_PLACES = ("the fence", "the bins", "the dumpster", "the blue van", "the parking lot", "the car park",
                  "the bus stop", "the fountain", "the statue", "the bench", "the tree", "the big tree", "the gate",
                  "the main gate", "the loading dock", "the bike rack", "the playground", "the hedge", "the wall",
                  "the stairs", "the lamp post", "the flagpole", "the train station", "the river", "the bridge",
                  "the pond", "the kiosk", "the phone booth", "the trash can", "the skip", "the shed", "the garden",
                  "the tennis court", "the football pitch", "the roundabout", "the crosswalk", "the traffic lights",
                  "the mailbox", "the vending machine", "the benches", "the bushes", "the alley", "the tunnel",
                  "the underpass", "the ramp", "the steps", "the fire hydrant", "the billboard", "the monument",
                  "the construction site", "the scaffolding", "the pier", "the dock", "the taxi rank",
                  "the containers", "the crane", "the vending machines", "the tram stop", "a bin", "the lot", "the van")

REAL_BUILDINGS: tuple[str, ...] = ()
REAL_STREETS: tuple[str, ...] = ()


@lru_cache(maxsize=1)
def _real_names() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Building and street names of the bundled OSM regions (lower case)."""
    from importlib import resources

    bld, st = set(), set()
    for f in resources.files("chatsearch.data").joinpath("regions").iterdir():
        if not f.name.endswith(".geojson"):
            continue
        for ft in json.loads(f.read_text(encoding="utf-8"))["features"]:
            p = ft["properties"]
            if p.get("name") and p.get("kind") == "building":
                bld.add(p["name"].lower())
            elif p.get("name") and p.get("kind") == "road":
                st.add(p["name"].lower())
    return tuple(sorted(bld)), tuple(sorted(st))


def _deaccent(s: str) -> str:
    return s.replace("ä", "a").replace("ö", "o").replace("å", "a").replace("é", "e")


def english_building(r: random.Random) -> tuple[str, list[str]]:
    """(map name, the ways people say it)."""
    s, t = r.choice(SURNAMES), r.choice(BUILDING_TYPES)
    kind = r.random()
    if kind < 0.25:
        f = r.choice(FIRST)
        name = f"{f} {r.choice(SURNAMES)} {s} {t}" if r.random() < 0.3 else f"{f} {s} {t}"
        ways = [name, f"{s} {t}", s] + ([name.replace(f + " ", f[0] + ". ")] if f[0] != "a" else [])
    elif kind < 0.4:
        a = r.choice(ADJ)
        name = f"{a} {t}"
        ways = [name, f"the {name}", f"{a} {t}s" if r.random() < 0.1 else name]
    elif kind < 0.5:
        sa = r.choice(SAINTS)
        tt = r.choice(("church", "chapel", "hospital", "school", "cathedral"))
        name = f"st. {sa}'s {tt}"
        ways = [name, f"st {sa}'s", f"st. {sa}'s", f"saint {sa}'s", f"st marys {tt}" if sa == "mary" else f"st {sa}s",
                f"saint {sa}'s {tt}"]
    elif kind < 0.6:
        a, b = r.choice(SURNAMES), r.choice(ADJ)
        name = f"{a} {b} house" if r.random() < 0.5 else f"{b} {a} building"
        ways = [name, " ".join(name.split()[:2])]
    elif kind < 0.72:
        k = r.choice(SHOP_KINDS)
        name = f"{r.choice(SURNAMES)}'s {k}" if r.random() < 0.5 else f"{r.choice(ADJ)} {k}"
        ways = [name, f"the {k}", name.replace("'s", "s")]
    elif kind < 0.85:
        name = r.choice(SHOPS).removeprefix("the ")
        ways = [name, f"the {name}", name.replace("-", " "), name.replace("7-eleven", "seven eleven")]
    else:
        name = f"{s} {t}"
        ways = [name, f"the {t}", s, f"{s}"]
    return name, ways


def english_street(r: random.Random) -> tuple[str, list[str]]:
    t = r.choice(STREET_TYPES)
    base = r.choice(ORDINAL_STREETS) if r.random() < 0.3 else r.choice(SURNAMES + ADJ)
    name = f"{base} {t}"
    ways = [name, base, f"{base} {STREET_ABBR.get(t, t)}", f"{base} {STREET_ABBR.get(t, t)}."]
    return name, ways


def real_building(r: random.Random) -> tuple[str, list[str]]:
    b = r.choice(_real_names()[0])
    w = b.split()
    ways = [b, _deaccent(b), b + " building" if len(w) == 1 else " ".join(w[:2])]
    if w[-1] in ("talo", "kirkko") and len(w) > 1:
        ways.append(w[0])
    return b, ways


def real_street(r: random.Random) -> tuple[str, list[str]]:
    s = r.choice(_real_names()[1])
    ways = [s, _deaccent(s)]
    for suf in ("intie", "inkatu", "enkatu", "ankatu", "katu", "tie", "kuja", "ranta", "tori", "aukio", "puistikko"):
        if s.endswith(suf) and len(s) - len(suf) >= 4:
            # the stem people say: kalevankatu -> kaleva, paasivuorenkatu -> paasivuori
            stem = s[: -len(suf)] + {"enkatu": "i", "ankatu": "a"}.get(suf, "")
            ways += [stem, f"{stem} street", f"{s} street"]
            break
    return s, ways


# --- how people talk ----------------------------------------------------------------------------

#: canonical relation -> phrasings (a phrase may end in "of"/"from"/"to" before the place)
REL_PHRASES: dict[str, tuple[str, ...]] = {
    "at": ("at", "right at", "over at", "on", "down at", "up at"),
    "by": ("by", "right by", "just by", "down by", "over by", "on the edge of"),
    "near": ("near", "close to", "nearby", "near to", "not far from", "in the vicinity of", "around the area of",
             "close by", "pretty close to", "a few metres from", "a few meters from", "within 50 m of",
             "somewhere near", "in the neighbourhood of", "a short walk from", "a stone's throw from", "nr"),
    "next to": ("next to", "beside", "right beside", "alongside", "adjacent to", "right next to", "immediately next to",
                "up against", "flush against", "nxt to", "besides"),
    "far from": ("far from", "far away from", "a long way from", "miles from", "well away from",
                 "far off from"),
    "in front of": ("in front of", "at the front of", "out front of", "by the entrance of", "by the front door of",
                    "at the main entrance of", "in frnt of", "infront of", "facing the entrance of"),
    "behind": ("behind", "round the back of", "in the back of", "at the back of", "at the rear of", "in back of",
               "around the back of", "out back of", "behnd", "back of", "to the rear of"),
    "inside": ("inside", "in", "within", "inside of", "indoors at", "in the lobby of", "somewhere in", "insdie",
               "in the basement of", "on the ground floor of"),
    "around": ("around", "all around", "round", "somewhere around", "circling", "around the corner from"),
    "across from": ("across from", "opposite", "across the street from", "across the road from", "opposite to",
                    "on the other side of the road from", "on the other side of the street from", "facing",
                    "directly across from", "accross from", "over the road from"),
    "north of": ("north of", "to the north of", "on the north side of", "just north of", "north from", "above",
                 "northward of", "up north of", "nrth of", "norht of"),
    "south of": ("south of", "to the south of", "on the south side of", "just south of", "south from", "below",
                 "southward of", "down south of", "souht of", "sth of"),
    "east of": ("east of", "to the east of", "on the east side of", "just east of", "east from", "eastward of",
                "right of", "est of", "eats of"),
    "west of": ("west of", "to the west of", "on the west side of", "just west of", "west from", "westward of",
                "left of", "wset of", "wst of"),
}
NEG_ONLY = {"far from": ("nowhere near",)}  # "nowhere near X" is "not near X", handled in the negation forms
#: "outside X" is "inside X" negated: the fact is negated while the sentence is not
OUTSIDE = ("outside", "outside of", "right outside", "just outside", "out of", "tied up outside", "waiting outside",
           "standing outside", "parked outside")
#: words between a relation and its place that name nothing on the map
FILLER_BEFORE = ("", "", "", "", "", "", "under a car ", "in the bushes ",
                 "in the corner ", "on the ground ", "on the steps ", "up against the wall ", "somewhere ")
#: places off the map said before a relation ("in the lot behind walgreens"): the line names them
FILLER_PLACES = {"in the lot ": ("inside", "the lot"), "on a bench ": ("at", "a bench"), "in a bin ": ("inside", "a bin"),
                 "in the parking deck ": ("inside", "the parking deck"), "in the playground ": ("inside", "the playground")}
#: details after a place that are not places ("3rd floor", "room 12")
DETAILS_AFTER = ("",) * 40 + (", 2nd floor", ", 3rd floor", ", ground floor", ", room 12",
                 " by the door", ", main entrance", ", near the top", ", left side", ", gate 4", " (the big one)",
                 ", i think", ", not sure", ", last i saw", ", 3rd floor stairwell", ", on the counter", ", in the lobby",
                 ", upstairs", ", top floor, east wing", ", by the till", " on the top shelf", ", reception desk",
                 ", within 20 m", ", give or take 10 m", ", +/- 15m", " (gps, 20m)", ", within 50 metres")
STREET_OK = ("near", "far from", "by", "next to", "across from", "north of", "south of", "east of", "west of", "at")
STREET_RELS = {"at": ("on", "at", "somewhere on", "parked on", "down on", "out on"),
               "next to": ("along", "alongside", "beside", "next to"),
               "across from": ("across", "on the other side of", "across from")}

TARGET_WORDS: dict[str, tuple[str, ...]] = {
    "bag": ("bag", "the bag", "the bag", "the black bag", "the holdall", "the package", "the item", "the bag"),
    "backpack": ("backpack", "the backpack", "the rucksack", "the pack", "the backpack"),
    "person": ("the person", "the guy", "the man", "the woman", "the suspect", "the individual", "him", "her",
               "the person", "the subject", "the bloke", "the lady", "the old man", "the owner", "the guy in the grey hoodie",
               "the man in the red jacket", "the target", "our guy"),
    "suitcase": ("the suitcase", "the case", "the luggage", "the suitcase", "the trolley case"),
    "bicycle": ("the bicycle", "the bike", "the cycle", "the bicycle", "the push bike"),
    "dog": ("the dog", "the puppy", "the pup", "the dog"),
    "child": ("the child", "the kid", "the little boy", "the little girl", "the child", "the toddler"),
    "laptop": ("the laptop", "the computer", "the laptop bag"),
    "package": ("the package", "the parcel", "the box"),
    "drone": ("the drone", "the quadcopter"),
    "wallet": ("the wallet", "the purse"),
}
#: targets that may be said with "a" ("a person was seen near 12") and the words for them
LIVING = {"person": ("person", "person", "person", "suspect", "individual"), "child": ("child", "kid", "little girl", "little boy"),
          "dog": ("dog", "puppy"), "cat": ("cat",)}
#: other things people lose: the scenario may name any of them
OTHER_TARGETS = ("phone", "stroller", "umbrella", "keys", "camera", "scooter", "briefcase", "box", "cat", "tablet",
                 "toolbox", "guitar case", "handbag", "helmet", "jacket", "trolley", "cooler", "parcel", "crate",
                 "skateboard", "wheelchair", "tent", "kayak", "ladder", "drone", "robot vacuum", "sign", "canister")
COLOURS = ("red", "blue", "green", "white", "black", "silver", "yellow", "grey")
VEHICLES = ("car", "van", "truck", "suv", "bike", "scooter", "motorbike", "pickup")
VEHICLE_WORDS = {"car": ("car", "vehicle", "sedan"), "van": ("van",), "truck": ("truck", "lorry"), "suv": ("suv", "jeep"),
                 "bike": ("bike", "bicycle"), "scooter": ("scooter",), "motorbike": ("motorbike", "motorcycle"),
                 "pickup": ("pickup", "pickup truck")}
OTHERS = ("a guard", "the guard", "a security guard", "my colleague", "a police officer", "the cops", "a man",
          "a woman", "some kids", "a jogger", "a cyclist", "a delivery guy", "a dog", "a cat", "some pigeons",
          "a crowd", "the janitor", "a bus", "a taxi", "a van", "the other team", "a fox", "two people", "a cleaner",
          "unit 2", "unit 3", "team b", "the other robot", "robot 2", "patrol 1", "my partner")

COPULA = ("is",) * 12 + ("'s",) * 4 + ("was",) * 3 + ("is", "'s", "is", "was", "is sitting", "is lying", "was left", "is located", "was dropped", "is placed",
          "was spotted", "is parked", "sits", "is hidden", "is stashed", "ended up", "was seen", "can be found",
          "has been left", "is somewhere", "is just", "is right", "is still", "has been dumped", "lies")
HEDGES = ("",) * 30 + ("i think ", "i guess ", "probably ", "maybe ", "pretty sure ", "looks like ", "seems like ",
          "i reckon ", "i believe ", "as far as i can tell ", "from camera 3 i can see ", "on the feed ",
          "i'm fairly sure ", "most likely ", "my guess is ", "it could be that ", "perhaps ", "i'd say ",
          "from what i can see ", "someone told me ", "a witness says ", "dispatch says ")
OPENERS = ("",) * 36 + ("ok ", "ok so ", "um ", "uh ", "hey ", "update: ", "copy, ", "alright, ", "so ",
           "hmm ", "right, ", "heads up, ", "ok, ", "yeah ", "well ", "listen, ", "fyi ", "control here, ",
           "unit 2 to base, ", "base, ", "robot, ", "base to robot: ", "copy that. ", "robot 1, ", "control to robot, ",
           "robot: ", "operator to robot, ", "roger. ")
ELIDED = {"in front of": ("in front", "at the front", "out front"), "behind": ("behind", "round the back", "at the back"),
          "inside": ("inside", "in it"), "north of": ("north", "on the north side"), "south of": ("south", "to the south"),
          "east of": ("east", "on the east side"), "west of": ("west", "to the west"), "near": ("near it", "close by"),
          "around": ("around it",), "next to": ("next to it", "beside it"), "across from": ("across from it", "opposite")}
PASSED_ON = ("a witness says ", "witness says ", "the guard says ", "a guard told me ", "caller says ",
             "someone told me ", "dispatch says ", "a bystander reports ", "security reports ", "got a report: ",
             "a shopkeeper says ", "the cleaner says ", "a student said ", "the owner thinks ", "guy at the counter said ",
             "a passer-by says ", "reception says ", "my colleague says ", "the driver said ", "a neighbour says ")
CLOSERS = ("",) * 20 + (".",) * 8 + ("!", " over", ", over", " lol", " i think", " pls check", " asap", "...",
           " - over", " thanks", " 👍", " !!", " maybe", ", copy?")
#: what people add after a place that names no other place (times, headings, states)
AFTER_PLACE = (" now", " just now", " a minute ago", " 5 min ago", " earlier", " last i saw", " heading north",
               " heading south", " moving east", " going west", " heading away", " right now", " again", " atm",
               " as of now", " for a while now", " on foot", " walking slowly", " not moving", " at the moment")
#: things near a target that are not the target, with what people add to say so
NOT_OURS = (", not ours", ", not our guy", ", he hasn't seen anything", ", different one", ", not the one we want",
            ", just fyi", ", ignore it", ", wrong one", "", "", "")
SAME_KIND_NOT_OURS = ("there's {a} {n} {ph} {p} but it's not ours", "{a} {n} {ph} {p}, not ours",
                      "found {a} {n} {ph} {p} but it's the wrong one", "{a} {n} {ph} {p} - different one",
                      "saw another {n} {ph} {p}, not the one we want", "there is {a} {n} {ph} {p}, not our {n} though",
                      "{a} {n} {ph} {p} but it doesn't match", "someone else's {n} is {ph} {p}",
                      "{a} {n} {ph} {p}, wrong colour", "false alarm, the {n} {ph} {p} isn't ours")
RELATIVES = ("the mother", "her mum", "his dad", "the father", "the owner", "her brother", "his sister",
             "the kid's mum", "the grandmother", "the teacher", "the dog's owner", "the caller", "the witness",
             "the boy's father", "her husband")
DISTRACTORS = ("a police car", "a van", "a taxi", "an ambulance", "a delivery truck", "a man in a yellow vest",
               "a woman with a pram", "a guard", "a security guard", "some tourists", "a cyclist", "a kid on a scooter",
               "a street sweeper", "the mail van", "a dog walker", "a bus", "a black suv", "another robot",
               "a man with a backpack", "a woman with a suitcase", "a stray dog", "someone with a bike")
#: relations said in one word or two in a correction of the relation alone ("west*", "behind, not in front")
BARE_RELATIONS = {"north of": ("north", "north side", "nroth"), "south of": ("south", "south side"),
                  "east of": ("east", "east side"), "west of": ("west", "west side", "wset"),
                  "behind": ("behind", "behind it", "the back", "round the back", "at the back"),
                  "in front of": ("in front", "in front of it", "the front", "out front"),
                  "inside": ("inside", "in it", "indoors", "inside it"), "next to": ("next to it", "beside it"),
                  "across from": ("opposite", "across the road", "opposite it"), "near": ("near it", "nearby", "close by"),
                  "far from": ("far from it", "far away")}
#: words that mark a line as a correction of the one before (without them only the line before does)
CORRECTION_CUE = re.compile(r"sorry|sry|scratch|ignore|actually|\bno\b|wait|mean|oops|whoops|my bad|correction|wrong|"
                            r"make that|\*|instead|after all|forget|previous|typo|typing|only|just|drop|disregard|"
                            r"never mind|cancel|delete|mistake|autocorrect|fat finger|\bis\b.*\bnot\b|\bIS\b")
#: words a question starts with; a line starting so stays a question without its "?"
QUESTION_STARTS = frozenset("is isn't did have could any was can shall should are do how why what where which has "
                            "anything still".split())
JOIN_POS = (" and ", ", and ", " but also ", ", ", " and also ", "; ", " plus ", ". also ", " while ", " whereas ", " and ")
JOIN_CONTRAST = (" but ", ", but ", " though ", " however ", ". but ", " - ", " yet ")


def _neg_phrase(r: random.Random, tgt: str, rel_phrase: str, place: str, pronoun: str, named: bool = False) -> str:
    """A sentence saying ``tgt`` is not ``rel_phrase`` ``place``, in one of many ways; ``named``:
    only shapes that say the target (it is not the scenario's first one, which may go unsaid)."""
    measure = bool(re.search(r"\d|a few|stone's throw|within|a block|blocks|short walk|yards|met(re|er)s", rel_phrase))
    if r.random() < 0.35 or measure:  # the plain shapes people type most ("hardly 10 yards behind" is near, not "not")
        return _named(r, tgt, pronoun, named, (f"{tgt} is not {rel_phrase} {place}", f"{tgt} isn't {rel_phrase} {place}",
                         f"{pronoun}'s not {rel_phrase} {place}", f"{pronoun} is not {rel_phrase} {place}",
                         f"{pronoun} isn't {rel_phrase} {place}", f"not {rel_phrase} {place}"))
    forms = (
        f"{tgt} is not {rel_phrase} {place}", f"{tgt} isn't {rel_phrase} {place}", f"{tgt}'s not {rel_phrase} {place}",
        f"{tgt} is definitely not {rel_phrase} {place}", f"{tgt} is no longer {rel_phrase} {place}",
        f"there's no {tgt.removeprefix('the ')} {rel_phrase} {place}", f"no {tgt.removeprefix('the ')} {rel_phrase} {place}",
        f"no sign of {tgt} {rel_phrase} {place}", f"i don't see {tgt} {rel_phrase} {place}",
        f"i can't see {tgt} {rel_phrase} {place}", f"{pronoun} isnt {rel_phrase} {place}",
        f"nobody has seen {tgt} {rel_phrase} {place}", f"no one saw {tgt} {rel_phrase} {place}",
        f"noone has seen {tgt} {rel_phrase} {place}", f"nothing {rel_phrase} {place}",
        f"{rel_phrase} {place} is clear", f"{rel_phrase} {place} is empty", f"checked {rel_phrase} {place}, nothing",
        f"i doubt {pronoun}'s {rel_phrase} {place}", f"{pronoun}'s hardly {rel_phrase} {place}",
        f"{tgt} was never {rel_phrase} {place}", f"couldn't find {tgt} {rel_phrase} {place}",
        f"{pronoun} ain't {rel_phrase} {place}", f"not {rel_phrase} {place}", f"negative {rel_phrase} {place}",
        f"{tgt} is not anywhere {rel_phrase} {place}", f"we found nothing {rel_phrase} {place}",
        f"{rel_phrase} {place}: nothing", f"{tgt} can't be {rel_phrase} {place}", f"{pronoun} is nt {rel_phrase} {place}",
        f"{tgt} wasnt {rel_phrase} {place}", f"there is nothing {rel_phrase} {place}",
        f"{tgt} has not been seen {rel_phrase} {place}", f"{pronoun} won't be {rel_phrase} {place}",
        f"there isn't any {tgt.removeprefix('the ')} {rel_phrase} {place}", f"i can't see {pronoun} {rel_phrase} {place}",
        f"{tgt}s not {rel_phrase} {place}", f"{tgt} is not {rel_phrase} {place} anymore",
        f"there is no {tgt.removeprefix('the ')} {rel_phrase} {place}", f"i don't think {pronoun}'s {rel_phrase} {place}",
        f"{pronoun} aint {rel_phrase} {place}", f"{tgt} aint {rel_phrase} {place}", f"{pronoun} was never {rel_phrase} {place}",
        f"not {rel_phrase} {place}. repeat, NOT {rel_phrase} {place}", f"{tgt} is NOT {rel_phrase} {place}",
    )
    return _named(r, tgt, pronoun, named, forms)


def _pos_phrase(r: random.Random, tgt: str, rel_phrase: str, place: str, pronoun: str, named: bool = False) -> str:
    cop = r.choice(COPULA)
    forms = (
        f"{r.choice(HEDGES)}{tgt} {cop} {rel_phrase} {place}", f"{r.choice(HEDGES)}{pronoun}'s {rel_phrase} {place}",
        f"{r.choice(HEDGES)}{pronoun} {cop} {rel_phrase} {place}", f"{tgt} {rel_phrase} {place}",
        f"{rel_phrase} {place}", f"saw {tgt} {rel_phrase} {place}", f"i see {tgt} {rel_phrase} {place}",
        f"there's a {tgt.removeprefix('the ')} {rel_phrase} {place}", f"{tgt} spotted {rel_phrase} {place}",
        f"found {tgt} {rel_phrase} {place}", f"{pronoun} might be {rel_phrase} {place}",
        f"{pronoun} could be {rel_phrase} {place}", f"{pronoun} should be {rel_phrase} {place}",
        f"{tgt} seems to be {rel_phrase} {place}", f"{tgt} appears to be {rel_phrase} {place}",
        f"target sighted {rel_phrase} {place}", f"{tgt} last seen {rel_phrase} {place}",
        f"someone left {tgt} {rel_phrase} {place}", f"{r.choice(HEDGES)}{tgt} {cop} somewhere {rel_phrase} {place}",
        f"{pronoun} is definitely {rel_phrase} {place}", f"{pronoun}s {rel_phrase} {place}",
        f"the camera shows {tgt} {rel_phrase} {place}", f"{tgt} may be {rel_phrase} {place}",
        f"{tgt}: {rel_phrase} {place}", f"there seems to be a {tgt.removeprefix('the ')} {rel_phrase} {place}",
        f"i'm pretty sure i saw {tgt} {rel_phrase} {place}", f"{tgt} is prob {rel_phrase} {place}",
    )
    return _named(r, tgt, pronoun, named, forms)


PRONOUNS = ("it", "he", "she", "they")


def _named(r: random.Random, tgt: str, pronoun: str, named: bool, forms) -> str:
    """One of ``forms``; with ``named`` one that says the target (its words, its bare noun, or a
    pronoun that is its name)."""
    if tgt in PRONOUNS:
        forms = [f for f in forms if not re.search(rf"\b(a|no|any) {tgt}\b|^{tgt}:|^{tgt}s ", f)] or forms
    if named:
        bare = tgt.removeprefix("the ")
        said = [f for f in forms if f" {bare} " in f" {f} " or f" {bare}s " in f" {f} " or f.startswith(bare)
                or (pronoun not in PRONOUNS and pronoun in f)]
        forms = said or forms
    return r.choice(forms)


TYPO_KEEP = {"not", "no", "isn't", "isnt", "nothing", "never", "nobody"}
#: words of relation phrases (and "think") that people mistype most ("nera", "clsoe", "oposite",
#: "sotuh", "outsdie", "bakc", "thnik"): a typo in them still means the relation
RELATION_WORDS = frozenset("near close next beside behind front inside outside opposite across north south east west "
                           "around back rear vicinity think entrance side corner between".split())


def typo(r: random.Random, w: str) -> str:
    if len(w) < 4 or not w.isalpha():
        return w
    i = r.randrange(1, len(w) - 1)
    op = r.random()
    if op < 0.3:
        return w[:i] + w[i + 1] + w[i] + w[i + 2:]
    if op < 0.6:
        return w[:i] + w[i + 1:]
    if op < 0.8:
        return w[:i] + w[i] + w[i:]
    return w[:i] + r.choice("aeiounrst") + w[i + 1:]


def relation_typos(r: random.Random, text: str, protect: set[str]) -> str:
    """One or two typos in the relation words of ``text`` (``RELATION_WORDS``), none in places."""
    ws = text.split(" ")
    idx = [i for i, w in enumerate(ws) if w in RELATION_WORDS and w not in protect]
    for i in r.sample(idx, min(len(idx), r.choice((1, 1, 2)))):
        ws[i] = typo(r, ws[i])
    return " ".join(ws)


def noisy(r: random.Random, text: str, rate: float, protect: set[str]) -> str:
    """Typos in words no place phrase uses (places get their own variants); now and then two
    short words run together ("nexto", "westof")."""
    out = []
    ws = text.split(" ")
    k = 0
    while k < len(ws):
        w = ws[k]
        if (k + 1 < len(ws) and r.random() < rate / 3 and w.isalpha() and ws[k + 1].isalpha() and len(w) + len(ws[k + 1]) <= 9
                and w not in protect and ws[k + 1] not in protect and w not in TYPO_KEEP):
            out.append(w + ws[k + 1])
            k += 2
            continue
        out.append(typo(r, w) if w not in protect and w not in TYPO_KEEP and r.random() < rate else w)
        k += 1
    return " ".join(out)


# --- a scenario and its places ------------------------------------------------------------------

@dataclass
class Place:
    name: str          # the map's name (for building numbers: "building N")
    ways: list[str]    # surface forms people use
    kind: str          # building | street | shop | unknown

    def say(self, r: random.Random) -> str:
        return r.choice(self.ways)


def number_ways(n: int) -> list[str]:
    words_ = ("zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen fifteen sixteen "
              "seventeen eighteen nineteen twenty").split()
    ways = [f"building {n}", f"building {n}", f"bldg {n}", f"{n}", f"{n}", f"#{n}", f"b{n}", f"bldg. {n}",
            f"building #{n}", f"building no. {n}", f"building number {n}", f"blg {n}", f"no. {n}", f"house {n}",
            f"block {n}", f"bulding {n}", f"buidling {n}", f"buiding {n}", f"the {n} building"]
    if n < len(words_):
        ways += [f"building {words_[n]}", words_[n]]
    return ways


def make_places(r: random.Random) -> list[Place]:
    n = r.randint(5, 40)
    places = [Place(f"building {k}", number_ways(k), "building") for k in range(1, n + 1)]
    style = r.random()
    for _ in range(r.choice((0, 1, 2, 3, 4, 6, 8))):
        street = r.random() >= (0.65 if style < 0.5 else 0.4)
        if style < 0.5:
            nm, ways = english_street(r) if street else english_building(r)
        else:
            nm, ways = real_street(r) if street else real_building(r)
        kind = "street" if street else "shop"
        places.append(Place(nm, [w for w in ways if w], kind))
    return places


def make_targets(r: random.Random) -> tuple[list[str], dict[str, list[str]]]:
    """The scenario's targets and how each may be called."""
    if r.random() < 0.2:  # vehicles of two colours
        v = r.choice(VEHICLES)
        c1, c2 = r.sample(COLOURS, 2)
        tg = [f"{c1} {v}", f"{c2} {v}"]
        calls = {f"{c}": [f"the {c} {w}" for w in VEHICLE_WORDS[v]] + [f"the {c} one", f"{c} {v}"] for c in (c1, c2)}
        return tg, {f"{c} {v}": calls[c] for c in (c1, c2)}
    k = r.random()
    names = list(TARGET_WORDS)
    if k < 0.12:  # something else: the model reads its name from the targets line
        tg = r.sample(OTHER_TARGETS, r.choice((1, 1, 2)))
        return tg, {t: [f"the {t}", f"the {t}", t, f"my {t}", f"the {r.choice(COLOURS)} {t}"] for t in tg}
    if k < 0.55:
        tg = ["bag"]
    elif k < 0.75:
        tg = r.sample(names, 1)
    else:
        tg = r.sample(names, 2) if r.random() < 0.6 else ["bag", "person"]
    # the bare noun too ("dog is beside 2", "bike's by the library")
    return tg, {t: list(TARGET_WORDS[t]) + [TARGET_WORDS[t][0].removeprefix("the ")] * 2 for t in tg}


@dataclass
class Example:
    sentence: str
    targets: list[str]
    answer: str
    category: str
    before: str = ""  # what the line before said (``utterance.said_before``), when the model is shown it

    def to_dict(self) -> dict:
        return {"sentence": self.sentence, "targets": self.targets, "answer": self.answer, "category": self.category,
                "before": self.before}


def fact(tg: str, rel: str, neg: bool, span: str) -> str:
    return f"{tg} {'not ' if neg else ''}{rel} @ {span}"


def span_of(surface: str) -> str:
    return strip_article(" ".join(words(surface)))


class Gen:
    def __init__(self, seed: int):
        self.r = random.Random(seed)

    def who(self, calls, tgt: str) -> str:
        """How the line calls ``tgt``; never "him"/"her", which cannot start a sentence."""
        return self.r.choice([c for c in calls[tgt] if c not in ("him", "her")] or calls[tgt])

    # one fact: (text, answer facts) -------------------------------------------------------------
    def place(self, places: list[Place], unknown_p: float = 0.06) -> Place:
        r = self.r
        if r.random() < unknown_p:
            u = r.choice(UNKNOWN_PLACES)
            return Place(u, [u, u.removeprefix("the ")], "unknown")
        named = [p for p in places if not p.name.startswith("building ")]
        if named and r.random() < 0.45:
            return r.choice(named)
        return r.choice(places)

    def relation(self, place: Place) -> tuple[str, str]:
        r = self.r
        if place.kind == "street":
            if r.random() < 0.7:
                rel = r.choice(list(STREET_RELS))
                return rel, r.choice(STREET_RELS[rel])
            rel = r.choice(STREET_OK)  # a street has no inside, front or back
            return rel, r.choice(REL_PHRASES[rel])
        rel = r.choice(list(REL_PHRASES))
        ph = r.choice(REL_PHRASES[rel])
        return rel, ("at" if ph == "on" else ph)

    def clause(self, tgt: str, tsay: str, places, neg: bool, first: bool, pronoun: str = "it", named: bool = False):
        """(text, facts) for one stated location; ``named``: the text must say the target (it is
        not the scenario's first)."""
        r = self.r
        p = self.place(places)
        surf = p.say(r)
        sp = span_of(surf)
        x = r.random()
        if x < 0.06 and not neg:  # "between A and B": near both
            q = self.place(places, 0.0)
            s2 = q.say(r)
            if span_of(s2) == sp or q.name == p.name:
                return None
            text = _pos_phrase(r, tsay, r.choice(("between", "in between", "somewhere between")), f"{surf} and {s2}", pronoun, named)
            return text, [fact(tgt, "near", False, sp), fact(tgt, "near", False, span_of(s2))]
        if x < 0.11:  # compass pair
            word = r.choice(list(COMPASS_PAIRS))
            ph = r.choice((f"{word} of", f"to the {word} of", f"{word} from", f"on the {word} side of"))
            text = (_neg_phrase if neg else _pos_phrase)(r, tsay, ph, surf, pronoun, named)
            return text, [fact(tgt, rel, neg, sp) for rel in COMPASS_PAIRS[word]]
        if x < 0.16:  # a distance
            rel = r.choice(("north of", "south of", "east of", "west of") + (("behind", "in front of") if p.kind != "street" else ()))
            d = r.choice(("about 20 m", "20 meters", "50m", "roughly 30 metres", "a few metres", "10 yards",
                          "a block", "two blocks", "100 m", "about 15m", "5 metres"))
            text = (_neg_phrase if neg else _pos_phrase)(r, tsay, f"{d} {rel}", surf, pronoun, named)
            return text, [fact(tgt, rel, neg, sp)]
        if x < 0.2 and not neg:  # "nowhere near X": not near
            text = f"{tsay} is nowhere near {surf}" if r.random() < 0.5 else f"{pronoun}'s nowhere near {surf}"
            return text, [fact(tgt, "near", True, sp)]
        if x < 0.23 and not neg and not named and p.kind != "street":  # "building 23 is clear": not inside it
            text = r.choice(("{p} is clear", "{p} is empty", "negative, {p} is clear", "{p}: clear", "{p} checked, nothing",
                             "{p} is clear, nothing there", "nothing in {p}", "{p} all clear", "checked {p}, empty",
                             "{p} has been searched, no {t}")).format(p=surf, t=tsay.removeprefix("the "))
            return text, [fact(t, "inside", True, sp) for t in self.unnamed(text, tsay, tgt, self.targets)]
        if x < 0.25 and not neg and p.kind != "street":  # "outside X": not inside X
            text = _pos_phrase(r, tsay, r.choice(OUTSIDE), surf, pronoun, named) + r.choice(DETAILS_AFTER)
            return text, [fact(tgt, "inside", True, sp)]
        if x < 0.29 and neg:  # several places, one relation: "not near 3, 4 or 5"
            qs = [self.place(places, 0.0) for _ in range(r.choice((2, 2, 3)))]
            ss = [surf] + [q.say(r) for q in qs]
            sps = [span_of(v) for v in ss]
            if len(set(sps)) < len(sps) or len({p.name} | {q.name for q in qs}) < len(sps):
                return None
            rel, ph = self.relation(p)
            if any(q.kind == "street" for q in qs) and rel not in STREET_OK:
                return None
            if rel == "far from":
                rel, ph = "near", "near"
            listed = ", ".join(ss[:-1]) + r.choice((" or ", " and ", ", ", " nor " if neg else " or "))+ ss[-1]
            text = (_neg_phrase if neg else _pos_phrase)(r, tsay, ph, listed, pronoun, named)
            return text, [fact(tgt, rel, neg, v) for v in sps]
        if x < 0.32 and not neg:  # "across mannerheimintie from kiasma"
            st = self.place([q for q in places if q.kind == "street"] or [p], 0.0)
            if st.name != p.name:
                text = _pos_phrase(r, tsay, f"across {st.say(r)} from", surf, pronoun, named)
                return text, [fact(tgt, "across from", False, sp)]
        rel, ph = self.relation(p)
        if neg and (rel == "far from" or ph == "not far from"):  # "not far from" is near, not a negation
            rel, ph = "near", r.choice(("near", "close to"))
        if not neg and r.random() < 0.05 and rel not in ("inside", "at"):  # "in the lot behind X": the lot is a place too
            fp = r.choice(list(FILLER_PLACES))
            text = _pos_phrase(r, tsay, fp + ph, surf, pronoun, named) + r.choice(DETAILS_AFTER)
            return text, [fact(tgt, FILLER_PLACES[fp][0], False, span_of(FILLER_PLACES[fp][1])), fact(tgt, rel, neg, sp)]
        ph = (r.choice(FILLER_BEFORE) + ph).strip() if r.random() < 0.3 and rel not in ("inside", "at") else ph
        text = (_neg_phrase if neg else _pos_phrase)(r, tsay, ph, surf, pronoun, named) + r.choice(DETAILS_AFTER)
        return text, [fact(tgt, rel, neg, sp)]

    # a whole line -----------------------------------------------------------------------------
    def observation(self, places, targets, calls):
        r = self.r
        parts, facts, negs = [], [], []
        n = r.choices((1, 2, 3), (0.6, 0.32, 0.08))[0]
        t0 = targets[0] if r.random() < 0.8 or len(targets) == 1 else targets[1]
        first_n = 0
        for k in range(n):
            tgt = t0 if (len(targets) == 1 or r.random() < 0.6) else r.choice(targets)
            # "it" for the target the clause before spoke of, when it is a thing
            said_before = bool(facts) and tg0_prefix(facts[-1], targets) == tgt
            tsay = self.who(calls, tgt) if (k == 0 or not said_before or tgt in LIVING or r.random() < 0.3) else "it"
            other_before = bool(facts) and tg0_prefix(facts[-1], targets) != tgt
            if tgt in ("person", "child") and not other_before:
                pron = r.choice(("he", "she", "they"))
            elif other_before:  # the clause before spoke of the other target: this one is named
                tsay = tsay if tsay not in ("it", "him", "her") else self.who(calls, tgt)
                tsay = tsay if tsay not in ("it", "him", "her") else calls[tgt][0]
                pron = tsay
            else:  # "it" means the first target; another one is named
                pron = "it" if tgt == targets[0] else (tsay if tsay != "it" else self.who(calls, tgt))
            neg = r.random() < 0.35
            if k > 0 and facts and r.random() < 0.3:
                # a second fact about the place just named: "near 6 but not inside it"
                last_span = facts[-1].rsplit(" @ ", 1)[1]
                street = any(p.kind == "street" and last_span in {span_of(w) for w in p.ways} for p in places)
                prev_rel = facts[-1].split(" @ ")[0]
                rel = r.choice([x for x in REL_PHRASES if (not street or x in STREET_OK) and not prev_rel.endswith(" " + x)])
                ph = r.choice(REL_PHRASES[rel][:3])
                ref = r.choice(("it", "it", "it", "that one", "the same building", "the same place"))
                prev_neg = " not " in f" {facts[-1].split(' @ ')[0]} "
                neg = (not prev_neg) if r.random() < 0.7 else prev_neg
                if neg and rel == "far from":  # "not far from it" is near it
                    rel, ph = "near", "near"
                if r.random() < 0.6:  # the target unsaid: the one just spoken of
                    tgt = tg0_prefix(facts[-1], targets)
                    pr = "it" if tgt not in LIVING else r.choice(("he", "she"))
                    text = f"not {ph} {ref}" if neg else (f"{pr}'s {ph} {ref}" if prev_neg else f"{ph} {ref}")
                else:
                    text = (_neg_phrase if neg else _pos_phrase)(r, tsay, ph, ref, pron, tgt != targets[0])
                parts.append(text)
                negs.append(neg)
                facts.append(fact(tgt, rel, neg, last_span))
                continue
            named = tgt != targets[0] or other_before
            c = self.clause(tgt, tsay, places, neg, k == 0, pron, named)
            if c is None:
                c = self.clause(tgt, tsay, places, neg, k == 0, pron, named)
            if c is None:
                return None
            parts.append(c[0])
            negs.append(neg)
            facts += c[1]
            if k == 0:
                first_n = len(c[1])
        if len(targets) > 1 and first_n == 1 and r.random() < 0.15 and not any(
                w in parts[0] for w in ("clear", "nothing", "empty", "between")):
            # elliptic second target: "the backpack isn't behind 5, the bag is"
            f0 = facts[0]
            tg0 = tg0_prefix(f0, targets)
            head = f0.split(" @ ")[0][len(tg0) + 1:]
            neg0, rel0, sp0 = head.startswith("not "), head.removeprefix("not "), f0.rsplit(" @ ", 1)[1]
            o = next(t for t in targets if t != tg0)
            osay = self.who(calls, o)
            if neg0:
                tail, oneg = r.choice((f"{osay} is", f"but {osay} is", f"{osay} is though")), False
            elif r.random() < 0.5:
                tail, oneg = r.choice((f"{osay} too", f"and {osay} as well", f"{osay} is too")), False
            else:
                tail, oneg = r.choice((f"but {osay} is not", f"{osay} isn't", f"but not {osay}")), True
            return parts[0] + r.choice((", ", " ", "; ")) + tail, [f0, fact(o, rel0, oneg, sp0)]
        text = parts[0]
        for k, p_ in enumerate(parts[1:], 1):  # a change of polarity is joined as a contrast
            text += (r.choice(JOIN_CONTRAST) if negs[k] != negs[k - 1] or negs[k] else r.choice(JOIN_POS)) + p_
        return text, facts

    def second_target(self, targets, calls):
        """The scenario's targets with another one added, and how each may be called."""
        o = self.r.choice([t for t in TARGET_WORDS if t not in targets])
        self.targets = targets + [o]
        words_ = [w for w in TARGET_WORDS[o] if w not in ("the target", "our guy")]
        return targets + [o], {**calls, o: words_ + [TARGET_WORDS[o][0].removeprefix("the ")]}

    def framed(self, o):
        """A generated (text, facts) with an opener and a closer round the text; None stays None.
        Now and then the report is passed on ("a witness says ..."): still a report."""
        if o is None:
            return None
        opener = self.r.choice(PASSED_ON) if o[1] and self.r.random() < 0.05 else self.r.choice(OPENERS)
        return opener + o[0] + self.r.choice(CLOSERS), o[1]

    def line(self):
        r = self.r
        self.before, self.needs_before = [], False
        places = make_places(r)
        targets, calls = make_targets(r)
        if "person" in targets[1:]:  # "the target", "our guy": the first target
            calls = {**calls, "person": [w for w in calls["person"] if w not in ("the target", "our guy")]}
        self.targets = targets
        u = r.random()
        x = (u - 0.125) / 0.875  # the share of the lines below
        if u < 0.07:  # a fact and what it is not
            if len(targets) < 2 and r.random() < 0.3:
                targets, calls = self.second_target(targets, calls)
            o = self.framed(self.contrast(places, targets, calls))
            if o is None:
                return None
            (text, facts), kind, cat = o, "observation", "contrast"
        elif u < 0.095:  # "a person was seen near 12" when the target is a person
            if not any(t in LIVING for t in targets):
                o = r.choice(list(LIVING))
                targets = ([o] + targets[1:]) if r.random() < 0.6 or len(targets) > 1 else (targets + [o])
                calls = {**calls, o: list(TARGET_WORDS.get(o, (f"the {o}",))) + [o] * 2}
            (text, facts), kind, cat = self.framed(self.indefinite(places, targets, calls)), "observation", "indefinite"
        elif u < 0.125:  # "outside 4" (not inside it), "not far from 6" (near it)
            (text, facts), kind, cat = self.framed(self.outside_near(places, targets, calls)), "observation", "outside"
        elif x < 0.16:  # the short plain lines people type most: "dog beside 2", "it's not inside tesco"
            o = self.short(places, targets, calls)
            if o is None:
                return None
            (text, facts), kind, cat = o, "observation", "short"
        elif x < 0.22:
            text, facts = self.crowd(places, targets, calls)
            kind, cat = "observation", "crowd"
            text = text + r.choice(CLOSERS)
        elif x < 0.40:
            o = self.framed(self.observation(places, targets, calls))
            if o is None:
                return None
            (text, facts), kind, cat = o, "observation", "observation"
            if r.random() < 0.2:  # a correction inside the line
                c = self.inline_correction(places, targets, calls)
                if c is None:
                    return None
                text, facts, cat = c
        elif x < 0.50:  # both targets, each with its own facts
            if len(targets) < 2:
                targets, calls = self.second_target(targets, calls)
            o = self.framed(self.two_targets(places, targets, calls))
            if o is None:
                return None
            (text, facts), kind, cat = o, "observation", "two-targets"
        elif x < 0.53:
            text, facts, kind, cat = *self.nested_unknown(places, targets, calls), "observation", "unknown"
        elif x < 0.56:
            text, facts, kind, cat = *self.self_fix(places, targets, calls), "observation", "inline-correction"
        elif x < 0.60:
            text, facts, kind, cat = *self.searched_here(places, targets, calls), "observation", "negation"
        elif x < 0.65:
            text, facts, kind, cat = *self.distractor(places, targets, calls), "other", "other"
        elif x < 0.73:
            text, facts, kind, cat = *self.question(places, targets, calls), "question", "question"
        elif x < 0.81:
            text, facts, kind, cat = *self.command(places, targets, calls), "command", "command"
        elif x < 0.88:
            text, facts, kind, cat = *self.other(places, targets, calls), "other", "other"
        elif x < 0.94:
            c = self.standalone_correction(places, targets, calls)
            if c is None:
                return None
            (text, facts), kind, cat = c, "correction", "correction"
            if facts and r.random() < 0.1:  # a remark after it names no place
                text += r.choice((". typing too fast", ", fat fingers", ". autocorrect", ", over", ". my mistake", " sry",
                                  ", sorry all", ". long day"))
        elif x < 0.97:
            text, facts, kind, cat = *self.unknown_mix(places, targets, calls), "observation", "unknown"
        else:
            text, facts, kind, cat = *self.nothing(targets, calls), "other", "empty"
        if kind == "observation" and facts and r.random() < 0.05:  # a request after a report is still a report
            text += r.choice((", can you check it", ", go check", ", pls check", ", check it out", ", can you confirm?",
                              ", robot go look", ". send the robot"))
        if text is None:
            return None
        # "they" takes "are": "they're behind 4", "they aren't inside 2"
        text = re.sub(r"\bthey's\b", "they're", text)
        text = re.sub(r"\bthey is\b", "they are", text)
        text = re.sub(r"\bthey isn'?t\b", "they aren't", text)
        text = re.sub(r"\bthey was\b", "they were", text)
        text = re.sub(r"\bthey s\b", "theyre", text)
        text = re.sub(r"\ba (?=(individual|umbrella|item|owner|old|orange|ambulance|ipad|empty)\b)", "an ", text)
        protect = set(w for f in facts for w in f.rsplit(" @ ", 1)[-1].split())
        if r.random() < 0.35:
            text = noisy(r, text, 0.12, protect)
        if r.random() < 0.2:  # "nera", "clsoe", "oposite": typos where the relation is
            text = relation_typos(r, text, protect)
        if r.random() < 0.3:
            text = text[0].upper() + text[1:] if text else text
        if r.random() < 0.08:
            text = text.upper()
        if contradicts(facts):
            return None
        answer = " | ".join([kind] + facts)
        before = self.line_before(kind, facts, places, targets, text)
        # every place must be a span of the sentence's words
        from chatsearch.parse.spans import spans as _spans
        sps = set(_spans(text))
        if any(f.rsplit(" @ ", 1)[1] not in sps and f.rsplit(" @ ", 1)[1] != "same" for f in facts):
            return None
        return Example(text, targets, answer, cat, before)

    def line_before(self, kind, facts, places, targets, text: str = "") -> str:
        """What the chat shows the model of the line before: most corrections the fact they
        correct (every correction no word marks as one); other lines now and then some fact that
        shares neither target and relation nor place with theirs (so a line before never makes a
        report a correction)."""
        r = self.r
        if kind == "correction":
            marked = bool(CORRECTION_CUE.search(text.lower()))
            if not self.before or (r.random() < 0.2 and marked and not self.needs_before):  # the chat's first line
                return ""
            before = list(self.before)
            whole = re.search(r"ignore|scratch|only|just|wrong|forget|disregard|never mind|cancel|delete|someone else|"
                              r"false alarm|not them", text.lower())
            if r.random() < 0.2 and not whole and not self.swap:  # another fact of the line before, not the one corrected
                p = r.choice(places)
                rel = r.choice([x for x in REL_PHRASES if p.kind != "street" or x in STREET_OK])
                if all(p.name != b[2] for b in before):
                    before.insert(0, (r.choice(targets), rel, p.name, rel != "far from" and r.random() < 0.2))
            return said_before(before)
        if r.random() > 0.2:
            return ""
        said, said_pos = set(), set()
        for f in facts:
            t = target_of(f, targets)
            if t:
                head = f.split(" @ ")[0][len(t) + 1:]
                said.add((t, head.removeprefix("not ")))
                if not head.startswith("not "):
                    said_pos.add((t, head))
        spans_said = {f.rsplit(" @ ", 1)[1] for f in facts}
        out = []
        for _ in range(r.choice((1, 1, 2))):
            p = r.choice(places)
            if p.kind == "unknown" or {span_of(w) for w in p.ways} & spans_said:  # the same place: a correction?
                continue
            rel = r.choice([x for x in REL_PHRASES if p.kind != "street" or x in STREET_OK])
            t = r.choice(targets)
            if (t, rel) in said_pos and rel != "far from" and r.random() < 0.5:
                # "behind 8" after "not behind 7": a new fact, not a correction of the old one
                out.append((t, rel, p.name, True))
                continue
            if (t, rel) in said:  # "south of 22" after "south of 21" would read as its correction
                continue
            out.append((t, rel, p.name, rel != "far from" and r.random() < 0.25))
        return said_before(out)

    def short(self, places, targets, calls):
        """One fact in a few words, as typed in a hurry; any target of the scenario."""
        r = self.r
        tgt = r.choice(targets)
        tsay = self.who(calls, tgt)
        pron = (r.choice(("he", "she", "they")) if tgt in ("person", "child") else "it") if tgt == targets[0] else tsay
        p = self.place(places, 0.03)
        sp = p.say(r)
        rel, ph = self.relation(p)
        neg = r.random() < 0.3
        if neg and (rel == "far from" or ph == "not far from"):
            rel, ph = "near", "near"
        if neg:
            form = r.choice(("{t} is not {ph} {p}", "{t} isn't {ph} {p}", "{t}'s not {ph} {p}", "{pr} isn't {ph} {p}",
                             "{pr}'s not {ph} {p}", "not {ph} {p}", "no {tb} {ph} {p}", "{t} not {ph} {p}",
                             "{pr} is not {ph} {p}", "{tb} isnt {ph} {p}", "{tb} nt {ph} {p}", "not {ph} {p}, checked",
                             "{tb} not {ph} {p}, chekd", "not {ph} {p}, checked around", "{t} is not {ph} {p}, staff checked"))
        else:
            form = r.choice(("{t} is {ph} {p}", "{t}'s {ph} {p}", "{tb} {ph} {p}", "{pr}'s {ph} {p}", "{pr} is {ph} {p}",
                             "{ph} {p}", "{t} {ph} {p}", "{tb} is {ph} {p}", "prob {ph} {p}", "{pr}s {ph} {p}",
                             "{t} was {ph} {p}", "{t} is {ph} {p} i think", "{t} is right {ph} {p}",
                             "{pr} is {ph} {p} now", "{t} is standing {ph} {p}", "{t} is sitting {ph} {p}"))
        while tgt != targets[0] and not any(k in form for k in ("{t}", "{tb}", "{pr}")):
            form = r.choice(("{t} isn't {ph} {p}", "{tb} not {ph} {p}") if neg else ("{t} is {ph} {p}", "{tb} {ph} {p}"))
        k = r.random()
        if k < 0.06 or (k < 0.1 and neg):  # "item between 13 and 15" (near both); "not at 3 or 4" (neither)
            q = self.place(places, 0.0)
            sq = q.say(r)
            if q.name == p.name or span_of(sq) == span_of(sp):
                return None
            if neg:
                ph = "near" if rel == "far from" else ph
                rel = "near" if rel == "far from" else rel
                both = f"{sp}{r.choice((' or ', ' or ', ' nor ', ', ', ' and '))}{sq}"
                text = form.format(t=tsay, tb=tsay.removeprefix("the "), pr=pron, ph=ph, p=both)
                return text, [fact(tgt, rel, True, span_of(sp)), fact(tgt, rel, True, span_of(sq))]
            form = r.choice(("{t} is between {p} and {q}", "{tb} between {p} and {q}", "between {p} and {q}",
                             "{pr}'s somewhere between {p} and {q}", "{t} is in between {p} and {q}",
                             "{tb} down between {p} and {q}", "{pr}s between {p} & {q}"))
            if tgt != targets[0] and not any(c in form for c in ("{t}", "{tb}")):
                form = "{t} is between {p} and {q}"
            text = form.format(t=tsay, tb=tsay.removeprefix("the "), pr=pron, p=sp, q=sq)
            return text, [fact(tgt, "near", False, span_of(sp)), fact(tgt, "near", False, span_of(sq))]
        if r.random() < 0.1:  # "backpack sw of building 4": two facts
            word = r.choice(list(COMPASS_PAIRS))
            ph = r.choice((f"{word} of", f"{word} of", f"to the {word} of", f"{word} from"))
            text = form.format(t=tsay, tb=tsay.removeprefix("the "), pr=pron, ph=ph, p=sp)
            return text, [fact(tgt, c, neg, span_of(sp)) for c in COMPASS_PAIRS[word]]
        text = form.format(t=tsay, tb=tsay.removeprefix("the "), pr=pron, ph=ph, p=sp)
        if r.random() < 0.1:  # "inside 4, 3rd floor": a part of the place is the place; "within 20 m"
            text += r.choice([d for d in DETAILS_AFTER if d])
        elif r.random() < 0.12:
            text += r.choice(AFTER_PLACE)
        elif not neg and r.random() < 0.06:  # where it is heading is no fact about where it is
            q = self.place(places, 0.0)
            if q.name != p.name and span_of(q.say(r)) != span_of(sp):
                text += r.choice((" walking toward ", " heading towards ", " running towards ", ", moving towards ",
                                  " going towards ", " headed for ")) + q.say(r)
        return text, [fact(tgt, rel, neg, span_of(sp))]

    def crowd(self, places, targets, calls):
        """A crowd worker's description: "the red car is parked on lavaca street in front of the
        sushi place, across from the bank" / "at the corner of 6th and colorado"."""
        r = self.r
        tgt = r.choice(targets)
        tsay = self.who(calls, tgt)
        streets = [p for p in places if p.kind == "street"] or [Place(*english_street(r), "street")]
        s1 = r.choice(streets)
        parts, facts = [], []
        used = {s1.name}
        shops = [p for p in places if p.kind == "shop"]
        if shops and r.random() < 0.2:  # "at starbucks on guadalupe"
            sh, st = r.choice(shops), s1.say(r)
            ssay = sh.say(r)
            lead = r.choice(("{t} is at", "{t}'s at", "{t} at", "{t} is by", "{t} was left at"))
            rel = "by" if " by" in lead else "at"
            text = lead.format(t=tsay) + f" {ssay} {r.choice(('on', 'on', 'off', 'down on'))} {st}"
            return text, [fact(tgt, rel, False, span_of(ssay)), fact(tgt, "at", False, span_of(st))]
        if r.random() < 0.35:
            s2 = Place(*english_street(r), "street") if len(streets) < 2 else r.choice([x for x in streets if x is not s1])
            a, b = s1.say(r), s2.say(r)
            used.add(s2.name)
            conj = r.choice((" and ", " & ", " and ", "/"))
            corner = r.choice(("at the corner of", "on the corner of", "at the intersection of", "at", "near the corner of"))
            rel = "near" if corner.startswith("near") else "at"
            parts.append(f"{corner} {a}{conj}{b}")
            facts.append(fact(tgt, rel, False, span_of(f"{a}{conj}{b}")))
        else:
            st = s1.say(r)
            parts.append(f"{r.choice(('on', 'on', 'along', 'parked on', 'down', 'on the side of'))} {st}")
            facts.append(fact(tgt, "next to" if parts[-1].startswith(("along", "on the side")) else "at", False, span_of(st)))
        for _ in range(r.choice((0, 1, 1, 2))):
            p = self.place(places, 0.08)
            if p.name in used:
                continue
            used.add(p.name)
            rel, ph = self.relation(p)
            sp = p.say(r)
            parts.append(f"{ph} {sp}")
            facts.append(fact(tgt, rel, False, span_of(sp)))
        lead = r.choice(("{t} is parked", "{t} is", "{t} is located", "{t} is sitting", "{t} can be found",
                         "i think {t} is", "{t} is parked right", "{t} was left") + (("it's",) if tgt == targets[0] else ()))
        text = lead.format(t=tsay) + " " + parts[0]
        for p_ in parts[1:]:
            text += r.choice((", ", " ", " and ", ", just ", " right "))
            text += p_
        return text, facts

    def inline_correction(self, places, targets, calls):
        r = self.r
        tgt = targets[0]
        tsay = self.who(calls, tgt)
        p, q = self.place(places, 0.0), self.place(places, 0.0)
        sp, sq = p.say(r), q.say(r)
        if p.name == q.name or span_of(sp) == span_of(sq):
            return None
        rel, ph = self.relation(p)
        rel2, ph2 = self.relation(q)
        fix = r.choice(("sorry, i mean", "no wait,", "sorry", "i mean", "correction:", "no, sorry,", "scratch that,",
                        "er, make that", "actually", "oops,", "my bad,", "- no -", "um no", "i meant",
                        f"wait, not {sp},", f"no, not {sp},", "wait no", "sorry, meant", "- sorry,", "oops", "or rather",
                        "- my bad,", "no,", "err", "sorry i mean", "i mean,", "no sorry", "whoops", "correction,", "- correction,",
                        "no", "or wait,", "wait, it was"))
        head = r.choice(("{t} is {ph} {s}", "{t} is {ph} {s}", "{tb} {ph} {s}", "{t}'s {ph} {s}", "{t} was {ph} {s}"))
        head = head.format(t=tsay, tb=tsay.removeprefix("the "), ph=ph, s=sp)
        sep = r.choice((", ", ", ", " - ", " ", "... ", " -- "))
        if fix.startswith("-") and sep != " ":
            sep = " "
        if r.random() < 0.5:  # the place changes
            text = f"{head}{sep}{fix} {sq}"
            facts = [fact(tgt, rel, False, span_of(sq))]
        else:  # relation and place
            text = f"{head}{sep}{fix} {ph2} {sq}"
            facts = [fact(tgt, rel2, False, span_of(sq))]
        return text, facts, "inline-correction"

    def standalone_correction(self, places, targets, calls):
        """A line that corrects the one before. "same" keeps the corrected fact's relation (or
        place); a negated "same" fact names what was wrong ("taylor hall, not johnson")."""
        r = self.r
        tgt = r.choice(targets)
        q, w = self.place(places, 0.0), self.place(places, 0.0)
        sq, sw = q.say(r), w.say(r)
        if q.name == w.name or span_of(sq) == span_of(sw):
            return None
        rel2, ph2 = self.relation(q)
        relw, phw = self.relation(w)
        lead = r.choice(("", "", "sorry, ", "um, no, ", "no wait, ", "correction: ", "my bad, ", "oops, ", "actually ",
                         "correction correction, ", "previous msg wrong, ", "i mean ", "sorry i meant ", "no sorry ",
                         "wait no ", "make that "))
        who = "" if tgt == targets[0] or len(targets) == 1 else self.who(calls, tgt) + " "
        if who.strip() in ("it", "him", "her"):
            who = calls[tgt][0] + " "
        self.swap = False
        k = r.random()
        # what the line before said: the fact this line corrects (last), now and then another first
        self.before = [(tgt, relw, w.name, False)]
        if q.kind == "street" and relw not in STREET_OK:  # the corrected relation must fit the new place
            return None
        if k < 0.25:  # only the place
            forms = ["{q}", "{q}, sorry", "{q} not the other one", "it's {q}", "{q}*", "*{q}", "that should be {q}",
                     "{w}? no, {q}", "just {q} actually", "{q} only", "only {q}", "{q} actually"]
            if q.kind == w.kind == "building" or (q.name.startswith("building ") and w.name.startswith("building ")):
                forms.append("wrong building, it's {q}")
            body = r.choice(forms).format(q=sq, w=sw)
            facts = [fact(tgt, "same", False, span_of(sq))]
            if sw in body:
                facts.append(fact(tgt, "same", True, span_of(sw)))
            return self._said(lead, who, body), facts
        if k < 0.42:  # the place, naming the wrong one
            body = r.choice(("{q}, not {w}", "not {w}, {q}", "{q} not {w}", "not {w}, i meant {q}",
                             "that's {q} not {w}", "{w} was wrong, it's {q}", "no not {w}, {q}", "no, not {w} - {q}",
                             "nope, not {w}, {q}")).format(q=sq, w=sw)
            return self._said(lead, who, body), [fact(tgt, "same", False, span_of(sq)), fact(tgt, "same", True, span_of(sw))]
        if k < 0.62:  # only the relation, in a phrase or a bare word ("west*", "west, sorry, not east")
            if r.random() < 0.5:
                rel2, relw = r.sample([x for x in BARE_RELATIONS if x != "far from"], 2)
                ph2, phw = r.choice(BARE_RELATIONS[rel2]), r.choice(BARE_RELATIONS[relw])
            elif relw == rel2 or relw == "far from":  # "not far from" would say near
                return None
            else:  # "meant over by" -> "meant over by it"
                dangling = ("of", "from", "to", "by", "on", "at", "with", "against")
                ph2 += " it" if ph2.split()[-1] in dangling else ""
                phw += " it" if phw.split()[-1] in dangling else ""
            form = r.choice(("{ph}", "i meant {ph}", "{ph}, not {phw}", "{ph} not {phw}", "meant {ph}", "not {phw}, {ph}",
                             "{ph}*", "*{ph}", "{ph}, sorry", "{ph}, sorry, not {phw}", "sorry {ph} not {phw}",
                             "{ph}!! not {phw}", "oops {ph}", "{ph} i mean", "not {phw} - {ph}", "{ph} of it, sorry"))
            if form == "{ph} of it, sorry" and ph2 not in ("north", "south", "east", "west"):
                form = "{ph}, sorry"
            body = form.format(ph=ph2, phw=phw)
            facts = [fact(tgt, rel2, False, "same")]
            if "{phw}" in form:
                facts.append(fact(tgt, relw, True, "same"))
            self.before = [(tgt, relw, self.place_for(places, relw, rel2).name, False)]
            return self._said(lead, who, body), facts
        if k < 0.7:  # the polarity: "sorry, outside" (not inside), "it IS in 5", "not behind it after all"
            o = self.polarity_correction(places, lead, who, tgt, q, sq, rel2, ph2)
            return o
        if k < 0.78 and len(targets) > 1:  # the target: "sorry, meant the blue car"
            o = next(t for t in targets if t != tgt)
            form = r.choice(("i meant {b}", "sorry, meant {b}", "{b}, not {a}", "not {a}, {b}", "{b} i mean", "{b}*",
                             "sorry {b} not {a}", "wrong one, it's {b}", "that was {b}, not {a}", "i mean {b}"))
            text = (lead if not form.startswith(("i mean", "sorry")) else "") + form.format(
                a=self.who(calls, o), b=self.who(calls, tgt))
            self.before, self.swap = [(o, relw, w.name, False)], True
            return text.strip(), [fact(tgt, "same", False, "same")]
        if k < 0.94:  # a whole new fact
            form = r.choice(("it's {ph} {q}", "{ph} {q}", "it is {ph} {q} actually", "{t} is {ph} {q}",
                             "scratch that, {ph} {q}", "ignore that, it's {ph} {q}"))
            if who:  # not the first target: say which
                form = r.choice(("{t} is {ph} {q}", "{t} is {ph} {q} actually", "scratch that, {t} is {ph} {q}"))
            text = self._said(lead, "", form.format(ph=ph2, q=sq, t=self.who(calls, tgt) if not who else who.strip()))
            if not lead.strip() and form in ("it's {ph} {q}", "{ph} {q}", "{t} is {ph} {q}"):
                # no word says it corrects: only the line before does ("south of 22" after "south of 21")
                self.before, self.needs_before = [(tgt, rel2, w.name, False)], True
            return text.strip(), [fact(tgt, rel2, False, span_of(sq))]
        if r.random() < 0.3 and not w.kind == "unknown":  # "forget the park bit": the fact about that place goes
            text = r.choice(("forget the {w} bit", "scratch the {w} part", "ignore the {w} part", "forget {w}",
                             "drop the {w} bit", "not {w}, ignore that bit", "scratch {w}", "ignore the part about {w}",
                             "forget the bit about {w}", "scratch what i said about {w}", "disregard the {w} part",
                             "leave out {w}")).format(w=sw)
            self.before = [(tgt, rel2, q.name, False), (tgt, relw, w.name, False)][::r.choice((1, -1))]
            return text, [fact(tgt, "same", True, span_of(sw))]
        text = r.choice(("scratch that", "ignore that", "forget what i said", "disregard my last message",
                         "never mind that", "cancel that last one", "sorry, ignore that", "delete that",
                         "no sorry that was someone else, ignore", "ignore, wrong person", "that was someone else",
                         "wrong target, ignore that", "ignore that, false alarm", "never mind, not them"))
        return text, []

    def place_for(self, places, *rels):
        """A place of the map that every one of ``rels`` may be said of (a street has no inside)."""
        ok = [p for p in places if p.kind != "street" or all(x in STREET_OK for x in rels)]
        return self.r.choice(ok or places)

    def _said(self, lead: str, who: str, body: str) -> str:
        """A correction line: its lead ("sorry, "), which target ("the red car "), what it says; no
        lead where the words already start with one ("scratch that, ...", "i meant ...")."""
        if re.match(r"(sorry|scratch|ignore|i mean|i meant|meant|oops|make that|my bad|wait|no\b|not\b|actually)", body):
            lead = "" if not who else lead
        if who:  # "sorry, the red car: house 4 only"
            who = who.strip() + ": "
        return (lead + who + body).strip()

    def polarity_correction(self, places, lead, who, tgt, q, sq, rel, ph):
        """A correction of whether the target is there: the relation may be said or not, the
        place may be said or not ("same")."""
        r = self.r
        k = r.random()
        before_at = q if r.random() < 0.5 else self.place_for(places, rel)  # the place the line before named
        if k < 0.45 and q.kind != "street":  # "outside": the target is not inside
            self.before = [(tgt, "inside", before_at.name if before_at.kind != "street" else q.name, False)]
            if r.random() < 0.5:
                text = r.choice(("outside", "outside, not inside", "it's outside", "outside actually", "no, outside it",
                                 "not inside, outside", "it's outside, not in it", "outside*", "its outside not inside",
                                 "not in it after all", "out of it, not inside", "outside of it"))
                return (lead + (who.strip() + ': ' if who else '') + text).strip(), [fact(tgt, "inside", True, "same")]
            text = r.choice(("it's outside {q}", "outside {q}, not inside", "outside {q}", "it's outside {q} not in it",
                             "outside of {q} actually")).format(q=sq)
            self.before = [(tgt, "inside", q.name, False)]
            return (lead + (who.strip() + ': ' if who else '') + text).strip(), [fact(tgt, "inside", True, span_of(sq))]
        bare = next((b for b, v in BARE_RELATIONS.items() if b == rel), None)
        neg_before = k < 0.75
        self.before = [(tgt, rel, before_at.name, neg_before)]
        if k < 0.75:  # it is there after all
            if bare and r.random() < 0.5:
                text = r.choice(("it IS {b}", "it is {b} after all", "no, it's {b}", "{b} after all", "it is {b}, sorry"))
                return (lead + (who.strip() + ': ' if who else '') + text.format(b=r.choice(BARE_RELATIONS[bare]))).strip(), [fact(tgt, rel, False, "same")]
            text = r.choice(("it IS {ph} {q}", "it is {ph} {q} after all", "it's {ph} {q} after all", "it is {ph} {q}, not not",
                             "no, it IS {ph} {q}")).format(ph=ph, q=sq)
            text = text.replace(", not not", "")
            self.before = [(tgt, rel, q.name, True)]
            return (lead + (who.strip() + ': ' if who else '') + text).strip(), [fact(tgt, rel, False, span_of(sq))]
        if bare and r.random() < 0.5:  # it is not there after all
            text = r.choice(("not {b} after all", "it's not {b}", "isn't {b} after all", "not {b}, sorry", "not {b}"))
            return (lead + (who.strip() + ': ' if who else '') + text.format(b=r.choice(BARE_RELATIONS[bare]))).strip(), [fact(tgt, rel, True, "same")]
        text = r.choice(("it's not {ph} {q} after all", "it isn't {ph} {q}", "not {ph} {q} after all", "it's NOT {ph} {q}")).format(
            ph=ph, q=sq)
        self.before = [(tgt, rel, q.name, False)]
        return (lead + (who.strip() + ': ' if who else '') + text).strip(), [fact(tgt, rel, True, span_of(sq))]

    def question(self, places, targets, calls):
        """A question about a place (its fact is what it asks about, never fused) or about the
        search; now and then typed without its question mark."""
        r = self.r
        tgt = targets[0]
        tsay = self.who(calls, tgt)
        p = self.place(places, 0.05)
        sp = p.say(r)
        rel, ph = self.relation(p)
        k = r.random()
        if k < 0.55:
            text = r.choice(("is it {ph} {p}?", "is {t} {ph} {p}?", "did you check {ph} {p}?", "have you looked {ph} {p}",
                             "could it be {ph} {p}?", "any chance it's {ph} {p}?", "did the camera see anything {ph} {p}?",
                             "is there anything {ph} {p}", "did you search {ph} {p} already?", "what about {ph} {p}?",
                             "was {t} {ph} {p}?", "isn't it {ph} {p}?", "is {t} not {ph} {p}?", "shall i check {ph} {p}?",
                             "can you see {t} {ph} {p}?", "anything {ph} {p}?", "you checked {ph} {p}, right?",
                             "did anyone look {ph} {p}", "are you {ph} {p}?", "are you near {p} yet?",
                             "how far are you from {p}?", "is {ph} {p} clear?", "why aren't you going {ph} {p}?",
                             "do you think it's {ph} {p}?", "should we look {ph} {p}?", "did anyone check {p}?",
                             "is anyone {ph} {p}?", "{ph} {p}? or not?", "{p}?", "still {ph} {p}?",
                             "is {t} still {ph} {p}?", "{tb} {ph} {p}??", "{t} {ph} {p}?", "{p}??", "{ph} {p}??")).format(
                ph=ph, p=sp, t=tsay, tb=tsay.removeprefix("the "))
            if r.random() < 0.1:  # a question in other words
                text = r.choice(("any idea if {t} is {ph} {p}", "wondering if it's {ph} {p}", "i wonder if {t} is {ph} {p}",
                                 "can you tell me if {t} is {ph} {p}", "do we know if it's {ph} {p}",
                                 "was it maybe {ph} {p}", "you sure it's not {ph} {p}", "could {t} be {ph} {p}",
                                 "might it be {ph} {p}", "is it possible {t} is {ph} {p}", "would it be {ph} {p}",
                                 "has anyone checked {ph} {p}", "anybody looked {ph} {p} yet", "ever check {ph} {p}",
                                 "what if it's {ph} {p}", "how about {ph} {p}")).format(
                    ph=ph, p=sp, t=tsay)
            if r.random() < 0.08:  # chat shorthand: "r u near 7", "u checked behind 4?"
                if r.random() < 0.5:
                    text = r.choice(("r u {ph} {p}", "r u at {p} yet", "u near {p}?", "r u close to {p}", "are u at {p}",
                                     "u at {p} yet", "r u {ph} {p} now?")).format(ph=ph, p=sp)
                    return text, []
                text = r.choice(("u checked {ph} {p}?", "did u check {ph} {p}", "u look {ph} {p} yet?", "u searched {ph} {p}",
                                 "did u look {ph} {p}?")).format(ph=ph, p=sp)
                return text, [fact(tgt, rel, False, span_of(sp))]
            if text.rstrip("?") == sp or text.startswith("did anyone check " + sp):
                # "koiton talo??", "did anyone check kiasma": about the place, no relation
                return text, [fact(tgt, "at", False, span_of(sp))]
            if text.endswith("?") and text.split()[0] in QUESTION_STARTS and r.random() < 0.35:
                text = text.rstrip("?")  # typed without its question mark: still a question
            facts = [fact(tgt, rel, False, span_of(sp))] if "you" not in text.split()[:2] or "did you" in text or "have you" in text \
                else []
            if any(w in text for w in ("are you", "how far are you", "why aren't")):
                facts = []
            return text, facts
        text = r.choice(("where are you?", "where is it?", "where do you think it is?", "any luck?", "any sign of {t}?",
                         "what's the status?", "how long have you been searching?", "where are you going?",
                         "what have you checked so far?", "did you find it?", "have you found {t} yet", "what did i tell you?",
                         "which building are you at?", "what are you doing", "where should i look?", "is anyone there?",
                         "how much longer?", "what's your position", "can you hear me?", "where did you last see it?",
                         "what do the cameras show?", "seen anything?")).format(t=tsay)
        if r.random() < 0.35:
            text = text.rstrip("?")
        return text, []

    def command(self, places, targets, calls):
        r = self.r
        tgt = targets[0]
        tsay = self.who(calls, tgt)
        p = self.place(places, 0.05)
        sp = p.say(r)
        rel, ph = self.relation(p)
        if r.random() < 0.75:
            text = r.choice(("go to {p}", "robot, go to {p}", "check {ph} {p}", "go check {ph} {p}", "search {ph} {p}",
                             "head {ph} {p}", "can someone check {ph} {p}", "please look {ph} {p}", "look {ph} {p} first",
                             "move to {p}", "drive to {p} now", "can you check {ph} {p}?", "try {ph} {p}",
                             "search {ph} {p} for {t}", "go {ph} {p} and look for {t}", "robot check {ph} {p} pls",
                             "sweep the area {ph} {p}", "send the robot {ph} {p}", "could you look {ph} {p}",
                             "get over to {p}", "have a look {ph} {p}", "inspect {p}", "focus on {ph} {p}",
                             "start {ph} {p}", "go around {p}", "all units hold at {p}", "hold at {p}",
                             "wait at {p}", "all units to {p}", "meet me at {p}", "stay {ph} {p}")).format(ph=ph, p=sp, t=tsay)
            if r.random() < 0.12:  # where not to go is an order too, not a report
                text = r.choice(("don't go {ph} {p}", "dont go near {p}", "stay away from {p}", "avoid {p}",
                                 "don't bother with {p}", "dont search {ph} {p}", "do not enter {p}", "keep clear of {p}",
                                 "skip {p} for now", "don't go into {p}", "stop going to {p}")).format(ph=ph, p=sp)
            return text, []
        text = r.choice(("stop", "stop there", "come back", "hurry up", "keep looking", "wait", "hold on", "turn around",
                         "go faster", "return to base", "resume the search", "pause", "keep going", "search everywhere",
                         "start over", "look again", "continue"))
        return text, []

    def other(self, places, targets, calls):
        r = self.r
        p = self.place(places, 0.1)
        sp = p.say(r)
        rel, ph = self.relation(p)
        k = r.random()
        if k < 0.35:
            who = r.choice(OTHERS) if r.random() < 0.75 else r.choice(RELATIVES)
            if any(w in who for w in targets) or ("man" in who and "person" in targets):
                who = "a guard"
            verb = r.choice(("is", "is standing", "was", "is waiting", "just walked", "is sitting", "was seen", "is parked"))
            text = f"{who} {verb} {ph} {sp}"
        elif k < 0.6:
            text = r.choice(("you're {ph} {p}", "you are {ph} {p} now", "you're right {ph} {p}", "you just passed {p}",
                             "robot is {ph} {p}", "the robot's {ph} {p}", "i can see you {ph} {p}", "you are at {p}",
                             "you're heading {ph} {p}", "i'm {ph} {p}", "we are {ph} {p}", "i am standing {ph} {p}",
                             "my team is {ph} {p}", "i'm heading to {p}", "we're parked {ph} {p}", "ok going to {p} now",
                             "10-4, checking {ph} {p} now", "on my way to {p}", "heading over to {p}",
                             "i'll check {ph} {p}", "copy that, moving to {p}", "be advised, guard dog loose {ph} {p}",
                             "there's a second guard posted {ph} {p}", "the robot is stuck {ph} {p}")).format(ph=ph, p=sp)
        else:
            text = r.choice(("ok", "thanks", "thank you", "copy that", "roger", "hello", "hi", "lol", "good job",
                             "ok thanks", "great", "cool", "yes", "no idea", "hmm", "got it", "understood", "nice one",
                             "i have no idea where it is", "the bag is black with a red strap", "the weather is bad",
                             "please hurry", "this is taking forever", "my shift ends at 6", "ten four",
                             "affirmative", "stand by", "sorry, wrong channel", "test test", "is this thing on",
                             "the camera 4 feed is down", "i'm not sure where it went", "it's a big blue bag"))
        return text, []

    def unknown_mix(self, places, targets, calls):
        r = self.r
        tgt = targets[0]
        tsay = self.who(calls, tgt)
        p = self.place(places, 0.0)
        u = r.choice(UNKNOWN_PLACES)
        rel, ph = self.relation(p)
        rel2, ph2 = r.choice(list(REL_PHRASES.items()))
        ph2 = r.choice(ph2[:4])
        sp, su = p.say(r), u
        if r.random() < 0.5:
            text = f"{r.choice(HEDGES)}{tsay} is {ph} {sp}, {ph2} {su}"
            facts = [fact(tgt, rel, False, span_of(sp)), fact(tgt, rel2, False, span_of(su))]
        else:
            text = f"{r.choice(HEDGES)}it's {ph2} {su} {r.choice(('and', ',', 'and also', 'kind of'))} {ph} {sp}"
            facts = [fact(tgt, rel2, False, span_of(su)), fact(tgt, rel, False, span_of(sp))]
        return text, facts

    # -- lines with several facts, as people write them ---------------------------------------------
    def _fact_text(self, tgt, tsay, places, neg, pron, street_first=False, named=False):
        """(text, facts) of one target's facts: a clause, or "on <street> <relation> <place>";
        ``named``: the target is said in so many words (a second target always is)."""
        r = self.r
        streets = [p for p in places if p.kind == "street"]
        if streets and (street_first or r.random() < 0.3):
            st = r.choice(streets)
            ss = st.say(r)
            lead = r.choice(("on", "on", "parked on", "walking on", "along", "down on", "sitting on", "out on"))
            rel0 = "next to" if lead == "along" else "at"
            head = r.choice(("{t} is {l} {s}", "{t} {l} {s}", "{t}'s {l} {s}", "{t} was {l} {s}")
                            + (() if named else ("{l} {s}",))).format(t=tsay, l=lead, s=ss)
            facts = [fact(tgt, rel0, False, span_of(ss))]
            if r.random() < 0.65:
                p = self.place([q for q in places if q is not st], 0.1)
                rel, ph = self.relation(p)
                if rel == "far from":
                    rel, ph = "near", "near"
                sp = p.say(r)
                if span_of(sp) == span_of(ss):
                    return head, facts
                head += r.choice((" ", ", ", " ", ", just ", " right ", " and ")) + f"{ph} {sp}"
                facts.append(fact(tgt, rel, False, span_of(sp)))
            elif r.random() < 0.5:
                head += r.choice(AFTER_PLACE)
            return head, facts
        c = self.clause(tgt, tsay, places, neg, True, pron, named)
        if c is None or (named and tsay not in c[0]):
            return None
        return c

    def two_targets(self, places, targets, calls):
        """Both targets of the scenario in one line, each with its own facts."""
        r = self.r
        a, b = targets[0], targets[1]
        if r.random() < 0.4:
            a, b = b, a
        asay, bsay = self.who(calls, a), self.who(calls, b)
        if bsay in ("him", "her"):
            bsay = calls[b][0]
        if asay in ("him", "her"):
            asay = calls[a][0]
        apron = r.choice(("he", "she", "they")) if a in ("person", "child") else "it"
        k = r.random()
        if k < 0.45:  # "A is on X near Y while B is behind Z"
            fa = self._fact_text(a, asay, places, r.random() < 0.25, apron, named=a != targets[0])
            fb = self._fact_text(b, bsay, places, r.random() < 0.25, bsay, named=True)
            if fa is None or fb is None:
                return None
            join = r.choice((" while ", " whereas ", ", and ", " and ", ". ", "; ", " but ", ", ", ". and ",
                             " and then ", ", meanwhile ", ". also "))
            return fa[0] + join + fb[0], fa[1] + fb[1]
        p = self.place(places, 0.0)
        rel, ph = self.relation(p)
        if rel == "far from":
            rel, ph = "near", "near"
        sp = p.say(r)
        q = self.place([x for x in places if x is not p], 0.05)
        rel2, ph2 = self.relation(q)
        if rel2 == "far from":
            rel2, ph2 = "near", "near"
        sq = q.say(r)
        if span_of(sq) == span_of(sp):
            return None
        P, Q = span_of(sp), span_of(sq)
        if k < 0.6:  # "A at X, B not there, B is inside Y"
            text = r.choice(("{a} {ph} {p}, {b} not there, {b} is {ph2} {q}", "{a} is {ph} {p}, {b} isn't, {b} is {ph2} {q}",
                             "{a} {ph} {p} but {b} isnt, {b} is {ph2} {q}", "{a}'s {ph} {p}; {b} is not there, {b}'s {ph2} {q}",
                             "{a} is {ph} {p}, {b} is not with it, {b} was last seen {ph2} {q}",
                             "{a} {ph} {p}, {b} not with {pr}, {b} {ph2} {q}")).format(
                a=asay, b=bsay, ph=ph, p=sp, ph2=ph2, q=sq, pr=apron if apron != "they" else "them")
            return text, [fact(a, rel, False, P), fact(b, rel, True, P), fact(b, rel2, False, Q)]
        if k < 0.72:  # "found A behind 1, B still missing, maybe near 12" / "not in 2"
            neg = r.random() < 0.4
            tail = (r.choice(("not {ph2} {q}", "not {ph2} {q} either", "definitely not {ph2} {q}", "it's not {ph2} {q}"))
                    if neg else r.choice(("maybe {ph2} {q}", "could be {ph2} {q}", "probably {ph2} {q}", "try {ph2} {q}",
                                          "last seen {ph2} {q}", "prob {ph2} {q}")))
            text = r.choice(("found {a} {ph} {p}, {b} still missing, {tail}", "{a} found {ph} {p}! {b} still missing, {tail}",
                             "got {a}, it was {ph} {p}. {b} still gone, {tail}",
                             "{a} is {ph} {p}, no sign of {b} yet, {tail}")).format(
                a=asay, b=bsay, ph=ph, p=sp, tail=tail.format(ph2=ph2, q=sq))
            return text, [fact(a, rel, False, P), fact(b, rel2, neg, Q)]
        if k < 0.82:  # the same place for both
            if r.random() < 0.5:
                text = r.choice(("{a} and {b} are both {ph} {p}", "both {a} and {b} {ph} {p}", "{a} {ph} {p}, {b} {ph} {p} too",
                                 "{a} is {ph} {p} and so is {b}", "{a} and {b} {ph} {p}")).format(a=asay, b=bsay, ph=ph, p=sp)
                return text, [fact(a, rel, False, P), fact(b, rel, False, P)]
            noun = a.split()[-1] if len(a.split()) > 1 and a.split()[-1] == b.split()[-1] else None
            if noun and r.random() < 0.6:  # "red car", "blue car": "neither car", "both cars"
                if r.random() < 0.5:
                    text = r.choice(("neither {n} is {ph} {p}", "neither of the {n}s is {ph} {p}", "no {n}s {ph} {p}",
                                     "both {n}s are not {ph} {p}")).format(n=noun, ph=ph, p=sp)
                    return text, [fact(a, rel, True, P), fact(b, rel, True, P)]
                text = r.choice(("both {n}s are {ph} {p}", "the two {n}s are {ph} {p}", "both {n}s {ph} {p}",
                                 "both of the {n}s are parked {ph} {p}")).format(n=noun, ph=ph, p=sp)
                return text, [fact(a, rel, False, P), fact(b, rel, False, P)]
            text = r.choice(("neither of them is {ph} {p}", "neither {a} nor {b} is {ph} {p}", "{a} and {b} are not {ph} {p}",
                             "no {ta} and no {tb} {ph} {p}", "both not {ph} {p}")).format(
                a=asay, b=bsay, ph=ph, p=sp, ta=asay.removeprefix("the "), tb=bsay.removeprefix("the "))
            return text, [fact(a, rel, True, P), fact(b, rel, True, P)]
        # "kid left his bike at the school, he's at the old mill now"
        if a in ("person", "child") and b not in ("person", "child"):
            text = r.choice(("{a} left {b} {ph} {p}, {pr}'s {ph2} {q} now", "{a} dropped {b} {ph} {p} and went {ph2} {q}",
                             "{b} is {ph} {p} but {a} walked off, {pr}'s {ph2} {q}")).format(
                a=asay, b=bsay.replace("the ", "his ", 1) if r.random() < 0.3 else bsay, ph=ph, p=sp, ph2=ph2, q=sq,
                pr=apron)
            return text, [fact(b, rel, False, P), fact(a, rel2, False, Q)]
        text = f"{asay} is {ph} {sp}, {r.choice(('and', 'but', 'while'))} {bsay} is {ph2} {sq}"
        if r.random() < 0.35 and (q.kind != "street" or rel in STREET_OK):  # "A behind 8, B behind 9 - wait, other way round"
            text = r.choice(("{a} {ph} {p}, {b} {ph} {q}", "{a} is {ph} {p}, {b} is {ph} {q}")).format(
                a=asay, b=bsay, ph=ph, p=sp, q=sq) + r.choice((
                " - wait, other way round", ", no wait, other way around", ". sorry, the other way round",
                " - no, vice versa", ", or the other way around actually", ". wait, reverse that"))
            return text, [fact(a, rel, False, Q), fact(b, rel, False, P)]
        return text, [fact(a, rel, False, P), fact(b, rel2, False, Q)]

    def nested_unknown(self, places, targets, calls):
        """A place not on the map that locates the target beside one on it, without a joining
        word: "suitcase by the dumpsters behind building 8": both are facts (the chat reports the
        unknown one)."""
        r = self.r
        tgt = r.choice(targets)
        tsay = self.who(calls, tgt)
        p = self.place(places, 0.0)
        rel, ph = self.relation(p)
        if rel == "far from":
            rel, ph = "near", "near"
        u = r.choice(UNKNOWN_PLACES)
        rel2 = r.choice(("by", "near", "next to", "behind", "in front of", "at"))
        ph2 = r.choice({"by": ("by",), "near": ("near", "close to"), "next to": ("next to", "beside"),
                        "behind": ("behind",), "in front of": ("in front of",), "at": ("at", "on")}[rel2])
        sp = p.say(r)
        lead = r.choice(("{t}", "{t} is", "{t}'s", "{t} was", "saw {t}", "{t} sitting", "{t} is standing", "found {t}"))
        text = lead.format(t=tsay) + f" {ph2} {u} {ph} {sp}"
        return text, [fact(tgt, rel2, False, span_of(u)), fact(tgt, rel, False, span_of(sp))]

    def self_fix(self, places, targets, calls):
        """The relation corrected in the same line, the place kept: "east of 8.. no west, west of
        8", "north of 12 sorry south": only the corrected fact."""
        r = self.r
        tgt = targets[0]
        tsay = self.who(calls, tgt)
        p = self.place(places, 0.0)
        sp = p.say(r)
        dirs = ("north", "south", "east", "west")
        d1, d2 = r.sample(dirs, 2)
        fix = r.choice(("sorry", "no", "no wait", "i mean", "er", "oops", "my bad", "sorry i mean", "..no", "- no"))
        form = r.choice(("{t} is {d1} of {p}.. {f} {d2}, {d2} of {p}", "{t} {d1} of {p} {f} {d2}",
                         "{t} is {d1} of {p}, {f}, {d2}", "{d1} of {p} - {f} - {d2} of {p}",
                         "{t}'s {d1} of {p}, {f} {d2} of it", "{t} is {d1} of {p} {f} i meant {d2}"))
        text = form.format(t=tsay, d1=d1, d2=d2, p=sp, f=fix)
        if r.random() < 0.35 and p.kind != "street":  # two relations that are not compass words
            rels = r.sample(("behind", "in front of", "inside", "next to", "across from"), 2)
            form = r.choice(("{t} is {r1} {p}, {f}, {r2} it", "{t} {r1} {p} {f} {r2}", "{r1} {p}.. {f} {r2} {p}"))
            text = form.format(t=tsay, r1=rels[0], r2=rels[1], p=sp, f=fix)
            return text, [fact(tgt, rels[1], False, span_of(sp))]
        return text, [fact(tgt, f"{d2} of", False, span_of(sp))]

    # a fact and what it is not ---------------------------------------------------------------------
    def contrast(self, places, targets, calls):
        """A fact with what it is not, in one line: "it isn't inside 3, it's behind it", "in front
        of 10, not behind it", "not near 5. it is near 6 though", "the bag is behind 11, the
        person isn't", "a bag and a backpack behind 7", "not outside 4" (inside)."""
        r = self.r
        tgt = r.choice(targets)
        tsay = self.who(calls, tgt)
        pron = r.choice(("he", "she", "they")) if tgt in ("person", "child") else "it"
        if tgt != targets[0]:
            pron = tsay
        p, q = self.place(places, 0.0), self.place(places, 0.0)
        sp, sq = p.say(r), q.say(r)
        if p.name == q.name or span_of(sp) == span_of(sq):  # one place said two ways is not two places
            return None
        rel, ph = self.relation(p)
        rel2, ph2 = self.relation(p)
        if rel == "far from" or ph == "not far from":
            rel, ph = "near", r.choice(("near", "close to"))
        if rel2 == rel or rel2 == "far from" or ph2 == "not far from":
            return None
        it = r.choice(("it", "it", "it", "that one", "the same place"))
        is_ = "are" if pron == "they" else "is"
        k = r.random()
        P, Q = span_of(sp), span_of(sq)
        if k < 0.16:  # not r1 P, r2 P
            form = r.choice(("{t} isn't {ph} {p}, {pr}'s {ph2} {it}", "{t} is not {ph} {p}, {pr} {is_} {ph2} {it}",
                             "not {ph} {p}, {ph2} {it}", "{pr}'s not {ph} {p} but {ph2} {it}",
                             "{t} isnt {ph} {p}. {pr}s {ph2} {it}", "not {ph} {p} - {ph2} {it}",
                             "{t} is not {ph} {p}, rather {ph2} {it}"))
            facts = [fact(tgt, rel, True, P), fact(tgt, rel2, False, P)]
            if rel2 in ELIDED and r.random() < 0.4:  # "not behind 1, it's in front": the place is not said again
                form = r.choice(("{t} isn't {ph} {p}, {pr}'s {el}", "not {ph} {p}, {el}", "not {ph} {p} after all, {pr}'s {el}",
                                 "{pr}'s not {ph} {p}, more like {el}", "{t} is not {ph} {p}, {pr} {is_} {el}",
                                 "not {ph} {p}, {pr}'s {el} i think", "{t}'s not {ph} {p} - {el}")).replace(
                    "{el}", r.choice(ELIDED[rel2]))
        elif k < 0.32:  # r1 P, not r2 P
            form = r.choice(("{t} is {ph} {p}, not {ph2} {it}", "{pr}'s {ph} {p}, not {ph2} {it}",
                             "there's a {tb} {ph} {p}, not {ph2} {it}", "{ph} {p} not {ph2} {it}",
                             "{t} was put {ph} {p}, not {ph2} {it}", "{t} is {ph} {p} but not {ph2} {it}",
                             "{pr} {is_} {ph} {p} and not {ph2} {it}"))
            facts = [fact(tgt, rel, False, P), fact(tgt, rel2, True, P)]
        elif k < 0.48:  # not r P, r Q
            form = r.choice(("{t} isn't {ph} {p}, {pr}'s {ph} {q}", "not {ph} {p}. {pr} {is_} {ph} {q} though",
                             "{pr}'s not {ph} {p}, i'm fairly sure {pr}'s {ph} {q}", "not {ph} {p}, try {ph} {q}",
                             "{t} is not {ph} {p}, {pr} {is_} {ph} {q}", "{pr} isn't {ph} {p}, {ph} {q} instead",
                             "not {ph} {p} but {ph} {q}", "{t}'s not {ph} {p}. it is {ph} {q}."))
            facts = [fact(tgt, rel, True, P), fact(tgt, rel, False, Q)]
        elif k < 0.60:  # r P, not r Q
            form = r.choice(("{t} is {ph} {p}, not {ph} {q}", "{ph} {p}, not {q}", "{t} is {ph} {p}, not {q}",
                             "{pr}'s {ph} {p} and not {ph} {q}", "{t} {ph} {p}, not {ph} {q}",
                             "{t} was spotted {ph} {p}, not {ph} {q}"))
            facts = [fact(tgt, rel, False, P), fact(tgt, rel, True, Q)]
        elif k < 0.68:  # not r1 P or r2 P: the negation covers both
            form = r.choice(("{t} isn't {ph} {p} or {ph2} {it}", "not {ph} {p} or {ph2} {it}",
                             "{t} is neither {ph} {p} nor {ph2} {it}", "{pr}'s not {ph} {p}, or {ph2} {it} either",
                             "no {tb} {ph} {p} or {ph2} {it}"))
            facts = [fact(tgt, rel, True, P), fact(tgt, rel2, True, P)]
        elif k < 0.76 and p.kind != "street":  # "not outside": inside
            form = r.choice(("{t} is not outside {p}", "{t} isn't outside {p}, {pr}'s inside", "not outside {p}, inside",
                             "{pr}'s not outside of {p}", "{t} isnt outside {p}"))
            facts = [fact(tgt, "inside", False, P)]
        elif k < 0.84:  # "checked behind P and behind Q, no bag at either"
            form = r.choice(("checked {ph} {p} and {ph} {q}, no {tb} at either", "{ph} {p} and {ph} {q}: nothing",
                             "looked {ph} {p} and {ph} {q}, no {tb} there", "we checked {ph} {p} and {q}, no sign of {t}"))
            facts = [fact(tgt, rel, True, P), fact(tgt, rel, True, Q)]
        else:  # the other target: "the bag is behind 11, the person isn't"; "a bag and a backpack behind 7"
            if len(targets) < 2:
                return None
            a, b = (tgt, next(t for t in targets if t != tgt))
            asay, bsay = tsay, self.who(calls, b)
            if bsay in ("him", "her", "it"):
                bsay = calls[b][0]
            j = r.random()
            if j < 0.3:
                text = r.choice(("{a} is {ph} {p}, {b} isn't", "{a} is {ph} {p} but {b} is not", "{a} {ph} {p}, no {bb}",
                                 "i see {a} {ph} {p}, no {bb} there", "{a} is {ph} {p}, but not {b}")).format(
                    a=asay, b=bsay, bb=bsay.removeprefix("the "), ph=ph, p=sp)
                return text, [fact(a, rel, False, P), fact(b, rel, True, P)]
            if j < 0.55:
                text = r.choice(("{a} isn't {ph} {p}, {b} is", "{a} is not {ph} {p} but {b} is", "no {aa} {ph} {p}, only {b}",
                                 "{a} isnt {ph} {p}, {b} is though")).format(
                    a=asay, aa=asay.removeprefix("the "), b=bsay, ph=ph, p=sp)
                return text, [fact(a, rel, True, P), fact(b, rel, False, P)]
            text = r.choice(("there is a {aa} and a {bb} {ph} {p}", "{a} and {b} are both {ph} {p}", "both {a} and {b} {ph} {p}",
                             "{a} and {b} {ph} {p}", "{a} is {ph} {p} and so is {b}", "{a} is {ph} {p}, {b} too")).format(
                a=asay, aa=asay.removeprefix("the "), b=bsay, bb=bsay.removeprefix("the "), ph=ph, p=sp)
            return text, [fact(a, rel, False, P), fact(b, rel, False, P)]
        if tgt != targets[0] and not any(k in form for k in ("{t}", "{tb}", "{pr}")):
            return None  # a line that does not say its target is about the first one
        text = form.format(t=tsay, tb=tsay.removeprefix("the "), pr=pron, ph=ph, ph2=ph2, p=sp, q=sq, it=it, is_=is_)
        return text, facts

    def outside_near(self, places, targets, calls):
        """"outside X" is "inside X" negated, the sentence itself not negated ("the bag is outside
        4", "it's just outside the library, near the bins"); "not far from X" is near X."""
        r = self.r
        tgt = r.choice(targets) if r.random() < 0.3 else targets[0]
        tsay = self.who(calls, tgt)
        pron = (r.choice(("he", "she", "they")) if tgt in ("person", "child") else "it") if tgt == targets[0] else tsay
        p = self.place([q for q in places if q.kind != "street"], 0.03)
        sp = p.say(r)
        P = span_of(sp)
        if r.random() < 0.62:
            ph = r.choice(OUTSIDE + ("outside", "outside", "outside", "outside of", "somewhere outside", "out the front of",
                                     "right outside of", "out by"))
            rel, neg = ("by", False) if ph == "out by" else ("in front of", False) if ph.startswith("out") and "front" in ph \
                else ("inside", True)
        else:
            ph = r.choice(("not far from", "not far from", "not too far from", "not that far from", "not very far from",
                           "not far away from", "not so far from", "no distance from"))
            rel, neg = "near", False
        forms = ["{h}{t} is {ph} {p}", "{h}{pr}'s {ph} {p}", "{h}{pr} is {ph} {p}", "{t} {ph} {p}", "{ph} {p}",
                 "saw {t} {ph} {p}", "{t} was {ph} {p}", "{t} is still {ph} {p}", "{t} is parked {ph} {p}",
                 "{t} is standing {ph} {p}", "{t} left {ph} {p}", "{pr} should be {ph} {p}", "found {t} {ph} {p}",
                 "{t} is somewhere {ph} {p}", "{tb} {ph} {p}", "{h}{t} {c} {ph} {p}"]
        if tgt != targets[0]:
            forms = [f for f in forms if "{t}" in f or "{tb}" in f or "{pr}" in f]
        text = r.choice(forms).format(h=r.choice(HEDGES), t=tsay, tb=tsay.removeprefix("the "), pr=pron, ph=ph, p=sp,
                                      c=r.choice(COPULA))
        facts = [fact(tgt, rel, neg, P)]
        streets = [q for q in places if q.kind == "street"]
        if streets and r.random() < 0.3:  # "on bulevardi outside g18", "outside barley house on 6th"
            st = r.choice(streets)
            ss = st.say(r)
            on = r.choice(("on", "on", "parked on", "out on"))
            if r.random() < 0.5:
                text = r.choice(("{t} is {on} {s} {ph} {p}", "{tb} {on} {s} {ph} {p}", "{t} is {on} {s}, {ph} {p}",
                                 "{t} is {on} {s} right {ph} {p}")).format(t=tsay, tb=tsay.removeprefix("the "), on=on,
                                                                            s=ss, ph=ph, p=sp)
            else:
                text = r.choice(("{pr}s {ph} {p} {on} {s}", "{t} is {ph} {p} {on} {s}", "{tb} {ph} {p}, {on} {s}")).format(
                    t=tsay, tb=tsay.removeprefix("the "), pr=pron, on=on, s=ss, ph=ph, p=sp)
            if tgt != targets[0] and tsay not in text and tsay.removeprefix("the ") not in text:
                return None
            return text, [fact(tgt, "at", False, span_of(ss))] + facts
        if r.random() < 0.25:  # and another place, or the inside said too
            if rel == "inside" and r.random() < 0.4:
                text += r.choice((", not inside", ", not in it", " - not inside it", ", it's not inside"))
            else:
                q = self.place(places, 0.1)
                sq = q.say(r)
                if q.name != p.name and span_of(sq) != P:
                    rel2, ph2 = self.relation(q)
                    if rel2 == "far from" or ph2 == "not far from":
                        rel2, ph2 = "near", "near"
                    text += r.choice((", ", " ", " and ", ", just ", ", kind of ")) + f"{ph2} {sq}"
                    facts.append(fact(tgt, rel2, False, span_of(sq)))
        else:
            text += r.choice(DETAILS_AFTER)
        return text, facts

    def indefinite(self, places, targets, calls):
        """The target said with "a" when it is a person, child or animal: "a person was seen near
        12", "there's a kid by the library" -- the target, not someone else."""
        r = self.r
        tgt = r.choice([t for t in targets if t in LIVING])
        word = r.choice(LIVING[tgt])
        p = self.place(places, 0.02)
        sp = p.say(r)
        rel, ph = self.relation(p)
        neg = r.random() < 0.2
        if rel == "far from" or ph == "not far from":
            rel, ph = "near", "near"
        if neg:
            form = r.choice(("there's no {w} {ph} {p}", "no {w} {ph} {p}", "i don't see a {w} {ph} {p}"))
        else:
            form = r.choice(("a {w} is standing {ph} {p}", "there's a {w} {ph} {p}", "a {w} was seen {ph} {p}",
                             "a {w} has been spotted {ph} {p}", "i see a {w} {ph} {p}", "there is a {w} standing {ph} {p}",
                             "a {w} is {ph} {p}", "spotted a {w} {ph} {p}", "theres a {w} {ph} {p}",
                             "a {w} matching the description {ph} {p}", "a {w} was spotted {ph} {p}"))
        text = form.format(w=word, ph=ph, p=sp)
        return text, [fact(tgt, rel, neg, span_of(sp))]

    def distractor(self, places, targets, calls):
        """Something or someone near a place that is not the target: nothing to fuse. Also one of
        the target's kind that is not the one searched for ("a dog near 4 but it's not ours")."""
        r = self.r
        p = self.place(places, 0.05)
        rel, ph = self.relation(p)
        if r.random() < 0.3:
            noun = r.choice([w for w in calls[targets[0]] if w.startswith("the ") and "target" not in w]
                            or ["the " + targets[0]]).removeprefix("the ")
            form = r.choice(SAME_KIND_NOT_OURS)
            return form.format(a="an" if noun[0] in "aeiou" else "a", n=noun, ph=ph, p=p.say(r)), []
        who = r.choice(DISTRACTORS)
        if any(t in who for t in targets):
            who = "a guard"
        form = r.choice(("there's {w} {ph} {p}{n}", "{w} is {ph} {p}{n}", "{w} just went {ph} {p}{n}",
                         "{w} is walking past {p}{n}", "theres {w} standing {ph} {p}{n}", "fyi {w} {ph} {p}{n}",
                         "{w} parked {ph} {p}{n}", "i see {w} {ph} {p}{n}", "{w} was {ph} {p} a minute ago{n}",
                         "the robot is {ph} {p} now", "fyi the robot is {ph} {p}", "robot's {ph} {p}",
                         "your robot just passed {p}", "i'm {ph} {p} now, heading your way"))
        return form.format(w=who, ph=ph, p=p.say(r), n=r.choice(NOT_OURS)), []

    def unnamed(self, text: str, tsay: str, tgt: str, targets) -> list[str]:
        """The targets a searched-and-empty line speaks of: ``tgt`` when the line says it, else
        every target ("nothing inside 22" with a bag and a person: neither is inside)."""
        return [tgt] if tsay.removeprefix("the ") in text else list(targets)

    def searched_here(self, places, targets, calls):
        """The operator was there and found nothing: "I'm near 9, nothing here", "nothing in 16"."""
        r = self.r
        tgt = targets[0]
        tsay = self.who(calls, tgt)
        p = self.place([q for q in places if q.kind != "street"] or places, 0.0)
        sp = p.say(r)
        k = r.random()
        if k < 0.4:
            rel = r.choice(("near", "at", "by", "behind", "in front of"))
            ph = {"near": "near", "at": "at", "by": "by", "behind": "behind", "in front of": "in front of"}[rel]
            text = r.choice(("i'm {ph} {p}, nothing here", "at {p} now, no {tb}", "standing {ph} {p}, nothing",
                             "we're {ph} {p}, no sign of {t}", "just checked {ph} {p}, nothing there",
                             "been {ph} {p}, {t} isn't here")).format(ph=ph, p=sp, t=tsay, tb=tsay.removeprefix("the "))
            if text.startswith("at "):
                rel = "at"
            return text, [fact(t, rel, True, span_of(sp)) for t in self.unnamed(text, tsay, tgt, targets)]
        if k < 0.7:
            text = r.choice(("nothing in {p}", "nothing inside {p}", "{p}: nothing", "{p} - nothing", "checked {p}: empty",
                             "{p} is clear", "{p} clear", "no {tb} in {p}", "{t} not in {p}", "{p}'s clear",
                             "{p} empty", "nothing at all in {p}")).format(p=sp, t=tsay, tb=tsay.removeprefix("the "))
            if r.random() < 0.2:  # "3 and 6 clear": two places
                q = self.place([x for x in places if x.kind != "street" and x is not p] or places, 0.0)
                sq = q.say(r)
                if q.name != p.name and span_of(sq) != span_of(sp):
                    text = r.choice(("{p} and {q} clear", "{p} & {q} are clear", "checked {p} and {q}, nothing",
                                     "nothing in {p} or {q}", "{p}, {q} clear", "cleared {p} and {q}",
                                     "{p} and {q} empty")).format(p=sp, q=sq)
                    return text, [fact(t, "inside", True, span_of(x)) for x in (sp, sq)
                                  for t in self.unnamed(text, tsay, tgt, targets)]
            return text, [fact(t, "inside", True, span_of(sp)) for t in self.unnamed(text, tsay, tgt, targets)]
        if k < 0.8:  # "gone from 9": it was there and is not now
            text = r.choice(("{t}'s gone from {p}", "{t} is gone from {p}", "{t} has left {p}", "{t} gone from {p}, someone moved it",
                             "{t} isn't at {p} any more", "{p}: {tb} gone", "{t} was at {p} but gone now",
                             "{t} no longer at {p}", "{t} moved, not at {p} now", "{t} disappeared from {p}")).format(
                t=tsay, tb=tsay.removeprefix("the "), p=sp)
            return text, [fact(tgt, "at", True, span_of(sp))]
        rel, ph = self.relation(p)
        if rel == "far from":
            rel, ph = "near", "near"
        text = r.choice(("{t} is hardly {ph} {p}", "{t} is hardly {ph} {p}, we looked there already",
                         "i doubt {t} is {ph} {p}", "i doubt {t} went {ph} {p}", "doubt it's {ph} {p}",
                         "{t} is hardly {ph} {p}, checked it", "no way it's {ph} {p}")).format(t=tsay, ph=ph, p=sp)
        return text, [fact(tgt, rel, True, span_of(sp))]

    def nothing(self, targets, calls):
        r = self.r
        text = r.choice(("i can't see {t} anywhere", "no sign of {t} yet", "still looking", "{t} is somewhere around here",
                         "it's not where i thought", "i lost sight of {t}", "{t} was here a minute ago",
                         "{t} is gone", "nothing on camera 2", "i think it moved")).format(t=r.choice(calls[targets[0]]))
        return text, []


def tg0_prefix(f: str, targets) -> str:
    return target_of(f, targets) or f.split(" ")[0]


#: relations of being close to a place: one said and another denied there is no contrast
ADJACENT = ("near", "by", "next to", "at", "around")


def contradicts(facts: list[str]) -> bool:
    """Whether a line's answer says one place both is and is not where the target is: one fact
    both ways, or an adjacency denied beside another asserted there ("close by 15, not by it")."""
    read = [(h.replace(" not ", " "), " not " in h, p) for h, _, p in (f.rpartition(" @ ") for f in facts)]
    polar: dict[tuple[str, str], bool] = {}
    for head, neg, place in read:
        if place == "same":
            continue
        if neg and head.endswith(ADJACENT) and any(not n and p == place and h.endswith(ADJACENT) for h, n, p in read):
            return True
        if polar.setdefault((head, place), neg) != neg:
            return True
    return False


def generate(n: int, seed: int = 0) -> list[Example]:
    g = Gen(seed)
    out: list[Example] = []
    while len(out) < n:
        e = g.line()
        if e is not None:
            out.append(e)
    return out


def corpus_digest(n: int, seed: int = 0) -> str:
    """A short hash of ``generate(n, seed)``: the shipped adapter's metadata records the digest of
    the corpus it was trained on, so a change to the generator shows."""
    import hashlib

    h = hashlib.sha256()
    for e in generate(n, seed):
        h.update(json.dumps(e.to_dict(), sort_keys=True, ensure_ascii=False).encode("utf-8"))
    return h.hexdigest()[:12]
