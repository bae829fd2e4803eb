"""The parser tables of docs/parsing.md: every parser on every parse set, measured now.

    .venv/bin/python scripts/parse_tables.py [--sets NAME,...] [--parsers tuned,untuned,frontend,slots,rules]
                                            [--json docs/parse/tables.json] [--details DIR]

Prints Markdown tables (exact records, dangerous errors, kind accuracy, latency) and writes the
summaries as JSON; ``--details DIR`` keeps every record's result per (set, parser).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
SETS = {
    "external-a": "parse_external_a.jsonl",
    "external-c": "parse_external_c.jsonl",
    "external-d": "parse_external_d.jsonl",
    "external-e": "parse_external_e.jsonl",
    "external-f": "parse_external_f.jsonl",
    "external-g": "parse_external_g.jsonl",
    "external-h": "parse_external_h.jsonl",
    "external-i": "parse_external_i.jsonl",
    "external-j": "parse_external_j.jsonl",
    "external-k": "parse_external_k.jsonl",
    "external-l": "parse_external_l.jsonl",
    "external-m": "parse_external_m.jsonl",
    "external-n": "parse_external_n.jsonl",
    "external-o": "parse_external_o.jsonl",
    "external-p": "parse_external_p.jsonl",
    "external-dev": "parse_external_dev.jsonl",
    "dev": "parse_dev.jsonl",
    "dev2": "parse_dev2.jsonl",
    "dev3": "parse_dev3.jsonl",
    "test": "parse_test.jsonl",
    "heldout": "parse_heldout.jsonl",
}


def parser(name: str):
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from parser_ablation import SlotsOnly

    from chatsearch.parse.llm import LlamaParser
    from chatsearch.parse.rules import RuleParser
    from chatsearch.parse.tuned import TunedParser

    return {"tuned": TunedParser, "untuned": lambda: TunedParser(adapter=False, few_shot=True),
            "frontend": LlamaParser, "slots": SlotsOnly, "rules": RuleParser}[name]()


def main() -> None:
    from rich.console import Console

    from chatsearch.parse.evaluate import evaluate_parser, load_benchmark

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", default=",".join(SETS))
    ap.add_argument("--parsers", default="tuned,untuned,frontend,slots,rules")
    ap.add_argument("--json", default=None)
    ap.add_argument("--details", default=None)
    args = ap.parse_args()
    con = Console(stderr=True)
    out: dict = {"date": time.strftime("%Y-%m-%d"), "rows": {}}
    from chatsearch.parse.tuned import POLARITY_DOUBT, default_adapter
    from chatsearch.registry import file_digest

    adapter = Path(os.environ.get("CHATSEARCH_PARSER_ADAPTER") or default_adapter())
    out["adapter"] = {"file": str(adapter), "digest": file_digest(adapter) if adapter.is_file() else None,
                      "polarity_doubt": POLARITY_DOUBT}
    sets = [s for s in args.sets.split(",") if s]
    for pname in args.parsers.split(","):
        p = parser(pname)
        out["rows"][pname] = {}
        for sname in sets:
            recs = load_benchmark(DATA / SETS[sname])
            if hasattr(p, "warm_up"):
                p.warm_up(recs[0].context)
            with con.status(f"{pname} on {sname}"):
                rep = evaluate_parser(p, recs)
            s = rep.summary(pname, getattr(p, "model_path", None))
            out["rows"][pname][sname] = s
            con.print(f"{pname:9s} {sname:13s} {s['accuracy']:.1%}  dangerous {s['dangerous']}")
            if args.details:
                d = Path(args.details)
                d.mkdir(parents=True, exist_ok=True)
                (d / f"{sname}.{pname}.jsonl").write_text(
                    "".join(json.dumps(x, ensure_ascii=False) + "\n" for x in rep.details), encoding="utf-8")
        del p
    print("| parser | " + " | ".join(sets) + " |")
    print("|---|" + "---|" * len(sets))
    for pname, row in out["rows"].items():
        cells = []
        for sname in sets:
            s = row[sname]
            k = f", kind {s['kind_accuracy']:.0%}" if s["kind_accuracy"] is not None and pname in ("tuned", "untuned") else ""
            cells.append(f"{s['accuracy']:.1%} ({s['dangerous']} dangerous{k})")
        print(f"| {pname} | " + " | ".join(cells) + " |")
    print()
    print("| parser | set | median ms | p95 ms |")
    print("|---|---|---|---|")
    for pname, row in out["rows"].items():
        for sname in sets:
            lat = row[sname]["latency_ms"]
            print(f"| {pname} | {sname} | {lat['median']:.0f} | {lat['p95']:.0f} |")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
