"""`chatsearch study`: item sampling, the answers file and resuming, the export, bad inputs, the
HTTP endpoints (an in-process server on port 0) and the page's no-external-URL rule. No browser
(tests/test_study_browser.py drives one)."""

from __future__ import annotations

import csv
import json
import re
import socket
import threading
import urllib.error
import urllib.request

import pytest
import shapely

from chatsearch.cli import main
from chatsearch.lab.data import CSV_COLUMNS, load_crowd_csv
from chatsearch.lab.study import FAR_MIN, FIELDS, Study, StudyError, export_crowd, load_answers
from chatsearch.lab.study_server import make_server
from chatsearch.world.regions import load_region

REGIONS = ["helsinki-bulevardi", "helsinki-aleksanterinkatu"]
RELATIONS = ["near", "behind", "in front of"]


def study(path, **kw) -> Study:
    return Study(REGIONS, RELATIONS, path, **{"per_worker": 10, "per_relation": 8, **kw})


def answer_all(s: Study, worker: str, fail_check: bool = False) -> list[tuple]:
    """Answer every question of ``worker``: judged ones alternately yes/no, checks right (or wrong)."""
    done = []
    while (it := s.next_item(worker)) is not None:
        if it.check:
            a = it.expected if not fail_check else {"yes": "no", "no": "yes"}[it.expected]
        else:
            a = "yes" if len(done) % 2 == 0 else "no"
        s.record(worker, it.id, a, 1500)
        done.append((it, a))
    return done


def one_line_error(capsys, args, msg) -> str:
    assert main(args) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return err


# --- sampling ------------------------------------------------------------------------------

def test_items_are_deterministic_by_seed_and_lie_in_the_region(tmp_path):
    a, b = study(tmp_path / "a.jsonl"), study(tmp_path / "b.jsonl")
    assert [i.id for i in a.pool] == [i.id for i in b.pool] and [i.id for i in a.checks] == [i.id for i in b.checks]
    assert [i.id for i in study(tmp_path / "c.jsonl", seed=1).pool] != [i.id for i in a.pool]
    assert len(a.pool) == 8 * len(RELATIONS) and {i.relation for i in a.pool} == set(RELATIONS)
    assert {i.region for i in a.pool} == set(REGIONS) and not any(i.check for i in a.pool)
    for it in a.pool + a.checks:
        m = load_region(it.region)
        x0, y0, x1, y1 = m.bounds
        assert x0 <= it.x <= x1 and y0 <= it.y <= y1
        m.building(it.landmark)
        others = [o.footprint for o in m.buildings if o.id != it.landmark]
        assert not shapely.contains_xy(shapely.union_all(others), it.x, it.y)  # as simulate_crowd samples
    assert a.next_item("w1") == b.next_item("w1")


def test_attention_checks_are_well_formed_and_every_worker_gets_them(tmp_path):
    s = study(tmp_path / "s.jsonl", per_worker=20)
    kinds = {(c.relation, c.expected) for c in s.checks}
    assert kinds == {("inside", "yes"), ("near", "no")} and {c.region for c in s.checks} == set(REGIONS)
    for c in s.checks:
        fp = load_region(c.region).building(c.landmark).footprint
        if c.relation == "inside":
            assert shapely.contains_xy(fp, c.x, c.y)
        else:
            assert shapely.distance(fp, shapely.Point(c.x, c.y)) >= FAR_MIN
    for w in ("w1", "w2", "w3"):
        got = answer_all(s, w)
        checks = [it for it, _ in got if it.check]
        assert len(got) == 20 and len(checks) == 2 and {c.relation for c in checks} == {"inside", "near"}
        assert len({it.id for it, _ in got}) == 20  # no question twice
    assert len([it for it, _ in answer_all(study(tmp_path / "t.jsonl", per_worker=3), "w")]) == 3
    assert sum(it.check for it, _ in answer_all(study(tmp_path / "u.jsonl", per_worker=3), "w")) == 1


# --- answers and resume ----------------------------------------------------------------------

def test_answers_are_recorded_and_a_restart_continues(tmp_path):
    path = tmp_path / "study.jsonl"
    s = study(path)
    first = []
    for _ in range(4):
        it = s.next_item("w1")
        s.record("w1", it.id, "yes", 1234.4)
        first.append(it.id)
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert len(rows) == 4 and all(set(r) == set(FIELDS) for r in rows)
    r = rows[0]
    assert r["worker"] == "w1" and r["item"] == first[0] and r["answer"] == "yes" and r["ms"] == 1234
    assert r["time"].endswith("+00:00") and isinstance(r["attention_check"], bool)
    with pytest.raises(StudyError, match="already answered"):
        s.record("w1", first[0], "no", 10)
    s2 = study(path)  # a restart on the same file
    assert s2.progress("w1") == 4 and len(s2.answers) == 4
    rest = [it.id for it, _ in answer_all(s2, "w1")]
    assert len(rest) == 6 and not set(rest) & set(first) and s2.next_item("w1") is None
    with pytest.raises(StudyError, match="all 10"):
        s2.record("w1", s2.pool[-1].id, "no", 10)
    assert len(load_answers(path)) == 10
    path.write_text(path.read_text().rstrip("\n"))  # a hand edit dropped the last newline
    s3 = study(path)
    answer_all(s3, "w2")
    assert len(load_answers(path)) == 20


def test_locations_with_fewest_answers_go_first(tmp_path):
    s = study(tmp_path / "s.jsonl")
    a = {it.id for it, _ in answer_all(s, "w1") if not it.check}
    b = {it.id for it, _ in answer_all(s, "w2") if not it.check}
    assert not a & b  # 24 locations: the second worker sees others first


# --- export ----------------------------------------------------------------------------------

def test_export_drops_checks_and_failing_workers(tmp_path, capsys):
    path, out = tmp_path / "study.jsonl", tmp_path / "crowd.csv"
    s = study(path)
    good, bad = answer_all(s, "good"), answer_all(s, "bad-1", fail_check=True)
    summary = export_crowd(path, out)
    assert (summary.judgements, summary.workers, summary.checks_dropped, summary.failed_workers) == (9, 1, 2, 1)
    with out.open(newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 10
    crowd = load_crowd_csv(out)
    want = [(it.region, it.landmark, it.x, it.y, it.relation, "good", int(a == "yes")) for it, a in good if not it.check]
    got = list(zip(crowd.region, crowd.landmark, crowd.x, crowd.y, crowd.relation, crowd.worker, crowd.label))
    assert [tuple(map(str, r)) for r in got] == [tuple(map(str, r)) for r in want]
    assert main(["study", "export", "--answers", str(path), "--out", str(out), "--keep-failed"]) == 0
    line = capsys.readouterr().out.strip()
    assert "wrote 18 judgement(s) from 2 worker(s)" in line and "2 attention-check" in line
    assert len(load_crowd_csv(out)) == 18 and set(load_crowd_csv(out).worker) == {"good", "bad-1"}
    assert len(bad) == 10
    assert main(["study", "export", "--answers", str(path), "--out", str(out)]) == 0
    assert "9 judgement(s) of 1 worker(s) who failed" in capsys.readouterr().out


def test_export_with_nothing_to_write(tmp_path, capsys):
    path, out = tmp_path / "study.jsonl", tmp_path / "crowd.csv"
    one_line_error(capsys, ["study", "export", "--answers", str(path), "--out", str(out)], "no such answers file")
    path.write_text("")
    one_line_error(capsys, ["study", "export", "--answers", str(path), "--out", str(out)], "no answers yet")
    answer_all(study(path), "bad", fail_check=True)
    one_line_error(capsys, ["study", "export", "--answers", str(path), "--out", str(out)], "failed an attention check")
    before = path.read_text()
    one_line_error(capsys, ["study", "export", "--answers", str(path), "--out", str(path)], "is the answers file")
    assert path.read_text() == before and not out.exists()


# --- bad input -------------------------------------------------------------------------------

@pytest.mark.parametrize("args, msg", [
    (["--regions", "helsinki-bulevardy"], "unknown region 'helsinki-bulevardy'. Did you mean helsinki-bulevardi"),
    (["--relations", "near,beneath"], "unknown relation 'beneath'; give a comma-separated list of: at, by"),
    (["--per-worker", "0"], "--per-worker 0"),
    (["--per-worker", "500"], "raise --per-relation"),
    (["--port", "70000"], "--port 70000"),
])
def test_serve_bad_input_one_line_exit_2(tmp_path, capsys, args, msg):
    one_line_error(capsys, ["study", "serve", "--answers", str(tmp_path / "s.jsonl"), *args], msg)


def test_garbled_answers_file_names_the_line_and_keeps_it(tmp_path, capsys):
    path = tmp_path / "study.jsonl"
    answer_all(study(path, per_worker=2), "w1")
    good = path.read_text()
    path.write_text(good + '{"worker": "w2", "item": \n')
    for cmd in (["serve", "--regions", ",".join(REGIONS), "--port", "0"], ["export", "--out", str(tmp_path / "c.csv")]):
        one_line_error(capsys, ["study", *cmd, "--answers", str(path)], "study.jsonl, line 3: not a JSON answer")
    path.write_text(good.replace('"answer": "yes"', '"answer": "maybe"', 1))
    one_line_error(capsys, ["study", "export", "--answers", str(path)], "line 1: a field has a bad value")
    path.write_text(good.replace('"region": "', '"region": ["', 1).replace('", "landmark"', '"], "landmark"', 1))
    one_line_error(capsys, ["study", "export", "--answers", str(path)], "line 1: a field has a bad value")
    assert path.read_text().count("\n") == 2


def test_port_in_use(tmp_path, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        one_line_error(capsys, ["study", "serve", "--regions", REGIONS[0], "--relations", "near", "--port", str(port),
                                "--answers", str(tmp_path / "s.jsonl")], f"port {port} on 127.0.0.1 is in use")


def test_help(capsys):
    assert main(["study"]) == 0
    out = capsys.readouterr().out
    assert "serve" in out and "export" in out and "train --crowd" in out
    for sub in ("serve", "export"):
        with pytest.raises(SystemExit) as e:
            main(["study", sub, "--help"])
        assert e.value.code == 0
        assert "--answers" in capsys.readouterr().out


# --- the HTTP server ---------------------------------------------------------------------------

@pytest.fixture
def server(tmp_path):
    s = study(tmp_path / "study.jsonl")
    srv = make_server(s, "127.0.0.1", 0)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield s, f"http://127.0.0.1:{srv.server_port}"
    srv.shutdown()
    srv.server_close()


def call(url: str, body: dict | bytes | None = None) -> tuple[int, dict | str, dict]:
    data = body if isinstance(body, bytes) or body is None else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"} if data else {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            code, text, headers = r.status, r.read().decode(), dict(r.headers)
    except urllib.error.HTTPError as e:
        code, text, headers = e.code, e.read().decode(), dict(e.headers)
    return code, (json.loads(text) if headers.get("Content-Type") == "application/json" else text), headers


def test_http_endpoints(server):
    s, base = server
    code, page, headers = call(base + "/")
    assert code == 200 and "<svg" not in page and 'id="yes"' in page and "connect-src 'self'" in headers["Content-Security-Policy"]
    code, d, _ = call(base + "/api/next?worker=w1")
    assert code == 200 and not d["done"] and (d["index"], d["total"]) == (1, 10)
    assert d["item"]["svg"].startswith("<svg") and d["item"]["question"].startswith("Is this location ")
    first = d["item"]["id"]
    code, d2, _ = call(base + "/api/answer", {"worker": "w1", "item": first, "answer": "no", "ms": 812})
    assert code == 200 and d2["index"] == 2 and d2["item"]["id"] != first
    assert s.answers[-1]["ms"] == 812 and s.answers[-1]["answer"] == "no" and s.answers[-1]["item"] == first
    assert call(base + "/api/answer", {"worker": "w1", "item": first, "answer": "no", "ms": 5})[0] == 409
    for bad in ({"worker": "w1", "item": d2["item"]["id"], "answer": "maybe", "ms": 5},
                {"worker": "w 1", "item": d2["item"]["id"], "answer": "yes", "ms": 5},
                {"worker": "w1", "item": "nope", "answer": "yes", "ms": 5},
                {"worker": "w1", "item": ["x"], "answer": "yes", "ms": 5},
                {"worker": "w1", "item": d2["item"]["id"], "answer": "yes", "ms": -3}):
        code, err, _ = call(base + "/api/answer", bad)
        assert code == 400 and err["error"], bad
    assert call(base + "/api/answer", b"[1, 2")[0] == 400
    assert call(base + "/api/next?worker=")[0] == 400
    assert call(base + "/nowhere")[0] == 404
    assert call(base + "/api/status")[1] == {"answers": 1, "workers": 1, "per_worker": 10}
    for _ in range(9):
        d = call(base + "/api/next?worker=w1")[1]
        it = s.items[d["item"]["id"]]
        d = call(base + "/api/answer", {"worker": "w1", "item": it.id, "answer": it.expected or "yes", "ms": 100})[1]
    assert d == {"done": True, "answered": 10, "total": 10}


def test_page_reaches_no_other_host(server):
    _, base = server
    page = call(base + "/")[1]
    nxt = call(base + "/api/next?worker=w1")[1]
    for text in (page, nxt["item"]["svg"]):
        hosts = re.findall(r"(?i)\b(?:https?:)?//([a-z0-9.\-\[\]:]+)", text)
        assert not [h for h in hosts if h.split(":")[0] not in ("127.0.0.1", "localhost")], hosts
        assert not re.search(r"(?i)(src|href)\s*=\s*[\"'](?!data:|#)", text)
        assert "@import" not in text and "url(" not in text
