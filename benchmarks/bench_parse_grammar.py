"""The tuned parser decoding without the grammar first (the default) against decoding under it
every time: the same answers, timed per sentence on 30 lines of ``parse_heldout.jsonl`` and 30
of ``parse_external_dev.jsonl``, the two parsers taking turns on each line so that both see the
same load. Prints figures only; asserts nothing.

    .venv/bin/python benchmarks/bench_parse_grammar.py
"""
import os, time, json, statistics
os.environ.setdefault("OMP_WAIT_POLICY","PASSIVE")
from chatsearch.parse.tuned import TunedParser
from chatsearch.parse.base import ParseContext
a = TunedParser(grammar_first=True); b = TunedParser(grammar_first=False)
recs=[json.loads(l) for l in open('tests/data/parse_heldout.jsonl')][:30]+[json.loads(l) for l in open('tests/data/parse_external_dev.jsonl')][:30]
ta=[]; tb=[]
for i,r in enumerate(recs):
    ctx = ParseContext(landmarks=tuple(r['landmarks']), targets=tuple(r['targets']))
    order = (a,b) if i%2==0 else (b,a)
    for p in order:
        t=time.perf_counter(); p.parse_utterance(r['sentence'], ctx); d=time.perf_counter()-t
        (ta if p is a else tb).append(d)
q=lambda v: sorted(v)[int(0.95*len(v))-1]
print(f"grammar first: median {statistics.median(ta)*1000:.0f} ms p95 {q(ta)*1000:.0f} ms; under the grammar: median {statistics.median(tb)*1000:.0f} ms p95 {q(tb)*1000:.0f} ms; fallbacks {a.constrained}/{a.calls}")
