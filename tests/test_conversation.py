"""The conversation: the robot answers questions (never fusing them), asks yes/no questions,
fuses the replies; everything logged and replayed; the simulated operator's answers and the
human-robot-ask experiment mode (SIMULATED operator)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from rich.console import Console

from chatsearch.agent.answers import Places, looks_like_question, short_reply, topic_of
from chatsearch.agent.questions import ASK_RELATIONS, BLOCK, QuestionChooser, _blocks, unseen_likelihood
from chatsearch.agent.session import LogError, SearchSession, SessionLog, read_log
from chatsearch.cli import main
from chatsearch.fusion.belief import Belief
from chatsearch.ground.expert import ExpertGrounder
from chatsearch.parse.rules import RuleParser
from chatsearch.sim.episode import World
from chatsearch.sim.scenario import random_scenario
from chatsearch.ui.chat import ChatLoop
from chatsearch.vocab import Observation
from chatsearch.world.regions import DEFAULT_MAP

SEED = 0  # on the default map a camera sees the bag in this scenario

QUESTIONS = {  # question -> the topic its answer must be about
    "where are you?": "position",
    "are you near building 12?": "position",
    "where are you going?": "heading",
    "how long have you been searching?": "time",
    "did you check behind building 4 already?": "seen",
    "where do you think it is?": "belief",
    "is it north of building 6?": "belief",
    "what did I tell you?": "told",
}


@pytest.fixture(scope="module")
def expert():
    return ExpertGrounder.load()


@pytest.fixture(scope="module")
def rules(expert):
    return RuleParser(), expert


@pytest.fixture(scope="module")
def llm(expert):
    from chatsearch.parse.base import get_parser

    return get_parser("llm"), expert


def session(parts, log=None, seed=SEED, ask="auto"):
    s = SearchSession(random_scenario(DEFAULT_MAP, seed), *parts, seed=seed, log=log, ask=ask)
    if log is not None:
        log.write(s.header())
    return s


def ask_relation(s):
    """The robot's first question is "Does any camera show the bag?"; answered "not sure" (which
    fuses nothing), the next one is a question about a building."""
    q = s.maybe_ask()
    assert q is not None and q.kind == "cameras" and q.text == "Does any camera show the bag?"
    res = s.say("not sure")
    assert res.reply == "unsure" and not res.fused and not s.sentences
    q = s.maybe_ask()
    assert q is not None and q.kind == "relation"
    return q


# -- answers ------------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["rules", pytest.param("llm", marks=pytest.mark.llm)])
def test_every_question_kind_is_answered_and_nothing_is_fused(which, request):
    parts = request.getfixturevalue(which)
    s = session(parts)
    s.say("the bag is near building 3")
    list(s.steps(12))
    before, n = s.belief.posterior.copy(), len(s.sentences)
    for text, topic in QUESTIONS.items():
        res = s.say(text)
        assert res.kind == "question" and not res.fused and res.topic == topic, (text, res)
        assert res.answer and res.answer[-1] in ".?", (text, res.answer)
    assert np.array_equal(s.belief.posterior, before) and len(s.sentences) == n


def test_answers_say_what_the_belief_map_and_record_hold(rules):
    s = session(rules, ask="never")
    s.say("the bag is near building 3")
    s.say("the bag is north of building 14")  # far from building 3: the two disagree
    list(s.steps(15))
    pos = s.say("where are you?").answer
    x, y = s.robot_xy()
    assert f"({x:.0f}, {y:.0f}) m" in pos and "building" in pos
    far = s.say("are you near building 14?").answer
    assert far.startswith("No:")  # the robot starts far from building 14
    top = Places(s.world.map, s.world.grid, s.world.reachable).top(s.belief.posterior)
    belief = s.say("where do you think it is?").answer
    assert top and belief.startswith("Most likely: " + top[0][0]) and f"{100 * top[0][1]:.0f} %" in belief
    told = s.say("what did I tell you?").answer
    r, c = s.belief.map_estimate()
    doubted = min(s.sentences, key=lambda x: x.raw[r, c])
    assert "You told me 2 thing(s)" in told and f'I doubt "{str(doubted.observations[0]).replace("bag is", "the bag is")}' in told
    took = s.say("how long have you been searching?").answer
    assert "searched for 15 steps" in took


def test_did_you_check_reports_the_seen_share(rules):
    s = session(rules, ask="never")
    o = Observation("bag", "near", "building 3")
    R = s.chooser().region(o.landmark, o.relation)
    before = s.say("did you check near building 3?").answer
    assert "I saw 0 % of it" in before
    list(s.steps(30))
    mine = float(((s.seen_step >= 0) & R).sum() / R.sum())
    after = s.say("did you check near building 3?").answer
    assert f"I saw {100 * mine:.0f} % of it" in after and "steps ago" in after


def test_question_detection_and_topics():
    assert looks_like_question("where are you") and looks_like_question("the bag is near 3?")
    assert not looks_like_question("the bag is near building 3")
    assert topic_of("where are you heading?") == "heading" and topic_of("what's the weather like") == "help"


# -- short replies --------------------------------------------------------------------------
@pytest.mark.parametrize("text,want", [("yes", "yes"), ("Yes.", "yes"), ("yep", "yes"), ("no", "no"),
                                       ("Nope!", "no"), ("no, it isn't", "no"), ("not sure", "unsure"),
                                       ("I can't tell", "unsure"), ("no idea", "unsure"), ("don't know", "unsure")])
def test_short_replies(text, want):
    assert short_reply(text) == (want, "")


def test_a_leading_yes_or_no_keeps_the_rest_and_sentences_are_no_short_reply():
    assert short_reply("no, it's behind building 4") == ("no", "it's behind building 4")
    assert short_reply("the bag is near building 3") is None and short_reply("nothing near 4") is None


# -- the robot's questions ------------------------------------------------------------------
@pytest.mark.slow
def test_a_question_answered_no_fuses_the_negated_observation(rules, tmp_path):
    log = SessionLog(tmp_path / "q.jsonl")
    s = session(rules, log=log)
    q = ask_relation(s)
    assert q.text == f"Is the bag {q.observation.relation} {q.observation.landmark}?"
    assert s.maybe_ask() is None  # at most one open question
    res = s.say("no")
    neg = Observation("bag", q.observation.relation, q.observation.landmark, negated=True)
    assert res.kind == "reply" and res.reply == "no" and res.fused and res.observations == [neg]
    direct = session(rules, ask="never")
    direct.say(f"the bag is not {neg.relation} {neg.landmark}")
    assert direct.sentences[0].observations == [neg]
    assert np.allclose(s.belief.posterior, direct.belief.posterior)
    assert s.open_question is None and s.sentences[-1].reply
    log.close()
    recs = [json.loads(x) for x in (tmp_path / "q.jsonl").read_text().splitlines()]
    assert [r["type"] for r in recs] == ["session", "question", "reply", "question", "reply"]
    assert recs[2]["reply"] == "unsure" and not recs[2]["fused"] and recs[1]["question"]["kind"] == "cameras"
    assert recs[4]["reply"] == "no" and recs[4]["fused"] and recs[4]["observations"] == [neg.to_dict()]


def test_yes_fuses_the_question_and_never_repeats_it(rules):
    s = session(rules)
    q = ask_relation(s)
    res = s.say("yes")
    assert res.fused and res.observations == [q.observation]
    q2 = s.maybe_ask()
    assert q2 is not None and q2.observation != q.observation


def test_not_sure_fuses_no_camera_view_once(rules):
    s = session(rules)
    ask_relation(s)
    seen = unseen_likelihood(s.world.camera_views, s.world.grid.shape) == 0
    before = float(s.belief.posterior[seen].sum())
    res = s.say("not sure")
    assert res.reply == "unsure" and res.fused and res.unseen and res.observations == []
    assert float(s.belief.posterior[seen].sum()) < before / 5
    s.maybe_ask(force=True)
    p = s.belief.posterior.copy()
    again = s.say("I can't tell")
    assert again.reply == "unsure" and not again.fused and np.array_equal(p, s.belief.posterior)


def test_the_cameras_question_is_asked_first_and_fuses_what_the_cameras_show(rules, tmp_path):
    from chatsearch.agent.questions import Question, seen_likelihood

    log = SessionLog(tmp_path / "c.jsonl")
    s = session(rules, log=log)
    seen = seen_likelihood(s.world.camera_views, s.world.grid.shape) > 0
    q = s.maybe_ask()
    assert q.kind == "cameras" and q.observation is None and Question.from_dict(q.to_dict()) == q
    before = float(s.belief.posterior[~seen & s.world.reachable].sum())
    res = s.say("yep")
    assert res.reply == "yes" and res.fused and res.seen and not res.unseen and res.observations == []
    assert float(s.belief.posterior[~seen & s.world.reachable].sum()) < before / 5
    q2 = s.maybe_ask(force=True)
    assert q2.kind == "relation"  # never asked twice
    p = s.belief.posterior.copy()
    res = s.say("not sure")  # the cameras' answer is known: a "not sure" now fuses nothing
    assert res.reply == "unsure" and not res.fused and np.array_equal(p, s.belief.posterior)
    assert "the bag is in a camera's view" in s.say("what did I tell you?").answer
    log.close()
    again = SearchSession.resume(tmp_path / "c.jsonl", *rules)
    assert np.allclose(again.belief.posterior, s.belief.posterior) and again.asked == s.asked
    other = session(rules)
    other.maybe_ask()
    before = float(other.belief.posterior[seen].sum())
    res = other.say("no")
    assert res.reply == "no" and res.fused and res.unseen and not res.seen and res.observations == []
    assert float(other.belief.posterior[seen].sum()) < before / 5


@pytest.mark.parametrize("text,want", [("I can't see it", "no"), ("none of them", "no"), ("not on any camera", "no"),
                                       ("nothing on the screens", "no"), ("no", "no"), ("I see it on camera 3", "yes"),
                                       ("camera 12 shows it", "yes"), ("yep", "yes"), ("not sure", "unsure"),
                                       ("the bag is near building 3", None)])
def test_answers_to_the_cameras_question(text, want):
    from chatsearch.agent.answers import camera_reply

    got = camera_reply(text)
    assert (got[0] if got else None) == want
    if want == "no" and "see" in text:
        assert short_reply(text) == ("unsure", "")  # to a question about a building it means "not sure"


def test_undoing_a_cameras_reply_lets_the_robot_ask_it_again(rules, tmp_path):
    log = SessionLog(tmp_path / "u.jsonl")
    s = session(rules, log=log)
    assert s.maybe_ask().kind == "cameras"
    res = s.say("I can't see it on any camera")
    assert res.reply == "no" and res.unseen and res.fused
    assert s.maybe_ask().kind == "relation"
    s.say("the bag is near building 3")  # answers the open question in a sentence of its own
    s.undo()
    gone = s.undo()
    assert gone.unseen and None not in s.asked
    assert s.maybe_ask().kind == "cameras"
    log.close()
    again = SearchSession.resume(tmp_path / "u.jsonl", *rules)
    assert again.asked == s.asked and again.open_question == s.open_question
    assert np.allclose(again.belief.posterior, s.belief.posterior)


def test_an_ignored_question_lapses_and_a_sentence_answers_it(rules):
    s = session(rules)
    s.maybe_ask()
    list(s.steps(40))
    assert s.open_question is None  # the robot moved QUESTION_TTL steps: it lapsed
    s.maybe_ask(force=True)
    res = s.say("the bag is near building 3")
    assert res.fused and res.kind == "observation" and s.open_question is None


def test_a_question_is_not_fused_even_with_a_question_open(rules):
    s = session(rules)
    s.maybe_ask()
    p = s.belief.posterior.copy()
    res = s.say("where do you think it is?")
    assert res.kind == "question" and res.answer and np.array_equal(p, s.belief.posterior)
    assert s.open_question is not None  # the operator may ignore it


@pytest.mark.slow
def test_undo_takes_back_a_fused_answer_and_resume_reproduces_the_belief(rules, tmp_path):
    path = tmp_path / "r.jsonl"
    log = SessionLog(path)
    s = session(rules, log=log)
    s.say("the bag is near building 3")
    list(s.steps(8))
    s.maybe_ask()
    s.say("yes")
    list(s.steps(5))
    s.maybe_ask()
    s.say("not sure")
    s.say("where are you?")
    s.maybe_ask()
    s.say("no")
    p_before_undo = s.belief.posterior.copy()
    gone = s.undo()
    assert gone.reply and not np.allclose(p_before_undo, s.belief.posterior)
    list(s.steps(4))
    s.maybe_ask()  # left open
    log.close()
    again = SearchSession.resume(path, *rules)
    assert np.allclose(again.belief.posterior, s.belief.posterior) and again.cell == s.cell
    assert again.open_question == s.open_question and again.asked == s.asked
    assert [x.text for x in again.sentences] == [x.text for x in s.sentences]
    assert any(r["type"] == "answer" for r in read_log(path)[1])


def test_a_version_1_log_still_reads_and_bad_records_are_refused(rules, tmp_path):
    path = tmp_path / "v1.jsonl"
    log = SessionLog(path)
    s = session(rules, log=log, ask="never")
    s.say("the bag is near building 3")
    list(s.steps(3))
    log.close()
    lines = path.read_text().splitlines()
    head = json.loads(lines[0])
    head["version"] = 1
    head.pop("ask")
    path.write_text("\n".join([json.dumps(head)] + lines[1:]) + "\n")
    assert np.allclose(SearchSession.resume(path, *rules).belief.posterior, s.belief.posterior)
    bad = tmp_path / "bad.jsonl"
    bad.write_text(lines[0] + "\n" + json.dumps({"type": "reply", "text": "maybe", "reply": "perhaps",
                                                 "observations": [], "fused": False}) + "\n")
    with pytest.raises(LogError, match="line 2: malformed reply record"):
        read_log(bad)
    bad.write_text(lines[0] + "\n" + json.dumps({"type": "reply", "text": "yes", "reply": "yes", "observations": [],
                                                 "fused": True, "seen": "yes"}) + "\n")
    with pytest.raises(LogError, match="line 2: malformed reply record"):
        read_log(bad)


# -- the chooser ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def world():
    return World(random_scenario(DEFAULT_MAP, SEED))


def test_eig_equals_the_expected_entropy_drop_computed_directly(world, expert):
    ch = QuestionChooser(world.map, world.grid, world.reachable, expert, camera_views=[world.reachable], score="eig")
    b = Belief(world.reachable)
    b.update(0.9 * ch.likelihood("building 3", "near") + 0.05)
    keys, gains = ch.scores(b.posterior)
    i = int(np.argmax(gains))
    L = ch.likelihood(*keys[i]).astype(float)
    w = _blocks(world.reachable.astype(float), BLOCK)
    keep = w > 0
    pb = _blocks(b.posterior, BLOCK)[keep]
    Lb = (_blocks(np.where(world.reachable, L, 0.0), BLOCK)[keep] / w[keep]) * 0.95 + 0.025

    def H(p):
        p = p / p.sum()
        return -(p[p > 0] * np.log2(p[p > 0])).sum()

    p_yes = (pb * Lb).sum()  # the cameras see everything: every answer is yes or no
    want = p_yes * (H(pb) - H(pb * Lb)) + (1 - p_yes) * (H(pb) - H(pb * (1 - Lb)))
    assert gains[i] == pytest.approx(want, rel=1e-3) and want > 0.05


def test_without_cameras_no_answer_can_help_and_the_robot_does_not_ask(world, expert):
    ch = QuestionChooser(world.map, world.grid, world.reachable, expert, camera_views=[])
    assert ch.camera_gain(Belief(world.reachable).posterior) is None  # no cameras: no cameras question
    ch.unseen_fused = True
    assert ch.choose(Belief(world.reachable).posterior) is None
    keys, gains = ch.scores(Belief(world.reachable).posterior)
    assert keys and np.allclose(gains, 0.0, atol=1e-6)


def test_the_cameras_question_first_scored_or_never(world, expert):
    flat = Belief(world.reachable).posterior
    first = QuestionChooser(world.map, world.grid, world.reachable, expert, camera_views=world.camera_views)
    q = first.choose(flat, world.start_cell())
    assert q.kind == "cameras" and q.gain == pytest.approx(first.camera_gain(flat, world.start_cell()))
    assert first.choose(flat, world.start_cell(), asked=[None]).kind == "relation"  # never asked twice
    scored = QuestionChooser(world.map, world.grid, world.reachable, expert, camera_views=world.camera_views,
                             cameras="scored")
    keys, gains = scored.scores(flat, world.start_cell())
    want = "cameras" if first.camera_gain(flat, world.start_cell()) > gains.max() else "relation"
    assert scored.choose(flat, world.start_cell(), force=True).kind == want
    never = QuestionChooser(world.map, world.grid, world.reachable, expert, camera_views=world.camera_views,
                            cameras="never")
    assert never.camera_gain(flat) is None and never.choose(flat, force=True).kind == "relation"
    eig = QuestionChooser(world.map, world.grid, world.reachable, expert, camera_views=world.camera_views,
                          score="eig")
    cs = eig._cam_share
    b = _blocks(flat, BLOCK).ravel()[eig._keep]
    b = b / b.sum()
    p_yes = float((b * cs).sum())

    def H(u):
        u = u / u.sum()
        return -(u[u > 0] * np.log2(u[u > 0])).sum()

    want = p_yes * (H(b) - H(b * (0.95 * cs + 0.025))) + (1 - p_yes) * (H(b) - H(b * (0.95 * (1 - cs) + 0.025)))
    assert eig.camera_gain(flat) == pytest.approx(want, rel=1e-6) and want > 0.5


def test_steps_score_prefers_questions_about_the_likely_area(world, expert):
    ch = QuestionChooser(world.map, world.grid, world.reachable, expert, camera_views=[world.reachable],
                         score="steps")
    b = Belief(world.reachable)
    b.update(0.98 * ch.likelihood("building 3", "near") + 0.01)
    keys, gains = ch.scores(b.posterior, world.start_cell())
    assert (gains >= -1e-3).all()  # the cost proxy is concave: an answer never raises it on average
    best = keys[int(np.argmax(gains))][0]
    assert best in {b_.id for b_ in world.map.buildings[:8]} and max(gains) > 0


# -- the simulated operator ------------------------------------------------------------------
def test_the_simulated_operator_answers_from_the_cameras(world):
    from chatsearch.sim.operator import SHORT_REPLIES, SimulatedOperator, render_reply

    op = SimulatedOperator.sample(SEED)
    assert any(v[world.target_cell] for v in world.camera_views)
    tx, ty = world.scenario.target
    answers = {}
    for b in world.map.buildings[:6]:
        for rel in ("near", "north of"):
            o = Observation("bag", rel, b.id)
            p = float(op._p(world, b, np.array([tx]), np.array([ty]), rel)[0])
            answers[o] = op.answer(world, o)
            assert answers[o] == ("yes" if p > 0.5 else "no")
    blind = World(random_scenario(DEFAULT_MAP, SEED, n_cameras=0))
    assert op.answer(blind, Observation("bag", "near", "building 3")) == "unsure"
    assert op.answer(world, None) == "yes" and op.answer(blind, None) == "no"  # the cameras question
    for kind, texts in SHORT_REPLIES.items():
        for t in texts:
            assert short_reply(t) == (kind, ""), t
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert short_reply(render_reply("unsure", Observation("bag", "near", "building 3"), rng))[0] == "unsure"
    assert set(ASK_RELATIONS) == set(__import__("chatsearch.sim.operator", fromlist=["x"]).SAY_RELATIONS)


@pytest.mark.slow
def test_human_robot_ask_mode_logs_its_dialogue(tmp_path):
    from chatsearch.sim.experiment import ExperimentConfig, run_experiment, summarize

    cfg = ExperimentConfig(scenarios=2, modes=("human-robot-ask", "robot-only"), step_limit=300, grounder="expert",
                           policy="mass")
    results = [ev for ev in run_experiment(cfg, root=tmp_path)][-1]["results"]
    for r in results:
        d = r["human-robot-ask"]
        assert d["questions"] == len(d["dialogue"]) and sum(d["replies"].values()) == d["questions"]
        for turn in d["dialogue"]:
            assert turn["question"].startswith("Is the bag ") or turn["question"] == "Does any camera show the bag?"
            assert turn["answered"] >= turn["step"] + 3
        assert d["dialogue"][0]["question"] == "Does any camera show the bag?"  # asked first
        assert d["dialogue"][0]["fused"] in (["the bag is in a camera's view"], ["the bag is in no camera's view"])
    s = summarize(cfg, results)
    v = s["modes"]["human-robot-ask"]
    assert v["questions_per_scenario"] == np.mean([r["human-robot-ask"]["questions"] for r in results])
    assert 0.0 <= v["not_sure_share"] <= 1.0 and "simulated" in s["note"]
    seen = [r["camera_sees_target"] for r in results]
    assert v["by_cameras"]["seen"]["scenarios"] == sum(seen) and v["by_cameras"]["unseen"]["scenarios"] == 2 - sum(seen)


# -- the chat and the command line -----------------------------------------------------------
def test_chat_asks_and_fuses_a_reply(rules):
    s = session(rules)
    out = io.StringIO()
    ChatLoop(s, Console(file=out, width=120, no_color=True), steps_per_sentence=5).run_script(
        ["the bag is near building 3", "yes", "no", "where are you?"])
    text = out.getvalue()
    assert "robot asks: Does any camera show the bag? (yes / no / not sure; asked first)" in text
    assert "understood: yes to 'Does any camera show the bag?': fused the bag is in a camera's view" in text
    assert "robot asks: Is the bag" in text and "understood: no to 'Is the bag" in text and "robot: I am" in text
    assert s.sentences[-1].reply and s.sentences[-1].observations[0].negated


def test_bad_ask_options_are_one_line_exit_2(capsys):
    for argv in (["chat", "--ask", "sometimes"], ["experiment", "--ask-score", "vibes"],
                 ["experiment", "--ask-gap", "0", "--scenarios", "1"], ["experiment", "--ask-cameras", "often"]):
        with pytest.raises(SystemExit) as e:
            code = main(argv)
            raise SystemExit(code)
        assert e.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "Traceback" not in err[0], err


class _Recording:
    """A parser that reports the bag near the map's first landmark and keeps what each line
    was told of the line before."""

    def __init__(self):
        self.before = []

    def parse_utterance(self, text, ctx):
        from chatsearch.parse.utterance import Utterance

        self.before.append(ctx.before)
        return Utterance(text=text, kind="observation", observations=[Observation("bag", "near", ctx.landmarks[0])])

    def parse(self, text, ctx):
        return self.parse_utterance(text, ctx).observations


def test_the_parser_is_told_what_the_line_before_said(expert):
    p = _Recording()
    s = session((p, expert))
    s.say("the bag is near the first place")
    s.say("south of 22, over")
    assert p.before[0] == ()
    assert [o.relation for o in p.before[1]] == ["near"] and p.before[1][0].target == "bag"
