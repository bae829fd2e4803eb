"""``chatsearch parse | parse-eval``: sentences to observations, and a parser on a benchmark."""

from __future__ import annotations

import json
import sys

from chatsearch.cli._common import RichProgress, make_parser, parser_args
from chatsearch.errors import ChatsearchError


def _parse(args) -> int:
    from dataclasses import replace

    from chatsearch.parse.base import ParseContext, context_from_names
    from chatsearch.parse.evaluate import utterance_of

    targets = tuple(t.strip().lower() for t in args.targets.split(",") if t.strip())
    if not targets:
        raise ChatsearchError("--targets: give at least one target, e.g. --targets bag,person")
    if args.landmarks:
        if args.map:
            raise ChatsearchError("give --map or --landmarks, not both")
        # a benchmark record names its own targets unless --targets says otherwise
        ctx = context_from_names(args.landmarks, None if args.targets == "bag" else targets)
    else:
        from chatsearch.world.regions import load_map

        ctx = ParseContext.from_map(load_map(args.map), targets)
    parser = make_parser(args)
    lines = args.sentences or [ln.rstrip("\n") for ln in sys.stdin]
    status = 0
    last: list = []  # --dialogue: what the line before left fused, as the chat holds it
    for text in lines:
        if args.dialogue:
            line_ctx = replace(ctx, before=tuple(last), last_landmark=last[-1].landmark if last else None)
            u = utterance_of(parser, text, line_ctx)
            fused = u.fusable(last)  # a correction's facts as corrected; a report's own
            if u.kind in ("observation", "correction") and (fused or u.kind == "correction"):
                last = fused
            obs = ctx.canonical_observations(fused)
        else:
            u = utterance_of(parser, text, ctx)
            obs = ctx.canonical_observations(u.fusable())
        if u.unknown and not obs:
            status = 2
        if args.json:
            print(json.dumps({"sentence": text, **u.to_dict(), "observations": [o.to_dict() for o in obs]},
                              ensure_ascii=False))
            continue
        print(f"{text}\n  [{u.kind}]")
        for o in obs:
            print(f"  - {o}")
        for o in u.about:
            print(f"  ? {o}")
        for c in u.corrections:
            print(f"  ~ {c.target} {'not ' if c.negated else ''}{c.relation} {c.place}")
        for n in u.notes():
            print(f"  ! {n}")
        if not obs and not u.notes() and not u.corrections:
            print("  (no location information)")
    return status


def _parse_eval(args) -> int:
    from chatsearch.parse.evaluate import FIELDS, evaluate_parser, load_benchmark

    records = load_benchmark(args.file)
    parser = make_parser(args)
    if hasattr(parser, "warm_up"):  # the prompt prefix cached: the first record's latency is like the rest
        parser.warm_up(records[0].context)
    with RichProgress() as prog:
        rep = evaluate_parser(parser, records, progress=prog)
    s = rep.summary(parser.name, getattr(parser, "model_path", None))
    if args.details:
        from pathlib import Path

        Path(args.details).write_text("".join(json.dumps(d, ensure_ascii=False) + "\n" for d in rep.details),
                                      encoding="utf-8")
    if args.json:
        print(json.dumps(s))
        return 0
    from rich.console import Console
    from rich.table import Table

    con = Console()
    con.print(f"[bold]{parser.name}[/bold] on {args.file}: exact-record accuracy {s['accuracy']:.1%} "
              f"({rep.correct}/{rep.n}); latency median {s['latency_ms']['median']:.1f} ms, "
              f"p95 {s['latency_ms']['p95']:.1f} ms; dangerous errors {rep.dangerous}"
              + (f"; kind accuracy {s['kind_accuracy']:.1%}" if s["kind_accuracy"] is not None else ""))
    con.print("per-field accuracy: " + ", ".join(f"{f} {s['field_accuracy'][f]:.1%}" for f in FIELDS))
    rels = sorted({e for e, _ in rep.confusion} | {g for _, g in rep.confusion})
    t = Table(title="relation confusion (rows: expected, columns: predicted)")
    t.add_column("")
    for r in rels:
        t.add_column(r[:6], justify="right")
    for e in rels:
        if any(rep.confusion[(e, g)] for g in rels):
            t.add_row(e, *[str(rep.confusion[(e, g)] or "") for g in rels])
    con.print(t)
    for f in rep.failures[:20]:
        con.print(f"[red]x[/red] {f['id']}: {f['sentence']!r}: expected {f['expected']}, got {f['got']}")
    return 0


def add(sub) -> None:
    pa = sub.add_parser("parse", help="parse sentences (arguments, or stdin lines) into observations")
    pa.add_argument("sentences", nargs="*")
    pa.add_argument("--map", default=None, help="the map whose places the sentences name (default: the default region)")
    pa.add_argument("--landmarks", default=None, metavar="NAMES|FILE.json",
                    help="the place names to use instead of a map: 'a,b,c', or a JSON file with a list of names "
                    "(or an object with \"landmarks\")")
    pa.add_argument("--targets", default="bag", help="comma-separated targets of the scenario")
    pa.add_argument("--dialogue", action="store_true",
                    help="the sentences are one conversation: each is read with what the line before left (as the "
                         "chat does), and a correction prints the facts as corrected")
    parser_args(pa)
    pa.add_argument("--json", action="store_true", help="JSON lines")
    pa.set_defaults(func=_parse)
    pe = sub.add_parser("parse-eval", help="batch-evaluate a parser on a JSONL benchmark")
    pe.add_argument("file")
    parser_args(pe)
    pe.add_argument("--json", action="store_true")
    pe.add_argument("--details", default=None, metavar="FILE.jsonl", help="write every record's result to FILE")
    pe.set_defaults(func=_parse_eval)
