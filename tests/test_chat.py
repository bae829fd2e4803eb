"""The chat: scripted dialogues end to end (rule parser, expert grounder, the real session),
the session log and resume, bad input, and the real chat in a pseudo-terminal."""

from __future__ import annotations

import io
import os
import select
import subprocess
import sys
import time

import numpy as np
import pytest
import shapely
from rich.console import Console

from chatsearch.cli import main
from chatsearch.ground.expert import ExpertGrounder
from chatsearch.parse.rules import RuleParser
from chatsearch.sim.scenario import random_scenario
from chatsearch.agent.session import LogError, SearchSession, SessionLog, read_log
from chatsearch.ui.chat import ChatLoop
from chatsearch.world.regions import DEFAULT_MAP


SEED = 0  # on the default map a camera sees the bag in this scenario


@pytest.fixture(scope="module")
def parts():
    return RuleParser(), ExpertGrounder.load()


def new_session(parts, log=None, seed=SEED):
    return SearchSession(random_scenario(DEFAULT_MAP, seed), *parts, seed=seed, log=log)


def dialogue(session, lines, steps=10):
    out = io.StringIO()
    loop = ChatLoop(session, Console(file=out, width=120, no_color=True), steps_per_sentence=steps)
    loop.run_script(lines)
    return out.getvalue()


def nearest_building(session):
    tx, ty = session.scenario.target
    bs = session.world.map.buildings
    return min(bs, key=lambda b: shapely.distance(b.footprint, shapely.Point(tx, ty)))


def mass_near(session, b, metres=15.0):
    X, Y = session.world.grid.centers()
    d = shapely.distance(b.footprint, shapely.points(X.ravel(), Y.ravel())).reshape(X.shape)
    return float(session.belief.posterior[d < metres].sum())


def test_dialogue_finds_the_target(parts):
    s = new_session(parts)
    assert s.cameras_seeing_target(), "the fixture scenario should have the bag in a camera's view"
    b = nearest_building(s)
    text = dialogue(s, [f"the bag is near {b.id}", "/run"])
    assert "camera" in text and "sees the bag" in text
    assert f"understood: target bag, relation 'near', landmark {b.id}, positive" in text
    assert s.found and f"FOUND: the robot sees the bag after {s.step} steps and 1 sentence(s)" in text


def test_dialogue_negation_moves_mass_away(parts):
    s = new_session(parts)
    b = s.world.map.buildings[2]
    before = mass_near(s, b)
    text = dialogue(s, [f"the bag's not near {b.id}"], steps=0)
    assert "negated" in text and len(s.sentences) == 1
    assert mass_near(s, b) < 0.5 * before


def test_dialogue_unknown_landmark_fuses_nothing(parts):
    s = new_session(parts)
    p0 = s.belief.posterior.copy()
    text = dialogue(s, ["the bag is behind building 99"], steps=0)
    assert "no landmark 'building 99' on this map" in text and "nothing fused" in text
    assert s.sentences == [] and np.array_equal(s.belief.posterior, p0)


def test_dialogue_undo_restores_the_belief(parts):
    s = new_session(parts)
    dialogue(s, ["/step 20"], steps=0)
    p_before = s.belief.posterior.copy()
    text = dialogue(s, ["the bag is near building 2", "/undo"], steps=0)
    assert "dropped 'the bag is near building 2'" in text
    assert s.sentences == []
    np.testing.assert_allclose(s.belief.posterior, p_before, rtol=1e-9, atol=1e-15)
    assert "nothing to undo" in dialogue(s, ["/undo"], steps=0)


def test_dialogue_resume_replays_to_the_same_belief(parts, tmp_path):
    path = tmp_path / "s.jsonl"
    log = SessionLog(path)
    s = new_session(parts, log)
    log.write(s.header())
    dialogue(s, ["the bag is near building 5", "it is not behind building 7", "/step 15", "/undo",
                 "the bag is near building 6"], steps=5)
    log.close()
    n_lines = len(path.read_text().splitlines())
    log2 = SessionLog(path)
    r = SearchSession.resume(path, *parts, log=log2)
    assert (r.step, r.cell, len(r.sentences), r.said) == (s.step, s.cell, len(s.sentences), s.said)
    np.testing.assert_allclose(r.belief.posterior, s.belief.posterior, rtol=1e-9, atol=1e-15)
    dialogue(r, ["/step 3"], steps=0)  # it goes on appending to the same log
    log2.close()
    assert len(path.read_text().splitlines()) == n_lines + 3


def test_dialogue_survives_bad_input(parts):
    s = new_session(parts)
    text = dialogue(s, ["x" * 10_000, "\x00\x01\x02\xff binary \x1b[2J", "/bogus", "/step -3", "/step many",
                        "/why", "", "/help"], steps=0)
    assert "input is 10000 characters; the limit is 2000" in text
    assert "unknown command '/bogus'" in text
    assert text.count("/step needs a positive whole number") == 2
    assert "nothing fused yet" in text and "/undo" in text  # /why with nothing, then /help
    assert s.sentences == []


def test_reset_and_why(parts):
    s = new_session(parts)
    text = dialogue(s, ["the bag is near building 3", "/why", "/reset"], steps=3)
    assert "likelihood of 'the bag is near building 3'" in text
    assert s.step == 0 and s.sentences == [] and s.cell == s.world.start_cell()


def test_corrupt_log_names_the_line(parts, tmp_path):
    path = tmp_path / "s.jsonl"
    log = SessionLog(path)
    s = new_session(parts, log)
    log.write(s.header())
    dialogue(s, ["the bag is near building 5"], steps=2)
    log.close()
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:2] + ["{not json"] + lines[2:]) + "\n")
    with pytest.raises(LogError, match="line 3 is not JSON"):
        read_log(path)
    path.write_text("\n".join(lines[:1] + ['{"type": "step", "step": 0}']) + "\n")
    with pytest.raises(LogError, match="line 2: malformed step record"):
        read_log(path)


@pytest.mark.llm
def test_cli_resume_into_another_log_keeps_the_history(tmp_path, capsys):
    first, second = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    script = tmp_path / "s.txt"
    script.write_text("the bag is near building 5\n/step 4\n")
    assert main(["chat", "--grounder", "expert", "--script", str(script), "--log", str(first), "--steps", "3"]) == 0
    a = SearchSession.resume(first, *_parts_cached())
    script.write_text("/step 2\n")
    assert main(["chat", "--resume", str(first), "--log", str(second), "--script", str(script)]) == 0
    b = SearchSession.resume(second, *_parts_cached())
    assert b.step == a.step + 2 and len(b.sentences) == 1
    assert first.read_text() in second.read_text()  # the old log is untouched and fully copied
    capsys.readouterr()
    assert main(["chat", "--resume", str(first), "--grounder", "fplgn", "--script", str(script)]) == 2
    assert "resume with --grounder expert" in capsys.readouterr().err


def _parts_cached(cache={}):
    if not cache:
        cache["p"] = (RuleParser(), ExpertGrounder.load())
    return cache["p"]


@pytest.mark.llm
def test_cli_bad_logs_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"type": "session"}\n')
    assert main(["chat", "--resume", str(bad), "--grounder", "expert", "--script", os.devnull]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.jsonl line 1" in err[0]
    assert main(["chat", "--log", "/dev/null/x.jsonl", "--grounder", "expert", "--script", os.devnull]) == 2
    assert "cannot write the session log" in capsys.readouterr().err
    bad.write_text('{"type": "session", "version": 1, "scenario": {"map_name": "x", "target": [1, 1], '
                   '"start": [2, 2]}, "epsilon": 0.05, "policy": "mass", "seed": Infinity}\n')
    assert main(["chat", "--resume", str(bad), "--grounder", "expert", "--script", os.devnull]) == 2
    assert "line 1: malformed session record" in capsys.readouterr().err
    for args in (["chat", "--seed", "-1"], ["chat", "--epsilon", "2"], ["demo", "--interval", "0"],
                 ["experiment", "--seed", "-1"], ["chat", "--threads", "0"]):
        assert main(args + ["--grounder", "expert"]) == 2, args
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("chatsearch: --"), err


@pytest.mark.llm
@pytest.mark.torch
def test_cli_threads_reach_both_models(tmp_path, capsys, monkeypatch):
    import torch

    from chatsearch.agent import parts

    made, real = [], parts.make_parser

    def recording(*a, **kw):
        p, why = real(*a, **kw)
        made.append(p)
        return p, why

    monkeypatch.setattr(parts, "make_parser", recording)
    script = tmp_path / "s.txt"
    script.write_text("the bag is near building 3\n")
    before = torch.get_num_threads()
    try:
        assert main(["chat", "--grounder", "fplgn", "--threads", "2", "--script", str(script),
                     "--log", str(tmp_path / "l.jsonl"), "--steps", "1"]) == 0
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
    assert "landmark building 3" in capsys.readouterr().out
    assert [p.llm.context_params.n_threads for p in made] == [2]  # the chat's own tuned parser


@pytest.mark.llm
@pytest.mark.torch
def test_cli_script_with_default_grounder(tmp_path, capsys):
    script = tmp_path / "dialogue.txt"
    script.write_text("the bag is near building 3\n/step 2\n/quit\nthe bag is near building 4\n")
    log = tmp_path / "log.jsonl"
    assert main(["chat", "--script", str(script), "--log", str(log), "--steps", "2"]) == 0
    out = capsys.readouterr().out
    assert "understood: target bag, relation 'near', landmark building 3" in out
    header, recs = read_log(log)
    # FP-LGN's weights ship with the package, so the default grounder is FP-LGN, not the fall back
    assert header["grounder"] == "fplgn" and [r["type"] for r in recs].count("sentence") == 1


@pytest.mark.llm
def test_demo_runs_end_to_end(capsys):
    assert main(["demo", "--grounder", "expert", "--max-steps", "300"]) == 0
    out = capsys.readouterr().out
    assert "operator (simulated) types:" in out and "SIMULATED" in out


def _read_until(fd, needle: bytes, timeout: float = 60.0) -> bytes:
    buf, end = b"", time.time() + timeout
    while needle not in buf and time.time() < end:
        r, _, _ = select.select([fd], [], [], 0.5)
        if r:
            try:
                chunk = os.read(fd, 65536)
            except OSError:
                break
            if not chunk:
                break
            buf += chunk
    return buf


@pytest.mark.llm
@pytest.mark.slow
@pytest.mark.skipif(sys.platform == "win32", reason="needs a POSIX pseudo-terminal")
def test_real_chat_in_a_small_pseudo_terminal_gets_the_line_prompt(tmp_path):
    """Under 60 x 14 the full-screen console (``test_console_pty.py``) does not fit: the chat
    prompts one line at a time and prints its transcript."""
    import fcntl
    import pty
    import struct
    import termios

    log = tmp_path / "pty.jsonl"
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 20, 50, 0, 0))
    env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": "50", "LINES": "20", "PROMPT_TOOLKIT_NO_CPR": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "chatsearch", "chat", "--grounder", "expert", "--steps", "3",
                             "--log", str(log)], stdin=slave, stdout=slave, stderr=slave, env=env, close_fds=True)
    os.close(slave)
    try:
        assert b"operator>" in _read_until(master, b"operator>")
        os.write(master, b"the bag is near building 3\r")
        got = _read_until(master, b"entropy now")
        assert b"understood" in got
        _read_until(master, b"operator>")
        os.write(master, b"the bag is near building 5")
        time.sleep(0.5)
        os.write(master, b"\x03")  # Ctrl-C cancels the half-typed line, the session goes on
        os.write(master, b"/bogus\r")
        assert b"unknown command" in _read_until(master, b"unknown command")
        _read_until(master, b"operator>")
        os.write(master, b"\x04")  # Ctrl-D quits
        assert b"bye" in _read_until(master, b"bye")  # keep draining: a full pty would block the chat
        _read_until(master, b"\x00never", timeout=5)
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
    _, recs = read_log(log)
    assert [r["text"] for r in recs if r["type"] == "sentence"] == ["the bag is near building 3"]


@pytest.mark.parametrize("width,no_color", [(60, True), (150, False)])
def test_screen_fits_the_terminal_and_explains_its_glyphs(parts, width, no_color):
    from chatsearch.ui.screen import SearchScreen

    s = new_session(parts)
    s.say("the bag is near building 3")
    list(s.steps(5))
    con = Console(file=io.StringIO(), width=width, no_color=no_color, force_terminal=not no_color,
                  color_system=None if no_color else "truecolor", record=True)
    con.print(SearchScreen(s))
    text = con.export_text()
    lines = text.splitlines()
    assert all(len(ln) <= width for ln in lines)
    legend = next(i for i, ln in enumerate(lines) if ln.startswith("legend"))
    drawn = "\n".join(lines[:legend])  # the map itself (and the panel beside it when wide)
    assert "R" in drawn and ("C12" in drawn if no_color else "12" in drawn)  # the robot, the camera seeing the bag
    assert "R robot" in text and "entrance" in text and "building 3" in text
    assert "most likely: " in text and "entropy" not in text and "MAP (" not in text  # words, not bits
    assert "camera 12, north-east corner of" in text  # the feed names where the camera is
    if no_color:
        assert "o planned path" in text and "' marks what the cameras see" in text and "e" in drawn


def test_contradiction_is_explained_and_fuses_nothing(parts):
    class ZeroGrounder:  # a fake: says the relation holds nowhere, so the product is zero
        name = "zero"

        def likelihood(self, obs, m, grid):
            return np.zeros(grid.shape)

    s = SearchSession(random_scenario(DEFAULT_MAP, SEED), parts[0], ZeroGrounder(), seed=SEED, epsilon=0.0)
    p0 = s.belief.posterior.copy()
    text = dialogue(s, ["the bag is near building 3"], steps=0)
    assert "no possible location" in text and "nothing fused" in text
    assert s.sentences == [] and np.array_equal(s.belief.posterior, p0)


@pytest.fixture(scope="module")
def tuned_parts():
    from chatsearch.parse.tuned import TunedParser

    return TunedParser(), ExpertGrounder.load()


@pytest.mark.llm
def test_questions_commands_and_remarks_are_never_fused(tuned_parts):
    s = new_session(tuned_parts)
    before = s.belief.posterior.copy()
    for line in ("did you check behind building 4 already?", "robot, go to building 9", "you're next to building 2"):
        res = s.say(line)
        assert not res.fused and res.kind in ("question", "command", "other") and "nothing fused" in res.error, res
    assert np.array_equal(s.belief.posterior, before) and not s.sentences


@pytest.mark.llm
def test_a_correction_replaces_the_sentence_it_corrects(tuned_parts, tmp_path):
    log = tmp_path / "c.jsonl"
    sl = SessionLog(log)
    s = new_session(tuned_parts, log=sl)
    sl.write(s.header())
    s.say("the bag is near building 4")
    res = s.say("sorry, I meant 5")
    assert res.fused and res.replaces_last and [str(o) for o in res.observations] == ["bag is near building 5"]
    direct = new_session(tuned_parts)
    direct.say("the bag is near building 5")
    assert len(s.sentences) == 1 and np.allclose(s.belief.posterior, direct.belief.posterior)
    sl.close()
    again = SearchSession.resume(log, *tuned_parts)
    assert np.allclose(again.belief.posterior, s.belief.posterior)
    gone = again.say("scratch that")
    assert gone.fused and not again.sentences


@pytest.mark.llm
def test_an_unknown_place_does_not_discard_the_rest(tuned_parts):
    s = new_session(tuned_parts)
    res = s.say("it's north of building 14, near the fence")
    assert res.fused and [str(o) for o in res.observations] == ["bag is north of building 14"]
    assert any("not on the map" in n for n in res.notes)
