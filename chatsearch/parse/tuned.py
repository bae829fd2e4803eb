"""The tuned parser (the default): SmolLM2-135M-Instruct with the chatsearch LoRA adapter, on
llama.cpp, decoding under a grammar built for each sentence.

The model reads the scenario's targets and the sentence (``finetune.prompt_text``) and writes::

    observation | bag not near @ building 4 | bag behind @ library

-- what kind of utterance it is, then one fact per place: a target of the scenario, "not" when
the sentence says the target is not there, one of the 14 relations (or "same" in a
correction), and the place as the sentence words it. The grammar (``grammar_for``) allows only
those: the five kinds, the scenario's targets, the relations, and runs of the sentence's own
words for places, so the model can name nothing the operator did not type. The model decides
everything the sentence means: the kind, polarity, relation, which target, which words are the
place, what a reference points back to, what a correction replaces. ``resolve`` then finds the
place on the map by name; a phrase that fits no place or several is reported, never guessed.

``parse_utterance`` returns an ``Utterance``; ``parse`` (the ``Parser`` protocol) returns the
observations to fuse and raises ``UnknownLandmark`` when a sentence's only places are not on
the map.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from dataclasses import replace
from pathlib import Path

from chatsearch.errors import ChatsearchError, UnknownLandmark
from chatsearch.parse.base import ParseContext, check_length
from chatsearch.parse.gguf import ModelNotFound, resolve_gguf
from chatsearch.parse.resolve import Ambiguous, NotOnMap, Reference, Resolved, names_no_place, resolve
from chatsearch.parse.spans import spans
from chatsearch.parse.utterance import (KINDS, RETRACT, SAME, Ambiguity, Fact, Utterance, at_corners, denied_as_said,
                                       WITH, names_target, not_ours_at, number_not_place, place_without_measure,
                                       said_after, said_directions, says_swap, target_of, tidy, with_compass_pairs)
from chatsearch.vocab import RELATIONS, Observation

#: an observation is held back, not fused, when at the token after its target the runner-up of
#: " not" and the likeliest other token (the model's weights before any grammar: mostly a
#: relation word, not always) has at least this share of the two's probability (``doubts``);
#: chosen on the development sets (docs/parsing.md)
POLARITY_DOUBT = 0.2
N_CTX = 1024  # tokens: a sentence of MAX_CHARS characters and its answer fit
ADAPTER_FILE = "parser-lora.gguf"
#: examples that show the untuned model the answer format (the ablation's "untuned" row; the
#: tuned model reads no examples)
FEW_SHOT = (("the bag is not near building 4", "bag", "observation | bag not near @ building 4"),
            ("i think it's behind the library, north of 7", "bag", "observation | bag behind @ library | bag north of @ 7"),
            ("is it inside 3?", "bag", "question | bag inside @ 3"),
            ("robot, go to building 9", "bag", "command"),
            ("a guard is standing by 2", "bag", "other"),
            ("sorry, i meant 5", "bag", "correction | bag same @ 5"),
            ("the person is across from kiasma but the bag isn't", "bag, person",
             "observation | person across from @ kiasma | bag not across from @ kiasma"))


def default_adapter() -> Path:
    from chatsearch.paths import models_dir

    return models_dir() / ADAPTER_FILE


def adapter_reads_before(adapter: Path | None) -> bool:
    """Whether ``adapter`` was trained on prompts with the line before (``finetune.PROMPT``): its
    metadata says so (``X.json`` beside ``X.gguf``, or a run's ``train_meta.json``); an adapter
    without metadata, or the base model alone, is shown the sentence only."""
    from chatsearch.parse.finetune import PROMPT

    if adapter is None:
        return False
    for meta in (adapter.with_suffix(".json"), adapter.parent / "train_meta.json"):
        if meta.is_file():
            try:
                return json.loads(meta.read_text()).get("prompt") == PROMPT
            except (OSError, ValueError):
                return False
    return False


def _lit(s: str) -> str:
    return json.dumps(s, ensure_ascii=False)


def grammar_for(text: str, targets) -> str:
    """The GBNF of one sentence's answer (module docstring)."""
    if not targets or not all(isinstance(t, str) and t.strip() and t.isprintable() for t in targets):
        raise ChatsearchError(f"targets {list(targets)!r}: give one or more names of printable characters")
    places = [SAME] + spans(text)
    rels = sorted(RELATIONS + (SAME,), key=len, reverse=True)
    return "\n".join([
        'root ::= " " kind ( " | " fact )*',
        "kind ::= " + " | ".join(_lit(k) for k in KINDS),
        'fact ::= target " " ( "not " )? relation " @ " place',
        "target ::= " + " | ".join(_lit(t) for t in targets),
        "relation ::= " + " | ".join(_lit(r) for r in rels),
        "place ::= " + " | ".join(_lit(p) for p in places),
    ])


def answer_fits(answer: str, text: str, targets) -> bool:
    """Whether ``answer`` is a complete string of ``grammar_for(text, targets)``'s language.

    A greedy answer decoded without the grammar that fits it is the answer decoding under the
    grammar gives: every prefix of it was allowed, so at each step the most likely token was
    allowed, and the grammar changed nothing (``TunedParser.raw`` decodes without it first)."""
    if not answer.startswith(" "):
        return False
    parts = answer[1:].split(" | ")
    if parts[0] not in KINDS:
        return False
    places = set(spans(text)) | {SAME}
    rels = RELATIONS + (SAME,)
    for f in parts[1:]:
        head, sep, place = f.partition(" @ ")
        if not sep or place not in places:
            return False
        if not any(head == f"{t} {neg}{r}" for t in targets for neg in ("", "not ") for r in rels):
            return False
    return True


def read_answer(answer: str, targets) -> tuple[str, list[Fact]]:
    """(kind, facts) of a model answer; a fact cut short by the token budget is dropped."""
    kind, facts = read_parts(answer, targets)
    return kind, [f for f in facts if f is not None]


def read_parts(answer: str, targets) -> tuple[str, list[Fact | None]]:
    """(kind, one entry per fact the answer writes): None where a fact cannot be read, so the
    entries line up with ``doubts``."""
    parts = [p.strip() for p in answer.strip().split(" | ")]
    kind = parts[0] if parts and parts[0] in KINDS else "other"
    facts: list[Fact | None] = []
    for p in parts[1:]:
        tg = target_of(p, targets)
        if tg is None or " @ " not in p:
            facts.append(None)
            continue
        head, place = p[len(tg) + 1:].split(" @ ", 1)
        neg = head.startswith("not ")
        rel = head.removeprefix("not ")
        facts.append(None if (rel not in RELATIONS and rel != SAME or not place) else Fact(tg, rel, place, neg))
    return kind, facts


class Trace:
    """What the model weighed at each token it wrote (a llama.cpp logits processor): the
    token written before it, the probabilities of the five kinds' words and of " not", and the
    likeliest few tokens. Reads the logits the model gives, before any grammar."""

    TOP = 4

    def __init__(self, llm):
        tok = lambda w: llm.tokenize(w.encode("utf-8"), add_bos=False)  # noqa: E731
        self.kind_ids = {k: tok(" " + k)[0] for k in KINDS}
        self.not_id = tok(" not")[0]
        self.llm = llm
        self.steps: list[tuple[int, dict[str, float], float, list[tuple[int, float]]]] = []

    def __call__(self, input_ids, scores):
        import numpy as np

        z = np.exp(scores - scores.max())
        z /= z.sum()
        top = np.argpartition(z, -self.TOP)[-self.TOP:]
        self.steps.append((int(input_ids[-1]) if len(input_ids) else -1,
                           {k: float(z[i]) for k, i in self.kind_ids.items()} if not self.steps else {},
                           float(z[self.not_id]), [(int(i), float(z[i])) for i in top]))
        return scores

    def written(self) -> list[int]:
        """The tokens written: each step's token is the one the next step saw last."""
        return [s[0] for s in self.steps[1:]]


def decision_steps(answer: str, trace: Trace, targets) -> list[int | None]:
    """Per fact of ``answer``, the step of ``trace`` that wrote what follows its target (" not"
    or the relation); None where the trace does not spell the answer or the fact has no target."""
    data, at = b"", []
    for t in trace.written():  # bytes: a token may hold half a character ("ä")
        at.append(len(data))
        data += trace.llm.detokenize([t])
    text = data.decode("utf-8", errors="replace")
    starts = [len(data[:b].decode("utf-8", errors="ignore")) for b in at]
    ans = answer.strip()
    parts = ans.split(" | ")[1:]
    if not text.lstrip().startswith(ans):  # (the answer may be the trace cut short at a fact)
        return [None] * len(parts)
    out: list[int | None] = []
    pos = 0
    for part in parts:
        pos = text.index(" | " + part, pos) + 2  # the space before the target
        tg = target_of(part, targets)
        out.append(None if tg is None else next((i for i, st in enumerate(starts) if st == pos + len(tg) + 1), None))
        pos += 1
    return out


def doubts(answer: str, trace: Trace, targets) -> tuple[dict[str, float], list[float]]:
    """(the five kinds' shares of probability at the first token, each fact's polarity doubt):
    the runner-up's share of the two likeliest continuations after the fact's target, " not"
    and the likeliest other token (0 where the trace cannot be read)."""
    kinds = trace.steps[0][1] if trace.steps else {}
    tot = sum(kinds.values()) or 1.0
    out = []
    for k in decision_steps(answer, trace, targets):
        d = 0.0
        if k is not None:
            _, _, p_not, top = trace.steps[k]
            other = max((p for i, p in top if i != trace.not_id), default=0.0)
            d = min(p_not, other) / max(p_not + other, 1e-12)
        out.append(d)
    return {k: v / tot for k, v in kinds.items()}, out


def build_utterance(text: str, kind: str, facts: list[Fact], ctx: ParseContext, raw: str = "",
                    doubt: list[float] | None = None, kind_share: dict[str, float] | None = None) -> Utterance:
    """Resolve each fact's place on the map and sort the facts into what is fused (observation),
    what a correction changes, and what a question or command is about. An observation whose
    polarity is in doubt (``doubt[i] >= POLARITY_DOUBT``) is held back (``Utterance.held``)."""
    u = Utterance(text=text, kind=kind, raw=raw, retract=kind == "correction" and not facts)
    if not facts and kind in ("correction", "other") and says_swap(text):  # "wait, other way round"
        if len({o.target for o in ctx.before}) == 2:
            u.kind, u.swap, u.retract = "correction", True, False
        else:  # nothing to change round: not a retraction either
            u.retract = False
    if kind_share:
        u.kind_share = {k: round(v, 4) for k, v in kind_share.items()}
    cut = not_ours_at(text, ctx.targets) if kind == "observation" and facts else None
    if cut is not None:  # "a dog near 4 but it's not ours": what it saw before that is someone else's
        kept = [k for k, f in enumerate(facts) if f.place != SAME and f.relation != SAME
                and said_after(text, f.place, cut) and isinstance(resolve(f.place, ctx.landmarks), Resolved)]
        facts, doubt = [facts[k] for k in kept], ([doubt[k] for k in kept if k < len(doubt)] if doubt else doubt)
        if not facts:
            kind = u.kind = "other"

    def same_place(a: str, b: str) -> bool:
        ra, rb = resolve(a, ctx.landmarks), resolve(b, ctx.landmarks)
        return a == b or (isinstance(ra, Resolved) and isinstance(rb, Resolved) and ra.landmark == rb.landmark)

    if kind in ("observation", "correction"):  # "south of 6, not north" read with north of 6 asserted
        facts = denied_as_said(text, facts, same_place, correction=kind == "correction")
    facts = [replace(f, place=place_without_measure(text, f.place)) if f.place != SAME else f for f in facts]
    if kind in ("observation", "correction"):  # "below building 14" read as south and east of 14
        kept = said_directions(text, facts, same_place)
        if doubt is not None and len(kept) < len(facts):
            doubt = [d for f, d in zip(facts, doubt) if any(f is g for g in kept)]
        facts = kept
    paired = with_compass_pairs(text, facts, same_place)  # "se of 8" read as south of 8 alone: east of 8 too
    if len(paired) > len(facts):
        doubts, k = [], 0
        for g in paired:  # an added fact follows the one it completes, with its doubt
            if k < len(facts) and g is facts[k]:
                doubts.append(doubt[k] if doubt is not None and k < len(doubt) else None)
                k += 1
            else:
                doubts.append(doubts[-1])
        facts, doubt = paired, (doubts if doubt is not None else None)
    denied: set[tuple[str, str]] = set()  # (target, landmark) of "not same @ X" in an observation
    with_other: list[tuple[str, str]] = []  # "the bag is with him": (bag, person)
    last: str | None = None
    for j, f in enumerate(facts):
        if f.place == SAME:
            lm = SAME
        elif number_not_place(text, f.place) or (
                re.search(rf"\b(called|named)\s+{re.escape(f.place)}\b", text.lower())
                and not isinstance(resolve(f.place, ctx.landmarks), Resolved)):
            continue  # "10 mins ago", "not 100%", "hes 6"; "a retriever called max": no place
        else:
            res = resolve(f.place, ctx.landmarks)
            if isinstance(res, Ambiguous):  # names of one landmark ("a & b", "corner of a and b") are one
                one: dict[str, str] = {}
                for c in res.candidates:
                    one.setdefault(ctx.canonical(c), c)
                res = Resolved(next(iter(one.values()))) if len(one) == 1 else Ambiguous(res.phrase, tuple(one.values()))
            if isinstance(res, Reference):
                lm = last or ctx.last_landmark
                if lm is None:
                    u.unknown.append(f.place)
                    continue
            elif isinstance(res, Resolved):
                lm = ctx.canonical(res.landmark)
            elif isinstance(res, Ambiguous):
                if not any(a.phrase == res.phrase for a in u.ambiguous):
                    u.ambiguous.append(Ambiguity(res.phrase, tuple(ctx.canonical(c) for c in res.candidates),
                                                 tuple(res.candidates)))
                continue
            else:
                assert isinstance(res, NotOnMap)
                if names_no_place(res.phrase):  # "near @ police officer", "at @ unit 12": no place was said
                    continue
                other = next((t for t in ctx.targets if t != f.target and names_target(res.phrase, t)), None)
                if other is not None:  # "the bag is with him": where he is
                    if not f.negated and f.relation in WITH:
                        with_other.append((f.target, other))
                    continue
                if res.phrase not in u.unknown:
                    u.unknown.append(res.phrase)
                continue
            last = lm
        g = Fact(f.target, f.relation, lm, f.negated)
        if kind == "correction":
            u.corrections.append(g)
        elif lm == SAME or f.relation == SAME:
            if kind == "observation" and f.relation == SAME and f.negated and lm != SAME:
                denied.add((f.target, lm))
            continue
        elif kind == "observation":
            o = Observation(g.target, g.relation, lm, g.negated)
            d = doubt[j] if doubt is not None and j < len(doubt) else None
            if d is not None:
                u.doubt[str(o)] = round(d, 4)
            if d is not None and d >= POLARITY_DOUBT:
                if o not in u.held:
                    u.held.append(o)
            elif o not in u.observations:
                u.observations.append(o)
        else:
            u.about.append(Observation(g.target, g.relation, lm, g.negated))
    # the model wrote that the target both is and is not there ("near the tower | not near the
    # tower"; "dog near @ 4 | dog not same @ 4" for "a dog near 4, not ours"): neither is fused
    def flipped(o):
        return Observation(o.target, o.relation, o.landmark, not o.negated)

    for o in [o for o in u.observations if flipped(o) in u.observations or flipped(o) in u.held
              or (not o.negated and (o.target, o.landmark) in denied)]:
        u.observations.remove(o)
        u.held.append(o)
    if kind == "observation":
        for t, other in with_other:
            u.observations += [o2 for o in list(u.observations) if o.target == other and not o.negated
                               if (o2 := Observation(t, o.relation, o.landmark, False)) not in u.observations]
        u.observations = tidy(text, u.observations, ctx.targets)
    if kind == "correction" and u.corrections:
        held = set(ctx.before)
        if any(not g.negated and SAME not in (g.relation, g.place) for g in u.corrections):
            # "sorry, behind the chapel, not koiton": the fact about koiton is the one replaced, not denied too
            u.corrections = [Fact(g.target, SAME, g.place, True) if g.negated and SAME not in (g.relation, g.place)
                             and Observation(g.target, g.relation, g.place, False) in held else g for g in u.corrections]
        only_target = all(g.relation == SAME and g.place == SAME and not g.negated for g in u.corrections)
        if only_target and RETRACT.search(text) and ctx.before \
                and all(o.target in {g.target for g in u.corrections} for o in ctx.before):
            u.corrections, u.retract = [], True  # "scratch that, that was a different blue car"
    if "corner" in text.lower():  # two streets read for the corner of both
        u.observations = at_corners(text, u.observations, corners_of(ctx))
    return u


def corners_of(ctx: ParseContext) -> dict:
    """The map's intersections by their two streets: {frozenset((street a, street b)): corner}, all
    canonical ids (from the names "a & b")."""
    out = {}
    for name in ctx.landmarks:
        parts = [p.strip() for p in name.split("&")]
        if len(parts) == 2 and all(parts) and not name.startswith("corner of"):
            out.setdefault(frozenset(ctx.canonical(p) for p in parts), ctx.canonical(name))
    return out


class TunedParser:
    """``parse_utterance(text, context)`` with the LoRA-tuned GGUF (module docstring).

    ``adapter=None`` uses the shipped adapter; ``adapter=False`` runs the base model alone under
    the same grammar (the "untuned" row of the ablation). ``grammar_first`` (the default) decodes
    without the grammar and checks the answer against it, decoding under it only when the answer
    does not fit: the same answers, faster (docs/performance.md). ``n_threads`` are llama.cpp's
    threads: one by default, which measured faster than two on idle cores
    (benchmarks/bench_parse.py).
    """

    name = "llm"

    def __init__(self, model_path: str | Path | None = None, adapter: str | Path | None | bool = None,
                 n_threads: int = 1, max_tokens: int = 96, few_shot: bool = False, grammar_first: bool = True):
        os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # a busy machine: do not spin
        from llama_cpp import Llama

        self.model_path = str(resolve_gguf(model_path))
        if adapter is None:
            adapter = os.environ.get("CHATSEARCH_PARSER_ADAPTER") or default_adapter()
        self.adapter = None if adapter is False else Path(adapter)
        if self.adapter is not None and not self.adapter.is_file():
            raise ModelNotFound(f"{self.adapter}: the parser's adapter is missing; reinstall chatsearch or "
                                "train one with `chatsearch train --arch parser`")
        try:
            self.llm = Llama(model_path=self.model_path, lora_path=str(self.adapter) if self.adapter else None,
                             n_ctx=N_CTX, n_batch=128, n_threads=n_threads, n_threads_batch=n_threads, seed=0,
                             verbose=False)
        except (ValueError, RuntimeError) as e:
            raise ModelNotFound(f"{self.model_path}: llama.cpp cannot load it ({e}); is the file complete?") from None
        self.reads_before = adapter_reads_before(self.adapter)  # the prompt shows the line before
        self.max_tokens = max_tokens
        #: decode without the grammar first and keep the answer when it fits the grammar (the
        #: same answer as decoding under it: ``answer_fits``); else decode again under it
        self.grammar_first = grammar_first
        self.calls = 0
        self.constrained = 0  # answers that needed the grammar
        self.prefix = ""
        if few_shot:
            from chatsearch.parse.finetune import prompt_text

            self.prefix = "".join(prompt_text(t, tg.split(", ")) + " " + a + "\n\n" for t, tg, a in FEW_SHOT)

    def raw(self, text: str, ctx: ParseContext) -> str:
        from llama_cpp import LlamaGrammar, LogitsProcessorList

        from chatsearch.parse.finetune import prompt_text
        from chatsearch.parse.utterance import said_before

        prompt = self.prefix + prompt_text(text, ctx.targets, said_before(ctx.before) if self.reads_before else "")
        n = len(self.llm.tokenize(prompt.encode("utf-8"), add_bos=False))
        if n + self.max_tokens > N_CTX:
            from chatsearch.parse.base import InputTooLong

            raise InputTooLong(f"that line is {n} tokens long; the parser reads at most {N_CTX - self.max_tokens} "
                               "(one or two sentences at a time)")
        self.calls += 1
        self.trace = Trace(self.llm)
        procs = LogitsProcessorList([self.trace])
        if self.grammar_first:  # the grammar costs about as much per token as the model: check after
            out = self.llm.create_completion(prompt, max_tokens=self.max_tokens, temperature=0.0, seed=0,
                                             logits_processor=procs)
            answer = out["choices"][0]["text"]
            if out["choices"][0].get("finish_reason") == "stop" and answer_fits(answer, text, ctx.targets):
                return answer
            self.constrained += 1
            self.trace.steps.clear()
        g = LlamaGrammar.from_string(grammar_for(text, ctx.targets), verbose=False)
        out = self.llm.create_completion(prompt, grammar=g, max_tokens=self.max_tokens,
                                         temperature=0.0, seed=0, logits_processor=procs)
        text = out["choices"][0]["text"]
        if out["choices"][0].get("finish_reason") == "length" and " | " in text:
            text = text.rsplit(" | ", 1)[0]  # the token budget cut the last fact short: drop it
        return text

    def warm_up(self, ctx: ParseContext) -> None:
        if ctx.landmarks and ctx.targets:
            self.parse_utterance(f"the {ctx.targets[0]} is near {ctx.landmarks[0]}", ctx)

    def parse_utterance(self, text: str, context: ParseContext) -> Utterance:
        check_length(text)
        if not text.strip() or not spans(text):
            return Utterance(text=text, kind="other")
        answer = self.raw(text, context)
        kind, parts = read_parts(answer, context.targets)
        kind_share, per_part = doubts(answer, self.trace, context.targets)
        facts = [f for f in parts if f is not None]
        doubt = [d for f, d in zip(parts, per_part) if f is not None]
        return build_utterance(text, kind, facts, context, raw=answer, doubt=doubt, kind_share=kind_share)

    def fingerprint(self) -> dict:
        """What changes this parser's answers: the model, the adapter and the prompt style."""
        from chatsearch.registry import file_digest

        return {"gguf": file_digest(self.model_path), "adapter": file_digest(self.adapter) if self.adapter else None,
                "prefix": hashlib.sha256(self.prefix.encode()).hexdigest()[:16], "reads_before": self.reads_before}

    def parse(self, text: str, context: ParseContext) -> list[Observation]:
        return observations_or_raise(self.parse_utterance(text, context), context)


def observations_or_raise(u: Utterance, ctx: ParseContext) -> list[Observation]:
    """The ``Parser`` protocol's answer: what to fuse; ``UnknownLandmark`` when the sentence's
    places are all off the map."""
    obs = u.fusable()
    if not obs and u.unknown:
        from rapidfuzz import fuzz, process

        close = process.extract(u.unknown[0], list(ctx.landmarks), scorer=fuzz.WRatio, limit=3)
        raise UnknownLandmark(u.unknown[0], [c[0] for c in close])
    return obs


def make(llm: str | None = None, model_path: str | None = None, n_threads: int = 1, adapter=None) -> TunedParser:
    return TunedParser(model_path or llm, adapter=adapter, n_threads=n_threads)
