"""Where shipped assets, training runs and the on-disk data cache live.

Shipped assets (weights, fitted parameters, prompts, grammars) are package resources under
``chatsearch/assets``; they are found the same way from a wheel and from a source checkout.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path


def asset(*parts: str) -> Path:
    """A shipped file, e.g. ``asset("prompts", "parse.txt")``."""
    return Path(str(files("chatsearch").joinpath("assets", *parts)))


def models_dir() -> Path:
    """Shipped weights and parameters: ``$CHATSEARCH_MODELS`` or the package's ``assets/models``."""
    env = os.environ.get("CHATSEARCH_MODELS")
    return Path(env) if env else asset("models")


def runs_dir() -> Path:
    """Where ``chatsearch train`` writes unless told to replace the shipped weights:
    ``$CHATSEARCH_RUNS`` or ``./runs``."""
    return Path(os.environ.get("CHATSEARCH_RUNS", "runs"))


def cache_dir() -> Path:
    """Generated data (curriculum stages, simulated crowd): ``$CHATSEARCH_CACHE`` or
    ``$XDG_CACHE_HOME/chatsearch`` (default ``~/.cache/chatsearch``)."""
    env = os.environ.get("CHATSEARCH_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "chatsearch"
