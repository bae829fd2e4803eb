"""The operator's console (``ui/console.py``) in process: the worker thread takes the lines while
the input side never waits, Ctrl-C cancels a sentence (nothing fused, nothing logged) or stops
the robot, the stand-in grounder is replaced and the belief grounded again, the screen's parts
fit 80 x 24 and 160 x 50, completion works anywhere in the line, and the cheap checks come
before any model loads. The real program in a pseudo-terminal: ``test_console_pty.py``."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from chatsearch.agent.session import SearchSession, SessionLog, read_log
from chatsearch.cli import main
from chatsearch.ground.expert import ExpertGrounder
from chatsearch.parse.rules import RuleParser
from chatsearch.sim.scenario import random_scenario
from chatsearch.ui.complete import completion_phrases, make_completer
from chatsearch.ui.console import OperatorConsole, StandIn
from chatsearch.world.regions import DEFAULT_MAP


class GatedParser:
    """A fake parser: the rule parser, held at a gate until the test opens it."""

    name = "gated"

    def __init__(self):
        self.rules, self.gate, self.entered = RuleParser(), threading.Event(), threading.Event()

    def parse(self, text, context):
        self.entered.set()
        assert self.gate.wait(30)
        return self.rules.parse(text, context)


class HalfGrounder:
    """A fake learned grounder: the expert's likelihood squared (so it differs from the expert)."""

    name = "half"

    def __init__(self):
        self.expert = ExpertGrounder.load()

    def likelihood(self, obs, m, grid):
        return np.clip(self.expert.likelihood(obs, m, grid) ** 2, 1e-4, 1 - 1e-4)


def wait_for(cond, timeout=30.0):
    end = time.time() + timeout
    while time.time() < end:
        if cond():
            return True
        time.sleep(0.02)
    return False


def transcript(con) -> str:
    return "\n".join(obj.plain for _, obj in con.sink.snapshot())


@pytest.fixture
def logged(tmp_path):
    def make(parser, grounder, load_grounder=None, ask="never"):
        log = SessionLog(tmp_path / "s.jsonl")
        s = SearchSession(random_scenario(DEFAULT_MAP, 0), parser, grounder, seed=0, log=log, ask=ask)
        log.write(s.header())
        con = OperatorConsole(s, steps_per_sentence=3, load_grounder=load_grounder)
        con.start_threads()
        return s, con, tmp_path / "s.jsonl"
    return make


def test_a_sentence_in_progress_is_cancelled_and_nothing_is_fused(logged):
    parser = GatedParser()
    s, con, log = logged(parser, ExpertGrounder.load())
    before = s.belief.posterior
    con.submit("the bag is near building 3")
    assert parser.entered.wait(10)  # the worker is parsing; this thread was never held up
    con.submit("the bag is near building 5")  # typed meanwhile: queued
    assert con.busy == "the bag is near building 3" and list(con.queue) == ["the bag is near building 5"]
    assert "parsing" in con.status_fragments()[0][1]
    assert con.interrupt() == "cancelled"
    parser.gate.set()
    assert wait_for(lambda: con.busy is None and not con.queue and len(s.sentences) == 1)
    text = transcript(con)
    assert "cancelled: nothing fused, nothing logged" in text and "Ctrl-C: cancelling" in text
    assert [x.text for x in s.sentences] == ["the bag is near building 5"] and s.said == 1
    _, recs = read_log(log)
    assert [r["text"] for r in recs if r["type"] == "sentence"] == ["the bag is near building 5"]
    assert before is not s.belief.posterior
    con.quit(now=True)


def test_ctrl_c_stops_the_robot_and_the_session_goes_on(logged):
    s, con, log = logged(RuleParser(), ExpertGrounder.load())
    con.submit("/run")
    assert wait_for(lambda: con.busy == "/run" and s.step > 5)
    con.interrupt()
    assert wait_for(lambda: con.busy is None)
    assert not s.found and f"stopped at step {s.step}" in transcript(con)
    con.submit("/undo")
    assert wait_for(lambda: "nothing to undo" in transcript(con))
    con.quit(now=False)
    assert wait_for(lambda: not con.worker.is_alive())


def test_the_stand_in_is_replaced_and_the_belief_grounded_again(logged):
    gate = threading.Event()
    half = HalfGrounder()

    def load():
        assert gate.wait(30)
        return half

    s, con, log = logged(RuleParser(), StandIn("half", ExpertGrounder.load()), load_grounder=load)
    assert con.snap.grounder.name == "half (loading; the expert meanwhile)"
    con.submit("the bag is near building 3")
    con.submit("it is not north of building 5")
    assert wait_for(lambda: len(s.sentences) == 2 and con.busy is None)
    gate.set()
    assert wait_for(lambda: "half has grounded building 5" in transcript(con) and not s.grounder.pending)
    text = transcript(con)
    assert "grounder half is ready; grounding building 3, building 5 with it" in text
    assert "half has grounded building 5: 1 sentence(s) about it grounded again; most likely:" in text
    assert wait_for(lambda: con.snap.grounder.name == "half")  # the next snapshot, published after the line
    assert read_log(log)[0]["grounder"] == "half"
    con.submit("it is behind building 7")  # a landmark it has not grounded: the expert's, then refined
    assert wait_for(lambda: "half has grounded building 7" in transcript(con) and not s.grounder.pending)
    assert "the expert's likelihood for building 7 until half has grounded it" in transcript(con)
    con.quit(now=False)
    assert wait_for(lambda: not con.worker.is_alive())
    again = SearchSession.resume(log, RuleParser(), half)  # what a resume rebuilds: the same belief
    np.testing.assert_allclose(again.belief.posterior, s.belief.posterior, rtol=1e-9, atol=1e-15)


class AheadGrounder(HalfGrounder):
    """A fake learned grounder that keeps whole landmarks (``learn``) in a cache of ``cap``; the
    first landmark grounded ahead of need waits until a line interrupts it."""

    def __init__(self, cap: int):
        super().__init__()
        self.cap, self.learned, self.stopped = cap, [], []
        self.hold = threading.Event()

    def capacity(self, grid) -> int:
        return self.cap

    def learn(self, m, grid, landmark, should_stop=None):
        from chatsearch.errors import Interrupted

        if should_stop is not None and should_stop():  # as the real one: checked between batches
            raise Interrupted(f"grounding {landmark} was interrupted")
        if len(self.learned) == 1 and not self.stopped:  # the first one ahead of need: until a line comes
            while not should_stop():
                time.sleep(0.01)
            self.stopped.append(landmark)
            raise Interrupted(f"grounding {landmark} was interrupted")
        self.learned.append(landmark)


def test_the_learned_grounder_grounds_landmarks_ahead_of_need_and_gives_way_to_lines(logged):
    ahead = AheadGrounder(cap=6)  # the stand-in trusts 5, and grounds ahead while it holds under 4
    s, con, log = logged(RuleParser(), StandIn("half", ExpertGrounder.load()), load_grounder=lambda: ahead)
    assert wait_for(lambda: ahead.stopped == [] and con.background and "ahead of need" in con.background)
    ids = [b.id for b in s.world.map.buildings]
    con.submit(f"the bag is near {ids[0]}")  # the landmark it warmed up on at load: the learned one's
    assert wait_for(lambda: len(s.sentences) == 1 and con.busy is None)
    assert ahead.stopped == [ids[1]]  # the line interrupted the landmark in progress ...
    assert wait_for(lambda: "has grounded 4 of the" in transcript(con))  # ... which was done after it
    assert ahead.learned == ids[:4] and list(s.grounder.known) == ids[:4]
    assert "the expert's likelihood" not in transcript(con) and not s.grounder.pending
    con.submit(f"the bag is not behind {ids[2]}")  # held: the learned grounder answers at once
    assert wait_for(lambda: len(s.sentences) == 2 and con.busy is None)
    assert "the expert's likelihood" not in transcript(con)
    con.quit(now=False)
    assert wait_for(lambda: not con.worker.is_alive())


def test_quitting_stops_grounding_ahead_of_need(logged):
    ahead = AheadGrounder(cap=40)  # its first landmark ahead of need waits until told to stop
    s, con, log = logged(RuleParser(), StandIn("half", ExpertGrounder.load()), load_grounder=lambda: ahead)
    assert wait_for(lambda: con.background and "ahead of need" in con.background)
    con.quit(now=False)
    assert wait_for(lambda: not con.worker.is_alive(), timeout=10)
    assert ahead.stopped and read_log(log)[0]["type"] == "session"


@pytest.mark.parametrize("cols,rows", [(80, 24), (160, 50)])
def test_the_screen_fits_the_terminal(logged, cols, rows, monkeypatch):
    s, con, _ = logged(RuleParser(), ExpertGrounder.load())
    con.submit("the bag is near building 3")
    assert wait_for(lambda: len(s.sentences) == 1 and con.busy is None)
    monkeypatch.setattr(con, "_size", lambda: (cols, rows))
    z = con.sizes()
    assert z.top + z.tx + 2 == rows and z.map_w + 1 + z.panel_w == cols

    def lines(frags):
        return "".join(t for _, t in frags).split("\n")

    drawn = lines(con.map_fragments())
    assert len(drawn) <= z.top and max(len(ln) for ln in drawn) <= z.map_w and "R" in "".join(drawn)
    panel = "\n".join(lines(con.panel_fragments()))
    assert "most likely: " in panel and "legend" in panel and "entropy" not in panel
    tx = lines(con.transcript_fragments())
    assert len(tx) <= z.tx and any("understood" in ln or "robot:" in ln for ln in tx)
    status = lines(con.status_fragments())
    assert len(status) == 1 and len(status[0]) <= cols and status[0].startswith("ready")
    con.quit(now=True)


def test_no_color_draws_without_colour(logged, monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    s, con, _ = logged(RuleParser(), ExpertGrounder.load())
    assert not con.colour
    frags = con.map_fragments() + con.panel_fragments()
    assert not any("fg:" in st or "bg:" in st for st, _ in frags)
    assert "C12" in "".join(t for _, t in con.map_fragments())  # camera 12 sees the bag
    con.quit(now=True)


def test_completion_anywhere_in_the_line():
    from prompt_toolkit.document import Document

    s = SearchSession(random_scenario(DEFAULT_MAP, 0), RuleParser(), ExpertGrounder.load(), seed=0)
    comp = make_completer(completion_phrases(s))

    def complete(text):
        return [c.text for c in comp.get_completions(Document(text), None)]

    assert complete("it's behind buil")[:3] == ["building 1", "building 2", "building 3"]
    assert "in front of" in complete("the bag is in fr")
    assert complete("/la") == ["/landmarks"] and "/relations" in complete("/re")
    assert complete("not north of building 1")[:1] == ["building 10"]


def test_landmarks_and_relations_commands(tmp_path):
    from io import StringIO

    from rich.console import Console

    from chatsearch.ui.chat import ChatLoop

    s = SearchSession(random_scenario(DEFAULT_MAP, 0), RuleParser(), ExpertGrounder.load(), seed=0)
    out = StringIO()
    ChatLoop(s, Console(file=out, width=120, no_color=True)).run_script(["/landmarks", "/relations"])
    text = out.getvalue()
    assert "14 buildings on helsinki-paasivuorenkatu" in text and "building 14:" in text
    assert "in front of (at the front of)" in text and "next to (" in text


def test_cheap_checks_come_before_any_model_loads(tmp_path, monkeypatch, capsys):
    import chatsearch.agent.parts as parts

    def no_models(*a, **k):
        raise AssertionError("a model was loaded before the checks")

    monkeypatch.setattr(parts, "make_parser", no_models)
    monkeypatch.setattr(parts, "make_grounder", no_models)
    empty = tmp_path / "empty.txt"
    empty.write_text("\n  \n")
    cases = [(["--script", str(empty)], "is empty"),
             (["--map", str(tmp_path / "nowhere.geojson"), "--script", str(empty)], "nowhere.geojson"),
             (["--map", "no-such-region"], "no-such-region"),
             (["--log", "/dev/null/x.jsonl"], "cannot write the session log")]
    for extra, msg in cases:
        assert main(["chat", *extra]) == 2, extra
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0] and "Traceback" not in err[0], err


def test_a_log_torn_by_a_crash_resumes_and_appends_on_a_line_of_its_own(tmp_path):
    log = tmp_path / "t.jsonl"
    sl = SessionLog(log)
    s = SearchSession(random_scenario(DEFAULT_MAP, 0), RuleParser(), ExpertGrounder.load(), seed=0, log=sl)
    sl.write(s.header())
    s.say("the bag is near building 3")
    list(s.steps(2))
    sl.close()
    with open(log, "a") as f:
        f.write('{"type": "step", "step": 2, "ce')  # killed in the middle of a write
    again = SearchSession.resume(log, RuleParser(), ExpertGrounder.load())
    assert again.step == 2 and [x.text for x in again.sentences] == ["the bag is near building 3"]
    again.log = SessionLog(log)
    list(again.steps(1))
    again.log.close()
    assert read_log(log)[1][-1]["type"] == "step" and log.read_text().count("\n") == len(log.read_text().splitlines())


def test_page_up_scrolls_the_transcript_back(logged, monkeypatch):
    s, con, _ = logged(RuleParser(), ExpertGrounder.load())
    monkeypatch.setattr(con, "_size", lambda: (80, 24))
    con.submit("/help")
    assert wait_for(lambda: con.busy is None and "/relations" in transcript(con))

    def shown():
        return "".join(t for _, t in con.transcript_fragments())

    assert "Ctrl-D quits" in shown() and "/run" not in shown()  # the end of the help
    for _ in range(10):
        if "/run " in shown():
            break
        con.scroll(+1)
    assert "/run " in shown() and "lines up (PageDown)" in "".join(t for _, t in con.status_fragments())
    con.submit("/undo")  # a new line brings the newest lines back
    assert con.tx_scroll == 0
    con.quit(now=True)
