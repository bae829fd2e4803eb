"""Completion of the chat's input line: commands, relations (and the phrases that mean them),
building ids, names and aliases, streets, corners ("corner of A and B"), places and the target,
for the words before the cursor anywhere in the line."""

from __future__ import annotations

import re

from chatsearch.vocab import RELATIONS, SYNONYMS

COMMANDS = ("/run", "/step", "/undo", "/why", "/ask", "/map", "/landmarks", "/relations", "/reset", "/help",
            "/quit")


def completion_phrases(session) -> list[str]:
    """Everything worth completing in ``session``, in natural order ("building 2" before "building 10")."""
    ctx = session.ctx
    kinds = getattr(ctx, "kinds", {}) or {}
    # building ids and names as the context holds them; a street, corner or place by its id, as
    # the map spells it (the other phrasings of a corner are left out: one entry per corner)
    names = {n for n in set(ctx.landmarks) | set(getattr(ctx, "aliases", {}) or {})
             if kinds.get(ctx.canonical(n), "building") == "building"}
    m = getattr(getattr(session, "world", None), "map", None)
    if m is not None and hasattr(m, "landmarks"):
        have = {n.lower() for n in names}
        for lm in m.landmarks():
            for n in ((lm.id,) if lm.kind == "intersection" else lm.names if lm.kind != "building" else ()):
                if n.lower() not in have:
                    have.add(n.lower())
                    names.add(n)

    def natural(p: str):
        return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.lower())]

    return sorted(set(COMMANDS) | set(RELATIONS) | set(SYNONYMS) | names | {session.target}, key=natural)


def make_completer(phrases):
    """A completer of ``phrases`` (names of several words too) for the words before the cursor,
    anywhere in the line."""
    from prompt_toolkit.completion import Completer, Completion

    class PhraseCompleter(Completer):
        def get_completions(self, document, complete_event):
            words = document.text_before_cursor.split(" ")
            seen = set()
            for n in range(min(4, len(words)), 0, -1):
                frag = " ".join(words[-n:])
                if not frag.strip() or frag.startswith(" "):
                    continue
                low = frag.lower()
                for p in phrases:
                    pl = p.lower()
                    if pl.startswith(low) and pl != low and p not in seen:
                        seen.add(p)
                        yield Completion(p, start_position=-len(frag))

    return PhraseCompleter()


def line_history(path=None):
    """The input line's history: kept in ``path`` (an unwritable file never ends the session:
    what cannot be stored is dropped), or in memory when ``path`` is None."""
    from prompt_toolkit.history import FileHistory, InMemoryHistory

    class _SafeHistory(FileHistory):
        def store_string(self, string: str) -> None:
            try:
                super().store_string(string)
            except OSError:
                pass

    return _SafeHistory(str(path)) if path else InMemoryHistory()
