"""The study's web server: one self-contained page (inline CSS, JS and SVG; no external URL, and
a Content-Security-Policy that lets the page reach nothing but this server) and a JSON API,
on the standard library's ``ThreadingHTTPServer``, bound to 127.0.0.1 unless told otherwise.

- ``GET /`` the page (``?worker=ID`` fills in the worker id);
- ``GET /api/next?worker=ID`` the worker's current question or ``{"done": true}``;
- ``POST /api/answer`` ``{"worker", "item", "answer": "yes"|"no", "ms"}``: records it, replies
  with the next question;
- ``GET /api/status`` how many answers and workers so far.
"""

from __future__ import annotations

import errno
import json
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

from chatsearch.errors import ChatsearchError
from chatsearch.lab.study import Study, StudyError

CSP = ("default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; connect-src 'self'; "
       "img-src 'self' data:; form-action 'none'; base-uri 'none'; frame-ancestors 'none'")
MAX_BODY = 4096


def payload(study: Study, worker: str) -> dict:
    """What the page shows ``worker`` next: a question (id, text, SVG, its number) or done."""
    it = study.next_item(worker)
    total, k = study.per_worker, study.progress(worker)
    if it is None:
        return {"done": True, "answered": k, "total": total}
    return {"done": False, "index": k + 1, "total": total,
            "item": {"id": it.id, "question": study.question(it), "svg": study.svg(it)}}


class Handler(BaseHTTPRequestHandler):
    server_version = "chatsearch-study"
    study: Study  # set on the subclass ``make_server`` builds

    def log_message(self, format, *args) -> None:  # noqa: A002  (quiet: the answers file is the log)
        pass

    def _send(self, code: int, body: bytes, ctype: str) -> None:
        self.send_response(code)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        if ctype.startswith("text/html"):
            self.send_header("Content-Security-Policy", CSP)
        self.end_headers()
        self.wfile.write(body)

    def _json(self, code: int, obj: dict) -> None:
        self._send(code, json.dumps(obj).encode(), "application/json")

    def do_GET(self) -> None:  # noqa: N802
        url = urlsplit(self.path)
        q = parse_qs(url.query)
        try:
            if url.path in ("/", "/index.html"):
                self._send(200, PAGE.encode(), "text/html; charset=utf-8")
            elif url.path == "/api/next":
                self._json(200, payload(self.study, q.get("worker", [""])[0]))
            elif url.path == "/api/status":
                s = self.study
                self._json(200, {"answers": len(s.answers), "workers": len(s.done), "per_worker": s.per_worker})
            else:
                self._json(404, {"error": f"no page {url.path}"})
        except ChatsearchError as e:
            self._json(400, {"error": str(e)})

    def do_POST(self) -> None:  # noqa: N802
        if urlsplit(self.path).path != "/api/answer":
            return self._json(404, {"error": f"no endpoint {self.path}"})
        try:
            n = int(self.headers.get("Content-Length", "0"))
        except ValueError:
            n = -1
        if not 0 < n <= MAX_BODY:
            return self._json(400, {"error": "send the answer as a small JSON object"})
        try:
            a = json.loads(self.rfile.read(n))
            if not isinstance(a, dict):
                raise ValueError
        except ValueError:
            return self._json(400, {"error": "the answer is not a JSON object"})
        try:
            self.study.record(a.get("worker"), a.get("item"), a.get("answer"), a.get("ms"))
            self._json(200, payload(self.study, a["worker"]))
        except StudyError as e:
            self._json(409, {"error": str(e)})
        except ChatsearchError as e:
            self._json(400, {"error": str(e)})


def make_server(study: Study, host: str = "127.0.0.1", port: int = 8765) -> ThreadingHTTPServer:
    """A server for ``study`` (not yet serving; ``port`` 0 picks a free one: see ``server_port``)."""
    handler = type("StudyHandler", (Handler,), {"study": study})
    try:
        srv = ThreadingHTTPServer((host, port), handler)
    except OSError as e:
        if e.errno == errno.EADDRINUSE:
            raise StudyError(f"port {port} on {host} is in use; give another with --port N "
                             "(or --port 0 for any free one)") from None
        raise StudyError(f"cannot listen on {host}:{port} ({e.strerror or e}); check --host and --port") from None
    srv.daemon_threads = True
    return srv


PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>Map study: where is it?</title>
<style>
 body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 0; background: #faf8f4;
        color: #222; }
 main { max-width: 680px; margin: 0 auto; padding: 16px; }
 h1 { font-size: 1.3rem; margin: 4px 0 10px; }
 .map { width: 100%; height: auto; max-height: 64vh; border: 1px solid #bbb; border-radius: 6px;
        background: #f3efe6; display: block; }
 #question-text { font-size: 1.25rem; font-weight: 600; margin: 12px 0; }
 .buttons { display: flex; gap: 12px; }
 button { font-size: 1.1rem; padding: 10px 28px; border-radius: 6px; border: 1px solid #555; cursor: pointer;
          background: #fff; }
 button:disabled { opacity: .5; cursor: default; }
 #yes { background: #2e7d32; color: #fff; border-color: #1b5e20; }
 #no { background: #c62828; color: #fff; border-color: #8e0000; }
 .progress { display: flex; align-items: center; gap: 10px; color: #555; margin-bottom: 8px; }
 .track { flex: 1; height: 6px; background: #e3ded3; border-radius: 3px; overflow: hidden; }
 #bar { height: 100%; width: 0; background: #c0392b; }
 .legend { font-size: .85rem; color: #555; margin-top: 6px; }
 .swatch { display: inline-block; width: 12px; height: 12px; vertical-align: -1px; margin: 0 4px 0 10px; }
 #error { color: #b00020; min-height: 1.2em; margin-top: 8px; }
 .hint { color: #666; font-size: .9rem; }
 input { font-size: 1.05rem; padding: 8px; width: 16em; }
</style></head>
<body><main>
<h1>Map study: where is it?</h1>
<section id="start">
 <p>Each question shows a map seen from above, north up. One building is <b>outlined in red</b> and named;
 a <b>red dot</b> marks a location. Say whether the sentence fits the location, as you would use the words
 yourself. There are no trick questions, though a few check that you are paying attention.</p>
 <p><label for="worker">Your worker id: </label><input id="worker" autocomplete="off" maxlength="64"
   placeholder="e.g. A1B2C3"></p>
 <p><button id="begin">Start</button></p>
</section>
<section id="question" hidden>
 <div class="progress"><span id="progress"></span><div class="track"><div id="bar"></div></div></div>
 <div id="map"></div>
 <div class="legend"><span class="swatch" style="background:#f7c873;border:2px solid #c0392b"></span>the building
  asked about <span class="swatch" style="background:#cfc8bb"></span>other buildings
  <span class="swatch" style="background:#2b5fa8"></span>entrance
  <span class="swatch" style="background:#d7191c;border-radius:6px"></span>the location</div>
 <p id="question-text"></p>
 <div class="buttons"><button id="yes">Yes</button><button id="no">No</button></div>
 <p class="hint">Keys: <b>y</b> for yes, <b>n</b> for no.</p>
</section>
<section id="thanks" hidden>
 <h2>Thank you!</h2>
 <p>You have answered all <span id="thanks-count"></span> questions. Your answers are saved; you may close
 this page.</p>
</section>
<p id="error" role="alert"></p>
</main>
<script>
"use strict";
const $ = (id) => document.getElementById(id);
const WORKER = /^[A-Za-z0-9._@-]{1,64}$/;
let worker = null, item = null, shownAt = 0, busy = false;

function show(id) { for (const s of ["start", "question", "thanks"]) $(s).hidden = s !== id; }
function setBusy(b) { busy = b; $("yes").disabled = b; $("no").disabled = b; }
function fail(e) { $("error").textContent = String(e.message || e); }

async function api(path, body) {
  const opts = body ? {method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body)} : {};
  let r;
  try { r = await fetch(path, opts); }
  catch (e) { throw new Error("cannot reach the study server; ask whoever runs the study whether it is still running"); }
  const data = await r.json().catch(() => ({error: "the study server sent a bad reply; reload the page"}));
  if (!r.ok) throw new Error(data.error || r.statusText);
  return data;
}

function render(d) {
  $("error").textContent = "";
  if (d.done) { item = null; $("thanks-count").textContent = d.total; show("thanks"); return; }
  item = d.item;
  $("map").innerHTML = item.svg;
  $("question").dataset.item = item.id;
  $("question").dataset.index = d.index;
  $("question-text").textContent = item.question;
  $("progress").textContent = "Question " + d.index + " of " + d.total;
  $("bar").style.width = (100 * (d.index - 1) / d.total) + "%";
  show("question");
  setBusy(false);
  shownAt = performance.now();
  requestAnimationFrame(() => requestAnimationFrame(() => { shownAt = performance.now(); }));
}

async function begin(id) {
  id = id.trim();
  if (!WORKER.test(id)) { fail("A worker id is 1 to 64 letters, digits or . _ @ -"); return; }
  worker = id;
  history.replaceState(null, "", "?worker=" + encodeURIComponent(id));
  try { render(await api("/api/next?worker=" + encodeURIComponent(id))); } catch (e) { fail(e); }
}

async function answer(a) {
  if (!item || busy) return;
  setBusy(true);
  const ms = Math.max(0, Math.round(performance.now() - shownAt));
  try { render(await api("/api/answer", {worker: worker, item: item.id, answer: a, ms: ms})); }
  catch (e) { setBusy(false); fail(e); }
}

$("begin").addEventListener("click", () => begin($("worker").value));
$("worker").addEventListener("keydown", (e) => { if (e.key === "Enter") begin($("worker").value); });
$("yes").addEventListener("click", () => answer("yes"));
$("no").addEventListener("click", () => answer("no"));
document.addEventListener("keydown", (e) => {
  if ($("question").hidden || e.ctrlKey || e.metaKey || e.altKey || e.repeat) return;
  const k = e.key.toLowerCase();
  if (k === "y") answer("yes"); else if (k === "n") answer("no");
});
const given = new URLSearchParams(location.search).get("worker");
if (given) { $("worker").value = given; begin(given); }
</script>
</body></html>
"""
