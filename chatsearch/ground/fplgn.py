"""FP-LGN and C-LGN as ``Grounder`` s, and their weight files (safetensors + metadata).

The backbone runs once per (map, landmark) and its pyramid is cached; for a grid, every cell
is pooled in batches once per (map, landmark, grid) into the relation-independent half of the
head's first layer, also cached; each relation then costs only the rest of the head.

With ``views`` > 1 the grounder averages the network's logits over that many dihedral views of
the window (``DIHEDRAL_VIEWS``: the map turned and mirrored about the landmark, the relation
relabelled to match), the test-time counterpart of training's augmentation; each view has its
own cached pyramid and grid embedding, so a relation costs ``views`` heads.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from chatsearch.cache import MapLRU
from chatsearch.errors import ChatsearchError
from chatsearch.ground.base import GrounderUnavailable, clip
from chatsearch.ground.lgn import LGN, LGNConfig, build_lgn
from chatsearch.ground.dihedral import dihedral_points, dihedral_relation_index, dihedral_window
from chatsearch.ground.window import landmark_window, lgn_input, to_window_px
from chatsearch.paths import models_dir
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.types import Grid, Map

WEIGHTS = {"fplgn": "fplgn.safetensors", "clgn": "clgn.safetensors"}
MIN_MAP_M = 40.0
BATCH = 8192
#: (quarter turns, mirror) of the test-time views, in the order ``views`` takes them: 2 views
#: are the map and its half turn, 4 the four quarter turns, 8 the whole dihedral group
DIHEDRAL_VIEWS = ((0, False), (2, False), (1, False), (3, False), (0, True), (2, True), (1, True), (3, True))
#: the grounder's default number of views (chosen on the stage-3 validation regions; model card)
DEFAULT_VIEWS = 4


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
    """A trained FP-LGN or C-LGN as a grounder (CPU, eval mode, no gradients), averaging its
    logits over ``views`` dihedral views (1: the map as it is)."""

    CACHE_PYRAMIDS = 64
    CACHE_GRIDS = 8

    def __init__(self, net: LGN, meta: dict | None = None, threads: int | None = None, views: int = DEFAULT_VIEWS):
        if views not in (1, 2, 4, 8):
            raise ValueError(f"views must be 1, 2, 4 or 8, not {views}")
        self.net, self.meta = net, meta or {}
        self.name = net.cfg.arch
        self.views = DIHEDRAL_VIEWS[:views]

        self._rel = [dihedral_relation_index(k, mi) for k, mi in self.views]
        self.path: Path | None = None
        # per landmark: the feature pyramids (about 5 MB each with 4 views) and the full-grid head
        # inputs (about 80 MB each with 4 views on a 200 m map at 1 m cells)
        self._pyramid_cache = MapLRU(self.CACHE_PYRAMIDS)
        self._grid_cache = MapLRU(self.CACHE_GRIDS)
        if threads:
            torch.set_num_threads(threads)

    @classmethod
    def load(cls, arch: str = "fplgn", path: str | Path | None = None, views: int = DEFAULT_VIEWS) -> "LGNGrounder":
        path = Path(path) if path else models_dir() / WEIGHTS[arch]
        net, meta = load_weights(path, arch)
        g = cls(net, meta, views=views)
        g.path = path
        return g

    def fingerprint(self) -> dict:
        """What changes this grounder's answers: its weights and the views it averages."""
        from chatsearch.registry import file_digest

        return {"weights": file_digest(self.path) if self.path else f"in-memory {id(self.net)}",
                "views": len(self.views)}

    def _check(self, m: Map) -> None:
        if min(m.width, m.height) < MIN_MAP_M:
            raise MapTooSmall(f"map {m.name!r} is {m.width:.0f} m x {m.height:.0f} m, too small for {self.name} "
                              f"(trained on ~200 m regions; needs at least {MIN_MAP_M:.0f} m a side); "
                              "use --grounder expert")

    @torch.no_grad()
    def _pyramids(self, m: Map, landmark: str):
        """(window, [pyramid per view]) of the landmark, cached on the map."""
        b = m.building(landmark)

        def make():
            self._check(m)
            grid = landmark_window(m, b.id, self.net.cfg)
            x = lgn_input(m, b.id, self.net.cfg, grid)
            none = np.zeros((0, 2), np.float32)
            return grid, [self.net.features(torch.from_numpy(dihedral_window(x, none, k, mi)[0])[None])
                          for k, mi in self.views]

        return self._pyramid_cache.get(m, b.id, make)

    @torch.no_grad()
    def _map_pre(self, m: Map, landmark: str, x: np.ndarray, y: np.ndarray) -> list[torch.Tensor]:
        """Per view, the relation-independent head input of each point, [N, H]."""
        window, feats = self._pyramids(m, landmark)
        q0 = to_window_px(window, x, y).astype(np.float32)
        out = []
        for (k, mi), f in zip(self.views, feats):
            q = torch.from_numpy(dihedral_points(q0, k, mi, self.net.cfg.window_px))
            parts = [self.net.map_embedding(f, torch.zeros(len(q[j:j + BATCH])), q[j:j + BATCH])
                     for j in range(0, len(q), BATCH)]
            out.append(torch.cat(parts) if parts else torch.zeros((0, self.net.cfg.head_hidden)))
        return out

    @torch.no_grad()
    def _head(self, pre: list[torch.Tensor], relation: str) -> np.ndarray:
        r = RELATIONS.index(relation)
        logits = 0.0
        for p, rel_map in zip(pre, self._rel):
            rel = torch.full((len(p),), int(rel_map[r]))
            logits = logits + torch.cat([self.net.head(p[k:k + BATCH], rel[k:k + BATCH])
                                         for k in range(0, len(p), BATCH)] or [torch.zeros(0)])
        return clip(torch.sigmoid(logits / len(pre)).double().numpy())

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        b = m.building(obs.landmark)

        def make():
            X, Y = grid.centers()
            return self._map_pre(m, b.id, X.ravel(), Y.ravel())

        return self._head(self._grid_cache.get(m, (b.id, grid), make), obs.relation).reshape(grid.shape)

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        return self._head(self._map_pre(m, landmark, np.asarray(x, float), np.asarray(y, float)), relation)


def make_fplgn(path: str | None = None, views: int = DEFAULT_VIEWS) -> LGNGrounder:
    return LGNGrounder.load("fplgn", path, views)


def make_fplgn_stage3only(path: str | None = None, views: int = DEFAULT_VIEWS) -> LGNGrounder:
    """The ablation: FP-LGN trained on stage 3 alone (no curriculum)."""
    try:
        g = LGNGrounder.load("fplgn", path or models_dir() / "fplgn_stage3only.safetensors", views)
    except GrounderUnavailable as e:
        raise GrounderUnavailable(str(e).replace("`chatsearch train --arch fplgn`", "`chatsearch train --arch fplgn "
                                                 "--stage 3 --name fplgn_stage3only`")) from None
    g.name = "fplgn_stage3only"
    return g


def make_clgn(path: str | None = None, views: int = DEFAULT_VIEWS) -> LGNGrounder:
    return LGNGrounder.load("clgn", path, views)
