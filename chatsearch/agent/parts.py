"""The parser and grounder a session runs with, and the fall backs when the defaults cannot load.

``make_parser("llm")`` falls back to the rule-based parser only when no model was asked for
(neither a path nor ``$CHATSEARCH_LLM``) and the bundled one cannot load; ``make_grounder(None)``
is FP-LGN, or the fitted expert when FP-LGN's weights cannot load. Each returns the part and a
note saying what was substituted (None when nothing was); the caller shows the note.
"""

from __future__ import annotations

import os

from chatsearch import registry
from chatsearch.errors import ChatsearchError

LLM_PARSERS = ("llm", "llm-frontend")


def make_parser(name: str = "llm", llm: str | None = None, **opts):
    """(parser, note). ``llm``: a GGUF path for the LLM parsers."""
    if name not in LLM_PARSERS:
        if llm:
            raise ChatsearchError(f"--llm is for the LLM parsers ({', '.join(LLM_PARSERS)}), not --parser {name}")
        return registry.create("parser", name, **registry.supported("parser", name, **opts)), None
    try:
        return registry.create("parser", name, model_path=llm, **registry.supported("parser", name, **opts)), None
    except ImportError as e:
        err: ChatsearchError = ChatsearchError(f"llama-cpp-python is not installed ({e}); run `make install`")
    except ChatsearchError as e:
        err = e
    if llm or os.environ.get("CHATSEARCH_LLM"):
        raise err
    return registry.create("parser", "rules"), f"the LLM parser is unavailable ({err}); using the rule-based parser"


def make_grounder(name: str | None = None):
    """(grounder, note): the named grounder, or by default FP-LGN when its weights load, else the
    fitted expert."""
    if name:
        return registry.create("grounder", name), None
    try:
        return registry.create("grounder", "fplgn"), None
    except (ChatsearchError, ImportError) as e:
        return registry.create("grounder", "expert"), f"FP-LGN unavailable ({e}); using the expert model"
