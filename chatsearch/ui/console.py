"""The operator's console: the chat as one full-screen prompt-toolkit application.

One steady screen, redrawn on every change and fitted to the terminal (80 x 24 and up):

    +--------------------------+----------------------------------------+
    | the map: the belief as a | the panel: map, step, the belief in    |
    | heatmap, buildings, the  | words, the last sentence, the camera   |
    | robot, its path, cameras | feed, parser and grounder, the legend  |
    +--------------------------+----------------------------------------+
    | the transcript (scrolls; the newest line at the bottom)           |
    | status: what the robot is doing and for how long                  |
    | operator> the input line, always there                            |
    +-------------------------------------------------------------------+

The input thread never waits: each line goes on a queue that one worker thread takes in order,
running ``ChatLoop`` (parse, ground, fuse, move) and publishing a ``Snapshot`` of the session
after every change; the screen is drawn from the latest snapshot only, so drawing never touches
the session while the worker changes it. Ctrl-C cancels the line in progress (nothing fused,
nothing logged) or stops the robot; it never quits. Ctrl-D quits once the lines already typed
are done (Ctrl-D again: at once). Tab completes landmark names (buildings, streets, corners,
places), relations and commands anywhere in the line; PageUp / PageDown scroll the transcript.

The models load in the background: the parser first (the worker waits for it before the first
line), then the learned grounder; until that is ready the fitted expert stands in for it (the
panel says so), and once it is, every sentence held is grounded again with it, so the belief
and the log are the learned grounder's, as a resume would rebuild them.
"""

from __future__ import annotations

import io
import os
import threading
import time
from collections import OrderedDict, deque
from types import SimpleNamespace

from rich.console import Console
from rich.text import Text

from chatsearch.agent.answers import sentence_facts
from chatsearch.errors import ChatsearchError, Interrupted
from chatsearch.ui.chat import ChatLoop, clean_line
from chatsearch.ui.complete import completion_phrases, line_history, make_completer
from chatsearch.ui.screen import NUMBERED_FROM, SearchScreen, compact_legend

TRANSCRIPT_ITEMS = 1000  # the transcript keeps this many printed items (the log keeps everything)
PUBLISH_EVERY = 0.08     # seconds between snapshots while the robot moves (about 12 frames a second)
PANEL_MIN = 34


def no_color() -> bool:
    return bool(os.environ.get("NO_COLOR"))


# -- the grounder that stands in while the learned one loads ----------------------------------------
class StandIn:
    """Grounder ``name`` as the console runs it: the fitted expert answers until the learned
    grounder has loaded (``learned``) and, after that, for every landmark the learned one has not
    grounded yet (``pending``); the worker grounds those in the background (``learn``) and the
    session grounds its sentences about them again. It keeps the learned grounder's name, so the
    log header and a resume name the grounder the session is for, and a resume (which grounds
    every sentence with the learned one) reaches the belief the console shows once nothing is
    pending. A kind of landmark the learned grounder does not take (weights trained on buildings
    only) is the expert's for good once it has loaded: never pending, never learned, never a
    ``grounder_error``."""

    @property
    def kinds(self) -> tuple[str, ...]:
        """The kinds the learned grounder takes: as declared (``declared``, read from its weights)
        until it has loaded, then those it declares itself (else still ``declared``), less any it
        refused (the session grounds the others with ``expert``: ``SearchSession.expert_grounds``)."""
        kinds = self.declared if self.learned is None else tuple(getattr(self.learned, "kinds", self.declared))
        return tuple(k for k in kinds if k not in self.refused)

    def takes(self, landmark: str, m) -> bool:
        """Whether the learned grounder is (or, not loaded yet, may be) the one for ``landmark``."""
        from chatsearch.errors import ChatsearchError
        from chatsearch.vocab import is_building_id

        try:
            kind = "building" if is_building_id(landmark) else m.landmark(landmark).kind
        except ChatsearchError:
            return False
        return kind in self.kinds

    def __init__(self, name: str, expert, kinds: tuple[str, ...] = ("building",)):
        """``expert``: the expert grounder, or a callable making it (on first use, off the start);
        ``kinds``: those the learned grounder will take (``ground.base.weights_kinds``)."""
        self.name = name
        self.declared = tuple(kinds)
        self.refused: set[str] = set()  # kinds the learned grounder refused (``KindNotSupported``)
        self._expert, self._lock = expert, threading.Lock()
        self.learned = None
        self.known: OrderedDict[str, None] = OrderedDict()  # landmarks the learned grounder holds, oldest first
        self.pending: set[str] = set()  # landmarks the expert answered for since it loaded
        self.grid = None  # the session's grid, once a landmark has been learned on it

    def capacity(self) -> int:
        """How many landmarks the learned grounder is trusted to hold: what its bounded cache of
        finished likelihoods keeps (every relation of each), or one under its cache of grid
        embeddings, so a landmark it has dropped is the expert's until grounded again in the
        background, never a first call on the input's path."""
        cap = getattr(self.learned, "capacity", None)
        if callable(cap) and self.grid is not None:
            return max(1, int(cap(self.grid)) - 1)
        return max(1, int(getattr(self.learned, "CACHE_GRIDS", 8)) - 1)

    def remember(self, landmark: str) -> None:
        self.known[landmark] = None
        self.known.move_to_end(landmark)
        while len(self.known) > self.capacity():
            self.known.popitem(last=False)

    @property
    def standin(self) -> bool:
        return self.learned is None or bool(self.pending)

    @property
    def expert(self):
        with self._lock:
            if not hasattr(self._expert, "likelihood"):
                self._expert = self._expert()
            return self._expert

    def likelihood(self, obs, m, grid):
        if not self.takes(obs.landmark, m):  # a kind the learned grounder does not take: the expert's, for good
            return self.expert.likelihood(obs, m, grid)
        if self.learned is not None and obs.landmark in self.known:
            self.known.move_to_end(obs.landmark)
            return self.learned.likelihood(obs, m, grid)
        self.pending.add(obs.landmark)
        return self.expert.likelihood(obs, m, grid)

    def learn(self, landmark: str, m, grid, target: str = "bag", should_stop=None) -> None:
        """Ground ``landmark`` with the learned grounder (its first, costly call for it): every
        relation where the grounder can keep them (``learn``), else its grid embedding. A
        landmark of a kind it does not take is left to the expert."""
        from chatsearch.vocab import Observation

        if not self.takes(landmark, m):
            self.pending.discard(landmark)
            return

        from chatsearch.errors import KindNotSupported

        self.grid = grid
        try:
            if callable(getattr(self.learned, "learn", None)):
                self.learned.learn(m, grid, landmark, should_stop=should_stop)
            else:
                self.learned.likelihood(Observation(target, "near", landmark), m, grid)
        except KindNotSupported as e:  # it takes fewer kinds than its weights said: the expert's, for good
            self.refused.add(e.kind)
            self.pending.discard(landmark)
            return
        self.remember(landmark)
        self.pending.discard(landmark)

    def label(self) -> str:
        if self.learned is None:
            return f"{self.name} (loading; the expert meanwhile)"
        if self.pending:
            return f"{self.name} (the expert for {', '.join(sorted(self.pending))} until it has grounded them)"
        return self.name


class PendingParser:
    """Placeholder until the parser has loaded (the worker loads it before the first line)."""

    def __init__(self, name: str):
        self.name = name

    def parse(self, text, context):  # pragma: no cover - the worker never lets a line reach it
        raise ChatsearchError("the parser is still loading")


# -- what the screen is drawn from ------------------------------------------------------------------
class Snapshot:
    """A copy of what ``SearchScreen`` reads from a session, taken by the worker; the arrays it
    holds are never changed in place by the session (each update makes new ones)."""

    def __init__(self, loop: "ConsoleLoop", version: int):
        s = loop.s
        self.version = version
        self.world, self.scenario, self.target = s.world, s.scenario, s.target
        self._seeing = loop.seeing
        self._path = list(s.path)
        self._robot, self._est = s.robot_xy(), s.map_estimate()
        self.belief = SimpleNamespace(posterior=s.belief.posterior)
        self.step, self.found, self.said = s.step, s.found, s.said
        self.sentences = [None] * len(s.sentences)
        self.last = s.last
        self.parser = SimpleNamespace(name=getattr(s.parser, "name", "?"))
        g = s.grounder
        self.grounder = SimpleNamespace(name=g.label() if isinstance(g, StandIn) else getattr(g, "name", "?"))
        self.summary = loop.describer.belief(s.belief.posterior, s.places())
        self.view = loop.view
        self.question = s.open_question.text if s.open_question is not None else None

    def cameras_seeing_target(self):
        return self._seeing

    def planned_path(self):
        return self._path

    def robot_xy(self):
        return self._robot

    def map_estimate(self):
        return self._est


# -- rich -> prompt-toolkit ---------------------------------------------------------------------
_STYLE_CACHE: dict = {}


def _pt_style(style, colour: bool) -> str:
    if style is None:
        return ""
    key = (style, colour)
    got = _STYLE_CACHE.get(key)
    if got is None:
        parts = []
        if colour and style.color is not None and not style.color.is_default:
            parts.append("fg:" + style.color.get_truecolor().hex)
        if colour and style.bgcolor is not None and not style.bgcolor.is_default:
            parts.append("bg:" + style.bgcolor.get_truecolor().hex)
        if style.bold:
            parts.append("bold")
        if style.reverse:
            parts.append("reverse")
        if style.dim:
            parts.append("fg:#808080" if colour else "")
        got = _STYLE_CACHE[key] = " ".join(p for p in parts if p)
        if len(_STYLE_CACHE) > 20000:
            _STYLE_CACHE.clear()
    return got


def render_console(width: int, colour: bool) -> Console:
    return Console(file=io.StringIO(), width=max(10, width), force_terminal=colour, no_color=not colour,
                   color_system="truecolor" if colour else None, legacy_windows=False, emoji=False,
                   highlight=False)


def fragments(renderables, width: int, colour: bool) -> list[list[tuple[str, str]]]:
    """Each renderable drawn at ``width`` columns, as prompt-toolkit lines of (style, text)."""
    con = render_console(width, colour)
    opts = con.options.update(width=max(10, width))
    lines = []
    for r in renderables:
        if isinstance(r, str):
            r = Text(r)
        for line in con.render_lines(r, opts, pad=False, new_lines=False):
            lines.append([(_pt_style(seg.style, colour), seg.text) for seg in line if seg.text])
    return lines


_PT_CELL: dict = {}


def cell_fragments(rows) -> list[list[tuple[str, str]]]:
    """``MapView.cells`` rows as prompt-toolkit lines, runs of one style merged."""
    lines = []
    for row in rows:
        line: list[tuple[str, str]] = []
        last, text = None, []
        for ch, fg, bg, bold in row:
            key = (fg, bg, bold)
            if key != last:
                if text:
                    line.append((_pt_cell(last), "".join(text)))
                last, text = key, []
            text.append(ch)
        if text:
            line.append((_pt_cell(last), "".join(text)))
        lines.append(line)
    return lines


def _pt_cell(key) -> str:
    got = _PT_CELL.get(key)
    if got is None:
        fg, bg, bold = key
        got = " ".join(p for p in (fg and "fg:" + fg, bg and "bg:" + bg, "bold" if bold else "") if p)
        if len(_PT_CELL) > 50000:
            _PT_CELL.clear()
        _PT_CELL[key] = got
    return got


def join_lines(lines) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    for k, line in enumerate(lines):
        if k:
            out.append(("", "\n"))
        out.extend(line)
    return out


class TranscriptSink:
    """What ``ChatLoop`` prints to in the console: the items are kept (bounded) for the transcript."""

    def __init__(self, changed):
        self.items: deque = deque(maxlen=TRANSCRIPT_ITEMS)
        self.serial = 0  # items printed so far
        self.lock = threading.Lock()
        self.changed = changed

    def print(self, obj="", style=None, **_kw):
        if isinstance(obj, str):
            obj = Text(obj, style=style or "")
        elif style and isinstance(obj, Text):
            obj.stylize(style)
        with self.lock:
            self.serial += 1
            self.items.append((self.serial, obj))
        self.changed()

    def snapshot(self):
        with self.lock:
            return list(self.items)


# -- the loop the worker runs --------------------------------------------------------------------
class ConsoleLoop(ChatLoop):
    """``ChatLoop`` as the console's worker runs it: it reports phases, can be cancelled and
    stopped, and shows ``/why`` on the map instead of printing a screen."""

    def __init__(self, session, sink: TranscriptSink, steps_per_sentence: int, on_state):
        super().__init__(session, sink, steps_per_sentence=steps_per_sentence)
        self.on_state = on_state  # called with no argument after a change worth drawing
        self.cancel = threading.Event()
        self.phase_text: str | None = None
        self.phase_t0 = time.perf_counter()
        self.view = None  # (heat, caption) while /why shows a likelihood
        self.seeing = session.cameras_seeing_target()
        self._last_pub = 0.0
        session.should_cancel = self.cancel.is_set

    def phase(self, what):
        from chatsearch.agent.session import Cancelled

        if what and self.cancel.is_set() and not what.startswith("robot"):
            raise Cancelled
        self.phase_text, self.phase_t0 = what, time.perf_counter()
        self.on_state(frame=False)

    def stop_requested(self) -> bool:
        return self.cancel.is_set()

    def moved(self) -> None:
        now = time.perf_counter()
        if now - self._last_pub >= PUBLISH_EVERY:
            self._last_pub = now
            self.on_state()

    def belief_brief(self, now: bool = False) -> str:
        words = self.describer.belief(self.s.belief.posterior, self.s.places())
        return words[0]

    def robot_line(self, steps: int) -> str:
        from chatsearch.agent.answers import describe_point

        s = self.s
        return f"robot: {steps} steps (step {s.step}), now {describe_point(s.world.map, *s.robot_xy())}"

    def feed_text(self) -> list[str]:
        from chatsearch.ui.words import camera_feed

        return camera_feed(self.s)

    def announce(self) -> None:
        feed = self.feed_text()
        for line in feed:
            self.con.print(Text(f"[camera feed] {line}", style="bold cyan"))
        if not feed:
            self.con.print(Text(f"[camera feed] no camera sees the {self.s.target}; the numbered cameras' views "
                                "are tinted on the map", style="cyan"))
        self.announced.update(self.seeing or [0])

    def command(self, line: str) -> bool:
        cmd = line.split()[0].lower()
        if cmd == "/map":
            self.view = None
            self.con.print("the map is always on screen; redrawn")
            return True
        if cmd == "/why":
            sent, L = self.s.last_likelihood()
            if sent is None:
                self.con.print("nothing fused yet: /why shows the likelihood of the last fused sentence")
            else:
                from chatsearch.ui.chat import why_highlight

                cap = f"likelihood of {sent.text!r}: " + "; ".join(sentence_facts(sent, self.s.target))
                self.view = (L, cap, why_highlight(sent.observations))
                self.con.print(f"the map shows the {cap}; the next line shows the belief again")
            return True
        return super().command(line)


# -- the application -------------------------------------------------------------------------------
class OperatorConsole:
    """The full-screen chat around one ``SearchSession``.

    ``load_parser``: a callable returning the parser (run on the worker before the first line);
    ``load_grounder``: a callable returning the learned grounder, run on a background thread
    while ``StandIn`` answers for it (None when the session's grounder is the one it keeps)."""

    def __init__(self, session, *, steps_per_sentence: int = 10, load_parser=None, load_grounder=None,
                 history_file=None, log_path: str | None = None, notes=(), input=None, output=None):
        self.s = session
        self.sink = TranscriptSink(self._changed)
        self.loop = ConsoleLoop(session, self.sink, steps_per_sentence, self._state)
        self.load_parser, self.load_grounder = load_parser, load_grounder
        self.history_file, self.log_path = history_file, log_path
        self.colour = not no_color()
        self.queue: deque[str] = deque()
        self.cv = threading.Condition()
        self.busy: str | None = None  # the line in progress
        self.quitting = False
        self.ready_grounder = None
        self.grounder_error: str | None = None
        self._warm_landmarks: set[str] = set()
        self._ahead_done: set[str] = set()  # landmarks grounded ahead of need (or tried)
        self.snap: Snapshot | None = None
        self._version = 0
        self._map_cache = (None, None)
        self._panel_cache = (None, None)
        self._tx_cache: dict = {}
        self._tx_key = None
        self._tx_lines: list = []
        self.tx_scroll = 0  # transcript lines scrolled up from the newest
        self.frames = 0
        self.app = None
        self._notes = list(notes)
        self._io = (input, output)
        self.parser_ready = load_parser is None
        self.background: str | None = None  # what the worker does while no line waits
        self._echoed = threading.Event()  # set once a frame was drawn after the last line typed
        self._echoed.set()
        self.listeners: list = []  # callables(event, payload) for benchmarks and tests

    # -- the worker side ------------------------------------------------------------------------
    def _changed(self) -> None:
        if self.app is not None:
            self.app.invalidate()

    def _state(self, frame: bool = True) -> None:
        if frame:
            self.publish()
        else:
            self._changed()

    def publish(self) -> None:
        """A new snapshot of the session (worker thread)."""
        self._version += 1
        self.snap = Snapshot(self.loop, self._version)
        self._changed()

    def _emit(self, event: str, payload=None) -> None:
        for f in self.listeners:
            f(event, payload)

    def _work(self) -> None:
        """The worker thread: load the parser, then do the queued lines one at a time."""
        lp = self.loop
        if self.load_parser is not None:
            lp.phase("loading the parser")
            try:
                self.s.parser = self.load_parser()
                try:
                    self.s.parser.parse(f"the {self.s.target} is near {self.s.world.map.buildings[0].id}",
                                        self.s.ctx)  # an LLM parser fills its prompt cache
                except (ChatsearchError, IndexError):
                    pass
            except Exception as e:  # noqa: BLE001 - the chat goes on with the rule parser
                from chatsearch.parse.rules import RuleParser

                self.s.parser = RuleParser()
                self.sink.print(Text(f"! the parser could not load ({e}); using the rule-based parser", style="red"))
            if isinstance(self.s.grounder, StandIn):
                self.s.grounder.expert  # noqa: B018 - made now, before the first line needs it
            self.parser_ready = True
            lp.phase(None)
            self.publish()
            self._emit("parser")
        to_warm = deque()  # the robot's candidate questions, grounded one at a time while nothing waits
        if self.s.ask == "auto":
            try:
                rels = self.s.chooser().relations
            except Exception:  # noqa: BLE001 - it only makes the first question faster
                rels = ()
            to_warm.extend((b.id, r) for b in self.s.world.map.buildings for r in rels)
        while True:
            with self.cv:
                while not self.queue and not self.quitting and self.ready_grounder is None and not to_warm \
                        and not self._to_learn() and not self._ahead():
                    self.cv.wait(0.25)
                if self.ready_grounder is not None:
                    g, self.ready_grounder = self.ready_grounder, None
                    line = None
                elif self.quitting and not self.queue:
                    break
                elif not self.queue and self._to_learn():
                    g, line = self._to_learn()[0], None
                elif not self.queue and not to_warm and self._ahead():
                    g, line = ("ahead", self._ahead()[0]), None
                elif self.queue:
                    line, g = self.queue.popleft(), None
                    self.busy = line
                elif self.quitting:
                    break
                else:
                    line = g = None
            if isinstance(g, str):
                self._learn(g)
                continue
            if isinstance(g, tuple):
                self._learn_ahead(g[1])
                continue
            if g is not None:
                self._refine(g)
                continue
            if line is not None and self.app is not None:  # let the screen show the line first
                self._echoed.wait(0.15)
            if line is None:  # idle: ground the robot's candidate questions now, not at its first question
                if not self._echoed.wait(0.15):
                    continue
                key = to_warm.popleft()
                self.background = "preparing the robot's questions"
                try:
                    self.s.chooser().warm_up([key])
                except Exception:  # noqa: BLE001 - it only makes the first question faster
                    to_warm.clear()
                self.background = None
                continue
            lp.cancel.clear()
            if lp.view is not None and not line.lower().startswith("/why"):
                lp.view = None
            t0 = time.perf_counter()
            g = self.s.grounder
            before = set(g.pending) if isinstance(g, StandIn) and g.learned is not None else None
            try:
                more = lp.handle(line)
            except Exception as e:  # noqa: BLE001 - the worker must survive anything
                self.sink.print(Text(f"! internal error ({type(e).__name__}: {e}); the session goes on", style="red"))
                more = True
            if before is not None and g.pending - before:
                self.sink.print(Text(f"  (the expert's likelihood for {', '.join(sorted(g.pending - before))} until "
                                     f"{g.name} has grounded it, in a moment)", style="dim"))
            with self.cv:
                self.busy = None
            lp.phase(None)
            self.publish()
            self._emit("done", (line, time.perf_counter() - t0))
            if not more:
                self.quit(now=False)
        self._emit("stopped")
        self._exit_app()

    def _exit_app(self) -> None:
        app = self.app
        if app is None:
            return

        def stop():
            if app.is_running and not app.future.done():
                app.exit()

        loop = getattr(app, "loop", None)
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(stop)

    def _to_learn(self) -> list[str]:
        g = self.s.grounder
        if not isinstance(g, StandIn) or g.learned is None or self.grounder_error:
            return []
        return sorted(g.pending)

    def _ahead(self) -> list[str]:
        """The landmarks the learned grounder can ground before anyone names them: those of the
        map it does not hold yet, while its cache has room (one fewer than it keeps, so the
        landmark of the next sentence fits)."""
        g = self.s.grounder
        if (not isinstance(g, StandIn) or g.learned is None or self.grounder_error or g.pending
                or not callable(getattr(g.learned, "learn", None))):
            return []
        g.grid = self.s.world.grid
        if len(g.known) >= g.capacity() - 1:
            return []
        return [lm for lm in self._learnable() if lm not in g.known and lm not in self._ahead_done]

    def _learnable(self) -> list[str]:
        """Every landmark of the map the learned grounder takes, buildings first."""
        g, m = self.s.grounder, self.s.world.map
        return [lm.id for lm in m.landmarks() if g.takes(lm.id, m)]

    def _learn_ahead(self, landmark: str) -> None:
        """Ground one landmark nobody has named yet with the learned grounder, in the background."""
        g = self.s.grounder
        n = len(self._learnable())
        self._ahead_done.add(landmark)
        self.background = f"grounding {landmark} with {g.name} ahead of need ({len(self._ahead_done)}/{n})"
        self.publish()
        try:
            g.learn(landmark, self.s.world.map, self.s.world.grid, self.s.target,
                    should_stop=lambda: bool(self.queue) or self.quitting or self.ready_grounder is not None)
        except Interrupted:  # a line came in: it goes first, this landmark later
            self._ahead_done.discard(landmark)
            return
        except Exception as e:  # noqa: BLE001 - the expert goes on answering for what it has not grounded
            self.grounder_error = str(e)
            self.sink.print(Text(f"! {g.name} could not ground {landmark} ({e}); the expert goes on", style="red"))
            return
        finally:
            self.background = None
        if not self._ahead():
            held = sum(lm in g.known for lm in self._learnable())
            self.sink.print(Text(f"{g.name} has grounded {held} of the {n} landmarks ahead of need", style="dim"))
        self.publish()
        self._emit("ahead", landmark)

    def _refine(self, learned) -> None:
        """The learned grounder has loaded: the landmarks the expert answered for are now pending."""
        g = self.s.grounder
        g.learned = learned
        for lm in self._warm_landmarks:
            g.remember(lm)
        g.pending = {o.landmark for x in self.s.sentences for o in x.observations
                     if g.takes(o.landmark, self.s.world.map)} - set(g.known)
        self.sink.print(Text(f"grounder {g.name} is ready" + (f"; grounding {', '.join(sorted(g.pending))} with it "
                                                               "in the background" if g.pending else ""),
                             style="cyan"))
        self.publish()
        self._emit("grounder")

    def _learn(self, landmark: str) -> None:
        """Ground one pending landmark with the learned grounder, then the sentences about it."""
        g = self.s.grounder
        self.background = f"grounding {landmark} with {g.name} (first time)"
        self.publish()
        try:
            g.learn(landmark, self.s.world.map, self.s.world.grid, self.s.target,
                    should_stop=lambda: bool(self.queue) or self.quitting)
            n = self.s.reground(landmarks={landmark})
        except Interrupted:  # a line came in: it goes first; the landmark stays pending
            return
        except Exception as e:  # noqa: BLE001 - the expert goes on answering for it
            self.grounder_error = str(e)
            self.sink.print(Text(f"! {g.name} could not ground {landmark} ({e}); the expert goes on", style="red"))
            return
        finally:
            self.background = None
        if n:
            words = self.loop.describer.belief(self.s.belief.posterior, self.s.places())[0]
            self.sink.print(Text(f"{g.name} has grounded {landmark}: {n} sentence(s) about it grounded again; "
                                 f"{words}", style="cyan"))
        self.publish()
        self._emit("learned", landmark)

    def _load_grounder(self) -> None:
        try:
            g = self.load_grounder()
            b = self.s.world.map.buildings
            if b:
                from chatsearch.ground.base import observation_likelihood
                from chatsearch.vocab import Observation

                if callable(getattr(g, "learn", None)):  # weights, the first forward pass
                    g.learn(self.s.world.map, self.s.world.grid, b[0].id)
                else:
                    observation_likelihood(g, Observation(self.s.target, "near", b[0].id), self.s.world.map,
                                           self.s.world.grid)
                self._warm_landmarks = {b[0].id}
        except Exception as e:  # noqa: BLE001 - the stand-in goes on
            self.grounder_error = str(e)
            self.sink.print(Text(f"! the learned grounder could not load ({e}); the expert goes on answering "
                                 "for it", style="red"))
            return
        with self.cv:
            self.ready_grounder = g
            self.cv.notify()

    # -- the input side ------------------------------------------------------------------------
    def submit(self, text: str) -> None:
        """Queue one line (input thread); the transcript shows it at once."""
        line = clean_line(text)
        if not line:
            return
        self.tx_scroll = 0
        self.sink.print(Text(f"> {line}", style="bold"))
        if line.split()[0].lower() == "/quit":
            self.quit(now=False)
            return
        with self.cv:
            self._echoed.clear()
            self.queue.append(line)
            self.cv.notify()
        self._emit("submitted", line)

    def interrupt(self) -> str:
        """Ctrl-C: cancel the line in progress or stop the robot; never quits."""
        with self.cv:
            busy = self.busy
            dropped = self.queue.pop() if busy is None and self.queue else None
        if dropped is not None:  # nothing started yet (the parser still loading): the newest line goes
            self.sink.print(Text(f"  Ctrl-C: dropped {dropped[:40]!r} before it started", style="yellow"))
            return "dropped"
        if busy is None:
            return "idle"
        self.loop.cancel.set()
        what = "stopping the robot" if busy.startswith(("/run", "/step")) else f"cancelling {busy[:40]!r}"
        self.sink.print(Text(f"  Ctrl-C: {what} ...", style="yellow"))
        return "cancelled"

    def quit(self, now: bool) -> None:
        with self.cv:
            pending = len(self.queue) + (self.busy is not None)
            if now or not pending or self.quitting:
                self.queue.clear()
                self.loop.cancel.set()
            self.quitting = True
            self.cv.notify()
        if now:
            self._exit_app()
        elif pending:
            self.sink.print(Text(f"quitting after the {pending} line(s) typed; Ctrl-D again quits now", style="yellow"))

    # -- drawing ----------------------------------------------------------------------------------
    def sizes(self):
        cols, rows = self._size()
        m = self.s.world.map
        tx = max(5, rows // 5)
        top = max(6, rows - tx - 2)
        map_w = int(2 * top * m.width / m.height)
        map_w = max(16, min(map_w, cols - PANEL_MIN - 1))
        return SimpleNamespace(cols=cols, rows=rows, tx=tx, top=top, map_w=map_w,
                               panel_w=max(10, cols - map_w - 1))

    def _size(self):
        if self.app is not None:
            sz = self.app.output.get_size()
            return sz.columns, sz.rows
        return 80, 24

    def map_fragments(self):
        snap, z = self.snap, self.sizes()
        if snap is None:
            return [("", "loading ...")]
        key = (snap.version, z.map_w, z.top, self.colour)
        if self._map_cache[0] != key:
            heat, _cap, hl = snap.view if snap.view else (None, None, None)
            scr = SearchScreen(snap, heat=heat, caption=None, describer=self.loop.describer, highlight=hl)
            con = render_console(z.map_w, self.colour)
            mv = scr.map_view(con, z.map_w, max_rows=z.top, legend=False)
            self._map_cache = (key, join_lines(cell_fragments(mv.cells(z.map_w, self.colour))))
        return self._map_cache[1]

    def panel_fragments(self):
        snap, z = self.snap, self.sizes()
        if snap is None:
            return [("", "")]
        key = (snap.version, z.panel_w, self.colour)
        if self._panel_cache[0] != key:
            scr = SearchScreen(snap, describer=self.loop.describer, feed=self.loop.feed_text())
            con = render_console(z.panel_w, self.colour)
            items = scr.panel_lines(compact=True)
            if snap.question:
                items.insert(1 + len(snap.summary), Text(f"robot asks: {snap.question}", style="bold magenta"))
            if snap.view:
                items.insert(0, Text(f"showing: {snap.view[1]}", style="bold"))
            items += compact_legend(con, numbered=z.map_w >= NUMBERED_FROM)
            self._panel_cache = (key, join_lines(fragments(items, z.panel_w, self.colour)))
        return self._panel_cache[1]

    def transcript_fragments(self):
        z = self.sizes()
        items = self.sink.snapshot()
        key = (items[-1][0] if items else 0, z.cols, self.colour)
        if key != self._tx_key:
            lines = []
            cache = {}
            for serial, obj in items[-400:]:  # what PageUp can reach; everything is in the log
                got = self._tx_cache.get((serial, z.cols, self.colour))
                if got is None:
                    got = fragments([obj], z.cols, self.colour)
                cache[(serial, z.cols, self.colour)] = got
                lines.extend(got)
            self._tx_cache, self._tx_key, self._tx_lines = cache, key, lines
        n = len(self._tx_lines)
        self.tx_scroll = max(0, min(self.tx_scroll, n - z.tx))
        return join_lines(self._tx_lines[max(0, n - z.tx - self.tx_scroll):n - self.tx_scroll])

    def scroll(self, pages: int) -> None:
        """PageUp (+1) / PageDown (-1) through the transcript."""
        self.tx_scroll = max(0, self.tx_scroll + pages * max(1, self.sizes().tx - 1))

    def status_fragments(self):
        lp = self.loop
        with self.cv:
            busy, queued = self.busy, len(self.queue)
        parts = []
        if lp.phase_text and busy is None and self.parser_ready:
            parts.append("ready (" + lp.phase_text + ")")
        elif lp.phase_text:
            parts.append(f"{lp.phase_text} ... {time.perf_counter() - lp.phase_t0:.1f} s")
        elif busy:
            parts.append(f"working on {busy[:30]!r}")
        elif not self.parser_ready:
            parts.append("loading the parser ...")
        else:
            parts.append("ready" + (f" ({self.background})" if self.background else ""))
        if queued:
            parts.append(f"{queued} line(s) queued")
        if lp.cancel.is_set() and busy:
            parts.append("cancelling")
        if self.quitting:
            parts.append("quitting")
        if self.tx_scroll:
            parts.append(f"transcript {self.tx_scroll} lines up (PageDown)")
        text = " | ".join(parts)
        cols = self.sizes().cols
        for keys in ("Tab completes  PgUp/PgDn transcript  Ctrl-C cancels  Ctrl-D quits", "Tab  ^C cancels  ^D quits"):
            if len(text) + len(keys) + 3 <= cols:
                text = text + " " * (cols - len(text) - len(keys)) + keys
                break
        return [("reverse" if self.colour else "reverse", text[:cols])]

    # -- running ------------------------------------------------------------------------------
    def build(self):
        from prompt_toolkit.application import Application
        from prompt_toolkit.buffer import Buffer
        from prompt_toolkit.key_binding import KeyBindings
        from prompt_toolkit.layout import FloatContainer, Float, HSplit, Layout, VSplit, Window
        from prompt_toolkit.layout.controls import BufferControl, FormattedTextControl
        from prompt_toolkit.layout.dimension import Dimension as D
        from prompt_toolkit.layout.menus import CompletionsMenu
        from prompt_toolkit.layout.processors import BeforeInput
        from prompt_toolkit.output.color_depth import ColorDepth

        history = line_history(self.history_file)

        def accept(buf) -> bool:
            self.submit(buf.text)
            return False  # the buffer is reset (and the line goes to the history)

        self.buffer = Buffer(multiline=False, accept_handler=accept, history=history,
                             completer=make_completer(completion_phrases(self.s)), complete_while_typing=False)
        kb = KeyBindings()

        @kb.add("c-c")
        def _(event):
            if self.interrupt() == "idle":
                event.current_buffer.reset()

        @kb.add("c-d")
        def _(event):
            self.quit(now=self.quitting)

        @kb.add("pageup")
        def _(event):
            self.scroll(+1)

        @kb.add("pagedown")
        def _(event):
            self.scroll(-1)

        @kb.add("tab")
        def _(event):
            b = event.current_buffer
            if b.complete_state:
                b.complete_next()
            else:
                b.start_completion(insert_common_part=True)

        z = lambda: self.sizes()  # noqa: E731
        tx_control = FormattedTextControl(self.transcript_fragments, focusable=False)
        top = VSplit([
            Window(FormattedTextControl(self.map_fragments, focusable=False), width=lambda: D.exact(z().map_w),
                   height=lambda: D.exact(z().top), wrap_lines=False),
            Window(width=1, char="│", style="fg:#606060" if self.colour else ""),
            Window(FormattedTextControl(self.panel_fragments, focusable=False), wrap_lines=False,
                   height=lambda: D.exact(z().top)),
        ])
        body = HSplit([
            top,
            Window(tx_control, height=lambda: D.exact(z().tx), wrap_lines=False),
            Window(FormattedTextControl(self.status_fragments, focusable=False), height=1),
            Window(BufferControl(self.buffer, input_processors=[BeforeInput("operator> ", style="bold")]),
                   height=1),
        ])
        root = FloatContainer(body, floats=[Float(xcursor=True, ycursor=True,
                                                  content=CompletionsMenu(max_height=8, scroll_offset=1))])
        kw = {}
        if self._io[0] is not None:
            kw["input"] = self._io[0]
        if self._io[1] is not None:
            kw["output"] = self._io[1]
        self.app = Application(layout=Layout(root, focused_element=self.buffer), key_bindings=kb, full_screen=True,
                               refresh_interval=0.5, mouse_support=False,
                               color_depth=ColorDepth.DEPTH_24_BIT if self.colour else ColorDepth.DEPTH_1_BIT,
                               **kw)
        self.app.after_render += lambda _app: self._after_render()
        return self.app

    def _after_render(self) -> None:
        self.frames += 1
        begin, self._begin = getattr(self, "_begin", None), None
        if begin is not None:  # the first frame (the prompt) is on the screen: now load the models
            begin()
        self._echoed.set()
        self._emit("frame", self.frames)

    def start_threads(self, after_first_frame: bool = False) -> None:
        """Say what the console starts with and start the worker (and the grounder's loader);
        ``after_first_frame``: once the first frame is drawn, so that loading the models does
        not hold up the prompt."""
        lp = self.loop
        m = self.s.world.map
        self.sink.print(Text(f"chatsearch: you are the security operator on {m.name}; /help lists the commands; "
                             "type where you think the bag is", style="bold"))
        if self.log_path:
            self.sink.print(Text(f"session log: {self.log_path}", style="dim"))
        for n in self._notes:
            self.sink.print(Text(f"note: {n}", style="yellow"))
        g = self.s.grounder
        if isinstance(g, StandIn):
            self.sink.print(Text(f"grounder {g.name} is loading; the fitted expert answers for it meanwhile, then "
                                 "what you said is grounded again with it", style="cyan"))
        lp.announce()
        self.publish()

        def begin():
            self.worker = threading.Thread(target=self._work, name="chatsearch-worker", daemon=True)
            self.worker.start()
            if self.load_grounder is not None:
                self.loader = threading.Thread(target=self._load_grounder, name="chatsearch-grounder", daemon=True)
                self.loader.start()

        if after_first_frame:
            self._begin = begin
        else:
            begin()

    def run(self) -> None:
        """Show the console until the operator quits."""
        self.build()
        self.start_threads(after_first_frame=True)
        try:
            self.app.run()
        finally:
            self.quit(now=True)
            if getattr(self, "worker", None) is not None:
                self.worker.join(timeout=5)
