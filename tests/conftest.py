"""Shared fixtures: ASCII worlds reused by rule, simulator and rendering tests."""

from __future__ import annotations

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


@pytest.fixture
def two_blocks():
    return parse_ascii_map(TWO_BLOCKS, cell=2.0, name="two-blocks")


@pytest.fixture
def l_and_square():
    return parse_ascii_map(L_AND_SQUARE, cell=1.0, name="l-and-square")
