"""A crowd study of one's own (``chatsearch study``): the questions, the answers file, the export.

A ``Study`` holds a pool of judged locations (sampled around landmarks as the simulated crowd's
are, ``data.sample_points``) and attention checks ("inside" at a point inside the landmark,
answer yes; "near" at a far point, answer no). Each worker gets ``per_worker`` questions, about
1 in 10 of them checks, at least one; the judged locations with the fewest answers go first, so
every location is judged by several workers. Answers are appended to a JSONL file, one object a
line, flushed and fsynced each; a study opened on the same file continues where it stopped.
``export_crowd`` turns the answers into the crowd CSV that ``load_crowd_csv`` reads. The HTTP
side is ``study_server``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import threading
from collections import Counter
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import shapely

from chatsearch.errors import ChatsearchError, InvalidInput
from chatsearch.lab.data import CrowdData, sample_points
from chatsearch.vocab import RELATIONS
from chatsearch.world.regions import list_regions, load_region
from chatsearch.world.types import Building, Map

#: a worker id: what the page accepts and the CSV's ``worker`` column holds
WORKER_ID = re.compile(r"[A-Za-z0-9._@-]{1,64}")
#: one attention check in this many questions (at least one per worker)
CHECK_EVERY = 10
#: a "near" check's point lies at least this far (metres) from its landmark
FAR_MIN = 60.0
FIELDS = ("worker", "item", "region", "landmark", "x", "y", "relation", "answer", "ms", "time",
          "attention_check", "expected", "passed")


class StudyError(ChatsearchError):
    """A study that cannot run or an answer that cannot be taken; the message says why."""


class StudyFileError(StudyError):
    """An answers file that cannot be read; the message names the line."""


@dataclass(frozen=True)
class Item:
    """One yes/no question: is (x, y) ``relation`` ``landmark`` on ``region``? ``expected`` is
    the right answer of an attention check ("yes"/"no"), None for a judged location."""

    region: str
    landmark: str
    relation: str
    x: float
    y: float
    expected: str | None = None

    @property
    def id(self) -> str:
        key = f"{self.region}|{self.landmark}|{self.relation}|{self.x:.2f}|{self.y:.2f}|{self.expected or ''}"
        return hashlib.sha256(key.encode()).hexdigest()[:12]

    @property
    def check(self) -> bool:
        return self.expected is not None


def parse_regions(text: str) -> list[str]:
    """``R1,R2`` -> bundled region names; ``StudyError`` for an unknown one."""
    import difflib

    names, known = [s.strip() for s in text.split(",") if s.strip()], list_regions()
    if not names:
        raise StudyError("--regions: give one or more bundled regions, e.g. --regions helsinki-bulevardi "
                         "(`chatsearch maps list` lists them)")
    for n in names:
        if n not in known:
            close = difflib.get_close_matches(n, known, n=3, cutoff=0.5)
            hint = f" Did you mean {', '.join(close)}?" if close else ""
            raise StudyError(f"--regions: unknown region {n!r}.{hint} `chatsearch maps list` lists the "
                             f"{len(known)} bundled regions (the crowd CSV names regions, so files are not taken)")
    return list(dict.fromkeys(names))


def parse_relations(text: str) -> list[str]:
    """``near,behind`` (or ``all``) -> canonical relations; ``StudyError`` for an unknown one."""
    names = [" ".join(s.split()).lower() for s in text.split(",") if s.strip()]
    if names == ["all"]:
        return list(RELATIONS)
    bad = [n for n in names if n not in RELATIONS]
    if bad or not names:
        what = f"unknown relation {bad[0]!r}" if bad else "no relation given"
        raise StudyError(f"--relations: {what}; give a comma-separated list of: {', '.join(RELATIONS)} (or all)")
    return list(dict.fromkeys(names))


def check_worker(worker: object) -> str:
    if not isinstance(worker, str) or not WORKER_ID.fullmatch(worker):
        raise InvalidInput("a worker id is 1 to 64 letters, digits or . _ @ -")
    return worker


def _inside_point(b: Building, rng: np.random.Generator) -> tuple[float, float]:
    """A point well inside ``b``: 5 m (else 3, 1.5) from its outline where it is wide enough."""
    cores = [b.footprint.buffer(-d) for d in (5.0, 3.0, 1.5)]
    area = next((c for c in cores if not c.is_empty and c.area > 4.0), b.footprint)
    x0, y0, x1, y1 = area.bounds
    for _ in range(500):
        x, y = round(float(rng.uniform(x0, x1)), 2), round(float(rng.uniform(y0, y1)), 2)
        if shapely.contains_xy(area, x, y):
            return x, y
    p = area.representative_point()
    return round(p.x, 2), round(p.y, 2)


def _far_point(m: Map, b: Building, rng: np.random.Generator) -> tuple[float, float, float]:
    """(x, y, distance): the farthest from ``b`` of a few hundred map points outside every building."""
    x0, y0, x1, y1 = m.bounds
    x, y = np.round(rng.uniform(x0, x1, 400), 2), np.round(rng.uniform(y0, y1, 400), 2)
    ok = ~shapely.contains_xy(shapely.union_all([o.footprint for o in m.buildings]), x, y)
    d = np.where(ok, shapely.distance(b.footprint, shapely.points(x, y)), -1.0)
    k = int(np.argmax(d))
    return float(x[k]), float(y[k]), float(d[k])


def sample_items(regions: list[str], relations: list[str], per_relation: int, seed: int = 0) -> list[Item]:
    """``per_relation`` judged locations per relation spread evenly over ``regions``: a random
    landmark, points around it as ``simulate_crowd`` draws them (``sample_points``)."""
    rng = np.random.default_rng(seed)
    counts = np.diff(np.linspace(0, per_relation, len(regions) + 1).round().astype(int))
    items: list[Item] = []
    for region, n_loc in zip(regions, counts):
        m = load_region(region)
        for rel in relations:
            lm_idx = rng.integers(len(m.buildings), size=n_loc)
            for li in np.unique(lm_idx):
                b = m.buildings[li]
                xs, ys = sample_points(m, b, int((lm_idx == li).sum()), rng)
                items += [Item(region, b.id, rel, float(x), float(y)) for x, y in zip(xs, ys)]
    return items


def sample_checks(regions: list[str], per_kind: int, seed: int = 0) -> list[Item]:
    """``per_kind`` (at least one per region) "inside" checks, a point inside the landmark (right
    answer yes), and as many "near" checks, a point at least ``FAR_MIN`` m from it (no)."""
    rng = np.random.default_rng([seed, 1])
    out: list[Item] = []
    for k in range(max(per_kind, len(regions))):
        region = regions[k % len(regions)]
        m = load_region(region)
        b = m.buildings[int(rng.integers(len(m.buildings)))]
        out.append(Item(region, b.id, "inside", *_inside_point(b, rng), "yes"))
        tries = [(*_far_point(m, m.buildings[i], rng), m.buildings[i].id)
                 for i in rng.permutation(len(m.buildings))[:4]]
        x, y, d, lm = max(tries, key=lambda t: t[2])
        if d >= FAR_MIN:
            out.append(Item(region, lm, "near", x, y, "no"))
    return out


def load_answers(path: str | Path) -> list[dict]:
    """The answers in a study's JSONL file ([] when it does not exist yet); ``StudyFileError``
    naming the first line that is not an answer."""
    path = Path(path)
    if not path.exists():
        return []
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise StudyFileError(f"{path}: cannot read the answers file ({getattr(e, 'strerror', None) or e}); "
                             "give a file written by `chatsearch study serve`") from None
    out, regions = [], set(list_regions())
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}, line {n}"
        try:
            a = json.loads(line)
        except json.JSONDecodeError:
            a = None
        if not isinstance(a, dict):
            raise StudyFileError(f"{where}: not a JSON answer object; fix or delete that line (the others are kept)")
        missing = [f for f in FIELDS if f not in a]
        if missing:
            raise StudyFileError(f"{where}: missing {', '.join(missing)}; fix or delete that line")
        ok = (all(isinstance(a[c], str) for c in ("worker", "item", "region", "landmark", "relation", "answer"))
              and WORKER_ID.fullmatch(a["worker"]) and a["region"] in regions
              and a["relation"] in RELATIONS and a["answer"] in ("yes", "no")
              and all(isinstance(a[c], (int, float)) and not isinstance(a[c], bool) and math.isfinite(a[c])
                      for c in ("x", "y", "ms"))
              and isinstance(a["attention_check"], bool) and a["expected"] in ("yes", "no", None)
              and (a["passed"] is None or isinstance(a["passed"], bool)))
        if not ok:
            raise StudyFileError(f"{where}: a field has a bad value (worker, region, relation, answer yes/no, "
                                 "x, y, ms numbers, attention_check true/false); fix or delete that line")
        out.append(a)
    return out


class Study:
    """The questions of one study and its answers file; thread-safe (the server's threads share it)."""

    def __init__(self, regions: list[str], relations: list[str], answers: str | Path, per_worker: int = 20,
                 per_relation: int = 20, seed: int = 0):
        if per_worker < 1:
            raise StudyError(f"--per-worker {per_worker}: give 1 or more questions per worker")
        if per_relation < 1:
            raise StudyError(f"--per-relation {per_relation}: give 1 or more locations per relation")
        if seed < 0:
            raise StudyError(f"--seed {seed}: give a seed of 0 or more")
        self.regions, self.relations, self.per_worker, self.seed = regions, relations, per_worker, seed
        self.n_checks = max(1, per_worker // CHECK_EVERY)
        self.pool = sample_items(regions, relations, per_relation, seed)
        self.checks = sample_checks(regions, self.n_checks, seed)
        if per_worker - self.n_checks > len(self.pool):
            raise StudyError(f"--per-worker {per_worker} asks more than the {len(self.pool)} locations in the pool "
                             "hold; raise --per-relation or lower --per-worker")
        self.items = {it.id: it for it in self.pool + self.checks}
        self.path = Path(answers)
        self.answers = load_answers(self.path)
        # a last line without its newline (a hand edit) gets one before the next answer
        self._sep = "\n" if self.answers and not self.path.read_bytes().endswith(b"\n") else ""
        self.done: dict[str, set[str]] = {}
        self.counts: Counter = Counter()
        for a in self.answers:
            self._count(a)
        self._lock = threading.Lock()
        self._plans: dict[str, tuple[set[int], list[int], list[int]]] = {}

    def _count(self, a: dict) -> None:
        self.done.setdefault(a["worker"], set()).add(a["item"])
        self.counts[a["item"]] += 1

    def _plan(self, worker: str) -> tuple[set[int], list[int], list[int]]:
        """(question numbers that are checks, the pool's tie-break order, the checks' order), by seed."""
        if worker not in self._plans:
            rng = np.random.default_rng([self.seed, int(hashlib.sha256(worker.encode()).hexdigest()[:12], 16)])
            slots = {int(k) for k in rng.choice(self.per_worker, self.n_checks, replace=False)}
            self._plans[worker] = (slots, list(rng.permutation(len(self.pool))), list(rng.permutation(len(self.checks))))
        return self._plans[worker]

    def progress(self, worker: str) -> int:
        """How many questions ``worker`` has answered."""
        return len(self.done.get(worker, ()))

    def next_item(self, worker: str) -> Item | None:
        """The question ``worker`` sees now, or None when they have answered ``per_worker``."""
        check_worker(worker)
        with self._lock:
            k, seen = self.progress(worker), self.done.get(worker, set())
            if k >= self.per_worker:
                return None
            slots, order, corder = self._plan(worker)
            if k in slots:
                kinds = ("inside", "near") if sum(s < k for s in slots) % 2 == 0 else ("near", "inside")
                for kind in kinds:
                    for i in corder:
                        if self.checks[i].relation == kind and self.checks[i].id not in seen:
                            return self.checks[i]
            fresh = [i for i in order if self.pool[i].id not in seen]
            if not fresh:
                return None
            return self.pool[min(fresh, key=lambda i: self.counts[self.pool[i].id])]

    def record(self, worker: str, item_id: str, answer: str, ms: object) -> dict:
        """Append ``worker``'s answer to ``item_id`` to the answers file (flushed, fsynced); the record."""
        check_worker(worker)
        if answer not in ("yes", "no"):
            raise InvalidInput(f"an answer is yes or no, not {answer!r}")
        if isinstance(ms, bool) or not isinstance(ms, (int, float)) or not 0 <= ms <= 86_400_000:
            raise InvalidInput("ms (the time taken) must be a number of milliseconds, 0 to a day")
        it = self.items.get(item_id) if isinstance(item_id, str) else None
        if it is None:
            raise InvalidInput(f"no question {item_id!r} in this study; reload the page")
        with self._lock:
            if item_id in self.done.get(worker, ()):
                raise StudyError(f"{worker} has already answered this question; reload the page")
            if self.progress(worker) >= self.per_worker:
                raise StudyError(f"{worker} has answered all {self.per_worker} questions")
            a = {"worker": worker, "item": item_id, "region": it.region, "landmark": it.landmark, "x": it.x,
                 "y": it.y, "relation": it.relation, "answer": answer, "ms": int(round(ms)),
                 "time": datetime.now(timezone.utc).isoformat(timespec="milliseconds"),
                 "attention_check": it.check, "expected": it.expected,
                 "passed": None if not it.check else answer == it.expected}
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with self.path.open("a", encoding="utf-8") as f:
                f.write(self._sep + json.dumps(a) + "\n")
                f.flush()
                os.fsync(f.fileno())
            self._sep = ""
            self.answers.append(a)
            self._count(a)
            return a

    def question(self, it: Item) -> str:
        return f"Is this location {it.relation} {landmark_label(load_region(it.region).building(it.landmark))}?"

    def svg(self, it: Item) -> str:
        return map_svg(load_region(it.region), it.landmark, it.x, it.y)


# --- the map as SVG -----------------------------------------------------------------------

def landmark_label(b: Building) -> str:
    return b.name or b.id


def _path(geom, y1: float, x0: float) -> str:
    polys = getattr(geom, "geoms", [geom])
    rings = [r for p in polys for r in (p.exterior, *p.interiors)]
    return " ".join("M" + " L".join(f"{x - x0:.1f},{y1 - y:.1f}" for x, y in r.coords[:-1]) + " Z" for r in rings)


def map_svg(m: Map, landmark: str, x: float, y: float) -> str:
    """The region as inline SVG, north up: roads, buildings, entrances, the landmark highlighted
    and labelled, the location a red dot, a scale bar and a north arrow. No external reference."""
    x0, y0, x1, y1 = m.bounds
    w, h = x1 - x0, y1 - y0
    s = max(w, h) / 200.0  # sizes below are for a 200 m region
    lm = m.building(landmark)
    out = [f'<svg viewBox="0 0 {w:.1f} {h:.1f}" role="img" aria-label="map of {_esc(m.name)}" class="map">',
           f'<rect width="{w:.1f}" height="{h:.1f}" fill="#f3efe6"/>']
    for r in m.roads:
        pts = " ".join(f"{px - x0:.1f},{y1 - py:.1f}" for px, py in r.centerline.coords)
        out.append(f'<polyline points="{pts}" fill="none" stroke="#ffffff" stroke-width="{r.width:.1f}" '
                   'stroke-linecap="round" stroke-linejoin="round"/>')
    for b in m.buildings:
        if b.id != lm.id:
            out.append(f'<path d="{_path(b.footprint, y1, x0)}" fill="#cfc8bb" stroke="#8c8477" '
                       f'stroke-width="{0.5 * s:.2f}" fill-rule="evenodd"/>')
    out.append(f'<path d="{_path(lm.footprint, y1, x0)}" fill="#f7c873" stroke="#c0392b" '
               f'stroke-width="{1.8 * s:.2f}" fill-rule="evenodd" class="landmark"/>')
    for b in m.buildings:
        for ex, ey in b.entrances:
            out.append(f'<rect x="{ex - x0 - 1.2 * s:.1f}" y="{y1 - ey - 1.2 * s:.1f}" width="{2.4 * s:.1f}" '
                       f'height="{2.4 * s:.1f}" fill="#2b5fa8"/>')
    bx0, by0, bx1, by1 = lm.footprint.bounds
    fs = 7.0 * s
    lx = min(max((bx0 + bx1) / 2 - x0, 0.2 * w), 0.8 * w)
    ly = y1 - by1 - 2.5 * s if y1 - by1 > 1.6 * fs else y1 - by0 + fs + 1.5 * s
    out.append(f'<text x="{lx:.1f}" y="{ly:.1f}" font-size="{fs:.1f}" text-anchor="middle" font-weight="bold" '
               f'fill="#7a1f12" stroke="#ffffff" stroke-width="{1.6 * s:.1f}" paint-order="stroke" '
               f'class="landmark-label">{_esc(landmark_label(lm))}</text>')
    cx, cy = x - x0, y1 - y
    out.append(f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="{7 * s:.1f}" fill="none" stroke="#d7191c" '
               f'stroke-width="{1.2 * s:.1f}" opacity="0.8"/>')
    out.append(f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="{3.2 * s:.1f}" fill="#d7191c" stroke="#ffffff" '
               f'stroke-width="{1.0 * s:.1f}" class="location"/>')
    bar = 50.0 if w >= 150 else 20.0
    out.append(f'<g font-size="{5 * s:.1f}" fill="#333"><rect x="{6 * s:.1f}" y="{h - 8 * s:.1f}" '
               f'width="{bar:.1f}" height="{1.6 * s:.1f}"/><text x="{6 * s:.1f}" y="{h - 10 * s:.1f}">'
               f'{bar:.0f} m</text>'
               f'<text x="{w - 8 * s:.1f}" y="{9 * s:.1f}" text-anchor="middle" font-weight="bold">N</text>'
               f'<path d="M{w - 8 * s:.1f},{11 * s:.1f} l{-3 * s:.1f},{8 * s:.1f} h{6 * s:.1f} Z"/></g>')
    if m.attribution:
        text = re.sub(r"\s*\(?https?://\S+\)?", "", m.attribution)
        out.append(f'<text x="{w - 2 * s:.1f}" y="{h - 2 * s:.1f}" font-size="{3.6 * s:.1f}" fill="#666" '
                   f'text-anchor="end">{_esc(text)}</text>')
    out.append("</svg>")
    return "".join(out)


def _esc(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


# --- export -------------------------------------------------------------------------------

@dataclass(frozen=True)
class ExportSummary:
    judgements: int
    workers: int
    checks_dropped: int
    failed_workers: int
    failed_judgements: int

    def line(self, out: Path) -> str:
        parts = [f"{self.checks_dropped} attention-check answer(s)"]
        if self.failed_workers:
            parts.append(f"{self.failed_judgements} judgement(s) of {self.failed_workers} worker(s) who "
                         "failed an attention check (--keep-failed keeps them)")
        return (f"wrote {self.judgements} judgement(s) from {self.workers} worker(s) -> {out}; "
                f"excluded {' and '.join(parts)}")


def export_crowd(answers: str | Path, out: str | Path, keep_failed: bool = False) -> ExportSummary:
    """Write the judgements in ``answers`` as a crowd CSV (``CSV_COLUMNS``) to ``out``: attention
    checks dropped; by default also every judgement of a worker who failed one. A worker's
    second answer to the same question is dropped."""
    answers, out = Path(answers), Path(out)
    if not answers.is_file():
        raise StudyFileError(f"{answers}: no such answers file; run `chatsearch study serve --answers {answers}` "
                             "and collect answers first")
    if out.resolve() == answers.resolve():
        raise StudyError(f"--out {out} is the answers file; give another path for the CSV")
    rows = load_answers(answers)
    if not rows:
        raise StudyError(f"{answers}: no answers yet; collect some with `chatsearch study serve --answers {answers}`")
    failed = {a["worker"] for a in rows if a["attention_check"] and a["passed"] is False}
    seen, keep = set(), []
    for a in rows:
        if not a["attention_check"] and (a["worker"], a["item"]) not in seen:
            seen.add((a["worker"], a["item"]))
            keep.append(a)
    judged = [a for a in keep if keep_failed or a["worker"] not in failed]
    summary = ExportSummary(len(judged), len({a["worker"] for a in judged}), sum(a["attention_check"] for a in rows),
                            0 if keep_failed else len(failed), len(keep) - len(judged))
    if not judged:
        why = ("every worker with judgements failed an attention check (--keep-failed keeps them)" if keep
               else "it holds only attention-check answers")
        raise StudyError(f"{answers}: nothing to export: {why}")
    col = lambda c, dt=object: np.array([a[c] for a in judged], dt)  # noqa: E731
    CrowdData(col("region"), col("landmark"), col("x", float), col("y", float), col("relation"), col("worker"),
              np.array([a["answer"] == "yes" for a in judged], np.int8)).write_csv(out)
    return summary
