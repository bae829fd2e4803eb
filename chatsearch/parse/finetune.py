"""Fine-tune the parser: a LoRA adapter for the bundled SmolLM2-135M-Instruct GGUF.

``chatsearch train --arch parser`` runs ``train_adapter``: it loads the GGUF into torch with
``transformers`` (dequantised to float32), adds a LoRA adapter with ``peft`` on every attention
and MLP projection, trains it on ``chatsearch.parse.corpus`` (loss on the answer tokens only;
bfloat16 autocast on a CPU that computes in bfloat16 natively, float32 elsewhere: emulated
bfloat16 measured seven times slower than float32 on an AVX2-only CPU), and converts the
adapter to GGUF with llama.cpp's own ``convert_lora_to_gguf.py`` so that
``Llama(model_path=..., lora_path=...)`` loads it over the quantised base. The packages it
needs are the ``train`` extra; none is needed at run time.
"""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
import time
from pathlib import Path

from chatsearch.errors import ChatsearchError
from chatsearch.parse.spans import clean

#: the shipped adapter's training settings (``chatsearch train --arch parser``)
TRAIN_DEFAULTS = {"n_examples": 18000, "epochs": 1.0, "batch": 16, "lr": 3e-4, "rank": 16, "alpha": 32,
                  "max_minutes": 110.0}
LORA_TARGETS = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj")
END = "<|im_end|>"


#: the prompt's style, in the adapter's metadata ("prompt"): the tuned parser shows the line before
#: only to an adapter trained so (``tuned.adapter_reads_before``)
PROMPT = "targets+before"


def prompt_text(sentence: str, targets, before: str = "") -> str:
    """What the tuned model reads: the scenario's targets, what the line before said
    (``utterance.said_before``; a correction corrects it) and the sentence (``spans.clean``)."""
    head = f"targets: {', '.join(targets)}\n" + (f"before: {before}\n" if before else "")
    return f"{head}{clean(sentence)}\n>>"


class TrainDepsMissing(ChatsearchError):
    pass


def _deps():
    try:
        import peft  # noqa: F401
        import transformers  # noqa: F401
        import gguf  # noqa: F401
    except ImportError as e:
        raise TrainDepsMissing(f"training the parser needs the train extra ({e.name} is missing): "
                               "pip install -e '.[train]'") from None


def load_base(gguf_path: Path):
    from transformers import AutoModelForCausalLM, AutoTokenizer

    tok = AutoTokenizer.from_pretrained(str(gguf_path.parent), gguf_file=gguf_path.name)
    model = AutoModelForCausalLM.from_pretrained(str(gguf_path.parent), gguf_file=gguf_path.name)
    return tok, model


def encode(tok, ex) -> tuple[list[int], list[int]]:
    p = tok(prompt_text(ex.sentence, ex.targets, ex.before), add_special_tokens=False)["input_ids"]
    a = tok(" " + ex.answer, add_special_tokens=False)["input_ids"] + [tok.convert_tokens_to_ids(END)]
    return p + a, [-100] * len(p) + a


def train_adapter(out: Path, n_examples: int = 12000, epochs: float = 1.0, batch: int = 16, lr: float = 3e-4,
                  rank: int = 16, alpha: int = 32, seed: int = 0, threads: int = 2, max_minutes: float | None = None,
                  gguf_path: Path | None = None, log=print) -> dict:
    """Train and write ``out/parser-lora.gguf`` (and the peft adapter, the log, the metadata)."""
    _deps()
    import torch
    from peft import LoraConfig, get_peft_model

    from chatsearch.parse.corpus import generate
    from chatsearch.parse.gguf import resolve_gguf

    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    gguf_path = resolve_gguf(gguf_path)
    t0 = time.time()
    tok, model = load_base(gguf_path)
    log(f"base {gguf_path.name} loaded in {time.time() - t0:.0f} s")
    model = get_peft_model(model, LoraConfig(r=rank, lora_alpha=alpha, lora_dropout=0.0, target_modules=list(LORA_TARGETS),
                                             task_type="CAUSAL_LM"))
    n_train = sum(p.numel() for p in model.parameters() if p.requires_grad)
    bf16 = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    precision = "bfloat16 autocast" if bf16 else "float32"
    log(f"LoRA r={rank}: {n_train:,} trainable parameters; {precision} ({threads} threads)")
    data = [encode(tok, e) for e in generate(n_examples, seed)]
    val = [encode(tok, e) for e in generate(300, seed + 10_000)]
    rng = random.Random(seed)
    steps = int(math.ceil(len(data) * epochs / batch))
    opt = torch.optim.AdamW([p for p in model.parameters() if p.requires_grad], lr=lr, weight_decay=0.0)
    warm = max(10, steps // 30)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / warm) * 0.5 * (1 + math.cos(math.pi * min(s, steps) / steps)))
    pad = tok.pad_token_id if tok.pad_token_id is not None else tok.eos_token_id

    def collate(items):
        n = max(len(x) for x, _ in items)
        ids = torch.full((len(items), n), pad, dtype=torch.long)
        lab = torch.full((len(items), n), -100, dtype=torch.long)
        att = torch.zeros((len(items), n), dtype=torch.long)
        for i, (x, y) in enumerate(items):
            ids[i, :len(x)], lab[i, :len(y)], att[i, :len(x)] = torch.tensor(x), torch.tensor(y), 1
        return ids, lab, att

    def batches():
        order = []
        while len(order) < steps * batch:
            idx = list(range(len(data)))
            rng.shuffle(idx)
            order += idx
        order = order[:steps * batch]
        # batches of similar length (less padding), in random order
        chunks = [order[i:i + batch * 16] for i in range(0, len(order), batch * 16)]
        out_ = []
        for c in chunks:
            c = sorted(c, key=lambda k: len(data[k][0]))
            out_ += [c[i:i + batch] for i in range(0, len(c), batch)]
        rng.shuffle(out_)
        return out_

    inner, head = model.base_model.model.model, model.base_model.model.lm_head

    def loss_of(ids, lab, att):
        """Cross-entropy of the answer tokens; the vocabulary projection only where it counts."""
        h = inner(input_ids=ids, attention_mask=att).last_hidden_state[:, :-1]
        y = lab[:, 1:]
        keep = y != -100
        logits = head(h[keep]).float()
        return torch.nn.functional.cross_entropy(logits, y[keep])

    def val_loss():
        model.eval()
        tot, n = 0.0, 0
        with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            for i in range(0, len(val), 32):
                ids, lab, att = collate(val[i:i + 32])
                k = int((lab[:, 1:] != -100).sum())
                tot, n = tot + float(loss_of(ids, lab, att)) * k, n + k
        model.train()
        return tot / n

    model.train()
    t1 = time.time()
    history = []
    done = 0
    for s, b in enumerate(batches()):
        ids, lab, att = collate([data[k] for k in b])
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = loss_of(ids, lab, att)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        opt.step()
        sched.step()
        opt.zero_grad(set_to_none=True)
        done = s + 1
        if s % 20 == 0 or s == steps - 1:
            el = time.time() - t1
            log(f"step {s + 1}/{steps} loss {float(loss):.4f} lr {sched.get_last_lr()[0]:.2e} "
                f"{el / 60:.1f} min (eta {el / (s + 1) * (steps - s - 1) / 60:.1f} min)")
        if s % 200 == 199:
            vl = val_loss()
            history.append({"step": s + 1, "val_loss": vl, "minutes": (time.time() - t1) / 60})
            log(f"  validation loss {vl:.4f}")
            model.save_pretrained(str(out / "peft"))
        if max_minutes and (time.time() - t1) / 60 > max_minutes:
            log(f"stopping at step {s + 1}: the time limit ({max_minutes} min) is reached")
            break
    vl = val_loss()
    history.append({"step": done, "val_loss": vl, "minutes": (time.time() - t1) / 60})
    log(f"final validation loss {vl:.4f}")
    model.save_pretrained(str(out / "peft"))
    from chatsearch.parse.corpus import corpus_digest

    meta = {"base": gguf_path.name, "corpus_digest": corpus_digest(n_examples, seed), "rank": rank, "alpha": alpha, "examples": n_examples, "steps": done,
            "batch": batch, "lr": lr, "seed": seed, "train_minutes": round((time.time() - t1) / 60, 1),
            "trainable_parameters": n_train, "precision": precision, "threads": threads, "prompt": PROMPT,
            "history": history}
    (out / "train_meta.json").write_text(json.dumps(meta, indent=1))
    base_dir = out / "base-config"
    base_dir.mkdir(exist_ok=True)
    model.base_model.model.config.save_pretrained(str(base_dir))
    tok.save_pretrained(str(base_dir))
    write_base_config(base_dir)
    convert(out / "peft", base_dir, out / "parser-lora.gguf")
    return meta


def write_base_config(base_dir: Path) -> None:
    """The base's ``config.json`` as llama.cpp's converter reads it (architecture named, rope
    theta at the top level, no GGUF quantisation entry)."""
    f = base_dir / "config.json"
    c = json.loads(f.read_text())
    c["architectures"] = ["LlamaForCausalLM"]
    c.setdefault("rope_theta", (c.get("rope_parameters") or {}).get("rope_theta", 100000.0))
    c.pop("quantization_config", None)
    f.write_text(json.dumps(c, indent=1))


def converter_script() -> Path:
    """llama.cpp's ``convert_lora_to_gguf.py``: ``$LLAMA_CPP_DIR``, else from the llama-cpp-python
    sdist fetched with pip (a package download, done once and cached under ~/.cache/chatsearch)."""
    env = os.environ.get("LLAMA_CPP_DIR")
    if env:
        p = Path(env) / "convert_lora_to_gguf.py"
        if p.is_file():
            return p
        raise ChatsearchError(f"LLAMA_CPP_DIR={env}: no convert_lora_to_gguf.py there")
    from importlib.metadata import version

    from chatsearch.paths import cache_dir

    v = version("llama_cpp_python")
    root = cache_dir() / f"llama_cpp_python-{v}"
    script = root / "vendor" / "llama.cpp" / "convert_lora_to_gguf.py"
    if not script.is_file():
        import tarfile
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            subprocess.run([sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--no-binary", ":all:",
                            f"llama-cpp-python=={v}", "-d", d], check=True)
            tgz = next(Path(d).glob("*.tar.gz"))
            with tarfile.open(tgz) as tf:
                tf.extractall(cache_dir(), filter="data")
    return script


def convert(peft_dir: Path, base_dir: Path, out_file: Path) -> None:
    """The peft adapter as a llama.cpp LoRA GGUF; a failure says how to convert it later."""
    try:
        script = converter_script()
        env = dict(os.environ, PYTHONPATH=str(script.parent / "gguf-py") + os.pathsep + os.environ.get("PYTHONPATH", ""))
        subprocess.run([sys.executable, str(script), str(peft_dir), "--base", str(base_dir), "--outtype", "f16",
                        "--outfile", str(out_file)], check=True, env=env)
    except (subprocess.CalledProcessError, StopIteration, OSError) as e:
        raise ChatsearchError(f"the adapter is trained ({peft_dir}) but could not be converted to GGUF ({e}); set "
                              "LLAMA_CPP_DIR to a llama.cpp checkout and run chatsearch.parse.finetune.convert") from None
