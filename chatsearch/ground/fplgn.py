"""FP-LGN and C-LGN as ``Grounder`` s, and their weight files (safetensors + metadata).

The backbone runs once per (map, landmark) and its pyramid is cached; for a grid, every cell
is pooled in batches once per (map, landmark, grid) into the relation-independent half of the
head's first layer, also cached; each relation then costs only the rest of the head.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from chatsearch.errors import ChatsearchError
from chatsearch.ground.base import GrounderUnavailable, clip, register
from chatsearch.ground.lgn import LGN, LGNConfig, build_lgn
from chatsearch.ground.window import landmark_window, lgn_input, to_window_px
from chatsearch.paths import models_dir
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.types import Grid, Map

WEIGHTS = {"fplgn": "fplgn.safetensors", "clgn": "clgn.safetensors"}
MIN_MAP_M = 40.0
BATCH = 8192


class MapTooSmall(ChatsearchError):
    pass


def save_weights(net: LGN, path: Path, meta: dict, half: bool = False) -> Path:
    """safetensors file with ``meta`` (config, seed, data hash, command ...) as JSON metadata."""
    from safetensors.torch import save_file

    state = {k: (v.half() if half and v.is_floating_point() else v).contiguous().cpu() for k, v in net.state_dict().items()}
    md = {"chatsearch": json.dumps({**meta, "config": net.cfg.to_dict(), "dtype": "float16" if half else "float32"})}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    save_file(state, str(tmp), metadata=md)
    tmp.chmod(0o644)
    tmp.replace(path)
    return path


def load_weights(path: Path, arch: str | None = None) -> tuple[LGN, dict]:
    """The network in ``path`` and its metadata; raises ``GrounderUnavailable`` saying which file
    is wrong and how to regenerate it."""
    from safetensors import safe_open

    path = Path(path)
    redo = f"regenerate it with `chatsearch train --arch {arch or 'fplgn'}`"
    if not path.is_file():
        raise GrounderUnavailable(f"{path}: no weights file; {redo}")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = json.loads((f.metadata() or {})["chatsearch"])
            state = {k: f.get_tensor(k) for k in f.keys()}
    except Exception as e:  # safetensors raises several types for a damaged file
        raise GrounderUnavailable(f"{path}: corrupt weights file ({type(e).__name__}); {redo}") from None
    cfg = LGNConfig.from_dict(meta["config"])
    if arch and cfg.arch != arch:
        raise GrounderUnavailable(f"{path}: holds {cfg.arch} weights, not {arch}; {redo}")
    net = build_lgn(cfg)
    state = {k: v.float() if v.is_floating_point() else v for k, v in state.items()}
    try:
        net.load_state_dict(state)
    except RuntimeError:
        raise GrounderUnavailable(f"{path}: weights do not fit the {cfg.arch} architecture of this version; {redo}") from None
    net.eval()
    return net, meta


class LGNGrounder:
    """A trained FP-LGN or C-LGN as a grounder (CPU, eval mode, no gradients)."""

    def __init__(self, net: LGN, meta: dict | None = None, threads: int | None = None):
        self.net, self.meta = net, meta or {}
        self.name = net.cfg.arch
        if threads:
            torch.set_num_threads(threads)

    @classmethod
    def load(cls, arch: str = "fplgn", path: str | Path | None = None) -> "LGNGrounder":
        net, meta = load_weights(Path(path) if path else models_dir() / WEIGHTS[arch], arch)
        return cls(net, meta)

    def _check(self, m: Map) -> None:
        if min(m.width, m.height) < MIN_MAP_M:
            raise MapTooSmall(f"map {m.name!r} is {m.width:.0f} m x {m.height:.0f} m, too small for {self.name} "
                              f"(trained on ~200 m regions; needs at least {MIN_MAP_M:.0f} m a side); "
                              "use --grounder expert")

    @torch.no_grad()
    def _pyramid(self, m: Map, landmark: str):
        b = m.building(landmark)
        key = ("lgn-pyramid", self.name, id(self.net), b.id)
        if key not in m._cache:
            self._check(m)
            grid = landmark_window(m, b.id, self.net.cfg)
            x = torch.from_numpy(lgn_input(m, b.id, self.net.cfg, grid))[None]
            m._cache[key] = (grid, self.net.features(x))
        return m._cache[key]

    @torch.no_grad()
    def _map_pre(self, m: Map, landmark: str, x: np.ndarray, y: np.ndarray) -> torch.Tensor:
        window, feats = self._pyramid(m, landmark)
        q = torch.from_numpy(to_window_px(window, x, y).astype(np.float32))
        out = []
        for k in range(0, len(q), BATCH):
            qb = q[k:k + BATCH]
            out.append(self.net.map_embedding(feats, torch.zeros(len(qb)), qb))
        return torch.cat(out) if out else torch.zeros((0, self.net.cfg.head_hidden))

    @torch.no_grad()
    def _head(self, pre: torch.Tensor, relation: str) -> np.ndarray:
        rel = torch.full((len(pre),), RELATIONS.index(relation))
        out = [torch.sigmoid(self.net.head(pre[k:k + BATCH], rel[k:k + BATCH])) for k in range(0, len(pre), BATCH)]
        return clip(torch.cat(out).double().numpy())

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        b = m.building(obs.landmark)
        key = ("lgn-grid", self.name, id(self.net), b.id, grid)
        if key not in m._cache:
            X, Y = grid.centers()
            m._cache[key] = self._map_pre(m, b.id, X.ravel(), Y.ravel())
        return self._head(m._cache[key], obs.relation).reshape(grid.shape)

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        return self._head(self._map_pre(m, landmark, np.asarray(x, float), np.asarray(y, float)), relation)


@register("fplgn")
def _fplgn(path: str | None = None, **_):
    return LGNGrounder.load("fplgn", path)


@register("fplgn_stage3only")
def _fplgn_s3(path: str | None = None, **_):
    """The ablation: FP-LGN trained on stage 3 alone (no curriculum)."""
    try:
        g = LGNGrounder.load("fplgn", path or models_dir() / "fplgn_stage3only.safetensors")
    except GrounderUnavailable as e:
        raise GrounderUnavailable(str(e).replace("`chatsearch train --arch fplgn`", "`chatsearch train --arch fplgn "
                                                 "--stage 3 --name fplgn_stage3only`")) from None
    g.name = "fplgn_stage3only"
    return g


@register("clgn")
def _clgn(path: str | None = None, **_):
    return LGNGrounder.load("clgn", path)
