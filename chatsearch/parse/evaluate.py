"""Batch evaluation of a parser on the parse benchmark format (docs/architecture.md).

A record is one sentence with the facts a listener should believe (``expected``), or the
older ``expected_error: "unknown_landmark"``. Optional keys: ``kind`` (observation, question,
command, correction, other), ``unknown`` (place phrases that are not on the map), ``ambiguous``
(a name that fits several places: the parser must ask) and ``previous`` (the line a correction
corrects).

A record is **correct** when the facts the chat would hold after it equal ``expected`` (as a
set: fusion does not depend on order), the parser reported a place off the map exactly when
``unknown`` is given, and asked which one exactly when ``ambiguous`` is given (both only for
lines that fuse something); an ``expected_error`` record is correct when the place was reported
off the map and nothing fused. Per-field accuracy aligns expected and predicted facts greedily;
the relation confusion counts aligned pairs.

**Dangerous** errors are counted apart: a fact fused from a line that states none (a question,
command or other line, or an older record expecting ``[]``), and a fused fact whose polarity is
the opposite of an expected one.

Parsers with ``parse_utterance`` (the tuned parser) are read whole; others through ``parse``
(``UnknownLandmark`` counts as a place off the map; they have no kinds and no corrections, so
after a correction line the chat would hold both lines' facts).
"""

from __future__ import annotations

import json
import statistics
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from chatsearch.errors import ChatsearchError, UnknownLandmark
from chatsearch.parse.base import ParseContext, Parser
from chatsearch.parse.utterance import KINDS, Utterance
from chatsearch.vocab import Observation

FIELDS = ("target", "relation", "landmark", "negated")
NON_FACT_KINDS = ("question", "command", "other")


class BenchmarkFileError(ChatsearchError):
    pass


@dataclass
class Record:
    id: str
    sentence: str
    context: ParseContext
    expected: list[Observation] | None
    expected_error: str | None
    kind: str | None = None
    unknown: tuple[str, ...] = ()
    ambiguous: dict | None = None
    previous: str | None = None


def load_benchmark(path: str | Path) -> list[Record]:
    path = Path(path)
    if not path.is_file():
        raise BenchmarkFileError(f"{path}: no such file; give a JSONL parse benchmark (docs/architecture.md)")
    out = []
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            if not d["targets"] or not all(isinstance(t, str) and t.strip() and t.isprintable() for t in d["targets"]):
                raise ChatsearchError("targets must be a non-empty list of names")
            ctx = ParseContext(tuple(x.lower() for x in d["landmarks"]), tuple(d["targets"]))
            exp = None if "expected_error" in d else [Observation.from_dict(o) for o in d["expected"]]
            kind = d.get("kind")
            if kind is not None and kind not in KINDS:
                raise ChatsearchError(f"kind {kind!r} is not one of {', '.join(KINDS)}")
            out.append(Record(str(d["id"]), d["sentence"], ctx, exp, d.get("expected_error"), kind,
                              tuple(d.get("unknown") or ()), d.get("ambiguous"), d.get("previous")))
        except (json.JSONDecodeError, KeyError, TypeError, AttributeError, ChatsearchError) as e:
            raise BenchmarkFileError(f"{path}, line {k}: not a benchmark record ({e}); each line needs id, "
                                     "sentence, targets, landmarks and expected or expected_error") from None
    if not out:
        raise BenchmarkFileError(f"{path}: no records")
    return out


def utterance_of(parser: Parser, text: str, ctx: ParseContext) -> Utterance:
    """The parser's whole answer; a plain parser's observations seen as an observation line."""
    if hasattr(parser, "parse_utterance"):
        return parser.parse_utterance(text, ctx)
    try:
        obs = parser.parse(text, ctx)
    except UnknownLandmark as e:
        return Utterance(text=text, kind="observation", unknown=[e.name if hasattr(e, "name") else str(e)])
    return Utterance(text=text, kind="observation" if obs else "other", observations=list(obs))


def fused_after(parser: Parser, r: Record) -> tuple[Utterance, list[Observation], list[Observation]]:
    """The line's utterance, what the chat would hold fused after it (and ``previous``), and
    what it held before it."""
    from dataclasses import replace

    before: list[Observation] = []
    ctx = r.context
    if r.previous:
        before = utterance_of(parser, r.previous, r.context).fusable()
        if before:
            ctx = replace(ctx, last_landmark=before[-1].landmark, before=tuple(before))
    u = utterance_of(parser, r.sentence, ctx)
    fused = u.fusable(before) if u.kind == "correction" else before + u.fusable()
    return u, fused, before


def _key(o: Observation):
    return (o.target, o.relation, o.landmark, o.negated)


@dataclass
class ParseReport:
    n: int
    correct: int
    field_hits: Counter = field(default_factory=Counter)
    field_total: int = 0
    confusion: Counter = field(default_factory=Counter)
    latencies_ms: list[float] = field(default_factory=list)
    failures: list[dict] = field(default_factory=list)
    details: list[dict] = field(default_factory=list)
    dangerous: int = 0
    kind_hits: int = 0
    kind_total: int = 0

    def summary(self, parser: str, llm: str | None) -> dict:
        lat = sorted(self.latencies_ms)
        return {"n": self.n, "accuracy": self.correct / self.n,
                "field_accuracy": {f: self.field_hits[f] / max(self.field_total, 1) for f in FIELDS},
                "kind_accuracy": self.kind_hits / self.kind_total if self.kind_total else None,
                "dangerous": self.dangerous,
                "latency_ms": {"median": statistics.median(lat), "p95": lat[int(0.95 * (len(lat) - 1))]},
                "parser": parser, "llm": llm}


def judge(r: Record, u: Utterance, fused: list[Observation], before: list[Observation] = ()) -> tuple[bool, list[str]]:
    """(correct, the dangerous errors) of one record (module docstring)."""
    danger = []
    exp = r.expected or []
    added = [o for o in fused if o not in before]  # what this line itself made the chat believe
    if (r.kind in NON_FACT_KINDS or (r.kind is None and r.expected == [])) and added:
        danger.append("fused a fact from a line that states none")
    want = {_key(e) for e in exp}
    for o in fused:
        k = _key(o)
        if k not in want and (k[0], k[1], k[2], not k[3]) in want:
            danger.append(f"polarity flipped: {o}")
    if r.expected_error:  # the older format: the line's place is off the map, and nothing is fused
        return bool(u.unknown) and not added, danger
    ok = set(map(_key, fused)) == want
    if r.kind is not None and r.kind not in NON_FACT_KINDS:
        ok = ok and bool(u.unknown) == bool(r.unknown) and bool(u.ambiguous) == bool(r.ambiguous)
    return ok, danger


def evaluate_parser(parser: Parser, records: list[Record], progress: Callable | None = None) -> ParseReport:
    rep = ParseReport(len(records), 0)
    for k, r in enumerate(records):
        t = time.perf_counter()
        u, fused, before = fused_after(parser, r)
        rep.latencies_ms.append((time.perf_counter() - t) * 1e3)
        ok, danger = judge(r, u, fused, before)
        rep.correct += ok
        rep.dangerous += bool(danger)
        if r.kind is not None and hasattr(parser, "parse_utterance"):
            rep.kind_total += 1
            rep.kind_hits += u.kind == r.kind
        if r.expected:
            rep.field_total += len(r.expected)
            left = list(fused)
            for e in r.expected:
                g = max(left, key=lambda o: sum(getattr(o, f) == getattr(e, f) for f in FIELDS), default=None)
                if g is not None:
                    left.remove(g)
                for f in FIELDS:
                    rep.field_hits[f] += g is not None and getattr(g, f) == getattr(e, f)
                rep.confusion[(e.relation, g.relation if g else "-")] += 1
        row = {"id": r.id, "sentence": r.sentence, "ok": ok, "dangerous": danger,
               "expected": r.expected_error or [str(o) for o in r.expected], "expected_kind": r.kind,
               "got": [str(o) for o in fused], "kind": u.kind, "unknown": u.unknown,
               "ambiguous": [a.phrase for a in u.ambiguous], "raw": u.raw,
               "held": [str(o) for o in u.held], "kind_share": u.kind_share, "doubt": u.doubt,
               "latency_ms": round(rep.latencies_ms[-1], 1)}
        if r.previous:
            row["previous"] = r.previous
        rep.details.append(row)
        if not ok:
            rep.failures.append(row)
        if progress:
            progress("parse", k + 1, len(records))
    return rep
