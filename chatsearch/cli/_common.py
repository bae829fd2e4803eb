"""What the command modules share: the one-line argparse, progress bars, common arguments."""

from __future__ import annotations

import argparse
import os
import sys



class ArgParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (exit 2)."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def note(text: str | None) -> None:
    """A line on stderr about something substituted or skipped (never on stdout: JSON stays clean)."""
    if text:
        print(f"chatsearch: {text}", file=sys.stderr)


class RichProgress:
    """A progress callback ``(stage, done, total)`` drawn as rich bars on stderr."""

    def __enter__(self):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.p = Progress(TextColumn("{task.description:<16}"), BarColumn(), MofNCompleteColumn(),
                          TimeElapsedColumn(), console=Console(stderr=True), transient=False)
        self.tasks: dict[str, int] = {}
        self.p.__enter__()
        return self

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage not in self.tasks:
            self.tasks[stage] = self.p.add_task(stage, total=total)
        self.p.update(self.tasks[stage], completed=done, total=total)

    def __exit__(self, *exc):
        self.p.__exit__(*exc)


def parser_args(sp, default: str = "llm") -> None:
    from chatsearch import registry

    sp.add_argument("--parser", default=default, choices=registry.names("parser"),
                    help="llm (the tuned model under a per-sentence grammar), llm-frontend (the untuned model "
                         f"behind a rule front end) or rules (the deterministic baseline); default {default}")
    sp.add_argument("--llm", default=None, metavar="FILE.gguf",
                    help="GGUF for the LLM parsers (default: $CHATSEARCH_LLM, else the bundled SmolLM2-135M)")


def grounder_arg(sp, default: str | None, help_default: str) -> None:
    from chatsearch import registry

    sp.add_argument("--grounder", default=default, metavar="NAME",
                    help=f"how language becomes a likelihood: {', '.join(registry.names('grounder'))} "
                         f"(default: {help_default})")


def session_args(sp) -> None:
    parser_args(sp)
    grounder_arg(sp, None, "fplgn when its weights load, else the fitted expert")
    sp.add_argument("--seed", type=int, default=0, help="scenario and detector seed")
    sp.add_argument("--policy", default="mass", choices=["mass", "map"], help="robot goal rule (default mass)")


def data_args(sp) -> None:
    sp.add_argument("--data-dir", default=None, help="data directory (default: the cache, keyed by the config)")
    sp.add_argument("--small", action="store_true", help="a tiny configuration for smoke runs")
    sp.add_argument("--stage2-teacher", choices=["fitted", "default"], default="fitted",
                    help="stage 2's soft labels from the expert fitted on the training crowd (default) or "
                         "with the literature-default parameters")
    sp.add_argument("--procedural-only", action="store_true",
                    help="stages 1-2 on procedural towns only, not also on the crowd's training regions")
    sp.add_argument("--crowd-model", choices=["a", "b"], default="a",
                    help="which SIMULATED crowd judges the regions: a (the expert's families with twists; "
                         "default) or b (other forms from the spatial-language literature, chatsearch.lab.crowd_b)")


def data_config(args):
    from chatsearch.lab.data import DataConfig

    teacher = getattr(args, "stage2_teacher", "fitted")
    crowd = getattr(args, "crowd_model", "a")
    if getattr(args, "small", False):  # a quick, tiny configuration (tests, smoke runs): procedural maps only
        return DataConfig(stage1_maps=6, stage2_maps=6, points_per_relation=8, crowd_train_per_relation=105,
                          crowd_test_per_relation=140, stage2_teacher=teacher, train_regions_in_synthetic=False,
                          crowd_model=crowd)
    return DataConfig(stage2_teacher=teacher, train_regions_in_synthetic=not getattr(args, "procedural_only", False),
                      crowd_model=crowd)


def build_data(args):
    from chatsearch.lab.data import build_data as _build

    with RichProgress() as prog:
        return _build(data_config(args), root=getattr(args, "data_dir", None), force=getattr(args, "force", False),
                      progress=prog)


def check_session_args(args) -> None:
    from chatsearch.settings import check

    check(**{k: getattr(args, k) for k in ("seed", "steps", "epsilon", "interval", "max_steps", "threads") if hasattr(args, k)})


def make_parser(args):
    """The session's parser from --parser/--llm, with a note when it fell back."""
    from chatsearch.agent.parts import make_parser as _make

    threads = getattr(args, "threads", None)
    parser, why = _make(args.parser, args.llm, **({"n_threads": threads} if threads else {}))
    note(why)
    return parser


def torch_threads(args) -> None:
    """Give torch ``--threads`` (the chat's), else one thread unless ``OMP_NUM_THREADS`` says
    otherwise: one core for the grounder, one for the parser and the screen."""
    threads = getattr(args, "threads", None) or (None if os.environ.get("OMP_NUM_THREADS") else 1)
    if threads:
        import torch

        torch.set_num_threads(threads)


def session_parts(args, grounder: str | None = None):
    from chatsearch.agent.parts import make_grounder

    parser = make_parser(args)
    g, why = make_grounder(args.grounder or grounder)
    note(why)
    if getattr(args, "threads", None) and "torch" in sys.modules:  # a learned grounder: torch is loaded
        torch_threads(args)
    return parser, g
