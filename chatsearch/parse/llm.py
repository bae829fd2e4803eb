"""The LLM parser (the default): llama.cpp on a GGUF, decoding held to a GBNF grammar filled
from the map's landmark dictionary, the scenario's targets and the 14 relations, so every output
is well-formed JSON that names only things that exist.

Pipeline: deterministic normalisation (``normalize``: case, typos, numbers, building references,
relation synonyms rewritten to canonical words) -> the prompt of ``prompts/parse.txt`` (its
few-shot prefix is identical for every sentence, so llama.cpp keeps it in the KV cache) -> a
grammar-constrained greedy decode -> JSON -> ``Observation`` s. An "unknown" landmark raises
``UnknownLandmark`` with the closest known names.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from rapidfuzz import fuzz, process

from chatsearch.errors import UnknownLandmark
from chatsearch.parse.base import ParseContext, check_length, register
from chatsearch.parse.gguf import ModelNotFound, resolve_gguf
from chatsearch.parse.normalize import normalize
from chatsearch.paths import ROOT
from chatsearch.vocab import RELATIONS, SYNONYMS, Observation

PROMPT_FILE = ROOT / "prompts" / "parse.txt"
GRAMMAR_FILE = ROOT / "grammars" / "observations.gbnf"

#: synonyms rewritten to the canonical words the prompt uses (longest first)
_REWRITE = sorted(((p, r, n) for p, (r, n) in SYNONYMS.items() if p != r), key=lambda x: -len(x[0]))
_REWRITE_RE = re.compile(r"\b(" + "|".join(re.escape(p) for p, _, _ in _REWRITE) + r")\b")
_REWRITE_MAP = {p: (r, n) for p, r, n in _REWRITE}


def canonical_words(t: str) -> str:
    """"beside" -> "next to", "outside" -> "not inside", "not far from" -> "near", ..."""
    def rep(m):
        rel, neg = _REWRITE_MAP[m.group(1)]
        return ("not " if neg else "") + rel
    return _REWRITE_RE.sub(rep, t)


def _alts(words) -> str:
    """GBNF alternatives that emit each word as a JSON string, quotes included."""
    def lit(w: str) -> str:
        body = json.dumps(w, ensure_ascii=False)  # "bag" with JSON escapes
        return '"' + body.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return " | ".join(lit(w) for w in words)


def fill_grammar(template: str, ctx: ParseContext) -> str:
    return (template.replace("{RELATIONS}", _alts(RELATIONS)).replace("{LANDMARKS}", _alts(ctx.landmarks))
            .replace("{TARGETS}", _alts(ctx.targets)))


class LlamaParser:
    """``parse(text, context)`` with a local GGUF model (default: SmolLM2-135M-Instruct)."""

    name = "llm"

    def __init__(self, model_path: str | Path | None = None, n_threads: int = 2, seed: int = 0,
                 max_tokens: int = 160):
        from llama_cpp import Llama

        self.model_path = str(resolve_gguf(model_path))
        try:
            self.llm = Llama(model_path=self.model_path, n_ctx=2048, n_threads=n_threads, seed=seed, verbose=False)
        except (ValueError, RuntimeError) as e:
            raise ModelNotFound(f"{self.model_path}: llama.cpp cannot load it ({e}); is the file complete?") from None
        self.prompt = PROMPT_FILE.read_text(encoding="utf-8")
        self.template = GRAMMAR_FILE.read_text(encoding="utf-8")
        self.max_tokens = max_tokens
        self._grammars: dict = {}

    def grammar(self, ctx: ParseContext):
        from llama_cpp import LlamaGrammar

        key = (ctx.landmarks, ctx.targets)
        if key not in self._grammars:
            self._grammars[key] = LlamaGrammar.from_string(fill_grammar(self.template, ctx), verbose=False)
        return self._grammars[key]

    def raw(self, text: str, ctx: ParseContext) -> str:
        """The grammar-constrained completion for already-normalised ``text``."""
        prompt = self.prompt.replace("{SENTENCE}", text)
        out = self.llm(prompt, grammar=self.grammar(ctx), max_tokens=self.max_tokens, temperature=0.0,
                       stop=["<|im_end|>"])
        return out["choices"][0]["text"]

    def parse(self, text: str, context: ParseContext) -> list[Observation]:
        check_length(text)
        t = canonical_words(normalize(text, context.landmarks + context.targets))
        if not t.strip():
            return []
        raw = self.raw(t, context)
        try:
            items = json.loads(raw)
        except json.JSONDecodeError:  # max_tokens cut the list short: keep the complete objects
            items = [json.loads(x) for x in re.findall(r"\{[^{}]*\}", raw)]
        out = []
        for it in items:
            if it["landmark"] == "unknown":
                name = _unknown_phrase(t, it["relation"])
                close = process.extract(name, list(context.landmarks), scorer=fuzz.WRatio, limit=3)
                raise UnknownLandmark(name, [c[0] for c in close])
            o = Observation(it["target"], it["relation"], it["landmark"], bool(it["negated"]))
            if o not in out:
                out.append(o)
        return out


def _unknown_phrase(t: str, relation: str) -> str:
    """The words after the relation in the sentence: the name the user gave."""
    m = re.search(r"\b" + re.escape(relation) + r"\b\s+(?:the\s+|a\s+|an\s+)?([\w ]{1,30})", t)
    return m.group(1).strip() if m else "that place"


@register("llm")
def _make(llm: str | None = None, **_):
    return LlamaParser(llm)
