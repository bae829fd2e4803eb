"""The chat loop: the user is the security operator; each sentence is parsed, shown, fused,
and the robot moves while the screen follows it.

``ChatLoop.handle(line)`` does one line (a sentence or a /command) and prints to its console;
``run_script(lines)`` feeds it lines (``--script``, or stdin when it is not a terminal);
``run_interactive()`` reads them with prompt-toolkit on one line (history, completion of
landmark names, relations and commands anywhere in the line; Ctrl-C cancels the line, Ctrl-D
quits); the full-screen console (``ui/console.py``) drives the same loop from a worker thread.
Nothing a user types can end the session except /quit and Ctrl-D: every error becomes a message.
"""

from __future__ import annotations

from typing import Iterable

from rich.console import Console
from rich.live import Live
from rich.text import Text

from chatsearch.agent.answers import sentence_facts
from chatsearch.agent.session import Cancelled
from chatsearch.errors import ChatsearchError
from chatsearch.sim.episode import STEP_LIMIT
from chatsearch.ui.complete import COMMANDS
from chatsearch.ui.screen import SearchScreen
from chatsearch.ui.words import Describer
from chatsearch.vocab import RELATIONS

HELP = """\
Type where you think the bag is, e.g. "the bag is near building 3" or "it's
not in front of building 8"; the robot fuses it and searches. Places by name
work too ("behind the library"), and streets, corners and places ("on
Paasivuorenkatu", "at the corner of A and B"), which the expert grounds. A correction on its own line ("sorry, I meant
5") replaces the sentence before it. Questions, orders and remarks about
others are never fused. Ask the robot: "where are you?", "where are you
going?", "how long have you searched?", "did you check behind 4?", "where do
you think it is?", "what did I tell you?". When a yes/no answer would help,
the robot asks ("Is the bag near building 7?"): answer yes, no or not sure (or
say anything else; you may ignore it); /undo takes a fused answer back.
Commands:
  /run          search until the robot finds the target (or the step limit)
  /step N       move the robot N steps (default 10)
  /undo         drop the last sentence and recompute the belief from the log
  /why          show the likelihood of the last sentence as a heatmap
  /ask          let the robot ask its most useful question now
  /map          show the screen again
  /landmarks    the places you can name (buildings, streets, corners, places)
  /relations    the relations the robot understands and the phrases for them
  /reset        start over (robot back at its start, flat belief)
  /help         this text
  /quit         leave (Ctrl-D too); the log keeps everything
Keys: Tab completes landmark names, relations and commands anywhere in the
line; PageUp / PageDown scroll the transcript; Ctrl-C cancels the sentence
being worked on (nothing fused) or stops the robot, never quits; Ctrl-D quits.
"""


def why_highlight(observations) -> str | None:
    """The landmark ``/why`` draws highlighted (in white): the sentence's first street, corner
    or place; None for a sentence about buildings only (their outlines are drawn anyway)."""
    from chatsearch.vocab import is_building_id

    return next((o.landmark for o in observations if not is_building_id(o.landmark)), None)


def clean_line(line: str) -> str:
    """Tabs to spaces, other control characters (a binary paste) dropped, ends trimmed; the
    parser refuses what is still too long, with its limit."""
    return "".join(ch if ch.isprintable() else " " if ch in "\t\r\n" else "" for ch in line).strip()


class ChatLoop:
    def __init__(self, session, console: Console, steps_per_sentence: int = 10, live: bool = False):
        self.s, self.con = session, console
        self.k, self.live = steps_per_sentence, live
        self.announced: set[int] = set()
        self.describer = Describer(session.world)
        self.grounded: set[str] = set()  # landmarks grounded before (the first time costs more)

    # -- hooks for a driver that shows progress or can stop the robot (``ui/console.py``) ----
    def phase(self, what: str | None) -> None:
        """What the loop is doing now ("parsing", "grounding building 6 (first time)"); None: done."""

    def stop_requested(self) -> bool:
        """True when the operator asked to stop the robot (checked before every step)."""
        return False

    def moved(self) -> None:
        """Called after every robot step."""

    # -- output ---------------------------------------------------------------------------
    def screen(self, **kw) -> SearchScreen:
        return SearchScreen(self.s, describer=self.describer, **kw)

    def feed_lines(self) -> list[str]:
        return [f"camera {k} sees the {self.s.target} (drawn in its view)" for k in self.s.cameras_seeing_target()]

    def announce(self) -> None:
        for k in self.s.cameras_seeing_target():
            if k not in self.announced:
                self.announced.add(k)
                self.con.print(Text(f"[camera feed] camera {k} sees the {self.s.target}", style="bold cyan"))
        if not self.s.cameras_seeing_target() and not self.announced:
            self.announced.add(0)
            self.con.print(Text(f"[camera feed] no camera sees the {self.s.target}; tinted cones show what "
                                "the cameras see empty", style="cyan"))

    def belief_brief(self, now: bool = False) -> str:
        """The belief in a few words, after a line that changed it."""
        return f"entropy{' now' if now else ''} {self.s.belief.entropy():.2f} bits"

    def robot_line(self, steps: int) -> str:
        s = self.s
        x, y = s.robot_xy()
        mx, my = s.map_estimate()
        return (f"robot: {steps} steps (step {s.step}), now at ({x:.0f}, {y:.0f}) m; "
                f"MAP ({mx:.0f}, {my:.0f}) m; {self.belief_brief()}")

    def found_message(self) -> str:
        return (f"FOUND: the robot sees the {self.s.target} after {self.s.step} steps and "
                f"{len(self.s.sentences)} sentence(s)")

    def move(self, n: int) -> None:
        """Advance the robot ``n`` steps, updating the screen as it moves."""
        s = self.s
        if s.found:
            self.con.print(self.found_message())
            return
        if self.live:
            try:
                with Live(self.screen(), console=self.con, refresh_per_second=12, transient=False) as live:
                    for _ in s.steps(n):
                        live.update(self.screen())  # rich redraws at most 12 times a second
            except KeyboardInterrupt:  # Ctrl-C stops the robot, not the session
                self.con.print(f"stopped at step {s.step}")
                return
        else:
            before = s.step
            self.phase(f"robot moving ({n} steps)" if n < STEP_LIMIT - before else "robot searching (/run)")
            for _ in s.steps(n):
                self.moved()
                if self.stop_requested():
                    self.con.print(f"stopped at step {s.step}")
                    return
            self.con.print(self.robot_line(s.step - before))
        if s.found:
            self.con.print(Text(self.found_message(), style="bold green"))
        elif s.step >= STEP_LIMIT:
            self.con.print(f"step limit {STEP_LIMIT} reached without finding the {s.target}")

    # -- one line ---------------------------------------------------------------------------
    def handle(self, raw: str) -> bool:
        """Do one line; False when the user quits."""
        line = clean_line(raw)
        if not line:
            return True
        try:
            if line.startswith("/"):
                return self.command(line)
            self.sentence(line)
        except Cancelled:  # the operator cancelled it (the full-screen console): nothing changed
            self.con.print(Text("  cancelled: nothing fused, nothing logged", style="yellow"))
        except ChatsearchError as e:
            self.con.print(Text(f"! {e}", style="red"))
        except Exception as e:  # noqa: BLE001 - the session must survive anything typed
            self.con.print(Text(f"! internal error ({type(e).__name__}: {e}); the session goes on, "
                                "please report this", style="red"))
        return True

    def ask(self, force: bool = False) -> None:
        """Let the robot pose its question, if one is worth it (``--ask auto``) or ``force``d."""
        q = self.s.maybe_ask(force=force)
        if q is not None:
            unit = "bits" if q.score == "eig" else "steps"
            why = "asked first" if q.kind == "cameras" else f"expected gain {q.gain:.2f} {unit}"
            self.con.print(Text(f"robot asks: {q.text} (yes / no / not sure; {why})", style="bold magenta"))
        elif force and self.s.open_question is not None:
            self.con.print(f"robot is still waiting for an answer to: {self.s.open_question.text}")
        elif force:
            self.con.print("robot has no question to ask now")

    def reply(self, res) -> None:
        q = res.question
        if res.error:
            self.con.print(Text(f"  ! {res.error.rstrip('.')}; nothing fused", style="red"))
        elif res.observations or res.fused:
            facts = "; ".join(sentence_facts(res, self.s.target))
            self.con.print(Text(f"  understood: {res.reply} to {q.text!r}: fused {facts}", style="green"))
            self.con.print(f"  fused in {res.seconds * 1000:.0f} ms; {self.belief_brief(True)}")
            self.move(self.k)
        else:
            self.con.print(f"  understood: {res.reply} to {q.text!r}: nothing fused")

    def sentence(self, line: str) -> None:
        self._sentence(line)
        self.ask()

    def _sentence(self, line: str) -> None:
        self.phase("parsing")
        res = self.s.interpret(line)  # show what was understood before anything is fused
        self.phase(self.grounding_phase(res.observations))
        if res.kind == "reply":
            self.reply(self.s.fuse(res))
            return
        said = {}
        if res.observations:
            for o in res.observations:
                said[o] = self.expert_note(o)
                self.con.print(Text(f"  understood: target {o.target}, relation {o.relation!r}, landmark "
                                    f"{o.landmark}, {'negated' if o.negated else 'positive'}{said[o]}",
                                    style="green"))
        res = self.s.fuse(res)
        for o in res.observations:  # a grounder that refused the kind only when asked
            if not said.get(o) and self.expert_note(o):
                self.con.print(Text(f"  {o.landmark}{self.expert_note(o)}", style="yellow"))
        if res.answer is not None:  # the operator asked: the robot answers, nothing is fused
            self.con.print(Text(f"robot: {res.answer}", style="bold magenta"))
            return
        if not res.fused:
            why = (res.error or "").rstrip(".")
            self.con.print(Text(f"  ! {why}" + ("" if "nothing fused" in why else "; nothing fused"), style="red"))
            return
        for n in res.notes:  # fused, but part of the sentence could not be used
            self.con.print(Text(f"  ! {n}", style="yellow"))
        if res.replaces_last:
            self.con.print("  (the correction replaces the previous sentence)")
        self.con.print(f"  fused in {res.seconds * 1000:.0f} ms; {self.belief_brief(True)}")
        self.move(self.k)

    def expert_note(self, o) -> str:
        """" (street: grounded by the expert)" where the expert grounds ``o`` for a session
        grounder that takes buildings only; "" otherwise."""
        kind = getattr(self.s, "expert_grounds", lambda _o: None)(o)
        return f" ({kind}: grounded by the expert)" if kind else ""

    def grounding_phase(self, obs) -> str:
        """"grounding building 6 (first time)": a landmark not grounded before costs more."""
        if not obs:
            return "working"
        names = sorted({o.landmark for o in obs})
        first = [n for n in names if n not in self.grounded]
        self.grounded.update(names)
        return "grounding " + ", ".join(names) + (" (first time)" if first else "")

    def landmarks_text(self) -> str:
        from chatsearch.agent.answers import compass

        m = self.s.world.map
        mx, my = (m.bounds[0] + m.bounds[2]) / 2, (m.bounds[1] + m.bounds[3]) / 2
        out = [f"{len(m.buildings)} buildings on {m.name} (numbered north to south, west to east):"]
        for b in m.buildings:
            c = b.footprint.centroid
            where = ("in the middle" if max(abs(c.x - mx) / m.width, abs(c.y - my) / m.height) < 0.15
                     else f"in the {compass(c.x - mx, c.y - my)}")
            names = [n for n in (getattr(b, "name", None), *getattr(b, "aliases", ())) if n]
            out.append(f"  {b.id}" + (f" ({', '.join(names)})" if names else "")
                       + f": {where} of the map, {len(b.entrances)} entrance(s)")
        groups = [("streets", [s.name for s in m.streets]),
                  ("corners", [" & ".join(x.streets) for x in m.intersections]),
                  ("places", [f"{p.id} ({p.category})" for p in m.places])]
        for title, names in groups:
            if names:
                out.append(f"{title}: " + ", ".join(names))
        return "\n".join(out)

    @staticmethod
    def relations_text() -> str:
        from chatsearch.vocab import SYNONYMS

        out = ["relations (phrases that mean the same in brackets; add \"not\" to negate):"]
        for r in RELATIONS:
            more = sorted(p for p, (rel, neg) in SYNONYMS.items() if rel == r and p != r)
            out.append(f"  {r}" + (f" ({', '.join(more)})" if more else ""))
        return "\n".join(out)

    def command(self, line: str) -> bool:
        cmd, *args = line.split()
        cmd = cmd.lower()
        s = self.s
        if cmd == "/quit":
            return False
        if cmd == "/help":
            self.con.print(HELP)
        elif cmd == "/map":
            self.con.print(self.screen())
        elif cmd == "/landmarks":
            self.con.print(Text(self.landmarks_text()))
        elif cmd == "/relations":
            self.con.print(Text(self.relations_text()))
        elif cmd == "/run":
            self.move(STEP_LIMIT - s.step)
        elif cmd == "/step":
            n = 10
            if args:
                try:
                    n = int(args[0])
                    if n < 1:
                        raise ValueError
                except ValueError:
                    self.con.print(Text(f"! /step needs a positive whole number of steps, got {args[0]!r}",
                                        style="red"))
                    return True
            self.move(n)
            self.ask()
        elif cmd == "/ask":
            self.ask(force=True)
        elif cmd == "/undo":
            gone = s.undo()
            if gone is None:
                self.con.print("nothing to undo: no sentence has been fused")
            else:
                self.con.print(f"dropped {gone.text!r}; belief recomputed from {len(s.sentences)} sentence(s) "
                               f"and {s.step} step(s); {self.belief_brief()}")
        elif cmd == "/why":
            sent, L = s.last_likelihood()
            if sent is None:
                self.con.print("nothing fused yet: /why shows the likelihood of the last fused sentence")
            else:
                self.con.print(self.screen(heat=L, highlight=why_highlight(sent.observations),
                                           caption=f"likelihood of {sent.text!r}: "
                                           + "; ".join(sentence_facts(sent, s.target))))
        elif cmd == "/reset":
            s.reset()
            self.announced.clear()
            self.con.print("reset: robot back at its start, flat belief, no sentences")
            self.announce()
        else:
            close = [c for c in COMMANDS if c.startswith(cmd[:2])]
            self.con.print(Text(f"! unknown command {cmd!r}; commands: {' '.join(COMMANDS)}"
                                + (f" (did you mean {close[0]}?)" if close else ""), style="red"))
        return True

    # -- drivers ------------------------------------------------------------------------------
    def start(self) -> None:
        self.con.print(Text(f"chatsearch: you are the security operator on {self.s.world.map.name}; "
                            "/help lists the commands", style="bold"))
        try:
            self.s.warm_up()
        except ChatsearchError as e:  # e.g. a map too small for the network: said at once, not mid-dialogue
            self.con.print(Text(f"! grounder {getattr(self.s.grounder, 'name', '?')}: {e}", style="red"))
        self.con.print(self.screen())
        self.announce()

    def run_script(self, lines: Iterable[str], echo: bool = True) -> None:
        self.start()
        for raw in lines:
            if echo:
                self.con.print(Text(f"> {clean_line(raw)}", style="bold"))
            if not self.handle(raw):
                break
        self.con.print(self.screen(status=self.found_message() if self.s.found else "not found yet"))

    def run_interactive(self, history_file=None) -> None:
        from prompt_toolkit import PromptSession

        from chatsearch.ui.complete import completion_phrases, line_history, make_completer

        history = line_history(history_file)
        ps = PromptSession(history=history, completer=make_completer(completion_phrases(self.s)))
        self.start()
        while True:
            try:
                line = ps.prompt("operator> ")
            except KeyboardInterrupt:  # Ctrl-C: cancel this line
                continue
            except EOFError:  # Ctrl-D: quit
                break
            if not self.handle(line):
                break
        self.con.print("bye; the session log has everything" if self.s.log else "bye")
