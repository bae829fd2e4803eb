"""What each part of the LLM parser buys: exact-record accuracy and latency of every pipeline
on a parse benchmark, beside the rule-based baseline. Prints a table and writes JSON.

Rows of the tuned parser (chatsearch/parse/tuned.py):
  tuned      the default: SmolLM2-135M with the shipped LoRA adapter, the per-sentence span grammar
  untuned    the same grammar and resolver, the base model without the adapter, a few-shot prompt
Rows of the front-end parser (chatsearch/parse/llm.py, ``mode``; ``--parser llm-frontend``):
  rules      the deterministic rule-based parser (no model)
  naive      SmolLM2 with a JSON few-shot prompt on the raw sentence, whole map in the grammar
  raw        the fact-format prompt on the raw sentence, whole map in the grammar
  whole-map  + deterministic normalisation (typos, numbers, building references, synonyms)
  full       + the per-sentence grammar from the sentence's mentions (the default parser)
  slots      the same front end with no model: every slot takes its first target and place, an
             open slot (unknown wording) is dropped -- what the model itself buys is full - slots

For ``full`` it also counts the sentences that reached the model and those whose grammar left
the model a choice (more than one target or place, or an open relation slot).

    .venv/bin/python benchmarks/parser_ablation.py [FILE.jsonl] [--modes rules,full] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from chatsearch.parse.evaluate import evaluate_parser, load_benchmark
from chatsearch.parse.llm import MODES, LlamaParser, prepare
from chatsearch.parse.mentions import OPEN, find_mentions
from chatsearch.parse.rules import RuleParser
from chatsearch.parse.tuned import TunedParser


class SlotsOnly:
    """The full pipeline's deterministic front end with no model (the ablation's last row)."""

    name = "slots"

    def parse(self, text, ctx):
        from chatsearch.errors import UnknownLandmark
        from chatsearch.parse.base import check_length
        from chatsearch.vocab import Observation

        check_length(text)
        m = find_mentions(prepare(text, ctx), ctx)
        if m.empty:
            return []
        out = []
        for sl in m.slots:
            if sl.relation.endswith(OPEN):
                continue
            if sl.places[0] not in ctx.landmarks:
                raise UnknownLandmark(sl.places[0], [])
            o = Observation(sl.targets[0], sl.relation.removeprefix("not "), sl.places[0], sl.relation.startswith("not "))
            if o not in out:
                out.append(o)
        return out


def choices(records) -> tuple[int, int]:
    """(sentences with something to ground, those whose grammar leaves the model a choice)."""
    grounded = choice = 0
    for r in records:
        m = find_mentions(prepare(r.sentence, r.context), r.context)
        if m.empty:
            continue
        grounded += 1
        choice += any(len(sl.targets) > 1 or len(sl.places) > 1 or sl.relation.endswith(OPEN) for sl in m.slots)
    return grounded, choice


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file", nargs="?", default="tests/data/parse_dev.jsonl")
    ap.add_argument("--modes", default="rules,slots,full,untuned,tuned",
                    help="rows, any of: tuned, untuned, rules, slots, " + ", ".join(MODES))
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args()
    records = load_benchmark(args.file)
    con = Console()
    rows = {}
    for mode in args.modes.split(","):
        t = time.perf_counter()
        parser = {"rules": RuleParser, "slots": SlotsOnly, "tuned": TunedParser,
                  "untuned": lambda: TunedParser(adapter=False, few_shot=True)}.get(mode, lambda: LlamaParser(mode=mode))()
        load_s = time.perf_counter() - t
        if hasattr(parser, "warm_up"):  # fill the prompt cache
            parser.warm_up(records[0].context)
        with con.status(f"{mode} on {len(records)} sentences"):
            rep = evaluate_parser(parser, records)
        s = rep.summary(mode, getattr(parser, "model_path", None))
        s["load_s"] = load_s
        if hasattr(parser, "calls"):
            s["model_calls"] = parser.calls - 1
        rows[mode] = s
        con.print(f"{mode}: {s['accuracy']:.1%} ({s['n']} records), median {s['latency_ms']['median']:.0f} ms")
    grounded, choice = choices(records)
    tab = Table(title=f"parser ablation on {args.file} ({len(records)} records)")
    for c in ("pipeline", "exact records", "dangerous", "target", "relation", "landmark", "negated", "median ms",
              "p95 ms"):
        tab.add_column(c, justify="right" if c != "pipeline" else "left")
    for mode, s in rows.items():
        fa = s["field_accuracy"]
        tab.add_row(mode, f"{s['accuracy']:.1%}", str(s["dangerous"]), *(f"{fa[f]:.1%}" for f in ("target", "relation", "landmark", "negated")),
                    f"{s['latency_ms']['median']:.0f}", f"{s['latency_ms']['p95']:.0f}")
    con.print(tab)
    con.print(f"full pipeline: {grounded} of {len(records)} sentences name something to ground and reach the "
              f"model; for {choice} of them the grammar leaves the model a choice of target, place or relation "
              "(the rest it can only confirm)")
    if args.json:
        Path(args.json).write_text(json.dumps({"file": args.file, "rows": rows, "grounded": grounded,
                                               "model_choice": choice}, indent=1) + "\n")


if __name__ == "__main__":
    main()
