"""The LLM parser (the default): llama.cpp on a GGUF, decoding held to a GBNF grammar built for
each sentence from the map's landmark dictionary, the scenario's targets and the 14 relations,
so every output is well-formed and names only things that exist.

Pipeline (``mode="full"``, the default):

1. deterministic normalisation (``prepare``: ``normalize`` -- case, Unicode, contractions,
   typos, numbers written as words, building references ("bldg 12", "#12", "b12") --, then
   corrections ("building 4, sorry, I mean 5"), prepositional idioms that name no place ("at
   least", "by the way") dropped, relation synonyms rewritten to the canonical words ("beside"
   -> "next to", "outside" -> "not inside"));
2. the slots (``mentions.find_mentions``): one fact per relation phrase, its relation and
   polarity fixed by the negation scope of its clause, its place and target fixed when its own
   clause names them, else a choice among those named before (a reference); wording the
   relation table does not know is an open slot. They fill ``assets/grammars/observations.gbnf``; a
   sentence that names no relation or no place gives ``[]`` without calling the model;
3. the chat prompt of ``assets/prompts/parse.txt`` (system message and examples, rendered with the
   GGUF's own chat template; the examples are normalised like any input). The prefix is the
   same for every sentence, so llama.cpp keeps it in the KV cache and evaluates only the new
   sentence;
4. a greedy decode under that grammar: "bag is not near building 4; bag is behind building 2".
   The model resolves the references and picks the relation of open slots; everything else
   the grammar already fixes (``benchmarks/parser_ablation.py`` measures what each part buys);
5. the facts become ``Observation`` s; a fact about an unknown place raises ``UnknownLandmark``
   with the closest known names.

The other modes are the rows of the ablation (``benchmarks/parser_ablation.py``): ``naive`` (a
JSON few-shot prompt on the raw sentence, the whole map in the grammar), ``raw`` (this prompt
and answer format, raw sentence, whole map), ``whole-map`` (normalised, whole map).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from rapidfuzz import fuzz, process

from chatsearch.errors import ChatsearchError, UnknownLandmark
from chatsearch.parse.base import ParseContext, check_length
from chatsearch.parse.gguf import ModelNotFound, resolve_gguf
from chatsearch.parse.mentions import OPEN, Mentions, find_mentions
from chatsearch.parse.normalize import apply_corrections, canonical_words, normalize
from chatsearch.paths import asset
from chatsearch.vocab import RELATIONS, Observation

PROMPT_FILE = asset("prompts", "parse.txt")
GRAMMAR_FILE = asset("grammars", "observations.gbnf")
NAIVE_PROMPT_FILE = asset("prompts", "parse_naive.txt")
NAIVE_GRAMMAR_FILE = asset("grammars", "observations_naive.gbnf")
MODES = ("full", "whole-map", "raw", "naive")
UNKNOWN_PLACE = "unknown place"  # the whole-map grammar's stand-in for a place not on the map

__all__ = ["LlamaParser", "canonical_words", "fill_grammar", "load_prompt", "prepare", "MODES"]


class PromptFileError(ChatsearchError):
    pass


#: prepositional idioms that name no place ("at least", "by the way", "in fact"): dropped before
#: relations are looked for, so "in" / "at" / "by" in them is never a relation
IDIOMS = re.compile(r"\b(?:at (?:all|least|most|once|first|last|the moment|this point|any rate|the same time|times)|"
                    r"by (?:the way|now|far|chance|accident|then)|"
                    r"(?:at|in|by) (?:either|both|any of them|all of them|each)|"
                    r"in (?:fact|general|case|any case|a hurry|sight|view|my opinion|charge|touch|time|the meantime|"
                    r"the end|a minute|a sec|a second|a moment|particular|short|total|person|public|advance|theory|"
                    r"practice))\b")


def prepare(text: str, ctx: ParseContext) -> str:
    """The normalised, canonical text the model reads."""
    t = IDIOMS.sub(" ", apply_corrections(normalize(text, ctx.landmarks + ctx.targets)))
    return " ".join(canonical_words(t).split())


def _lit(w: str) -> str:
    """A GBNF string literal for ``w``."""
    return json.dumps(w, ensure_ascii=False)


def _alts(words, quoted: bool = False) -> str:
    """GBNF alternatives; ``quoted`` emits each word as a JSON string, quotes included."""
    return " | ".join(_lit(json.dumps(w, ensure_ascii=False)) if quoted else _lit(w) for w in words)


def fill_grammar(template: str, ctx: ParseContext, mentions: Mentions | None = None, quoted: bool = False) -> str:
    """The template with its placeholders filled: from ``mentions`` when given (the
    per-sentence grammar: one fact per slot, each with its own targets and places), else from
    the whole context (any number of facts, every relation in either polarity, every landmark)."""
    template = "\n".join(ln for ln in template.splitlines() if not ln.startswith("#"))
    slots = ""
    if mentions is None:
        rels = RELATIONS if quoted else RELATIONS + tuple("not " + r for r in RELATIONS)
        lms, tgs = ctx.landmarks + (() if quoted else (UNKNOWN_PLACE,)), ctx.targets
        facts = '"none" | fact ( "; " fact )*'
    else:
        rels, lms, tgs = RELATIONS, mentions.landmarks + mentions.unknown, mentions.targets
        facts = ' "; " '.join(f"fact{k}" for k in range(len(mentions.slots)))
        lines = []
        for k, sl in enumerate(mentions.slots):
            if sl.relation.endswith(OPEN):
                body = f"target{k} {_lit(' is ' + sl.relation.removesuffix(OPEN))} relation \" \" place{k}"
            else:
                body = f"target{k} {_lit(' is ' + sl.relation + ' ')} place{k}"
            lines += [f"fact{k} ::= {body}", f"target{k} ::= {_alts(sl.targets)}", f"place{k} ::= {_alts(sl.places)}"]
        slots = "\n".join(lines)
    return (template.replace("{FACTS}", facts).replace("{SLOTS}", slots).replace("{RELATIONS}", _alts(rels, quoted))
            .replace("{LANDMARKS}", _alts(lms, quoted)).replace("{TARGETS}", _alts(tgs, quoted)))


@dataclass(frozen=True)
class Prompt:
    system: str
    shots: tuple[tuple[str, str], ...]


def load_prompt(path: Path) -> Prompt:
    """``system:`` / ``user:`` / ``assistant:`` lines; ``#`` starts a comment line."""
    system, shots, user = None, [], None
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        if not line.strip() or line.startswith("#"):
            continue
        role, sep, body = line.partition(": ")
        if not sep or role not in ("system", "user", "assistant") or (role == "assistant") != (user is not None):
            raise PromptFileError(f"{path}, line {k}: expected 'system: ...', then 'user: ...' and "
                                  "'assistant: ...' lines in turn")
        if role == "system":
            system = body
        elif role == "user":
            user = body
        else:
            shots.append((user, body))
            user = None
    if system is None or not shots:
        raise PromptFileError(f"{path}: needs a 'system:' line and at least one user/assistant example")
    return Prompt(system, tuple(shots))


class LlamaParser:
    """``parse(text, context)`` with a local GGUF model (default: SmolLM2-135M-Instruct).

    ``mode`` picks the pipeline (module docstring); ``n_threads`` the CPU threads of llama.cpp.
    """

    name = "llm-frontend"

    def __init__(self, model_path: str | Path | None = None, n_threads: int = 2, seed: int = 0,
                 max_tokens: int = 64, mode: str = "full"):
        from llama_cpp import Llama

        if mode not in MODES:
            raise ChatsearchError(f"unknown LLM parser mode {mode!r}; use one of: {', '.join(MODES)}")
        self.model_path = str(resolve_gguf(model_path))
        try:
            self.llm = Llama(model_path=self.model_path, n_ctx=2048, n_threads=n_threads, n_threads_batch=n_threads,
                             seed=seed, verbose=False)
        except (ValueError, RuntimeError) as e:
            raise ModelNotFound(f"{self.model_path}: llama.cpp cannot load it ({e}); is the file complete?") from None
        self.mode = mode
        naive = mode == "naive"
        self.prompt = load_prompt(NAIVE_PROMPT_FILE if naive else PROMPT_FILE)
        self.template = (NAIVE_GRAMMAR_FILE if naive else GRAMMAR_FILE).read_text(encoding="utf-8")
        self.max_tokens = 160 if naive else max_tokens
        self._normalise = mode in ("full", "whole-map")
        self._grammars: dict = {}
        self.calls = 0  # sentences that reached the model (the rest had nothing to ground)

    # -- the pieces --------------------------------------------------------------------------
    def messages(self, text: str, ctx: ParseContext) -> list[dict]:
        prep = (lambda s: prepare(s, ctx)) if self._normalise else (lambda s: s)
        msgs = [{"role": "system", "content": self.prompt.system}]
        for u, a in self.prompt.shots:
            msgs += [{"role": "user", "content": prep(u)}, {"role": "assistant", "content": a}]
        return msgs + [{"role": "user", "content": text}]

    def grammar(self, ctx: ParseContext, mentions: Mentions | None = None):
        from llama_cpp import LlamaGrammar

        key = (ctx.landmarks, ctx.targets, mentions)
        if key not in self._grammars:
            if len(self._grammars) > 256:
                self._grammars.clear()
            g = fill_grammar(self.template, ctx, mentions, quoted=self.mode == "naive")
            self._grammars[key] = LlamaGrammar.from_string(g, verbose=False)
        return self._grammars[key]

    def raw(self, text: str, ctx: ParseContext, mentions: Mentions | None = None) -> str:
        """The grammar-constrained answer to ``text`` (already normalised when the mode
        normalises)."""
        budget = self.max_tokens if mentions is None else 16 * len(mentions.relations) + 8  # room for every fact
        out = self.llm.create_chat_completion(self.messages(text, ctx), grammar=self.grammar(ctx, mentions),
                                              max_tokens=budget, temperature=0.0, seed=0)
        self.calls += 1
        return out["choices"][0]["message"]["content"] or ""

    def warm_up(self, ctx: ParseContext) -> None:
        """Parse one throw-away sentence about the context's first place, so the prompt prefix
        is in the KV cache before the first real sentence."""
        if ctx.landmarks:
            self.parse(f"the {ctx.targets[0]} is near {ctx.landmarks[0]}", ctx)

    # -- the parser --------------------------------------------------------------------------
    def fingerprint(self) -> dict:
        """What changes this parser's answers: the model, its prompt and grammar files, the mode."""
        from chatsearch.registry import file_digest

        return {"gguf": file_digest(self.model_path), "prompt": file_digest(PROMPT_FILE),
                "grammar": file_digest(GRAMMAR_FILE), "naive_prompt": file_digest(NAIVE_PROMPT_FILE),
                "naive_grammar": file_digest(NAIVE_GRAMMAR_FILE), "mode": self.mode}

    def parse(self, text: str, context: ParseContext) -> list[Observation]:
        check_length(text)
        if not text.strip():
            return []
        if self.mode == "naive":
            return self._from_json(self.raw(text, context), text, context)
        if self._normalise:
            t = prepare(text, context)
            mentions = find_mentions(t, context) if self.mode == "full" else None
            if mentions is not None and mentions.empty:
                return []
        else:
            t, mentions = text, None
        if not t.strip():
            return []
        answer = self.raw(t, context, mentions)
        return self._from_facts(answer, t, context, mentions)

    def _from_facts(self, answer: str, t: str, ctx: ParseContext, mentions: Mentions | None) -> list[Observation]:
        if answer.strip() in ("", "none"):
            return []
        targets = mentions.targets if mentions else ctx.targets
        out: list[Observation] = []
        for fact in answer.split("; "):
            tg = next((x for x in sorted(targets, key=len, reverse=True) if fact.startswith(x + " is ")), None)
            if tg is None:  # max_tokens cut the last fact short
                break
            rest = fact[len(tg) + 1:].removeprefix("is ")
            neg = rest.startswith("not ")
            rest = rest[4:] if neg else rest
            rel = next((r for r in sorted(RELATIONS, key=len, reverse=True) if rest.startswith(r + " ")), None)
            if rel is None:
                break
            lm = rest[len(rel) + 1:]
            if mentions is not None and lm in mentions.unknown or lm == UNKNOWN_PLACE:
                raise _unknown(lm if lm != UNKNOWN_PLACE else _unknown_phrase(t, rel), ctx)
            if lm not in ctx.landmarks:
                break
            o = Observation(tg, rel, lm, neg)
            if o not in out:
                out.append(o)
        return out

    def _from_json(self, raw: str, t: str, ctx: ParseContext) -> list[Observation]:
        try:
            items = json.loads(raw)
        except json.JSONDecodeError:  # max_tokens cut the list short: keep the complete objects
            items = [json.loads(x) for x in re.findall(r"\{[^{}]*\}", raw)]
        out = []
        for it in items:
            if it["landmark"] == "unknown":
                raise _unknown(_unknown_phrase(t.lower(), it["relation"]), ctx)
            o = Observation(it["target"], it["relation"], it["landmark"], bool(it["negated"]))
            if o not in out:
                out.append(o)
        return out


def _unknown(name: str, ctx: ParseContext) -> UnknownLandmark:
    close = process.extract(name, list(ctx.landmarks), scorer=fuzz.WRatio, limit=3)
    return UnknownLandmark(name, [c[0] for c in close])


def _unknown_phrase(t: str, relation: str) -> str:
    """The words after the relation in the sentence: the name the user gave."""
    m = re.search(r"\b" + re.escape(relation) + r"\b\s+(?:the\s+|a\s+|an\s+)?([\w ]{1,30})", t)
    return m.group(1).strip() if m else "that place"


def make(llm: str | None = None, model_path: str | None = None, n_threads: int = 2) -> "LlamaParser":
    return LlamaParser(model_path or llm, n_threads=n_threads)
