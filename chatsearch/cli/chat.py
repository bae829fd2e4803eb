"""``chatsearch chat | demo``: the interactive search, and a search the simulated operator drives."""

from __future__ import annotations

import os
import sys

from chatsearch.cli._common import check_session_args, session_args, session_parts, torch_threads
from chatsearch.errors import ChatsearchError


def _chat(args) -> int:
    import time as _time
    from pathlib import Path

    from chatsearch.agent.session import SearchSession, SessionLog, read_log
    from chatsearch.paths import cache_dir

    # every check that needs no model comes first: a bad option, file or map costs no model load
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
    log_path = args.log or args.resume or str(cache_dir() / "sessions" / _time.strftime("chat-%Y%m%d-%H%M%S.jsonl"))
    scen = spec = None
    if not args.resume:
        from chatsearch.sim.scenario import random_scenario
        from chatsearch.world.regions import DEFAULT_MAP

        spec = args.map or DEFAULT_MAP
        if Path(spec).is_file():  # the log names the file so a resume elsewhere finds it
            spec = str(Path(spec).resolve())
        scen = random_scenario(spec, args.seed)
    interactive = lines is None and args.script != "-" and sys.stdin.isatty()
    if interactive and not args.resume and Path(log_path).is_file() and Path(log_path).stat().st_size > 0:
        # (a script appends a second session to it, as it always has)
        raise ChatsearchError(f"the session log {log_path} already holds a session; continue it with --resume "
                              f"{log_path}, or give --log a new file")
    _check_writable(log_path)
    if lines is not None and not any(ln.strip() for ln in lines):
        raise ChatsearchError(f"the script {args.script} is empty; give a file with one line per sentence or /command")
    if interactive and sys.stdout.isatty() and _console_fits():
        return _console(args, header, scen, log_path)

    from rich.console import Console

    from chatsearch.ui.chat import ChatLoop

    parser, grounder = session_parts(args, header.get("grounder") if header else None)
    if args.resume:  # a new log starts with everything the old one holds
        session = SearchSession.resume_into(args.resume, log_path, parser, grounder)
        if args.ask_given:
            session.ask = args.ask
    else:
        log = SessionLog(log_path)
        session = SearchSession(scen, parser, grounder, epsilon=args.epsilon, policy=args.policy, seed=args.seed,
                                log=log, ask=args.ask)
        log.write(session.header())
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


def _check_writable(path: str) -> None:
    from pathlib import Path

    from chatsearch.agent.session import LogError

    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(p, "a", encoding="utf-8"):
            pass
    except OSError as e:
        raise LogError(f"cannot write the session log {p}: {e.strerror or e}; pass --log with a writable path") from None


def _console_fits() -> bool:
    """The full-screen console needs 60 x 14 at least; smaller terminals get the line prompt."""
    import shutil

    size = shutil.get_terminal_size((0, 0))
    return size.columns >= 60 and size.lines >= 14 and os.environ.get("TERM", "") != "dumb"


def _console(args, header, scen, log_path: str) -> int:
    """The full-screen console: the screen is up before any model has loaded (``ui/console.py``)."""
    import importlib.util

    from chatsearch import registry
    from chatsearch.agent.parts import LLM_PARSERS, make_parser
    from chatsearch.agent.session import SearchSession, SessionLog
    from chatsearch.paths import cache_dir
    from chatsearch.ui.console import OperatorConsole, PendingParser, StandIn

    if args.parser in LLM_PARSERS:
        if args.llm or os.environ.get("CHATSEARCH_LLM"):
            from chatsearch.parse.gguf import resolve_gguf

            resolve_gguf(args.llm)  # a missing or wrong model file: said now, in one line
    elif args.llm:
        raise ChatsearchError(f"--llm is for the LLM parsers ({', '.join(LLM_PARSERS)}), not --parser {args.parser}")
    name = args.grounder or (header.get("grounder") if header else None) or "fplgn"
    if name not in registry.names("grounder"):
        registry.create("grounder", name)  # raises UnknownGrounder, listing the names
    notes = []
    load_grounder = None
    if name in ("expert", "chance"):
        grounder = registry.create("grounder", name)
    elif args.grounder is None and header is None and importlib.util.find_spec("torch") is None:
        grounder = registry.create("grounder", "expert")
        notes = ["torch is not installed: the fitted expert grounds every sentence"]
    else:
        from chatsearch.ground.base import weights_kinds

        grounder = StandIn(name, lambda: registry.create("grounder", "expert"),  # made on the worker
                           kinds=weights_kinds(name) or ("building",))

        def _load_learned():
            torch_threads(args)
            return registry.create("grounder", name)

        load_grounder = _load_learned

    def load_parser():
        parser, why = make_parser(args.parser, args.llm, **({"n_threads": args.threads} if args.threads else {}))
        if why:
            notes_late.append(why)
        return parser

    notes_late: list[str] = []
    pending = PendingParser(args.parser)
    if args.resume:
        session = SearchSession.resume_into(args.resume, log_path, pending, grounder)
        if args.ask_given:
            session.ask = args.ask
        notes.append(f"resumed at step {session.step} with {len(session.sentences)} sentence(s); scenario and "
                     "settings from the log")
    else:
        log = SessionLog(log_path)
        session = SearchSession(scen, pending, grounder, epsilon=args.epsilon, policy=args.policy, seed=args.seed,
                                log=log, ask=args.ask)
        log.write(session.header())
    con = OperatorConsole(session, steps_per_sentence=args.steps, load_parser=load_parser,
                          load_grounder=load_grounder, history_file=cache_dir() / "chat_history",
                          log_path=log_path, notes=notes)
    def said_late(event, _payload):  # what the parser's fall back said, once it has loaded
        if event == "parser":
            for n in notes_late:
                con.sink.print(f"note: {n}")

    con.listeners.append(said_late)
    con.run()
    session.log.close()
    print(f"bye; the session log {log_path} has everything")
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
    ch.add_argument("--threads", type=int, default=None, metavar="N",
                    help="CPU threads for each model, llama.cpp's parser and torch's grounder (default 1 each: "
                         "they share two cores, and a busy machine slows them least)")
    ch.add_argument("--steps", type=int, default=10, help="robot steps after each fused sentence (default 10)")
    ch.add_argument("--epsilon", type=float, default=0.05, help="human reliability mixing (default 0.05)")
    ch.add_argument("--ask", default=None, choices=["auto", "never"],
                    help="auto (default): the robot asks a yes/no question when the steps it expects the answer "
                         "to save are enough; never: it only answers (with --resume: the log's setting)")
