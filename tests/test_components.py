"""The real components the install must bring: llama.cpp with the shipped GGUF, torch and
torchvision on the CPU. No fakes here."""

import numpy as np
import pytest

from chatsearch.parse.gguf import ModelNotFound, default_gguf, resolve_gguf
from chatsearch.world.raster import rasterize
from chatsearch.world.regions import load_map
from chatsearch.world.types import Grid


def test_default_gguf_found_on_disk():
    p = default_gguf()
    assert p.name == "SmolLM2-135M-Instruct.Q4_1.gguf" and p.stat().st_size > 50_000_000
    assert resolve_gguf() == p


def test_resolve_gguf_errors(tmp_path, monkeypatch):
    with pytest.raises(ModelNotFound, match="no such file"):
        resolve_gguf(tmp_path / "missing.gguf")
    fake = tmp_path / "x.gguf"
    fake.write_bytes(b"NOPE" + b"\0" * 16)
    with pytest.raises(ModelNotFound, match="not a GGUF file"):
        resolve_gguf(fake)
    monkeypatch.setenv("CHATSEARCH_LLM", str(tmp_path / "env.gguf"))
    with pytest.raises(ModelNotFound, match="CHATSEARCH_LLM"):
        resolve_gguf()


@pytest.mark.llm
def test_llama_cpp_decodes_under_a_grammar():
    from llama_cpp import Llama, LlamaGrammar

    llm = Llama(model_path=str(default_gguf()), n_ctx=256, n_threads=2, seed=0, verbose=False)
    grammar = LlamaGrammar.from_string('root ::= "yes" | "no"', verbose=False)
    out = llm("Is the sky blue? Answer yes or no:", grammar=grammar, max_tokens=4, temperature=0.0)
    assert out["choices"][0]["text"].strip() in {"yes", "no"}


@pytest.mark.torch
def test_torchvision_fpn_and_roi_align_on_a_real_map():
    import torch
    from torchvision.ops import FeaturePyramidNetwork, roi_align

    torch.manual_seed(0)
    m = load_map()
    x = torch.from_numpy(rasterize(m, "building 1", Grid.for_map(m, 2.0)))[None]  # [1, 4, 100, 100]
    c1 = torch.nn.Conv2d(4, 8, 3, stride=2, padding=1)(x)
    c2 = torch.nn.Conv2d(8, 16, 3, stride=2, padding=1)(c1)
    fpn = FeaturePyramidNetwork([8, 16], 12)
    feats = fpn({"c1": c1, "c2": c2})
    assert feats["c1"].shape == (1, 12, 50, 50) and feats["c2"].shape == (1, 12, 25, 25)
    boxes = torch.tensor([[0.0, 10.0, 10.0, 20.0, 20.0]])
    pooled = roi_align(feats["c1"], boxes, output_size=(3, 3), spatial_scale=0.5, aligned=True)
    assert pooled.shape == (1, 12, 3, 3) and torch.isfinite(pooled).all()
    assert np.isfinite(x.numpy()).all()
