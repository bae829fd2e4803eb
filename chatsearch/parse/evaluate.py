"""Batch evaluation of a parser on the parse benchmark format of DESIGN.md.

A record is correct only when the whole observation list (order included) or the expected
error matches. Per-field accuracy compares observations position by position (target,
relation, landmark, negated) over the records whose expected list is non-empty; the relation
confusion table counts (expected, predicted) relations at aligned positions.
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
from chatsearch.vocab import Observation

FIELDS = ("target", "relation", "landmark", "negated")


class BenchmarkFileError(ChatsearchError):
    pass


@dataclass
class Record:
    id: str
    sentence: str
    context: ParseContext
    expected: list[Observation] | None
    expected_error: str | None


def load_benchmark(path: str | Path) -> list[Record]:
    path = Path(path)
    if not path.is_file():
        raise BenchmarkFileError(f"{path}: no such file; give a JSONL parse benchmark (see DESIGN.md)")
    out = []
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
            ctx = ParseContext(tuple(x.lower() for x in d["landmarks"]), tuple(d["targets"]))
            exp = None if "expected_error" in d else [Observation.from_dict(o) for o in d["expected"]]
            out.append(Record(str(d["id"]), d["sentence"], ctx, exp, d.get("expected_error")))
        except (json.JSONDecodeError, KeyError, TypeError, ChatsearchError) as e:
            raise BenchmarkFileError(f"{path}, line {k}: not a benchmark record ({e}); each line needs id, "
                                     "sentence, targets, landmarks and expected or expected_error") from None
    if not out:
        raise BenchmarkFileError(f"{path}: no records")
    return out


@dataclass
class ParseReport:
    n: int
    correct: int
    field_hits: Counter = field(default_factory=Counter)
    field_total: int = 0
    confusion: Counter = field(default_factory=Counter)
    latencies_ms: list[float] = field(default_factory=list)
    failures: list[dict] = field(default_factory=list)

    def summary(self, parser: str, llm: str | None) -> dict:
        lat = sorted(self.latencies_ms)
        return {"n": self.n, "accuracy": self.correct / self.n,
                "field_accuracy": {f: self.field_hits[f] / max(self.field_total, 1) for f in FIELDS},
                "latency_ms": {"median": statistics.median(lat), "p95": lat[int(0.95 * (len(lat) - 1))]},
                "parser": parser, "llm": llm}


def evaluate_parser(parser: Parser, records: list[Record], progress: Callable | None = None) -> ParseReport:
    rep = ParseReport(len(records), 0)
    for k, r in enumerate(records):
        t = time.perf_counter()
        try:
            got, err = parser.parse(r.sentence, r.context), None
        except UnknownLandmark:
            got, err = None, "unknown_landmark"
        rep.latencies_ms.append((time.perf_counter() - t) * 1e3)
        ok = (err == r.expected_error) if r.expected_error else (err is None and got == r.expected)
        rep.correct += ok
        if r.expected:
            rep.field_total += len(r.expected)
            for i, e in enumerate(r.expected):
                g = got[i] if got and i < len(got) else None
                for f in FIELDS:
                    rep.field_hits[f] += g is not None and getattr(g, f) == getattr(e, f)
                rep.confusion[(e.relation, g.relation if g else "-")] += 1
        if not ok:
            rep.failures.append({"id": r.id, "sentence": r.sentence,
                                 "expected": r.expected_error or [str(o) for o in r.expected],
                                 "got": err or [str(o) for o in got]})
        if progress:
            progress("parse", k + 1, len(records))
    return rep
