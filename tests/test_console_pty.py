"""The real full-screen chat in a pseudo-terminal at 80 x 24 and 160 x 50: a sentence, Ctrl-C
while the robot searches (the program goes on), /undo redraws, Ctrl-D quits with the log
complete. What is on the screen is read back through a small VT100 screen model (the cursor
moves, erases and characters prompt-toolkit writes), so a test reads the screen as a person
would, not the byte stream."""

from __future__ import annotations

import codecs
import fcntl
import os
import re
import select
import struct
import subprocess
import sys
import termios
import time

import pytest

from chatsearch.agent.session import read_log

pytestmark = [pytest.mark.slow, pytest.mark.skipif(sys.platform == "win32", reason="needs a POSIX pseudo-terminal")]

_CSI = re.compile(r"\x1b\[([?>=]?)([0-9;]*)([A-Za-z@`~])")
_OTHER = re.compile(r"\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)|\x1b[()][0-9A-Za-z]|\x1b[=>78DEMc]")


class Screen:
    """Just enough of a VT100 to read what prompt-toolkit draws."""

    def __init__(self, cols: int, rows: int):
        self.cols, self.rows = cols, rows
        self.grid = [[" "] * cols for _ in range(rows)]
        self.r = self.c = 0
        self.wrap = True
        self.tail = ""
        self.dec = codecs.getincrementaldecoder("utf-8")("replace")

    def feed(self, data: bytes) -> None:
        s = self.tail + self.dec.decode(data)
        self.tail = ""
        pos = 0
        while pos < len(s):
            ch = s[pos]
            if ch == "\x1b":
                m = _CSI.match(s, pos)
                if m:
                    self._csi(m.group(1), m.group(2), m.group(3))
                else:
                    m = _OTHER.match(s, pos)
                if m is None:
                    if len(s) - pos < 64:  # an escape sequence cut in two by the read
                        self.tail = s[pos:]
                        return
                    pos += 1
                    continue
                pos = m.end()
                continue
            if ch == "\r":
                self.c = 0
            elif ch == "\n":
                self.r = min(self.rows - 1, self.r + 1)
            elif ch == "\b":
                self.c = max(0, self.c - 1)
            elif ord(ch) >= 0x20:
                if self.c >= self.cols and self.wrap:
                    self.c, self.r = 0, min(self.rows - 1, self.r + 1)
                if self.c < self.cols:
                    self.grid[self.r][self.c] = ch
                self.c += 1
            pos += 1

    def _csi(self, priv: str, args: str, cmd: str) -> None:
        if priv:
            if priv == "?" and "7" in args.split(";") and cmd in "hl":
                self.wrap = cmd == "h"  # autowrap on / off
            return
        nums = [int(x) if x else 0 for x in args.split(";")] if args else []
        n = nums[0] if nums and nums[0] else 1
        if cmd == "H" or cmd == "f":
            self.r = min(self.rows - 1, max(0, (nums[0] if nums else 1) - 1))
            self.c = min(self.cols - 1, max(0, (nums[1] if len(nums) > 1 else 1) - 1))
        elif cmd == "A":
            self.r = max(0, self.r - n)
        elif cmd == "B":
            self.r = min(self.rows - 1, self.r + n)
        elif cmd == "C":
            self.c = min(self.cols - 1, self.c + n)
        elif cmd == "D":
            self.c = max(0, self.c - n)
        elif cmd == "G":
            self.c = min(self.cols - 1, n - 1)
        elif cmd == "K":
            mode = nums[0] if nums else 0
            row = self.grid[self.r]
            lo, hi = (self.c, self.cols) if mode == 0 else (0, self.c + 1) if mode == 1 else (0, self.cols)
            for k in range(lo, min(hi, self.cols)):
                row[k] = " "
        elif cmd == "J":
            mode = nums[0] if nums else 0
            if mode == 0:
                self.grid[self.r][self.c:] = [" "] * (self.cols - self.c)
                for r in range(self.r + 1, self.rows):
                    self.grid[r] = [" "] * self.cols
            else:
                self.grid = [[" "] * self.cols for _ in range(self.rows)]

    def text(self) -> str:
        return "\n".join("".join(row).rstrip() for row in self.grid)


class Chat:
    """``chatsearch chat`` in a pseudo-terminal of the given size."""

    def __init__(self, cols: int, rows: int, log, tmp_path):
        master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        env = {**os.environ, "TERM": "xterm-256color", "PROMPT_TOOLKIT_NO_CPR": "1", "COLUMNS": str(cols),
               "LINES": str(rows)}
        env.pop("NO_COLOR", None)
        self.proc = subprocess.Popen([sys.executable, "-m", "chatsearch", "chat", "--grounder", "expert", "--parser",
                                      "rules", "--steps", "3", "--log", str(log)], stdin=slave, stdout=slave,
                                     stderr=slave, env=env, close_fds=True, start_new_session=True, cwd=tmp_path)
        os.close(slave)
        self.fd, self.screen = master, Screen(cols, rows)

    def pump(self, seconds: float = 0.1) -> None:
        end = time.time() + seconds
        while True:
            left = end - time.time()
            r, _, _ = select.select([self.fd], [], [], max(0.0, left))
            if r:
                try:
                    chunk = os.read(self.fd, 65536)
                except OSError:
                    return
                if not chunk:
                    return
                self.screen.feed(chunk)
            elif left <= 0:
                return

    def wait_for(self, needle: str, timeout: float = 60.0) -> str:
        end = time.time() + timeout
        while time.time() < end:
            self.pump(0.2)
            if needle in self.screen.text():
                return self.screen.text()
            if self.proc.poll() is not None:
                break
        raise AssertionError(f"{needle!r} never appeared on the screen:\n{self.screen.text()}")

    def type(self, keys: bytes) -> None:
        os.write(self.fd, keys)

    def exit_code(self, timeout: float = 30.0):
        """Wait for the program to end, reading what it writes meanwhile (a full pty would block it)."""
        end = time.time() + timeout
        while self.proc.poll() is None and time.time() < end:
            self.pump(0.2)
        return self.proc.poll()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        os.close(self.fd)


@pytest.mark.parametrize("cols,rows", [(80, 24), (160, 50)])
def test_the_full_screen_chat_in_a_pseudo_terminal(tmp_path, cols, rows):
    log = tmp_path / "pty.jsonl"
    chat = Chat(cols, rows, log, tmp_path)
    try:
        screen = chat.wait_for("operator>")
        lines = screen.splitlines()
        assert len(lines) == rows and lines[-1].startswith("operator>") and "D quits" in lines[-2]
        assert "nothing known yet" in screen  # the flat belief, said in words
        chat.type(b"the bag is near building 3\r")
        screen = chat.wait_for("understood: target bag, relation 'near', landmark building 3")
        chat.wait_for("most likely:")
        chat.wait_for("ready")
        chat.type(b"/run\r")
        chat.wait_for("robot searching")  # the status line says what is going on
        chat.type(b"\x03")  # Ctrl-C while the robot searches: it stops, the program goes on
        screen = chat.wait_for("stopped at step")
        assert chat.proc.poll() is None
        chat.wait_for("ready")
        chat.type(b"/undo\r")
        screen = chat.wait_for("dropped 'the bag is near building 3'")
        chat.wait_for("0 fused of 1 typed")  # the panel was redrawn with the belief recomputed
        assert chat.screen.text().splitlines()[-1].startswith("operator>")
        chat.type(b"\x04")  # Ctrl-D quits
        assert chat.exit_code() == 0
    finally:
        chat.close()
    _, recs = read_log(log)
    assert [r["text"] for r in recs if r["type"] == "sentence"] == ["the bag is near building 3"]
    assert [r["type"] for r in recs].count("undo") == 1 and recs[-1]["type"] == "undo"


def test_kill_9_then_resume_loses_no_logged_sentence(tmp_path):
    """A real chat reading its lines from a pipe is killed with SIGKILL in the middle of a search;
    ``--resume`` rebuilds every sentence the log holds and goes on appending to it."""
    import signal

    from chatsearch.agent.session import SearchSession
    from chatsearch.ground.expert import ExpertGrounder
    from chatsearch.parse.rules import RuleParser

    log = tmp_path / "k.jsonl"
    args = [sys.executable, "-m", "chatsearch", "chat", "--grounder", "expert", "--parser", "rules", "--steps", "5"]
    proc = subprocess.Popen(args + ["--log", str(log)], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, cwd=tmp_path)

    def sentences():
        try:
            return sum('"type": "sentence"' in ln for ln in log.read_text().splitlines())
        except FileNotFoundError:
            return 0

    lines = ["the bag is near building 3", "it is not north of building 5", "the bag is behind building 7",
             "it's near building 9", "/run"]
    try:
        for k, line in enumerate(lines):
            proc.stdin.write((line + "\n").encode())
            proc.stdin.flush()
            end = time.time() + 60
            while k < 4 and sentences() < k + 1 and time.time() < end:
                time.sleep(0.05)
        end = time.time() + 60
        while time.time() < end and sum('"type": "step"' in ln for ln in log.read_text().splitlines()) < 40:
            time.sleep(0.01)  # the robot is searching: the log grows step by step
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    _, recs = read_log(log)
    logged = [r["text"] for r in recs if r["type"] == "sentence"]
    assert logged == lines[:4]
    script = tmp_path / "more.txt"
    script.write_text("/step 2\n")
    r = subprocess.run(args + ["--resume", str(log), "--script", str(script)], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    again = SearchSession.resume(log, RuleParser(), ExpertGrounder.load())
    assert [x.text for x in again.sentences] == lines[:4] and again.said == 4
    steps = [x for x in read_log(log)[1] if x["type"] == "step"]
    assert again.step == len(steps) and again.step >= 42


def test_the_console_will_not_start_a_second_session_in_a_log(tmp_path):
    """A log that holds a session is continued with --resume; the console never appends a
    second session to it (a log with two would no longer resume)."""
    log = tmp_path / "held.jsonl"
    log.write_text('{"type": "session"}\n')
    chat = Chat(80, 24, log, tmp_path)
    try:
        assert chat.exit_code() == 2
        screen = chat.screen.text().replace("\n", "")
        assert "already holds a session; continue it with --resume" in screen and "Traceback" not in screen
    finally:
        chat.close()
    assert log.read_text() == '{"type": "session"}\n'
