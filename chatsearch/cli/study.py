"""``chatsearch study serve|export``: a local web study that collects crowd judgements, and the
crowd CSV made from its answers."""

from __future__ import annotations

import argparse

from chatsearch.errors import ChatsearchError

DESCRIPTION = """\
A yes/no map study in the browser, run on this machine. `serve` shows each worker a region map with
a building outlined and a location marked, asks "Is this location <relation> <building>?", and
appends every answer (worker id, location, answer, time taken, attention-check result) to a JSONL
file. `export` writes the answers as the crowd CSV that `chatsearch train --crowd` and
`chatsearch evaluate --crowd` read. Nothing is sent anywhere: the page loads nothing from other
hosts and the server listens on 127.0.0.1 unless --host says otherwise. See docs/study.md."""


def _serve(args) -> int:
    import signal

    from chatsearch.lab.study import Study, parse_regions, parse_relations
    from chatsearch.lab.study_server import make_server

    if not 0 <= args.port <= 65535:
        raise ChatsearchError(f"--port {args.port}: give a port from 1 to 65535 (or 0 for any free one)")
    study = Study(parse_regions(args.regions), parse_relations(args.relations), args.answers,
                  per_worker=args.per_worker, per_relation=args.per_relation, seed=args.seed)
    srv = make_server(study, args.host, args.port)
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"study on http://{host}:{srv.server_port}/ : {len(study.regions)} region(s), {len(study.relations)} "
          f"relation(s), {len(study.pool)} locations, {study.per_worker} questions a worker; answers -> "
          f"{args.answers} ({len(study.answers)} so far from {len(study.done)} worker(s)). Ctrl-C stops.", flush=True)

    def stop(*_):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        srv.server_close()
    print(f"stopped; {len(study.answers)} answers in {args.answers}", flush=True)
    return 0


def _export(args) -> int:
    from pathlib import Path

    from chatsearch.lab.study import export_crowd

    summary = export_crowd(args.answers, args.out, keep_failed=args.keep_failed)
    print(summary.line(Path(args.out)))
    return 0


def add(sub) -> None:
    from chatsearch.cli._common import ArgParser
    from chatsearch.world.regions import DEFAULT_MAP

    fmt = argparse.RawDescriptionHelpFormatter
    st = sub.add_parser("study", help="a local web study that collects yes/no judgements; export them as a crowd CSV",
                        description=DESCRIPTION, formatter_class=fmt)
    ssub = st.add_subparsers(dest="study_command", parser_class=ArgParser, metavar="{serve,export}")
    sv = ssub.add_parser("serve", help="serve the study page and record answers",
                         description="Serve the study page on this machine and append every answer to --answers "
                         "(flushed to disk each time; restarting on the same file continues the study). Workers "
                         "open the printed address, optionally with ?worker=ID.")
    sv.add_argument("--regions", default=DEFAULT_MAP, metavar="R1,R2",
                    help=f"bundled regions to ask about, comma-separated (`chatsearch maps list`; default {DEFAULT_MAP})")
    sv.add_argument("--relations", default="all", metavar="REL,REL",
                    help="relations to ask about, comma-separated, e.g. near,behind,\"in front of\" (default all 14)")
    sv.add_argument("--port", type=int, default=8765, help="port to listen on (default 8765; 0 picks a free one)")
    sv.add_argument("--host", default="127.0.0.1",
                    help="address to listen on (default 127.0.0.1: only this machine can reach the study)")
    sv.add_argument("--answers", default="study.jsonl", metavar="FILE.jsonl",
                    help="answers file, appended to (default study.jsonl)")
    sv.add_argument("--per-worker", type=int, default=20, metavar="N",
                    help="questions per worker, 1 in 10 of them attention checks, at least one (default 20)")
    sv.add_argument("--per-relation", type=int, default=20, metavar="N",
                    help="judged locations per relation, spread evenly over the regions (default 20)")
    sv.add_argument("--seed", type=int, default=0, help="seed of the locations and each worker's order (default 0)")
    sv.set_defaults(func=_serve)
    ex = ssub.add_parser("export", help="write the answers as a crowd CSV for train/evaluate --crowd",
                         description="Write the judgements in --answers as a crowd CSV (region,landmark,x,y,"
                         "relation,worker,label) for `chatsearch train --crowd` and `chatsearch evaluate --crowd`. "
                         "Attention checks are left out, and so, unless --keep-failed, is every answer of a "
                         "worker who failed one.")
    ex.add_argument("--answers", default="study.jsonl", metavar="FILE.jsonl",
                    help="answers file written by `study serve` (default study.jsonl)")
    ex.add_argument("--out", default="crowd.csv", metavar="FILE.csv", help="crowd CSV to write (default crowd.csv)")
    ex.add_argument("--keep-failed", action="store_true",
                    help="keep the judgements of workers who failed an attention check")
    ex.set_defaults(func=_export)
    st.set_defaults(func=lambda args: st.print_help() or 0)
