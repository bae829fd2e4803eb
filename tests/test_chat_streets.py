"""Streets, corners and places in the chat: the parser offers every kind of landmark, the expert
grounds the kinds a learned grounder does not take (and says so), a relation that does not apply
is reported and nothing fused, completion and /landmarks list them, /why highlights them, and a
resume rebuilds the same belief. Rule parser and expert grounder only (fast)."""

from __future__ import annotations

import io
import time

import numpy as np
import pytest
from rich.console import Console

from chatsearch.agent.session import SearchSession, SessionLog, read_log
from chatsearch.ground.base import building_for, clip
from chatsearch.ground.expert import ExpertGrounder
from chatsearch.parse.base import ParseContext
from chatsearch.parse.rules import RuleParser
from chatsearch.parse.tuned import build_utterance
from chatsearch.parse.utterance import Fact
from chatsearch.sim.scenario import random_scenario
from chatsearch.ui.chat import ChatLoop
from chatsearch.world.regions import load_map

MAP = "helsinki-paasivuorenkatu"
CORNER = "corner of Paasivuorenkatu and Saariniemenkatu"
SCRIPT = ["it's on Paasivuorenkatu", "the bag is at the corner of Paasivuorenkatu and Saariniemenkatu",
          "it is near Nyrkkeilijät"]


@pytest.fixture(scope="module")
def expert():
    return ExpertGrounder.load()


@pytest.fixture(scope="module")
def ctx():
    return ParseContext.from_map(load_map(MAP))


class BuildingsOnly:
    """A fake learned grounder that takes buildings only and does not say so up front: another
    kind raises ``KindNotSupported`` (as FP-LGN does); ``learn`` records what it was given."""

    name = "fake"

    def __init__(self, expert):
        self._e, self.calls, self.learned = expert, [], []

    def likelihood(self, obs, m, grid):
        building_for(self.name, m, obs.landmark)  # KindNotSupported for a street, corner or place
        self.calls.append(obs.landmark)
        return clip(self._e.likelihood(obs, m, grid) ** 2)

    def learn(self, m, grid, landmark, should_stop=None):
        building_for(self.name, m, landmark)
        self.learned.append(landmark)


def session(grounder, log=None):
    return SearchSession(random_scenario(MAP, 0), RuleParser(), grounder, seed=0, log=log)


def dialogue(s, lines, steps=0):
    out = io.StringIO()
    ChatLoop(s, Console(file=out, width=140, no_color=True), steps_per_sentence=steps).run_script(lines)
    return out.getvalue()


@pytest.mark.parametrize("text,want", [
    ("it's on Paasivuorenkatu", [("at", "Paasivuorenkatu", False)]),
    ("the bag is not on paasivuorenkatu", [("at", "Paasivuorenkatu", True)]),
    ("at the corner of Paasivuorenkatu and Saariniemenkatu", [("at", CORNER, False)]),
    ("near Saariniemenkatu & Paasivuorenkatu", [("near", CORNER, False)]),
    ("it is near Paasivuorenkatu and Pitkänsillanranta",  # no corner of these two: two streets
     [("near", "Paasivuorenkatu", False), ("near", "Pitkänsillanranta", False)]),
    ("near Nyrkkeilijät", [("near", "Nyrkkeilijät", False)]),
    ("next to nyrkkeilijat", [("next to", "Nyrkkeilijät", False)]),
    ("behind Studio Siltasaari", [("behind", "building 3", False)]),  # a building's alias
    ("behind building 5", [("behind", "building 5", False)]),
])
def test_the_rule_parser_reads_every_kind(ctx, text, want):
    got = ctx.canonical_observations(RuleParser().parse(text, ctx))
    assert [(o.relation, o.landmark, o.negated) for o in got] == want


def test_the_context_offers_every_kind_with_its_id(ctx):
    assert ctx.canonical("paasivuorenkatu") == "Paasivuorenkatu" and ctx.kind("paasivuorenkatu") == "street"
    assert ctx.canonical("saariniemenkatu and paasivuorenkatu") == CORNER and ctx.kind(CORNER) == "intersection"
    assert ctx.kind("nyrkkeilijät") == "place" and ctx.canonical("vuorovaikutus-reliefi") == "building 2"
    only = ParseContext.from_map(load_map(MAP), kinds=("building",))
    assert "paasivuorenkatu" not in only.landmarks and "building 1" in only.landmarks


@pytest.mark.parametrize("place,want", [
    ("Paasivuorenkatu", "Paasivuorenkatu"), ("the corner of Paasivuorenkatu and Saariniemenkatu", CORNER),
    ("saariniemenkatu and paasivuorenkatu", CORNER), ("nyrkkeilijat", "Nyrkkeilijät"),
])
def test_the_llm_parsers_resolution_finds_every_kind(ctx, place, want):
    u = build_utterance("x", "observation", [Fact("bag", "near", place, False)], ctx)
    assert [o.landmark for o in u.observations] == [want] and not u.ambiguous


def test_a_dialogue_about_a_street_a_corner_and_a_place_is_fused_and_resumed(expert, tmp_path):
    log = SessionLog(tmp_path / "s.jsonl")
    s = session(expert, log)
    log.write(s.header())
    p0 = s.belief.posterior.copy()
    text = dialogue(s, SCRIPT + ["the bag is inside Paasivuorenkatu", "/why", "what did I tell you?"])
    assert len(s.sentences) == 3 and s.said == 5
    assert [o.landmark for x in s.sentences for o in x.observations] == ["Paasivuorenkatu", CORNER, "Nyrkkeilijät"]
    assert "'inside' does not apply to a street" in text and "nothing fused" in text
    assert "grounded by the expert" not in text  # the session's grounder is the expert
    assert "Nyrkkeilijät (place)" in text  # /why after the place sentence highlights it
    assert "You told me 3 thing(s)" in text and "at Paasivuorenkatu" in text
    assert not np.allclose(s.belief.posterior, p0)
    log.close()
    recs = read_log(tmp_path / "s.jsonl")[1]
    assert [r["fused"] for r in recs if r["type"] == "sentence"] == [True, True, True, False, False]
    again = SearchSession.resume(tmp_path / "s.jsonl", RuleParser(), expert)
    np.testing.assert_allclose(again.belief.posterior, s.belief.posterior, rtol=1e-9, atol=1e-15)


def test_why_after_a_street_sentence_highlights_the_street(expert):
    s = session(expert)
    text = dialogue(s, ["it's on Paasivuorenkatu", "/why"])
    assert "= Paasivuorenkatu (street centre line)" in text


def test_a_learned_grounder_leaves_streets_to_the_expert_visibly(expert, tmp_path):
    fake = BuildingsOnly(expert)
    log = SessionLog(tmp_path / "s.jsonl")
    s = session(fake, log)
    log.write(s.header())
    text = dialogue(s, ["the bag is near building 3"] + SCRIPT + ["the bag is inside Paasivuorenkatu"])
    assert len(s.sentences) == 4 and "building 3" in fake.calls  # (and building 1: the warm-up)
    assert all(n.startswith("building ") for n in fake.calls)
    assert "  Paasivuorenkatu (street: grounded by the expert)" in text  # said once the grounder refused it
    assert "(intersection: grounded by the expert)" in text and "(place: grounded by the expert)" in text
    assert "'inside' does not apply to a street" in text
    want = expert.likelihood(s.sentences[1].observations[0], s.world.map, s.world.grid)
    np.testing.assert_allclose(s.sentences[1].raw, want)  # the expert's map, not a squared one
    log.close()
    again = SearchSession.resume(tmp_path / "s.jsonl", RuleParser(), BuildingsOnly(expert))
    np.testing.assert_allclose(again.belief.posterior, s.belief.posterior, rtol=1e-9, atol=1e-15)


@pytest.mark.torch
def test_learned_grounders_declare_the_kinds_their_weights_know():
    pytest.importorskip("torch")
    from chatsearch.ground.base import weights_kinds
    from chatsearch.ground.fplgn import LGNGrounder
    from chatsearch.registry import create

    assert LGNGrounder.kinds == ("building",)  # weights without the entry
    assert create("grounder", "fplgn").kinds == ("building", "street", "intersection", "place")
    assert weights_kinds("fplgn") == ("building", "street", "intersection", "place")
    assert create("grounder", "clgn").kinds == weights_kinds("clgn") == ("building",)


def test_the_console_never_sends_a_street_to_the_learned_grounder(expert, tmp_path):
    from chatsearch.ui.console import OperatorConsole, StandIn

    fake = BuildingsOnly(expert)
    s = session(StandIn("fake", expert))
    con = OperatorConsole(s, steps_per_sentence=0, load_grounder=lambda: fake)
    con.start_threads()
    try:
        for line in ["it's on Paasivuorenkatu", "the bag is near building 4", "near Nyrkkeilijät"]:
            con.submit(line)

        def done():
            return len(s.sentences) == 3 and con.busy is None and s.grounder.learned is not None \
                and not s.grounder.pending

        end = time.time() + 60
        while time.time() < end and not done():
            time.sleep(0.02)
        assert done()
        assert con.grounder_error is None
        assert all(n.startswith("building ") for n in fake.learned + fake.calls)
        text = "\n".join(obj.plain for _, obj in con.sink.snapshot())
        assert "landmark Paasivuorenkatu, positive (street: grounded by the expert)" in text, text
        assert "landmark Nyrkkeilijät, positive (place: grounded by the expert)" in text
    finally:
        con.quit(now=True)
        con.worker.join(timeout=5)


def test_completion_and_landmarks_offer_streets_and_places(expert):
    from prompt_toolkit.document import Document

    from chatsearch.ui.complete import completion_phrases, make_completer

    s = session(expert)
    comp = make_completer(completion_phrases(s))

    def complete(text):
        return [c.text for c in comp.get_completions(Document(text), None)]

    assert "Paasivuorenkatu" in complete("it's on Paasi")
    assert "Nyrkkeilijät" in complete("near nyrk")
    assert CORNER in complete("at the corner of Paa")
    assert complete("it's behind buil")[:3] == ["building 1", "building 2", "building 3"]
    text = dialogue(s, ["/landmarks"])
    assert "streets: Paasivuorenkatu, Pitkänsillanranta, Saariniemenkatu" in text
    assert "corners: Paasivuorenkatu & Saariniemenkatu" in text
    assert "places: Nyrkkeilijät (artwork), Paasivuoren puistikko (park)" in text
    assert text.index("building 14") < text.index("streets:")
