"""``chatsearch chat | demo``: the interactive search, and a search the simulated operator drives."""

from __future__ import annotations

import sys

from chatsearch.cli._common import check_session_args, session_args, session_parts
from chatsearch.errors import ChatsearchError


def _chat(args) -> int:
    import time as _time
    from pathlib import Path

    from rich.console import Console

    from chatsearch.paths import cache_dir
    from chatsearch.sim.scenario import random_scenario
    from chatsearch.agent.session import SearchSession, SessionLog, read_log
    from chatsearch.ui.chat import ChatLoop
    from chatsearch.world.regions import DEFAULT_MAP

    check_session_args(args)
    args.ask_given = args.ask is not None
    args.ask = args.ask or "auto"
    if args.script and args.script != "-":
        try:
            lines = open(args.script, encoding="utf-8", errors="replace").read().splitlines()
        except OSError as e:
            raise ChatsearchError(f"cannot read the script {args.script}: {e.strerror or e}") from None
    else:
        lines = None
    header = read_log(args.resume)[0] if args.resume else None  # a corrupt log stops here, untouched
    parser, grounder = session_parts(args, header.get("grounder") if header else None)
    log_path = args.log or args.resume or str(cache_dir() / "sessions" / _time.strftime("chat-%Y%m%d-%H%M%S.jsonl"))
    if args.resume:  # a new log starts with everything the old one holds
        session = SearchSession.resume_into(args.resume, log_path, parser, grounder)
        if args.ask_given:
            session.ask = args.ask
    else:
        spec = args.map or DEFAULT_MAP
        if Path(spec).is_file():  # the log names the file so a resume elsewhere finds it
            spec = str(Path(spec).resolve())
        log = SessionLog(log_path)
        scen = random_scenario(spec, args.seed)
        session = SearchSession(scen, parser, grounder, epsilon=args.epsilon, policy=args.policy, seed=args.seed,
                                log=log, ask=args.ask)
        log.write(session.header())
    interactive = lines is None and args.script != "-" and sys.stdin.isatty()
    con = Console()
    print(f"session log: {log_path}" + (f" (resumed at step {session.step}; scenario and settings from the log)"
                                        if args.resume else ""), file=sys.stderr)
    loop = ChatLoop(session, con, steps_per_sentence=args.steps, live=interactive and con.is_terminal)
    if interactive:
        loop.run_interactive(cache_dir() / "chat_history")
    else:
        if lines is None:
            sys.stdin.reconfigure(errors="replace")  # a binary paste must not end the session
        loop.run_script(lines if lines is not None else (ln.rstrip("\n") for ln in sys.stdin))
    session.log.close()
    return 0


def _demo(args) -> int:
    import time as _time

    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    from chatsearch.agent.demo import run_demo
    from chatsearch.sim.operator import SimulatedOperator
    from chatsearch.sim.scenario import random_scenario
    from chatsearch.agent.session import SearchSession
    from chatsearch.ui.chat import ChatLoop
    from chatsearch.world.regions import DEFAULT_MAP

    check_session_args(args)
    parser, grounder = session_parts(args)
    scen = random_scenario(DEFAULT_MAP, args.seed)
    session = SearchSession(scen, parser, grounder, policy=args.policy, seed=args.seed)
    op = SimulatedOperator.sample(args.seed, interval=args.interval)
    con = Console()
    loop = ChatLoop(session, con)
    t0 = _time.perf_counter()
    con.print(Text(f"chatsearch demo (SIMULATED operator and world) on {DEFAULT_MAP}, seed {args.seed}: "
                   f"parser {parser.name}, grounder {grounder.name}", style="bold"))
    loop.announce()
    live = Live(loop.screen(), console=con, refresh_per_second=10) if con.is_terminal else None
    if live:
        live.start()
    try:
        for ev in run_demo(session, op, args.max_steps):
            if ev.text is not None:
                res = ev.result
                said = "; ".join(str(o) for o in res.observations) or "nothing"
                con.print(Text(f"[step {ev.step}] operator (simulated) types: {ev.text!r} -> "
                               f"{said}{'' if res.fused else ' (not fused: ' + str(res.error) + ')'}"))
                if not live:
                    con.print(loop.screen())
            elif live and ev.step % 2 == 0:
                live.update(loop.screen())
    finally:
        if live:
            live.update(loop.screen())
            live.stop()
    status = loop.found_message() if session.found else f"not found within {args.max_steps} steps"
    if not live:
        con.print(loop.screen(status=status))
    con.print(Text(f"{status} ({_time.perf_counter() - t0:.1f} s wall)", style="bold green" if session.found else "bold"))
    return 0


def add(sub) -> None:
    ch = sub.add_parser("chat", help="the interactive search (the default command)")
    chat_args(ch)
    ch.set_defaults(func=_chat)
    de = sub.add_parser("demo", help="a non-interactive search with the simulated operator typing")
    session_args(de)
    de.add_argument("--interval", type=int, default=30, help="steps between operator sentences")
    de.add_argument("--max-steps", type=int, default=3000)
    de.set_defaults(func=_demo)


def chat_args(ch) -> None:
    session_args(ch)
    ch.add_argument("--map", default=None, help="bundled region or map file (default: the default region)")
    ch.add_argument("--script", default=None, metavar="FILE", help="read the lines from FILE ('-' = stdin)")
    ch.add_argument("--log", default=None, metavar="FILE.jsonl", help="session log (default: a new file in the cache)")
    ch.add_argument("--resume", default=None, metavar="FILE.jsonl", help="replay this log and go on appending to it")
    ch.add_argument("--steps", type=int, default=10, help="robot steps after each fused sentence (default 10)")
    ch.add_argument("--epsilon", type=float, default=0.05, help="human reliability mixing (default 0.05)")
    ch.add_argument("--ask", default=None, choices=["auto", "never"],
                    help="auto (default): the robot asks a yes/no question when the steps it expects the answer "
                         "to save are enough; never: it only answers (with --resume: the log's setting)")
