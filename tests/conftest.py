"""Shared fixtures: ASCII worlds reused by rule, simulator and rendering tests, and a cache and
runs directory of the test session's own (nothing a test writes lands in the user's cache)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from chatsearch.world.ascii import parse_ascii_map

DATA = Path(__file__).parent / "data"
ROOT = Path(__file__).resolve().parents[1]

#: Two buildings with a street between them; A has an entrance facing the street.
TWO_BLOCKS = """
. . . . . . . . . .
. A A A . . B B B .
. A A A . . B B B .
. A A A . . B B B .
. . e . . . . . . .
= = = = = = = = = =
"""

#: An L-shaped building (concave) and a small square one.
L_AND_SQUARE = """
C C . . . . . .
C C . . . D D .
C C C C . D D .
C C C C . . . .
"""


@pytest.fixture(scope="session", autouse=True)
def isolated_cache(tmp_path_factory):
    """``$CHATSEARCH_CACHE`` and ``$CHATSEARCH_RUNS`` point into the test session's temporary
    directory (subprocesses inherit them): the chat history, session logs, generated data and
    experiment results of the tests never touch ``~/.cache/chatsearch``."""
    root = tmp_path_factory.mktemp("chatsearch-home")
    saved = {k: os.environ.get(k) for k in ("CHATSEARCH_CACHE", "CHATSEARCH_RUNS")}
    os.environ["CHATSEARCH_CACHE"] = str(root / "cache")
    os.environ["CHATSEARCH_RUNS"] = str(root / "runs")
    yield root
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


@pytest.fixture
def two_blocks():
    return parse_ascii_map(TWO_BLOCKS, cell=2.0, name="two-blocks")


@pytest.fixture
def l_and_square():
    return parse_ascii_map(L_AND_SQUARE, cell=1.0, name="l-and-square")
