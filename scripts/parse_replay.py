"""Score the tuned model's stored answers again with the current post-processing: the answers of
a ``scripts/parse_tables.py --details DIR`` run (``DIR/<set>.tuned.jsonl``: each record's raw
answer and the polarity doubt of each fact it fused or held) go through ``build_utterance`` as
it is now, with no model. What changed in resolving, correcting and tidying shows at once;
what the model would now write does not. A fact's doubt is found by the observation it resolved
to when the answers were stored (a fact the new code reads otherwise has none), and a record's
line before is replayed from the stored answer to that line where it is a record of the set
(otherwise it reads as an empty line): figures can differ from a fresh run, most on corrections.

    .venv/bin/python scripts/parse_replay.py external-m DIR/external-m.tuned.jsonl[.gz] [--details OUT.jsonl]
"""

from __future__ import annotations

import argparse
import gzip
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))


def main() -> None:
    from parse_tables import DATA, SETS

    from chatsearch.parse.evaluate import evaluate_parser, load_benchmark
    from chatsearch.parse.resolve import Resolved, resolve
    from chatsearch.parse.tuned import build_utterance, observations_or_raise, read_parts
    from chatsearch.parse.utterance import Utterance
    from chatsearch.vocab import Observation

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("set", choices=sorted(SETS))
    ap.add_argument("answers", help="a --details file of scripts/parse_tables.py for the tuned parser (or .gz)")
    ap.add_argument("--details", default=None, help="write every record's result here")
    args = ap.parse_args()
    stored = {}
    opener = gzip.open if args.answers.endswith(".gz") else open
    for line in opener(args.answers, "rt", encoding="utf-8"):
        d = json.loads(line)
        stored[d["sentence"]] = d

    class Replay:
        name = "replay"

        def parse_utterance(self, text, ctx):
            d = stored.get(text)
            if d is None or not d.get("raw"):
                return Utterance(text=text, kind="other")
            kind, parts = read_parts(d["raw"], ctx.targets)
            facts = [f for f in parts if f is not None]
            doubt = []
            for f in facts:
                r, key = resolve(f.place, ctx.landmarks), None
                if isinstance(r, Resolved):
                    try:
                        key = str(Observation(f.target, f.relation, ctx.canonical(r.landmark), f.negated))
                    except Exception:  # "same": no observation
                        key = None
                doubt.append(d.get("doubt", {}).get(key) if key else None)
            return build_utterance(text, kind, facts, ctx, raw=d["raw"], doubt=doubt, kind_share=d.get("kind_share"))

        def parse(self, text, ctx):
            return observations_or_raise(self.parse_utterance(text, ctx), ctx)

    rep = evaluate_parser(Replay(), load_benchmark(DATA / SETS[args.set]))
    print(f"{args.set}: {rep.correct} of {rep.n} right ({rep.correct / rep.n:.1%}), {rep.dangerous} dangerous "
          f"(stored answers, current post-processing)")
    if args.details:
        Path(args.details).write_text("".join(json.dumps(x, ensure_ascii=False) + "\n" for x in rep.details),
                                      encoding="utf-8")


if __name__ == "__main__":
    main()
