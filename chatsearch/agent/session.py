"""An interactive search: the operator's sentences and the robot's steps, logged and replayable.

``SearchSession`` is the state behind ``chatsearch chat`` and ``chatsearch demo``: one scenario
(``World``: the truth), the robot's belief, its position and plan, and the log. It never prints.

- ``say(text)``: parse -> ground -> fuse (``SayResult`` says what was understood, or why
  nothing was fused: an unknown landmark, no location information, a contradiction).
- ``steps(n)``: the robot senses (a detector reading drawn with a generator seeded by
  ``(seed, step)``, so a replay draws the same readings), fuses, plans and moves one cell per
  step; it stops when the target comes into view.
- ``undo()`` drops the last fused sentence and recomputes the belief from what is left:
  ``posterior ∝ free · Π detections · Π sentences`` (kept as sums of logs, so recomputing is
  one pass, and equal to the sequential updates up to rounding).
- The conversation (``docs/conversation.md``): a question the operator asks is answered
  (``SayResult.answer``, worded by ``agent/answers.py`` from the belief, map and record) and
  never fused; with ``ask="auto"`` ``maybe_ask()`` poses the yes/no question worth most
  (``agent/questions.py``), at most one open at a time; a short reply ("yes", "no", "not sure")
  is fused as the question's observation, its negation, or nothing (``/undo`` takes it back); to
  the first question, "Does any camera show the bag?", as "in a camera's view" or "in none".
- The log (JSONL, one record a line, flushed as written): a ``session`` header, then
  ``sentence``, ``step``, ``undo``, ``reset``, ``question`` (the robot asked), ``reply`` (the
  operator's reply to it, with what was fused) and ``answer`` (the robot's answer to the
  operator's question) records. ``SearchSession.resume`` replays one to the same belief and
  position (sentences and replies are re-grounded from their logged facts, never re-parsed) and
  keeps appending to it. Version 2 logs; version 1 logs (before the conversation) still read.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from chatsearch.errors import ChatsearchError
from chatsearch.fusion.belief import Belief, ZeroEvidence, human_likelihood, normalize
from chatsearch.fusion.detector import Detector
from chatsearch.sim.episode import GOAL_EVERY, POLICIES, STEP_LIMIT, World, needs_replan, next_goal
from chatsearch.sim.scenario import Scenario
from chatsearch.vocab import Observation

LOG_VERSION = 3
READS_VERSIONS = (1, 2, 3)  # 1: without question / reply / answer records; 2: without the cameras question
ASK_MODES = ("auto", "never")
QUESTION_TTL = 30  # robot steps after which an unanswered question lapses (the operator ignored it)
REPLIES = ("yes", "no", "unsure", "sentence", "ignored")


class LogError(ChatsearchError):
    """A session log that cannot be written, or read back on resume (names the line)."""


class Cancelled(Exception):
    """The operator cancelled the sentence in progress (``SearchSession.should_cancel``):
    nothing was fused or logged, the session is as it was before the sentence."""


@dataclass
class SayResult:
    text: str
    observations: list[Observation] = field(default_factory=list)
    fused: bool = False
    error: str | None = None  # why nothing was fused
    seconds: float = 0.0      # parse + ground + fuse
    kind: str = "observation"  # observation | question | command | correction | other
    notes: list[str] = field(default_factory=list)  # what was not used (places off the map, which one?)
    replaces_last: bool = False  # a correction: the last fused sentence is taken back first
    utterance: object = None     # the parser's whole answer (parse.utterance.Utterance), when it gives one
    about: list[Observation] = field(default_factory=list)  # what a question is about (never fused)
    answer: str | None = None    # the robot's answer to a question
    topic: str | None = None     # what that answer is about (agent/answers.py TOPICS)
    reply: str | None = None     # yes | no | unsure: a short reply to the robot's open question
    question: object = None      # that question (agent/questions.Question)
    unseen: bool = False         # a first "not sure", or "no" to the cameras question: "the target is in no camera's view"
    seen: bool = False           # "yes" to the cameras question: fused as "the target is in a camera's view"


class SessionLog:
    """Appends JSON records to ``path``, one a line, flushed at once."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            _drop_torn_tail(self.path)
            self._f = open(self.path, "a", encoding="utf-8")
        except OSError as e:
            raise LogError(f"cannot write the session log {self.path}: {e.strerror or e}; "
                           "pass --log with a writable path") from None

    def write(self, rec: dict) -> None:
        try:
            self._f.write(json.dumps(rec) + "\n")
            self._f.flush()
        except OSError as e:
            raise LogError(f"cannot write the session log {self.path}: {e.strerror or e}") from None

    def close(self) -> None:
        self._f.close()


def _drop_torn_tail(path: Path) -> None:
    """A process killed while writing a record leaves a last line without its newline: cut it
    off before appending, so the next record starts on a line of its own."""
    try:
        with open(path, "rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)
    except FileNotFoundError:
        pass


RECORD_TYPES = ("session", "sentence", "step", "undo", "reset", "question", "reply", "answer")


def read_log(path: str | Path) -> tuple[dict, list[dict]]:
    """(header, records) of a session log; ``LogError`` names the first bad line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        if lines and not text.endswith("\n"):
            try:
                json.loads(lines[-1])
            except json.JSONDecodeError:  # torn by a crash while it was being written: never complete
                lines.pop()
    except FileNotFoundError:
        raise LogError(f"no session log {path}; give the file a chat session wrote (--log)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise LogError(f"cannot read the session log {path}: {e}") from None
    recs = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as e:
            raise LogError(f"{path} line {n} is not JSON ({e.msg}); remove that line (and any after it) "
                           "to resume from the part before") from None
        if not isinstance(rec, dict) or rec.get("type") not in RECORD_TYPES:
            raise LogError(f"{path} line {n}: not a session record (type must be one of "
                           f"{', '.join(RECORD_TYPES)})")
        try:
            _check_record(rec, first=not recs)
        except (KeyError, TypeError, ValueError, OverflowError) as e:
            raise LogError(f"{path} line {n}: malformed {rec['type']} record ({e})") from None
        recs.append(rec)
    if not recs:
        raise LogError(f"{path} is empty; it is not a session log")
    return recs[0], recs[1:]


def _want(value, kind, what: str):
    ok = isinstance(value, kind) and not isinstance(value, bool) if kind in (int, float, (int, float)) \
        else isinstance(value, kind)
    if not ok or (isinstance(value, float) and not np.isfinite(value)):
        raise ValueError(f"{what} must be {getattr(kind, '__name__', 'a number')}, got {value!r}")
    return value


def _check_record(rec: dict, first: bool) -> None:
    if first != (rec["type"] == "session"):
        raise ValueError("a log starts with one session record" if first else "a second session header")
    if rec["type"] == "session":
        if rec.get("version") not in READS_VERSIONS:
            raise ValueError(f"log version {rec.get('version')!r}, this chatsearch reads "
                             + " and ".join(str(v) for v in READS_VERSIONS))
        if rec.get("ask", "never") not in ASK_MODES:
            raise ValueError(f"ask {rec.get('ask')!r} is not one of {', '.join(ASK_MODES)}")
        Scenario.from_dict(rec["scenario"])
        eps = _want(rec["epsilon"], (int, float), "epsilon")
        if not 0.0 <= eps <= 1.0:
            raise ValueError(f"epsilon {eps} outside [0, 1]")
        if rec["policy"] not in POLICIES:
            raise ValueError(f"policy {rec['policy']!r} is not one of {', '.join(POLICIES)}")
        if _want(rec["seed"], int, "seed") < 0:
            raise ValueError("seed must be 0 or more")
    elif rec["type"] == "sentence":
        _want(rec["text"], str, "text")
        _want(rec["fused"], bool, "fused")
        [Observation.from_dict(o) for o in _want(rec["observations"], list, "observations")]
    elif rec["type"] == "question":
        from chatsearch.agent.questions import Question

        q = _want(rec["question"], dict, "question")
        _want(q["gain"], (int, float), "gain"), _want(q["step"], int, "step")
        Question.from_dict(q)
    elif rec["type"] == "reply":
        _want(rec["text"], str, "text"), _want(rec["fused"], bool, "fused")
        if rec["reply"] not in REPLIES:
            raise ValueError(f"reply {rec['reply']!r} is not one of {', '.join(REPLIES)}")
        [Observation.from_dict(o) for o in _want(rec["observations"], list, "observations")]
        for key in ("seen", "unseen"):
            if key in rec:
                _want(rec[key], bool, key)
        if rec.get("seen") and rec.get("unseen"):
            raise ValueError("a reply is seen or unseen, not both")
    elif rec["type"] == "answer":
        _want(rec["question"], str, "question"), _want(rec["text"], str, "text"), _want(rec["topic"], str, "topic")
    elif rec["type"] == "step":
        _want(rec["step"], int, "step"), _want(rec["detected"], bool, "detected")
        for key in ("cell", "to"):
            r, c = _want(rec[key], list, key)
            _want(r, int, key), _want(c, int, key)


@dataclass
class _Sentence:
    text: str
    observations: list[Observation]
    log_l: np.ndarray  # log of the epsilon-mixed joint likelihood
    raw: np.ndarray    # the grounder's joint likelihood (negation applied), float32, for /why and answers
    reply: bool = False  # a reply to the robot's question, not a sentence of the operator's own
    unseen: bool = False  # a "not sure": the target is in no camera's view (questions.py)
    seen: bool = False    # "yes" to the cameras question: the target is in a camera's view


class SearchSession:
    """One interactive search (see the module docstring)."""

    def __init__(self, scenario: Scenario, parser, grounder, *, epsilon: float = 0.05, policy: str = "mass",
                 seed: int = 0, target: str = "bag", detector: Detector = Detector(),
                 log: SessionLog | None = None, world: World | None = None, ask: str = "never",
                 ask_score: str = "steps", ask_threshold: float | None = None):
        from chatsearch.parse.base import ParseContext

        if policy not in POLICIES:
            raise ChatsearchError(f"unknown policy {policy!r}; use one of {', '.join(POLICIES)}")
        self.scenario, self.parser, self.grounder = scenario, parser, grounder
        if ask not in ASK_MODES:
            raise ChatsearchError(f"--ask {ask}: use one of {', '.join(ASK_MODES)}")
        self.epsilon, self.policy, self.seed, self.target = epsilon, policy, seed, target
        self.ask, self.ask_score, self.ask_threshold = ask, ask_score, ask_threshold
        self._chooser = None
        self._places = None
        self._expert = None  # the expert that grounds the kinds of landmark the session's grounder does not take
        self._refused: set[str] = set()  # kinds the session's grounder refused (KindNotSupported)
        self.world = world or World(scenario, detector)
        self.ctx = ParseContext.from_map(self.world.map, (target,))
        self.log = log
        self.should_cancel = None  # a callable: True when the sentence in progress is to be dropped
        self._clear()

    # -- state ---------------------------------------------------------------------------
    def _clear(self) -> None:
        self.belief = Belief(self.world.reachable)
        self.cell = self.world.start_cell()
        self.path: list[tuple[int, int]] = []
        self.goal: tuple[int, int] | None = None
        self.step = 0
        self.found = False
        self.sentences: list[_Sentence] = []
        self.said = 0  # sentences typed (fused or not)
        self.last: SayResult | None = None
        self._log_det = np.zeros(self.world.grid.shape)
        self._goal_step = -GOAL_EVERY
        self._replan = True
        self.seen_step = np.full(self.world.grid.shape, -1, dtype=np.int64)  # the last step the robot saw a cell
        self.seen_first = np.full(self.world.grid.shape, -1, dtype=np.int64)
        self.open_question = None  # agent.questions.Question: at most one at a time
        self.asked: list[Observation | None] = []  # every question asked (never twice; None: the cameras question)

    def header(self) -> dict:
        return {"type": "session", "version": LOG_VERSION, "scenario": self.scenario.to_dict(),
                "epsilon": self.epsilon, "policy": self.policy, "seed": self.seed, "target": self.target,
                "parser": getattr(self.parser, "name", "?"), "grounder": getattr(self.grounder, "name", "?"),
                "ask": self.ask,
                "started": time.strftime("%Y-%m-%dT%H:%M:%S")}

    def _write(self, rec: dict) -> None:
        if self.log is not None:
            self.log.write(rec)

    def cameras_seeing_target(self) -> list[int]:
        """Camera numbers (1-based) whose view contains the target."""
        tr, tc = self.world.target_cell
        return [k + 1 for k, v in enumerate(self.world.camera_views) if v[tr, tc]]

    def map_estimate(self) -> tuple[float, float]:
        r, c = self.belief.map_estimate()
        x, y = self.world.grid.cell_to_world(r, c)
        return float(x), float(y)

    def robot_xy(self) -> tuple[float, float]:
        x, y = self.world.grid.cell_to_world(*self.cell)
        return float(x), float(y)

    def warm_up(self) -> float:
        """Ground and parse one throw-away observation so the first sentence does not pay for
        loading the grounder (weights, first forward pass) or the parser's prompt; returns the
        seconds it took. Nothing is fused or logged."""
        from chatsearch.ground.base import observation_likelihood

        t0 = time.perf_counter()
        if not self.world.map.buildings:
            return 0.0
        b = self.world.map.buildings[0]
        observation_likelihood(self.grounder, Observation(self.target, "near", b.id), self.world.map, self.world.grid)
        self.parser.parse(f"the {self.target} is near {b.id}", self.ctx)  # an LLM parser fills its prompt cache
        if self.ask == "auto":
            self.chooser().warm_up()  # every candidate question grounded once: choosing is then fast
        return time.perf_counter() - t0

    # -- the operator ----------------------------------------------------------------------
    def say(self, text: str) -> SayResult:
        """Parse, ground and fuse one sentence; nothing is fused when anything fails. A question
        is answered (``answer``); a short reply to the robot's open question is fused as its
        observation (yes), its negation (no) or nothing (not sure)."""
        return self.fuse(self.interpret(text))

    # -- the conversation ----------------------------------------------------------------
    def chooser(self):
        """The question chooser of this world (``agent/questions.py``); it grounds with the
        fitted expert when it loads (fast), else with the session's grounder."""
        if self._chooser is None:
            from chatsearch.agent.questions import QuestionChooser

            g = self.grounder
            if getattr(g, "name", "") != "expert":
                try:
                    from chatsearch.ground.expert import ExpertGrounder

                    g = ExpertGrounder.load()
                except ChatsearchError:
                    pass
            self._chooser = QuestionChooser(self.world.map, self.world.grid, self.world.reachable, g,
                                            target=self.target, camera_views=self.world.camera_views,
                                            epsilon=self.epsilon, score=self.ask_score, threshold=self.ask_threshold)
        return self._chooser

    def places(self):
        if self._places is None:
            from chatsearch.agent.answers import Places

            self._places = Places(self.world.map, self.world.grid, self.world.reachable)
        return self._places

    def maybe_ask(self, force: bool = False):
        """Pose the question worth most now (``ask="auto"``, none open, not found), log it and
        return it; None when none is worth asking."""
        if self.open_question is not None or self.found or self.step >= STEP_LIMIT:
            return None
        if self.ask != "auto" and not force:
            return None
        ch = self.chooser()
        ch.unseen_fused = self.cameras_told()
        q = ch.choose(self.belief.posterior, self.cell, self.asked, self.step, force=force)
        if q is not None:
            self.open_question = q
            self.asked.append(q.observation)
            self._write({"type": "question", "question": q.to_dict()})
        return q

    def cameras_told(self) -> bool:
        """Whether a fused reply already says if a camera shows the target (a first "not sure",
        or an answer to the cameras question): a later "not sure" then fuses nothing."""
        return any(x.unseen or x.seen for x in self.sentences)

    def _close_question(self, reply: str, text: str = "", obs=(), fused: bool = False, error=None,
                        unseen: bool = False, seen: bool = False) -> None:
        q, self.open_question = self.open_question, None
        self._write({"type": "reply", "text": text, "reply": reply, "question": q.text if q else "",
                     "observations": [o.to_dict() for o in obs], "fused": fused, "error": error,
                     **({"unseen": True} if unseen else {}), **({"seen": True} if seen else {})})

    def interpret(self, text: str) -> SayResult:
        """Parse only (nothing changes yet): the observations, or why there are none. A question,
        command or remark is never fused; a correction replaces the last fused sentence."""
        from dataclasses import replace

        from chatsearch.agent.answers import camera_reply, looks_like_question, short_reply

        t0 = time.perf_counter()
        res = SayResult(text)
        q = self.open_question
        short = None if q is None else camera_reply(text) if q.observation is None else short_reply(text)
        if short is not None:  # resolved against the open question here, never by the parser
            kind, rest = short
            res.kind, res.reply, res.question = "reply", kind, q
            o = q.observation
            if o is None:  # "Does any camera show the bag?"
                res.seen = kind == "yes" and not self.cameras_told()
                res.unseen = kind == "no" and not self.cameras_told()
            else:
                res.observations = [] if kind == "unsure" else [o if kind == "yes" else
                                                                Observation(o.target, o.relation, o.landmark, True)]
                res.unseen = kind == "unsure" and not self.cameras_told()
            if rest:  # "no, it's behind 4": the rest is read as a sentence too
                more = self.interpret_plain(rest)
                if more.kind == "observation":
                    res.observations += [x for x in more.observations if x not in res.observations]
                res.notes += [n for n in more.notes if "nothing fused" not in n]
            res.seconds = time.perf_counter() - t0
            return res
        prev = self.sentences[-1].observations if self.sentences else []
        try:
            if not hasattr(self.parser, "parse_utterance") and looks_like_question(text):
                res.kind = "question"  # a parser without utterance kinds: a question is never fused
                res.notes = ["that is a question, not a report: nothing fused"]
                try:
                    res.about = self.ctx.canonical_observations(self.parser.parse(text, self.ctx))
                except ChatsearchError:
                    res.about = []
                obs = []
            elif hasattr(self.parser, "parse_utterance"):
                ctx = replace(self.ctx, last_landmark=prev[-1].landmark if prev else None, before=tuple(prev))
                u = self.parser.parse_utterance(text, ctx)
                res.utterance, res.kind, res.notes = u, u.kind, u.notes()
                res.about = self.ctx.canonical_observations(u.about)
                obs = u.fusable(prev)
                res.replaces_last = u.kind == "correction" and bool(self.sentences) and (u.retract or (
                    (bool(u.corrections) or u.swap) and obs != prev))
                if u.kind == "correction" and not res.replaces_last:
                    obs = []  # nothing it said could be used: the line before stands
            else:
                obs = self.parser.parse(text, self.ctx)
            res.observations = self.ctx.canonical_observations(obs)
        except ChatsearchError as e:
            res.error = str(e)
        else:
            if res.kind == "correction" and not self.sentences:
                res.error = "nothing to correct yet" if not res.observations else None
            if not res.observations and not res.replaces_last and res.error is None:
                res.error = "; ".join(res.notes) or "no location information in that sentence; nothing fused"
        res.seconds = time.perf_counter() - t0
        return res

    def interpret_plain(self, text: str) -> SayResult:
        """``interpret`` ignoring any open question."""
        q, self.open_question = self.open_question, None
        try:
            return self.interpret(text)
        finally:
            self.open_question = q

    def fuse(self, res: SayResult) -> SayResult:
        """Ground and fuse what ``interpret`` understood (unless it failed); log the sentence."""
        t0 = time.perf_counter()
        if res.kind == "reply":
            return self._fuse_reply(res, t0)
        self.said += 1
        if res.error is None:
            try:
                self._fuse_sentence(res)
            except Cancelled:
                self.said -= 1
                raise
        self.last = res
        self._write({"type": "sentence", "text": res.text, "observations": [o.to_dict() for o in res.observations],
                     "fused": res.fused and bool(res.observations), "error": res.error, "kind": res.kind,
                     **({"notes": res.notes} if res.notes else {})})
        if res.kind == "question":
            from chatsearch.agent.answers import answer

            res.topic, res.answer = answer(self, res.text, res.about)
            self._write({"type": "answer", "question": res.text, "topic": res.topic, "text": res.answer})
        elif res.kind in ("observation", "correction") and self.open_question is not None and res.fused:
            self._close_question("sentence", res.text)  # answered in a sentence of its own (fused above)
        res.seconds += time.perf_counter() - t0
        return res

    def _fuse_sentence(self, res: SayResult) -> None:
        """Fuse ``res``'s observations (a correction first takes the last sentence back)."""
        try:
            if res.replaces_last:  # take the corrected sentence back; restore it if the new one fails
                gone = self.sentences.pop()
                self._recompute()
                try:
                    if res.observations:
                        self._fuse(res.text, res.observations)
                except (ChatsearchError, Cancelled):
                    self.sentences.append(gone)
                    self._recompute()
                    raise
                self._write({"type": "undo"})  # logged before the sentence that replaces it
            elif res.observations:
                self._fuse(res.text, res.observations)
            res.fused = True
        except ChatsearchError as e:  # ZeroEvidence, or a grounder that cannot serve this map
            res.error = str(e)

    def _fuse_reply(self, res: SayResult, t0: float) -> SayResult:
        """Fuse a short reply to the open question; log it as a ``reply`` record."""
        if res.observations or res.unseen or res.seen:
            try:
                self._fuse(res.text, res.observations, reply=True, unseen=res.unseen, seen=res.seen)
                res.fused = True
            except ChatsearchError as e:  # (Cancelled passes: the question stays open, nothing logged)
                res.error = str(e)
        else:
            res.fused = False
        self._close_question(res.reply, res.text, res.observations, res.fused, res.error,
                             unseen=res.unseen and res.fused, seen=res.seen and res.fused)
        res.seconds += time.perf_counter() - t0
        self.last = res
        return res

    def expire_question(self) -> bool:
        """The open question lapses once the robot moved ``QUESTION_TTL`` steps since it asked."""
        q = self.open_question
        if q is not None and self.step - q.step >= QUESTION_TTL:
            self._close_question("ignored")
            return True
        return False

    # -- grounding: the expert takes the kinds of landmark the session's grounder does not ---------
    def expert(self):
        """The expert grounder that grounds streets, corners and places for a grounder taking
        buildings only (the console's stand-in's own expert, else the fitted one)."""
        if self._expert is None:
            e = getattr(self.grounder, "expert", None)
            if e is None or not hasattr(e, "likelihood"):
                from chatsearch.ground.expert import ExpertGrounder

                e = ExpertGrounder.load()
            self._expert = e
        return self._expert

    def landmark_kind(self, landmark: str) -> str | None:
        """The kind of landmark ``landmark`` is on this map (None when the map has no such one)."""
        from chatsearch.vocab import is_building_id

        if is_building_id(landmark):
            return "building"
        try:
            return self.world.map.landmark(landmark).kind
        except ChatsearchError:
            return None

    def expert_grounds(self, o: Observation) -> str | None:
        """The landmark's kind when the expert grounds ``o`` in place of the session's grounder
        (a street, corner or place for a grounder that takes buildings only), else None."""
        from chatsearch.ground.base import grounds_kind

        kind = self.landmark_kind(o.landmark)
        if kind is None or kind == "building" or getattr(self.grounder, "name", "") == "expert":
            return None
        return kind if kind in self._refused or not grounds_kind(self.grounder, kind) else None

    def likelihood(self, o: Observation) -> np.ndarray:
        """The likelihood of ``o`` over the grid (negation applied): the session's grounder's,
        or the expert's for a kind of landmark it does not take (``expert_grounds``)."""
        from chatsearch.errors import KindNotSupported
        from chatsearch.ground.base import observation_likelihood

        m, grid = self.world.map, self.world.grid
        if self.expert_grounds(o):
            return observation_likelihood(self.expert(), o, m, grid)
        try:
            return observation_likelihood(self.grounder, o, m, grid)
        except KindNotSupported as e:  # a grounder that does not declare its kinds
            self._refused.add(e.kind)
            return observation_likelihood(self.expert(), o, m, grid)

    def _likelihoods(self, obs: list[Observation], unseen: bool, seen: bool = False) -> list[np.ndarray]:
        """Each observation's likelihood, and for a "not sure" reply the cameras' unseen area
        (for "yes" to the cameras question their seen area)."""
        Ls = [self.likelihood(o) for o in obs]
        if unseen or seen:
            from chatsearch.agent.questions import seen_likelihood, unseen_likelihood

            f = unseen_likelihood if unseen else seen_likelihood
            Ls.append(f(self.world.camera_views, self.world.grid.shape))
        return Ls

    def _fuse(self, text: str, obs: list[Observation], reply: bool = False, unseen: bool = False,
              seen: bool = False) -> None:
        Ls = self._likelihoods(obs, unseen, seen)
        if self.should_cancel is not None and self.should_cancel():
            raise Cancelled
        mixed = human_likelihood(Ls, self.epsilon)
        self.belief.update(mixed)  # raises ZeroEvidence before anything changes
        with np.errstate(divide="ignore"):
            log_l = np.log(mixed)
        self.sentences.append(_Sentence(text, obs, log_l, np.prod(Ls, axis=0).astype(np.float32), reply, unseen, seen))
        self._replan = True

    def reground(self, grounder=None, landmarks=None) -> int:
        """Ground the held sentences again (those about any of ``landmarks``, default all), with
        ``grounder`` (which becomes the session's) or the session's own, and recompute the
        belief: what a grounder that was standing in for another (the expert while FP-LGN loads)
        fused is then as if the other had fused it. Returns the number of sentences grounded again."""
        if grounder is not None:
            self.grounder = grounder
            self._refused = set()
        todo = [x for x in self.sentences
                if landmarks is None or any(o.landmark in landmarks for o in x.observations)]
        for x in todo:
            Ls = self._likelihoods(x.observations, x.unseen, x.seen)
            with np.errstate(divide="ignore"):
                x.log_l = np.log(human_likelihood(Ls, self.epsilon))
            x.raw = np.prod(Ls, axis=0).astype(np.float32)
        if todo:
            self._recompute()
        return len(todo)

    def undo(self) -> _Sentence | None:
        """Drop the last fused sentence; the belief is recomputed from the rest."""
        if not self.sentences:
            return None
        gone = self._drop_last()
        self._write({"type": "undo"})
        return gone

    def _drop_last(self) -> _Sentence:
        """Take back the last fused sentence; a reply to the cameras question taken back makes
        that question one the robot may ask again."""
        gone = self.sentences.pop()
        if gone.seen or gone.unseen:
            self.asked = [o for o in self.asked if o is not None]
        self._recompute()
        return gone

    def _recompute(self) -> None:
        total = self._log_det + sum((s.log_l for s in self.sentences), np.zeros(self.world.grid.shape))
        total = np.where(self.world.reachable, total, -np.inf)
        top = np.max(total)
        self.belief = Belief(self.world.reachable, posterior=normalize(np.exp(total - top)))
        self._replan = True

    def reset(self) -> None:
        """Back to the start: robot at its start, flat belief, no sentences."""
        self._clear()
        self._write({"type": "reset"})

    def last_likelihood(self) -> tuple[_Sentence | None, np.ndarray | None]:
        s = self.sentences[-1] if self.sentences else None
        return s, (s.raw if s else None)

    # -- the robot -------------------------------------------------------------------------
    def steps(self, n: int) -> Iterator[int]:
        """Advance up to ``n`` steps (stopping when found or at the step limit); yields the step."""
        for _ in range(max(0, int(n))):
            if self.found or self.step >= STEP_LIMIT:
                return
            self._one_step(None)
            self.expire_question()
            yield self.step

    def _one_step(self, replay: dict | None) -> None:
        w = self.world
        if replay is not None:
            for key in ("cell", "to"):
                r, c = int(replay[key][0]), int(replay[key][1])
                if not w.grid.contains_cell(r, c) or w.blocked[r, c]:
                    raise ValueError(f"{key} {[r, c]} is not a free cell of this map")
            self.cell = (int(replay["cell"][0]), int(replay["cell"][1]))
        view = w.view(self.cell)
        self.seen_step[view] = self.step
        self.seen_first[view & (self.seen_first < 0)] = self.step
        if view[w.target_cell]:
            self.found = True
            return
        if replay is None:
            detected = bool(w.detector.read(False, np.random.default_rng([self.seed, self.step])))
        else:
            detected = bool(replay["detected"])
        L = w.detector.likelihood(detected, view)
        self._log_det += np.log(L)
        try:
            self.belief.update(L)
        except ZeroEvidence:
            pass
        rec = {"type": "step", "step": self.step, "cell": list(self.cell), "detected": detected}
        if replay is None:
            self._plan()
            if self.path:
                self.cell = self.path.pop(0)
            self._write({**rec, "to": list(self.cell)})
        else:
            self.cell = (int(replay["to"][0]), int(replay["to"][1]))
            self.path = []
        self.step += 1
        if w.view(self.cell)[w.target_cell]:
            self.found = True

    def _plan(self) -> None:
        w = self.world
        new, self._goal_step = next_goal(self.policy, self.belief, w.reachable, self.cell, self.goal, self.path,
                                         self.step, self._goal_step, self._replan)
        if needs_replan(self.goal, new, self.path, w.grid.cell) or self._replan:
            self.goal = new
            self.path = (w.planner.plan(self.cell, new) or [self.cell])[1:]
        self._replan = False

    def planned_path(self) -> list[tuple[int, int]]:
        return list(self.path)

    # -- resume ----------------------------------------------------------------------------
    @classmethod
    def resume(cls, path: str | Path, parser, grounder, log: SessionLog | None = None) -> "SearchSession":
        """Rebuild the session a log describes (its scenario and settings), replay it, and keep
        appending to ``log``. ``grounder`` must be the one the log was made with."""
        header, recs = read_log(path)
        logged = header.get("grounder")
        if logged and getattr(grounder, "name", logged) != logged:
            raise LogError(f"{path} was grounded with {logged!r}, not {grounder.name!r}; resume with "
                           f"--grounder {logged} so the replay reaches the same belief")
        scen = Scenario.from_dict(header["scenario"])
        s = cls(scen, parser, grounder, epsilon=float(header["epsilon"]), policy=str(header["policy"]),
                seed=int(header["seed"]), target=str(header.get("target", "bag")), ask=str(header.get("ask", "never")))
        for n, rec in enumerate(recs, 2):
            t = rec["type"]
            if t == "sentence":
                s.said += 1
                obs = [Observation.from_dict(o) for o in rec["observations"]]
                s.last = SayResult(rec["text"], obs, bool(rec["fused"]), rec.get("error"))
                if rec["fused"]:
                    try:
                        s._fuse(rec["text"], obs)
                    except (ChatsearchError, ValueError) as e:
                        raise LogError(f"{path} line {n}: cannot replay {rec['text']!r} on this map ({e})") from None
            elif t == "step":
                try:
                    s._one_step(rec)
                except ValueError as e:
                    raise LogError(f"{path} line {n}: {e}; the log does not belong to this map") from None
            elif t == "undo":
                if s.sentences:
                    s._drop_last()
            elif t == "reset":
                s._clear()
            elif t == "question":
                from chatsearch.agent.questions import Question

                q = Question.from_dict(rec["question"])
                s.open_question = q
                s.asked.append(q.observation)
            elif t == "reply":
                s.open_question = None
                obs = [Observation.from_dict(o) for o in rec["observations"]]
                if rec["fused"]:
                    try:
                        s._fuse(rec["text"], obs, reply=True, unseen=bool(rec.get("unseen", False)),
                                seen=bool(rec.get("seen", False)))
                    except (ChatsearchError, ValueError) as e:
                        raise LogError(f"{path} line {n}: cannot replay the reply {rec['text']!r} ({e})") from None
        s._replan = True  # the replay applied every update in order: the belief is the original's
        s.log = log
        return s

    @classmethod
    def resume_into(cls, path: str | Path, log_path: str | Path, parser, grounder) -> "SearchSession":
        """``resume`` and go on logging to ``log_path``: the same file, or a new one that starts
        with everything the old log holds (the old log is never touched)."""
        s = cls.resume(path, parser, grounder)
        if Path(log_path).resolve() != Path(path).resolve():
            try:
                Path(log_path).parent.mkdir(parents=True, exist_ok=True)
                Path(log_path).write_text(Path(path).read_text(encoding="utf-8"), encoding="utf-8")
            except OSError as e:
                raise LogError(f"cannot write the session log {log_path}: {e.strerror or e}") from None
        s.log = SessionLog(log_path)
        return s
