"""The robot's answers: to the operator's questions, and reading the operator's reply to its own.

Answers are computed from the belief, the map and the session's record, and worded from
**templates** (not by the LLM): every figure in an answer is a number the session holds, the
wording must never invent a place or a share, and a template costs microseconds where the
135M-parameter parser model, tuned to read reports and not to write, would add hundreds of
milliseconds and could state what the belief does not say.

Topics (``topic_of``): ``position`` (where the robot is; "are you near building 12?"),
``heading`` (where it is going and why), ``time`` (how long it has searched), ``seen`` ("did you
check behind 4?": the share of that region the robot and the cameras have seen, and when),
``belief`` ("where do you think it is?": the most likely places in landmark words with their
mass, or the mass of a region the question names), ``told`` (the fused sentences and the one
the robot doubts: the lowest likelihood at its current estimate) and ``help``.

``short_reply`` reads a short answer to the robot's open question ("yes", "nope", "not sure",
"yes, behind 4"...); the session fuses "yes" as the question's observation and "no" as its
negation, "not sure" as nothing. Nothing an operator's *question* says is ever fused.
"""

from __future__ import annotations

import math
import re

import numpy as np

YES = {"yes", "yeah", "yep", "yup", "y", "correct", "right", "affirmative", "it is", "yes it is", "sure",
       "yes it's there", "that's right", "thats right", "indeed", "true"}
NO = {"no", "nope", "n", "nah", "negative", "it isn't", "it is not", "no it isn't", "no it is not", "not there",
      "no it's not", "it's not", "false", "no way", "wrong", "no it's not there"}
UNSURE = {"not sure", "unsure", "i'm not sure", "im not sure", "i am not sure", "don't know", "dont know",
          "i don't know", "i dont know", "no idea", "i can't tell", "i cant tell", "can't tell", "cant tell",
          "maybe", "dunno", "i can't see it", "i cannot tell", "i can't see", "can't see", "not sure sorry",
          "no clue", "?", "pass", "skip"}
_FILLER = re.compile(r"\b(?:sorry|i think|i guess|probably|well|um|uh|hmm|ok|okay)\b")


def _norm(text: str) -> str:
    t = text.lower().replace("’", "'")
    t = re.sub(r"[.!,;:]+", " ", t)
    return " ".join(t.split())


def short_reply(text: str) -> tuple[str, str] | None:
    """(reply, rest): ``reply`` is "yes", "no" or "unsure" when ``text`` answers a yes/no
    question, ``rest`` what follows a leading yes/no ("no, it's behind 4" -> ("no", "it's
    behind 4")); None when the line is no short answer (it is read as a sentence)."""
    t = _norm(text)
    if not t:
        return None
    if t.strip("? ") in UNSURE or t in UNSURE:
        return "unsure", ""
    bare = " ".join(_FILLER.sub(" ", t).split())
    for words, kind in ((YES, "yes"), (NO, "no"), (UNSURE, "unsure")):
        if t in words or bare in words:
            return kind, ""
    raw = text.strip()
    m = re.match(r"(?i)\s*(yes|yeah|yep|no|nope)\b[\s,.;:!-]+(.+)$", raw)
    if m:
        return ("yes" if m.group(1).lower() in ("yes", "yeah", "yep") else "no"), m.group(2).strip()
    return None


# to "Does any camera show the bag?": "I can't see it" means no camera does, "on camera 3" that one does
_CAM_NO = re.compile(r"^(?:(?:no|nope|nah)\s+)?(?:i\s+)?(?:can't|cant|cannot|don't|dont|do not)\s+see(?:\s+it|\s+the\s+\w+)?"
                     r"(?:\s+(?:anywhere|on\s+(?:any|the)\s+(?:cameras?|feeds?|screens?)))?$"
                     r"|^(?:(?:no|nope|nah)\s+)?(?:none(?:\s+of\s+them)?|no\s+camera(?:\s+does|\s+shows\s+it)?"
                     r"|not\s+on\s+any(?:\s+(?:cameras?|feeds?|screens?))?|nothing\s+on\s+the\s+(?:cameras?|feeds?|screens?))$")
_CAM_YES = re.compile(r"\b(?:on|in)\s+(?:camera|cam|feed)\s*#?\d+\b|^(?:yes\s+)?(?:camera|cam)\s*#?\d+(?:\s+(?:does|shows\s+it|has\s+it))?$"
                      r"|^(?:yes\s+)?i\s+(?:can\s+)?see\s+it(?:\s+on\s+(?:a|one)\s+(?:camera|feed|screen))?$")


def camera_reply(text: str) -> tuple[str, str] | None:
    """``short_reply`` for the question "Does any camera show the bag?": "I can't see it",
    "none", "not on any camera" are no; "on camera 3", "I see it" are yes."""
    t = " ".join(_FILLER.sub(" ", _norm(text)).split())
    if _CAM_NO.match(t):
        return "no", ""
    if _CAM_YES.search(t):
        return "yes", ""
    return short_reply(text)


_QWORD = re.compile(r"^(?:where|what|which|how|why|when|who|did|do|does|have|has|had|is|are|was|were|can|could|"
                    r"will|would|should|any)\b")


def looks_like_question(text: str) -> bool:
    """For a parser that reports no utterance kind (the rule parser): a line that ends with "?"
    or opens with a question word is a question."""
    t = _norm(text)
    return text.strip().endswith("?") or bool(_QWORD.match(t))


TOPICS = ("position", "heading", "time", "seen", "belief", "told", "help")
_TOPIC_RES = (
    ("told", r"\b(?:what (?:did|have|had) i (?:tell|told|say|said)|what (?:were|have) you (?:been )?told|"
             r"what do you know|doubt|which (?:one|sentence|report).*(?:wrong|trust)|what have you (?:heard|fused))"),
    ("time", r"\b(?:how long|how many steps|how much time|since when|how far have you)"),
    ("heading", r"\b(?:where (?:are|r) (?:you|u) (?:going|heading|headed|off to)|why (?:are|r) you|"
                r"what are you doing|where to|what'?s your (?:plan|goal)|where next|why (?:there|that way))"),
    ("seen", r"\b(?:did|have|has) (?:you|anyone|anybody|the cameras?|somebody) (?:already )?"
             r"(?:check|checked|look|looked|search|searched|see|seen|been|cover|covered|scan|scanned)|"
             r"\b(?:checked|searched|covered) (?:already|yet)\b"),
    ("position", r"\b(?:where (?:are|r) (?:you|u)(?! going| heading| headed)|your (?:position|location)|"
                 r"are you (?:near|at|next to|close to|by|behind|in front of|north of|south of|east of|west of|"
                 r"across from|around|far from|inside)|where is the robot|where am i)"),
    ("belief", r"\b(?:where (?:do|would|might) you (?:think|guess|reckon|believe)|your (?:best )?(?:guess|estimate)|"
               r"most likely|where (?:is|could|might|would) (?:it|the \w+) (?:be|is)?|where is (?:it|the \w+)\b|"
               r"how (?:likely|sure|probable)|what do you think|do you think|is it|could it be|any idea)"),
)


def topic_of(text: str, about=()) -> str:
    """Which topic a question is about (module docstring)."""
    t = _norm(text)
    for topic, rx in _TOPIC_RES:
        if re.search(rx, t):
            return topic
    return "belief" if about else "help"


# -- places in landmark words -------------------------------------------------------------
_COMPASS = ("east", "north-east", "north", "north-west", "west", "south-west", "south", "south-east")


def compass(dx: float, dy: float) -> str:
    """The compass word of a direction (x east, y north)."""
    a = math.degrees(math.atan2(dy, dx)) % 360.0
    return _COMPASS[int(((a + 22.5) % 360.0) // 45.0)]


def _name(b) -> str:
    return f"{b.id} ({b.name})" if getattr(b, "name", None) else b.id


def describe_point(m, x: float, y: float) -> str:
    """A point in landmark words: "next to building 3, on its north side" or "12 m south-west of
    building 3"."""
    import shapely

    if not m.buildings:
        return f"at ({x:.0f}, {y:.0f}) m"
    pt = shapely.Point(x, y)
    d = np.array([b.footprint.distance(pt) for b in m.buildings])
    b = m.buildings[int(np.argmin(d))]
    c = b.footprint.centroid
    side = compass(x - c.x, y - c.y)
    if d.min() < 4.0:
        return f"next to {_name(b)}, on its {side} side"
    return f"{d.min():.0f} m {side} of {_name(b)}"


class Places:
    """Each free cell of a world labelled "<side> of building N" (the nearest building and the
    compass side, north / east / south / west, of its centroid), to say where belief lies."""

    SIDES = ("east", "north", "west", "south")

    def __init__(self, m, grid, reachable):
        from scipy.ndimage import distance_transform_edt

        from chatsearch.world.raster import building_index

        self.m, self.grid = m, grid
        idx = building_index(m, grid)
        self.label = np.full(grid.shape, -1, dtype=np.int64)
        if not (idx > 0).any():
            return
        _, (ri, ci) = distance_transform_edt(idx == 0, return_indices=True)
        nb = idx[ri, ci] - 1
        X, Y = grid.centers()
        cx = np.array([b.footprint.centroid.x for b in m.buildings])[nb]
        cy = np.array([b.footprint.centroid.y for b in m.buildings])[nb]
        side = (np.round(np.arctan2(Y - cy, X - cx) / (math.pi / 2)).astype(int)) % 4
        self.label = np.where(reachable, nb * 4 + side, -1)

    def top(self, p: np.ndarray, k: int = 3, min_share: float = 0.05) -> list[tuple[str, float]]:
        """The ``k`` labelled places holding the most of ``p`` (each at least ``min_share``)."""
        ok = self.label >= 0
        if not ok.any():
            return []
        mass = np.bincount(self.label[ok], weights=p[ok], minlength=4 * len(self.m.buildings))
        order = np.argsort(-mass, kind="stable")[:k]
        out = []
        for i in order:
            if mass[i] < min_share and out:
                break
            b = self.m.buildings[int(i) // 4]
            out.append((f"{self.SIDES[int(i) % 4]} of {_name(b)}", float(mass[i])))
        return out


def _pct(v: float) -> str:
    return f"{100 * v:.0f} %" if v >= 0.01 or v == 0 else "under 1 %"


def _fact(o) -> str:
    return f"the {o.target} is {'not ' if o.negated else ''}{o.relation} {o.landmark}"


def answer(session, text: str, about=()) -> tuple[str, str]:
    """(topic, one or two plain sentences) answering the operator's question ``text``;
    ``about`` holds the facts the parser read in it (used for their place, never fused)."""
    about = list(about)
    if not about and hasattr(session, "ctx"):  # the parser read no place in it: the rule lexicon may
        from chatsearch.errors import ChatsearchError
        from chatsearch.parse.rules import RuleParser

        try:
            about = session.ctx.canonical_observations(RuleParser().parse(text, session.ctx))
        except ChatsearchError:
            about = []
    topic = topic_of(text, about)
    fn = {"position": _position, "heading": _heading, "time": _time, "seen": _seen, "belief": _belief,
          "told": _told}.get(topic)
    if fn is None:
        return "help", ("I can tell you where I am, where I am going and why, how long I have searched, whether "
                        "a place has been checked, where I think the " + session.target + " is, and what you told me.")
    return topic, fn(session, list(about))


def _position(s, about) -> str:
    x, y = s.robot_xy()
    here = f"I am {describe_point(s.world.map, x, y)}, at ({x:.0f}, {y:.0f}) m."
    if about:
        import shapely

        o = about[0]
        try:
            b = s.world.map.building(o.landmark)
        except Exception:  # noqa: BLE001 - a place the map does not have: say where the robot is
            return here
        d = b.footprint.distance(shapely.Point(x, y))
        c = b.footprint.centroid
        near = d <= 25.0
        return (f"{'Yes' if near else 'No'}: I am {d:.0f} m from {o.landmark} (it lies to my "
                f"{compass(c.x - x, c.y - y)}). " + here)
    return here


def _heading(s, about) -> str:
    if s.found:
        return f"Nowhere: I have found the {s.target}."
    if s.goal is None:
        return "I have not picked a goal yet; I choose one when I move (/step or /run)."
    x, y = s.world.grid.cell_to_world(*s.goal)
    near = _mass_within(s, s.goal, 10.0)
    why = (f"it is where the most belief lies within reach ({_pct(near)} of it within 10 m of there)"
           if s.policy == "mass" else "it is the most likely cell of my belief")
    return (f"I am heading {describe_point(s.world.map, float(x), float(y))}, {len(s.path)} steps away, "
            f"because {why}.")


def _mass_within(s, cell, r_m: float) -> float:
    H, W = s.world.grid.shape
    rr, cc = np.ogrid[0:H, 0:W]
    disc = np.hypot(rr - cell[0], cc - cell[1]) * s.world.grid.cell <= r_m
    return float(s.belief.posterior[disc].sum())


def _time(s, about) -> str:
    seen = s.seen_step >= 0
    share = float((seen & s.world.reachable).sum() / max(1, s.world.reachable.sum()))
    fused = sum(1 for x in s.sentences if not x.reply)
    replies = len(s.sentences) - fused
    return (f"I have searched for {s.step} steps ({s.step} s at 1 m a step) and seen {_pct(share)} of the open "
            f"ground; I hold {fused} sentence(s) from you" + (f" and {replies} answer(s) to my questions" if replies
                                                              else "") + ".")


def _region(s, o) -> np.ndarray | None:
    try:
        return s.chooser().region(o.landmark, o.relation)
    except Exception:  # noqa: BLE001 - a place or relation the grounder cannot serve
        return None


def _seen(s, about) -> str:
    if not about:
        seen = s.seen_step >= 0
        share = float((seen & s.world.reachable).sum() / max(1, s.world.reachable.sum()))
        return (f"I have seen {_pct(share)} of the open ground in {s.step} steps; name a place "
                "(\"did you check behind building 4?\") and I will say how much of it.")
    o = about[0]
    R = _region(s, o)
    where = f"{o.relation} {o.landmark}"
    if R is None or not R.any():
        return f"I cannot tell where \"{where}\" is on this map."
    mine = (s.seen_step >= 0) & R
    cams = s.chooser().cams & R
    n = float(R.sum())
    share_me, share_cam, share_any = mine.sum() / n, cams.sum() / n, (mine | cams).sum() / n
    when = ""
    if mine.any():
        steps = s.seen_step[mine]
        last = int(steps.max())
        when = (f" (first at step {int(steps.min())}, last at step {last}, "
                f"{s.step - last} steps ago)")
    p = float(s.belief.posterior[R].sum())
    return (f"{_pct(share_any)} of the area {where} has been seen: I saw {_pct(share_me)} of it{when}, and the "
            f"cameras watch {_pct(share_cam)}. I give it {_pct(p)} of my belief now.")


def _belief(s, about) -> str:
    if about:
        o = about[0]
        R = _region(s, o)
        if R is not None and R.any():
            p = float(s.belief.posterior[R].sum())
            share = float(R.sum() / max(1, s.world.reachable.sum()))
            top = s.places().top(s.belief.posterior, k=1)
            best = f" My best guess is {top[0][0]} ({_pct(top[0][1])})." if top else ""
            return (f"I give \"{o.relation} {o.landmark}\" {_pct(p)} of my belief (it covers {_pct(share)} of the "
                    f"open ground).{best}")
    top = s.places().top(s.belief.posterior)
    if not top:
        return "I have no idea yet: my belief is flat."
    return "Most likely: " + "; ".join(f"{name}: {_pct(v)}" for name, v in top) + "."


def camera_fact(target: str, seen: bool) -> str:
    """The fact a reply about the cameras fuses, in words."""
    return f"the {target} is in {'a' if seen else 'no'} camera's view"


def camera_facts(x, target: str) -> list[str]:
    """What a fused reply said about the cameras (``x`` a fused sentence or a ``SayResult``)."""
    if getattr(x, "unseen", False):
        return [camera_fact(target, False)]
    return [camera_fact(target, True)] if getattr(x, "seen", False) else []


def sentence_facts(x, target: str) -> list[str]:
    """Everything a fused sentence or reply said: its observations, then what it said about the cameras."""
    return [str(o) for o in x.observations] + camera_facts(x, target)


def _told(s, about) -> str:
    if not s.sentences:
        return "You have not told me anything I could use yet."
    r, c = s.belief.map_estimate()
    parts, worst = [], None
    for x in s.sentences:
        v = float(x.raw[r, c])
        facts = "; ".join([_fact(o) for o in x.observations] + camera_facts(x, s.target))
        parts.append(f"\"{facts}\"")
        if worst is None or v < worst[0]:
            worst = (v, facts)
    x_, y_ = s.world.grid.cell_to_world(r, c)
    told = f"You told me {len(parts)} thing(s): " + ", ".join(parts) + "."
    return (told + f" I doubt \"{worst[1]}\" most: it gives only {worst[0]:.2f} where I think the {s.target} is "
            f"({describe_point(s.world.map, float(x_), float(y_))}).")
