"""The **simulated** human operator: watches the security cameras and types what they show.

One operator is one simulated annotator of the crowd population (``ground/crowd.py``), so it
chooses relations the way that person would judge them. Every ``interval`` steps it looks at the
feeds:

- a camera sees the target: it describes the target relative to a landmark near it
  (``CANDIDATES``: the 3 nearest buildings, the 2 nearest streets, the nearest intersection and
  the 2 nearest named places, those but the buildings within 60 m of the target), with a relation
  that applies to that landmark (``semantics.relations_for``) and that it would say holds there
  (its probability > 0.5). It first draws the landmark's kind by ``KIND_MIX`` (renormalised over
  the kinds it has something left to say about), then the report within that kind in proportion
  to p³;
- no camera sees it: it picks a camera and says where the target is *not*: a (landmark,
  relation) whose region (where it would say yes) lies at least 80 % inside that camera's view
  (the share it must see before it rules the whole region out), of a landmark whose geometry
  lies within the camera's range; the kind is drawn by ``KIND_MIX`` among the kinds that have
  such a report, then the one with the largest share in view.

``kinds`` restricts the landmarks it names (the experiment's ``--operator-kinds``); with
``("building",)`` it is the buildings-only operator of experiment version 9, draw for draw (no
kind is drawn when only one kind has something to say).

Landmarks are written as people write them: a street "on Annankatu" (relation at), "near
Annankatu", "north of Annankatu"; an intersection "at the corner of A and B", "near the corner of
A and B"; a place by its name ("next to Hesburger"; commas left out, or the parser reads
"Rautatientori, laituri 6" as two landmarks), or, when its id is "Name (category)" (the name is
another landmark's), as "the Name category" ("near the Kaivokatu bus stop").

It never repeats a report word for word (a repeated sentence would be fused as if it were new
evidence), so once it has said everything it can, it falls silent.

The observation is then written as text with a mix of phrasings (83 % subject-predicate, 17 %
existential, about 30 % passive), "is" contracted to "'s" about half the time, and a typo in
about a third of sentences; the text goes through the real parser, so parse errors count.

Asked a yes/no question by the robot ("Is the bag near building 7?", mode ``human-robot-ask``:
``Asker``), the **simulated** operator answers from the camera feeds with the same reliability
model as its reports: when a camera sees the target, "yes" if it would say the relation holds
there (its probability > 0.5), else "no"; when none does, "no" if the cameras together show at
least 80 % of the region where it would say yes (``MIN_VIEW_FRACTION``, as for a negative
report), else "not sure"; to "Does any camera show the bag?" (asked first) "yes" or "no", which it always
knows. It types the answer ``ANSWER_DELAY`` steps later, as a short reply
("yes", "nope", "not sure", ...) or, one time in five, as a full sentence (``render``); short
replies are resolved against the open question by ``chatsearch.agent.answers.short_reply`` (the
chat's code), full sentences go through the parser.
"""

from __future__ import annotations

import numpy as np
import shapely

from chatsearch.agent.answers import camera_fact, camera_reply, short_reply
from chatsearch.agent.questions import SCORES, QuestionChooser, seen_likelihood, unseen_likelihood
from chatsearch.errors import ChatsearchError, InvalidInput, KindNotSupported
from chatsearch.ground.semantics import relations_for
from chatsearch.lab.crowd import Annotator, population
from chatsearch.vocab import Observation
from chatsearch.world.types import LANDMARK_KINDS

SAY_RELATIONS = ("near", "next to", "by", "in front of", "behind", "across from", "north of", "south of",
                 "east of", "west of", "at", "around")
MIN_VIEW_FRACTION = 0.8  # a negative report needs this share of the relation's region in view
#: The share of reports naming each kind of landmark, when every kind has something to say (it is
#: renormalised over the kinds that do). A SIMULATION choice, set from the observation that people
#: describing where a vehicle or object is on a city map name streets and shops most of the time,
#: buildings less than half the time and street corners now and then; not measured on real operators.
KIND_MIX = {"building": 0.40, "street": 0.35, "intersection": 0.10, "place": 0.15}
#: kind -> (how many of the nearest landmarks a positive report considers, within how many metres
#: of the target; None: any distance)
CANDIDATES = {"building": (3, None), "street": (2, 60.0), "intersection": (1, 60.0), "place": (2, 60.0)}
PASSIVE_VERBS = ("left", "dropped", "spotted", "seen", "placed", "put")
ANSWER_DELAY = 3   # steps the simulated operator takes to answer a question
ASK_GAP = 5        # fewest steps between two questions of the robot
P_SENTENCE_REPLY = 0.2  # share of yes/no answers typed as a full sentence
SHORT_REPLIES = {"yes": ("yes", "Yes.", "yeah", "yep", "yes it is", "Correct"),
                 "no": ("no", "No.", "nope", "no, it isn't", "nah", "it's not"),
                 "unsure": ("not sure", "I can't tell", "no idea", "don't know", "Not sure, sorry", "I can't see")}


def render_reply(kind: str, obs: Observation | None, rng: np.random.Generator,
                 p_sentence: float = P_SENTENCE_REPLY) -> str:
    """An answer to "Is the bag <obs>?" as the operator might type it (``obs`` None: to "Does
    any camera show the bag?", always a short reply)."""
    if kind in ("yes", "no") and obs is not None and rng.random() < p_sentence:
        return render(obs if kind == "yes" else Observation(obs.target, obs.relation, obs.landmark, True), rng)
    opts = SHORT_REPLIES[kind]
    return opts[int(rng.integers(len(opts)))]


def _typo(word: str, rng) -> str:
    if len(word) < 4:
        return word
    k = int(rng.integers(1, len(word) - 1))
    kind = rng.integers(3)
    if kind == 0:
        return word[:k] + word[k + 1:]  # a dropped letter
    if kind == 1:
        return word[:k - 1] + word[k] + word[k - 1] + word[k + 1:]  # two letters swapped
    return word[:k] + word[k] + word[k:]  # a doubled letter


def landmark_phrase(relation: str, landmark_id: str, landmark=None) -> str:
    """"<relation> <landmark>" as people write it: a street "on Annankatu" for at, else "near
    Annankatu"; an intersection "at the corner of A and B"; a place by its name (commas left out),
    or "the Name category" when its id is "Name (category)"; a building (or ``landmark`` None)
    "near building 7"."""
    kind = getattr(landmark, "kind", "building")
    if kind == "street":
        return f"on {landmark.id}" if relation == "at" else f"{relation} {landmark.id}"
    if kind == "intersection":
        return f"{relation} the {landmark.id}"
    if kind == "place":  # without commas: "next to Rautatientori, laituri 6" reads as two landmarks
        name = " ".join(landmark.name.replace(",", " ").split())
        return f"{relation} {name}" if landmark.id == landmark.name else f"{relation} the {name} {landmark.category}"
    return f"{relation} {landmark_id}"


def render(obs: Observation, rng: np.random.Generator, p_typo: float = 0.325, landmark=None) -> str:
    """One observation as an operator might type it; ``landmark`` (the observation's ``Landmark``)
    says how to write a street, intersection or place (``landmark_phrase``). The same draws for
    every kind."""
    t, neg = obs.target, obs.negated
    ph = landmark_phrase(obs.relation, obs.landmark, landmark)
    u = rng.random()
    if u < 0.17:  # existential
        s = f"there is no {t} {ph}" if neg else f"there is a {t} {ph}"
    elif u < 0.17 + 0.30:  # passive
        verb = PASSIVE_VERBS[int(rng.integers(len(PASSIVE_VERBS)))]
        s = f"the {t} was not {verb} {ph}" if neg else f"the {t} was {verb} {ph}"
    else:
        s = f"the {t} is not {ph}" if neg else f"the {t} is {ph}"
        if neg and rng.random() < 0.3:
            s = f"i do not see the {t} {ph}"
    if rng.random() < 0.5:
        s = s.replace(f"{t} is ", f"{t}'s ").replace("there is ", "there's ")
    if rng.random() < p_typo:
        words = s.split()
        cand = [i for i, w in enumerate(words) if len(w) >= 4 and w.isalpha() and w not in (t,)]
        if cand:
            i = cand[int(rng.integers(len(cand)))]
            words[i] = _typo(words[i], rng)
            s = " ".join(words)
    if rng.random() < 0.3:
        s = s[0].upper() + s[1:]
    return s


class SimulatedOperator:
    """The SIMULATED operator: says one sentence every ``interval`` steps about what the cameras
    show (module docstring), naming landmarks of ``kinds`` only (default every kind)."""

    def __init__(self, annotator: Annotator, rng: np.random.Generator, interval: int = 30, target: str = "bag",
                 cache: dict | None = None, reply_rng: np.random.Generator | None = None,
                 kinds: tuple[str, ...] = LANDMARK_KINDS):
        """``cache`` may be shared between operators (keys name the annotator, the map and the
        landmark's kind and id); ``reply_rng`` draws the wording of answers apart from ``rng``, so
        asking never changes what the operator reports on its own."""
        self.a, self.rng, self.interval, self.target = annotator, rng, interval, target
        self.kinds = operator_kinds(kinds)
        self.reply_rng = reply_rng if reply_rng is not None else np.random.default_rng(0)
        self._yes: dict = {} if cache is None else cache
        self.said: set[Observation] = set()  # a person does not repeat a report word for word
        self.reports = {k: 0 for k in self.kinds}  # reports made, per kind of landmark

    @classmethod
    def sample(cls, seed: int, **kw) -> "SimulatedOperator":
        rng = np.random.default_rng([seed, 77])
        pool = population()
        kw.setdefault("reply_rng", np.random.default_rng([seed, 78]))
        return cls(pool[int(rng.integers(len(pool)))], rng, **kw)

    def _p(self, world, lm, x, y, rel):
        return self.a.judge(rel, world.map, lm, x, y)

    def _positive(self, world, kind: str) -> list:
        """[(observation, p³)] for the ``CANDIDATES`` of ``kind`` near the (static) target."""
        key = ("positive", self.a.worker, id(world), kind)  # the target is static: what holds there is fixed
        if key not in self._yes:
            tx, ty = world.scenario.target
            lms = world.map.landmarks(kind)
            n, within = CANDIDATES[kind]
            d = [shapely.distance(lm.geometry, shapely.Point(tx, ty)) for lm in lms]
            found = []
            for i in np.argsort(d)[:n]:
                lm = lms[int(i)]
                if within is not None and d[int(i)] > within:
                    continue
                ok = relations_for(world.map, lm)
                for rel in SAY_RELATIONS:
                    if rel not in ok:
                        continue
                    p = float(self._p(world, lm, np.array([tx]), np.array([ty]), rel)[0])
                    if p > 0.5:
                        found.append((Observation(self.target, rel, lm.id), p ** 3))
            self._yes[key] = found
        return self._yes[key]

    def _kind(self, kinds: list[str]) -> str:
        """One of ``kinds`` by ``KIND_MIX`` (renormalised); no draw when there is one."""
        if len(kinds) == 1:
            return kinds[0]
        w = np.array([KIND_MIX[k] for k in kinds])
        return kinds[int(self.rng.choice(len(kinds), p=w / w.sum()))]

    def _region(self, world, lm, rel):
        """Where this annotator would say yes for (``rel``, ``lm``) at the ``_samples`` points."""
        key = (self.a.worker, id(world), lm.kind, lm.id, rel)  # on this map
        if key not in self._yes:
            x, y = self._samples(world)[2:]
            self._yes[key] = self._p(world, lm, x, y, rel) > 0.5
        return self._yes[key]

    def observe(self, world, step: int) -> Observation | None:
        """What the operator would report now, or None (silent this step / nothing to say)."""
        if step % self.interval:
            return None
        tr, tc = world.target_cell
        seeing = [k for k, v in enumerate(world.camera_views) if v[tr, tc]]
        if seeing:
            by_kind = {}
            for kind in self.kinds:
                left = [(o, w) for o, w in self._positive(world, kind) if o not in self.said]
                if left:
                    by_kind[kind] = left
            if not by_kind:
                return None
            kind = self._kind(list(by_kind))
            options = by_kind[kind]
            w = np.array([w for _, w in options])
            return self._say(options[int(self.rng.choice(len(options), p=w / w.sum()))][0], kind)
        k = int(self.rng.integers(len(world.camera_views))) if world.camera_views else None
        if k is None:
            return None
        view = world.camera_views[k] & world.reachable
        if not view.any():
            return None
        rows, cols, x, y = self._samples(world)
        in_view = view[rows, cols]
        cam = world.scenario.cameras[k]
        best = {}
        for kind in self.kinds:
            for lm in world.map.landmarks(kind):
                if lm.geometry.distance(shapely.Point(cam.x, cam.y)) >= cam.range_m:
                    continue
                ok = relations_for(world.map, lm)
                for rel in SAY_RELATIONS:
                    if rel not in ok:
                        continue
                    yes = self._region(world, lm, rel)
                    if yes.sum() < 9:  # under about 80 m²: too small a region to rule out
                        continue
                    frac = float((yes & in_view).sum() / yes.sum())
                    obs = Observation(self.target, rel, lm.id, negated=True)
                    if frac >= MIN_VIEW_FRACTION and obs not in self.said and (kind not in best or frac > best[kind][0]):
                        best[kind] = (frac, obs)
        if not best:
            return None
        kind = self._kind(list(best))
        return self._say(best[kind][1], kind)

    def _say(self, obs: Observation, kind: str) -> Observation:
        self.said.add(obs)
        self.reports[kind] += 1
        return obs

    def _samples(self, world):
        """Every third reachable cell each way (enough to judge overlap): rows, cols, x, y."""
        key = ("samples", id(world))
        if key not in self._yes:
            rows, cols = np.nonzero(world.reachable)
            keep = (rows % 3 == 0) & (cols % 3 == 0)
            rows, cols = rows[keep], cols[keep]
            x, y = world.grid.cell_to_world(rows, cols)
            self._yes[key] = (rows, cols, x, y)
        return self._yes[key]

    def answer(self, world, obs: Observation | None) -> str:
        """"yes", "no" or "unsure": the answer to "Is the target <obs>?" (module docstring), about
        a landmark of any kind; ``obs`` None: to "Does any camera show the target?", which it
        always knows. A landmark it cannot find on the map, or a relation that means nothing for
        it, gets "unsure"."""
        if obs is None:
            tr, tc = world.target_cell
            return "yes" if any(v[tr, tc] for v in world.camera_views) else "no"
        try:
            lm = world.map.landmark(obs.landmark)
        except ChatsearchError:  # a place the operator cannot find on the map (or several of that name)
            return "unsure"
        if obs.relation not in relations_for(world.map, lm):
            return "unsure"
        tr, tc = world.target_cell
        if any(v[tr, tc] for v in world.camera_views):
            tx, ty = world.scenario.target
            p = float(self._p(world, lm, np.array([tx]), np.array([ty]), obs.relation)[0])
            return "yes" if p > 0.5 else "no"
        rows, cols, x, y = self._samples(world)
        yes = self._region(world, lm, obs.relation)
        if yes.sum() < 9:
            return "unsure"
        ckey = ("cameras", id(world))
        if ckey not in self._yes:
            seen = np.zeros(world.grid.shape, bool)
            for v in world.camera_views:
                seen |= v
            self._yes[ckey] = seen[rows, cols]
        frac = float((yes & self._yes[ckey]).sum() / yes.sum())
        return "no" if frac >= MIN_VIEW_FRACTION else "unsure"


def operator_kinds(kinds) -> tuple[str, ...]:
    """``kinds`` checked (``InvalidInput`` naming the bad one) and put in ``LANDMARK_KINDS``
    order, without repeats."""
    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in LANDMARK_KINDS]
    use = f"use a comma-separated list of {', '.join(LANDMARK_KINDS)}"
    if bad:
        raise InvalidInput(f"--operator-kinds {','.join(kinds)}: unknown kind {bad[0]!r}; {use}")
    if not kinds:
        raise InvalidInput(f"--operator-kinds: give at least one kind; {use}")
    return tuple(k for k in LANDMARK_KINDS if k in kinds)


class Speaker:
    """Operator -> text -> parser -> grounder: the ``speak`` callback of ``run_episode``.
    Keeps the transcript and counts sentences the parser got wrong or could not parse
    (``parse_errors``), the operator's reports per kind of landmark (``reports``) and the
    observations the grounder refused (``refused``: a grounder that takes buildings only, given a
    street, intersection or place, ``KindNotSupported``): those are not fused."""

    def __init__(self, operator: SimulatedOperator, parser, grounder):
        from chatsearch.parse.base import ParseContext

        self.op, self.parser, self.grounder = operator, parser, grounder
        self.ctx = None
        self.transcript: list[str] = []
        self.parse_errors = 0
        self.refused = 0      # observations the grounder would not take (their kind)
        self.ungrounded = 0   # (mis)parsed observations the grounder could not ground otherwise
        self._ParseContext = ParseContext

    @property
    def reports(self) -> dict[str, int]:
        """The operator's reports so far, per kind of landmark."""
        return dict(self.op.reports)

    def next_turn(self, step: int) -> int:
        """The first step at or after ``step`` at which the operator may speak."""
        k = self.op.interval
        return -(-step // k) * k

    def __call__(self, world, step, belief) -> list:
        from chatsearch.ground.base import observation_likelihood

        truth = self.op.observe(world, step)
        if truth is None:
            return []
        if self.ctx is None:  # every name of every kind, as the chat offers the parser
            self.ctx = self._ParseContext.from_map(world.map, (self.op.target,))
        text = render(truth, self.op.rng, landmark=world.map.landmark(truth.landmark))
        self.transcript.append(text)
        try:
            parsed = self.parser.parse(text, self.ctx)
        except ChatsearchError:
            self.parse_errors += 1
            return []
        if self.ctx.canonical_observations(parsed) != [truth]:
            self.parse_errors += 1
        out = []
        for o in self.ctx.canonical_observations(parsed):
            try:
                out.append(observation_likelihood(self.grounder, o, world.map, world.grid))
            except KindNotSupported:
                self.refused += 1
            except ChatsearchError:  # e.g. a misread relation that means nothing for the landmark
                self.ungrounded += 1
        return out


class Asker:
    """The robot's questions and the **simulated** operator's answers: the ``ask`` callback of
    ``run_episode`` (mode ``human-robot-ask``). The robot asks the question its
    ``QuestionChooser`` scores highest when that score reaches the threshold (at most one open,
    at least ``gap`` steps apart, never the same twice); the operator answers ``delay`` steps
    later; the answer is read as the chat reads it and its likelihoods are fused. Keeps the
    dialogue (``dialogue``) and counts the replies (``replies``) and parse errors."""

    def __init__(self, operator: SimulatedOperator, parser, grounder, chooser_grounder=None, *, score: str = "steps",
                 threshold: float | None = None, gap: int = ASK_GAP, delay: int = ANSWER_DELAY,
                 epsilon: float = 0.05, cameras: str = "first"):
        if score not in SCORES:
            raise ValueError(f"score must be one of {', '.join(SCORES)}")
        self.op, self.parser, self.grounder = operator, parser, grounder
        self.chooser_grounder = chooser_grounder or grounder
        self.score, self.threshold, self.gap, self.delay, self.epsilon = score, threshold, gap, delay, epsilon
        self.cameras = cameras  # when the cameras question is asked (questions.CAMERA_MODES)
        self.open = None
        self.due = 0
        self.next_ask = 0
        self.asked: list[Observation | None] = []  # None: the cameras question
        self.dialogue: list[dict] = []
        self.replies = {"yes": 0, "no": 0, "unsure": 0, "sentence": 0}
        self.camera_replies = {"yes": 0, "no": 0, "unsure": 0}  # of these, to "Does any camera show it?"
        self.parse_errors = 0
        self._chooser = None
        self.ctx = None

    def chooser(self, world) -> QuestionChooser:
        if self._chooser is None or self._chooser.m is not world.map:
            self._chooser = QuestionChooser(world.map, world.grid, world.reachable, self.chooser_grounder,
                                            target=self.op.target, camera_views=world.camera_views,
                                            epsilon=self.epsilon, score=self.score, threshold=self.threshold,
                                            cameras=self.cameras)
        return self._chooser

    def __call__(self, world, step: int, belief, cell) -> list:
        out = []
        if self.open is not None and step >= self.due:
            out = self._answer(world, step)
        if self.open is None and step >= self.next_ask:
            q = self.chooser(world).choose(belief.posterior, cell, self.asked, step)
            if q is not None:
                self.open, self.due, self.next_ask = q, step + self.delay, step + self.gap
                self.asked.append(q.observation)
        return out

    def _answer(self, world, step: int) -> list:
        from chatsearch.errors import ChatsearchError
        from chatsearch.ground.base import observation_likelihood
        from chatsearch.parse.base import ParseContext

        q, self.open = self.open, None
        if self.ctx is None:
            self.ctx = ParseContext.from_map(world.map, (self.op.target,), kinds=("building",))
        o = q.observation
        kind = self.op.answer(world, o)
        truth = [] if kind == "unsure" or o is None else [
            o if kind == "yes" else Observation(o.target, o.relation, o.landmark, True)]
        text = render_reply(kind, o, self.op.reply_rng)
        short = camera_reply(text) if o is None else short_reply(text)
        obs: list[Observation] = []
        chooser = self.chooser(world)
        if o is None:  # the cameras question: a short reply, read as the chat reads it
            reply = short[0] if short is not None else "unsure"
            self.replies[reply] += 1
            self.camera_replies[reply] += 1
            out, fused = [], []
            if reply in ("yes", "no") and not chooser.unseen_fused:
                f = seen_likelihood if reply == "yes" else unseen_likelihood
                out = [f(world.camera_views, world.grid.shape)]
                fused = [camera_fact(self.op.target, reply == "yes")]
                chooser.unseen_fused = True  # what the cameras show is known: a "not sure" fuses nothing more
            if reply != kind:
                self.parse_errors += 1
            self.dialogue.append({"step": q.step, "answered": step, "question": q.text, "gain": round(q.gain, 4),
                                  "answer": text, "reply": reply, "fused": fused})
            return out
        if short is not None:  # resolved against the open question, as the chat does
            reply, rest = short
            obs = [] if reply == "unsure" else [o if reply == "yes" else Observation(o.target, o.relation, o.landmark, True)]
            self.replies[reply] += 1
        else:  # a full sentence: the parser reads it, as any sentence
            self.replies["sentence"] += 1
            try:
                obs = self.ctx.canonical_observations(self.parser.parse(text, self.ctx))
            except ChatsearchError:
                obs = []
        if obs != truth:
            self.parse_errors += 1
        self.op.said.update(truth)  # what it answered, it does not report again on its own
        out = [observation_likelihood(self.grounder, x, world.map, world.grid) for x in obs]
        fused = [str(x) for x in obs]
        if short is not None and short[0] == "unsure" and not chooser.unseen_fused:
            out.append(unseen_likelihood(world.camera_views, world.grid.shape))  # (questions.py docstring)
            chooser.unseen_fused = True
            fused.append(camera_fact(o.target, False))
        self.dialogue.append({"step": q.step, "answered": step, "question": q.text, "gain": round(q.gain, 4),
                              "answer": text, "reply": short[0] if short else "sentence", "fused": fused})
        return out
