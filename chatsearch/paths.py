"""Where shipped models and the on-disk data cache live."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def models_dir() -> Path:
    """Shipped weights: ``$CHATSEARCH_MODELS`` or the repository's ``models/``."""
    return Path(os.environ.get("CHATSEARCH_MODELS", ROOT / "models"))


def cache_dir() -> Path:
    """Generated data (curriculum stages, simulated crowd): ``$CHATSEARCH_CACHE`` or
    ``$XDG_CACHE_HOME/chatsearch`` (default ``~/.cache/chatsearch``)."""
    env = os.environ.get("CHATSEARCH_CACHE")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "chatsearch"
