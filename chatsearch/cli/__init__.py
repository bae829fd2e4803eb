"""The command line: one module per command, each a thin layer over library calls. The only
place that prints results and sets exit codes: 0 success, 2 bad input (one line on stderr, no
traceback), 130 interrupted."""

from __future__ import annotations

import argparse
import os
import sys

# numpy's BLAS threads spin on every core for small matrix products (the robot's question scoring,
# the filter): on a busy machine one thread is several times faster. Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from chatsearch.cli._common import ArgParser
from chatsearch.errors import ChatsearchError

COMMANDS = ("chat", "demo", "maps", "parse", "parse-eval", "experiment", "data", "ground", "train", "evaluate", "study")


def build_parser() -> argparse.ArgumentParser:
    from chatsearch import __version__
    from chatsearch.cli import chat, experiment, ground, maps, parse, study, train

    p = ArgParser(prog="chatsearch", description="Tell a search robot, in plain language, where to look. "
                  "With no command (or only chat options, e.g. `chatsearch --map M`), runs `chatsearch chat`.")
    p.add_argument("--version", action="version", version=f"chatsearch {__version__}")
    sub = p.add_subparsers(dest="command", parser_class=ArgParser)
    for mod in (maps, chat, parse, experiment, ground, train, study):
        mod.add(sub)
    return p


def _with_command(argv: list[str]) -> list[str]:
    """Plain `chatsearch` and `chatsearch --map M ...` are `chatsearch chat ...`."""
    if not argv:
        return ["chat"]
    if argv[0].startswith("-") and argv[0] not in ("-h", "--help", "--version"):
        return ["chat", *argv]
    return argv


def main(argv: list[str] | None = None) -> int:
    argv = _with_command(sys.argv[1:] if argv is None else list(argv))
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except ChatsearchError as e:
        print(f"chatsearch: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("chatsearch: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as e:  # e.g. a --png path in a folder that does not exist
        where = f"{e.filename}: " if e.filename else ""
        print(f"chatsearch: {where}{e.strerror or e}; check the path and its permissions", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
