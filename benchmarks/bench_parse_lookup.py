"""Prompt-lookup drafts for the tuned parser: the model's answer copies the sentence's words (the
target, the relation, the place), so llama.cpp's prompt-lookup decoding
(``LlamaPromptLookupDecoding``: draft the tokens that followed the last n-gram where it occurs
in the prompt, verify them in one batch) might write it faster. Times the same answers with and
without drafts, one llama.cpp thread, greedy, on the first ``--n`` sentences of a parse set, and
checks that the answers are the same. Prints figures only.

    .venv/bin/python benchmarks/bench_parse_lookup.py [--n 30] [--set tests/data/parse_external_dev.jsonl]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def main() -> None:
    from llama_cpp import Llama
    from llama_cpp.llama_speculative import LlamaPromptLookupDecoding

    from chatsearch.parse.finetune import prompt_text
    from chatsearch.parse.gguf import default_gguf
    from chatsearch.parse.tuned import default_adapter

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--set", default="tests/data/parse_external_dev.jsonl")
    args = ap.parse_args()
    recs = [json.loads(line) for line in open(args.set, encoding="utf-8")][: args.n]
    variants = [("no drafts", None), ("drafts: 2-grams, 6 tokens", (2, 6)), ("no drafts, again", None),
                ("drafts: 3-grams, 10 tokens", (3, 10))]
    first = None
    for name, draft in variants:
        llm = Llama(model_path=str(default_gguf()), lora_path=str(default_adapter()), n_ctx=512, n_batch=128,
                    n_threads=1, n_threads_batch=1, seed=0, verbose=False,
                    draft_model=LlamaPromptLookupDecoding(max_ngram_size=draft[0], num_pred_tokens=draft[1])
                    if draft else None)
        outs, ts = [], []
        for r in recs:
            t = time.perf_counter()
            o = llm.create_completion(prompt_text(r["sentence"], r["targets"]), max_tokens=96, temperature=0.0,
                                      seed=0, stop=["\n"])
            ts.append(time.perf_counter() - t)
            outs.append(o["choices"][0]["text"])
        first = first or outs
        same = sum(a == b for a, b in zip(outs, first))
        print(f"{name:28s} median {statistics.median(ts) * 1000:5.0f} ms  mean {statistics.mean(ts) * 1000:5.0f} ms  "
              f"answers as without drafts: {same}/{len(outs)}")
        del llm


if __name__ == "__main__":
    main()
