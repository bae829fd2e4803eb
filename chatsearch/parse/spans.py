"""Words and spans of a sentence: what the tuned parser may name as a place.

The tuned model never writes a place name of its own: its grammar offers only contiguous runs of
the sentence's own words (``spans``), so whatever it names is something the operator typed. The
resolver (``chatsearch.parse.resolve``) then maps that phrase to a landmark of the map.
"""

from __future__ import annotations

import re
import unicodedata

MAX_SPAN = 7  # words in one place phrase at most ("the corner of 6th street and colorado street")
WORD_RE = re.compile(r"[\w#][\w'&#.-]*[\w]|[\w#]")
ARTICLES = ("the", "a", "an")


def clean(text: str) -> str:
    """Lower case, NFKC, typographic quotes and dashes made plain, whitespace collapsed."""
    t = unicodedata.normalize("NFKC", text).lower()
    t = t.replace("\u2019", "'").replace("\u2018", "'").replace("\u201c", '"').replace("\u201d", '"')
    t = t.replace("\u2013", "-").replace("\u2014", "-")
    return " ".join(t.split())


def words(text: str) -> list[str]:
    """The sentence's words, lower case, punctuation at their edges dropped ("st. mary's" ->
    ["st", "mary's"]; "7-eleven", "#5" and "mary's" stay whole)."""
    return WORD_RE.findall(clean(text))


def strip_article(span: str) -> str:
    w = span.split()
    while len(w) > 1 and w[0] in ARTICLES:
        w = w[1:]
    return " ".join(w)


def spans(text: str, max_len: int = MAX_SPAN) -> list[str]:
    """Every contiguous run of 1..``max_len`` words, in order of first appearance, without
    duplicates, never starting with an article (the place phrase is given without it)."""
    ws = words(text)
    out: dict[str, None] = {}
    for i in range(len(ws)):
        if ws[i] in ARTICLES:
            continue
        for j in range(i + 1, min(len(ws), i + max_len) + 1):
            out[" ".join(ws[i:j])] = None
    return list(out)


def is_span_of(span: str, text: str) -> bool:
    return span in set(spans(text))
