"""FP-LGN and C-LGN as ``Grounder`` s, and their weight files (safetensors + metadata).

The backbone runs once per (map, landmark), over every view at once (a batch), and its pyramid
is cached with the query-independent part of the map encoder's first layer (``_Encoder``: the
landmark context, and on C-LGN's coarse 3 x 3 level the projection of every cell); for a grid,
every cell is embedded in batches once per (map, landmark, grid) into the relation-independent
half of the head's first layer, also cached; each relation then costs only the rest of the head.
``likelihood_many`` scores points with a relation each on one landmark (the evaluation's way):
one embedding per distinct point, one head per distinct (point, relation).

With ``views`` > 1 the grounder averages the network's logits over that many dihedral views of
the window (``DIHEDRAL_VIEWS``: the map turned and mirrored about the landmark, the relation
relabelled to match), the test-time counterpart of training's augmentation; each view has its
own pyramid (one batch item) and grid embedding, so a relation costs ``views`` heads.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

# torch's OpenMP threads wait passively for work unless the environment says otherwise: spinning
# threads fight a busy machine for its cores (on two busy cores a spinning pair made Table I and
# C-LGN's first call ten times slower). Read once, when torch is first imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
import torch  # noqa: E402
from torchvision.ops import roi_align  # noqa: E402

from chatsearch.cache import MapLRU
from chatsearch.errors import ChatsearchError, Interrupted, KindNotSupported
from chatsearch.ground.base import WEIGHT_FILES, GrounderUnavailable, building_for, clip
from chatsearch.ground.expert import expert_logits, log_odds
from chatsearch.ground.lgn import LGN, LGNConfig, RoIPooler, build_lgn
from chatsearch.ground.semantics import check_relation, relations_for
from chatsearch.ground.dihedral import dihedral_points, dihedral_relation_index, dihedral_window
from chatsearch.ground.window import anchor_of, landmark_window, lgn_input, street_anchors, to_window_px
from chatsearch.paths import models_dir
from chatsearch.vocab import RELATIONS, Observation
from chatsearch.world.types import LANDMARK_KINDS, Grid, Map

WEIGHTS = {k: WEIGHT_FILES[k] for k in ("fplgn", "clgn")}
MIN_MAP_M = 40.0
#: points per map-embedding batch, rows per head batch: large enough that the threads wake
#: seldom, small enough that the transient buffers (a few MB) are reused rather than mapped
#: and faulted in afresh each time (65536: a third more page faults, no faster)
BATCH = 8192
HEAD_BATCH = 8192
#: (quarter turns, mirror) of the test-time views, in the order ``views`` takes them: 2 views
#: are the map and its half turn, 4 the four quarter turns, 8 the whole dihedral group
DIHEDRAL_VIEWS = ((0, False), (2, False), (1, False), (3, False), (0, True), (2, True), (1, True), (3, True))
#: the grounder's default number of views (chosen on the stage-3 validation regions; model card)
DEFAULT_VIEWS = 4
_REL_INDEX = {r: i for i, r in enumerate(RELATIONS)}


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


def _cell_weights(q: np.ndarray, half: float, scale: float, H: int, W: int, out: np.ndarray | None = None) -> np.ndarray:
    """float32 [H * W * 4, N]: the weight of each cell of an H x W feature map in each of the
    2 x 2 bins of ``roi_align(..., output_size=2, spatial_scale=scale, sampling_ratio=1,
    aligned=True)`` over the square box of half-side ``half`` (window px) around each query
    (``q`` [2, N]: px, py), row ``cell * 4 + bin`` (cell = row * W + col, bin = bin_row * 2 +
    bin_col); written into ``out`` when given. What roi_align returns for a one-hot map per cell
    (transposed), computed directly and bit for bit the same: the same float32 operations on the
    box, one bilinear sample per bin, a sample off the map zero, clamped at the last row and
    column. Queries along the last axis, so that every operation runs over all of them."""
    f = np.float32
    q = np.asarray(q, f)
    start = (q - f(half)) * f(scale) - f(0.5)
    size = ((q + f(half)) * f(scale) - f(0.5) - start) / f(2)
    factors = []
    for axis, n in ((1, H), (0, W)):  # rows from y, then columns from x
        t = np.stack([start[axis] + f(p) * size[axis] + f(0.5) * size[axis] for p in (0, 1)])  # [bin, N]
        inside = ~((t < -1.0) | (t > n))
        t[t <= 0] = 0
        low = t.astype(np.int32)
        last = low >= n - 1
        low[last] = n - 1
        t[last] = low[last]
        frac = t - low.astype(f)
        cells = np.arange(n)[:, None, None]
        w = ((cells == low) * (f(1) - frac) + (cells == low + 1) * frac) * inside  # [cell, bin, N]
        factors.append(w.astype(f))
    wy, wx = factors
    a = out.reshape(H, W, 2, 2, -1) if out is not None else np.empty((H, W, 2, 2, q.shape[1]), f)
    np.multiply(wy[:, None, :, None], wx[None, :, None, :], out=a)  # [row, col, bin_row, bin_col, N]
    return a.reshape(H * W * 4, -1)


class _Landmark:
    """What ``LGNGrounder`` keeps per (map, landmark): the window, the backbone's pyramid of
    every view in one batch (``[V, C_l, H_l, W_l]`` per level, view ``v`` at batch index ``v``)
    and the query-independent parts of the map encoder's first layer (``_Encoder``)."""

    __slots__ = ("window", "feats", "proj", "cells")

    def __init__(self, window: Grid, feats, prepared=None):
        self.window, self.feats = window, feats
        self.proj, self.cells = prepared or (None, None)


class _Encoder:
    """``LGN.map_embedding`` with the map encoder's first layer rearranged so that what does not
    depend on the query is computed once per landmark and view: ``W [pooled; context; offset;
    sample] + b`` = ``[pooled; offset; sample; 1] [W_q; W_c context + b]``, one matrix product
    per view and batch of queries. On a coarse level (fewer cells than channels: C-LGN's
    3 x 3 x 512) the pooled block goes through the cells instead: roi_align is linear in the
    feature map, so ``W_p pooled(q) = sum_cell a_cell(q) (W_p F_cell)``, with ``a_cell(q)``
    roi_align's own sampling weights (``_cell_weights``) and ``W_p F_cell`` computed once per
    view; a C-LGN query then costs 144 inputs instead of 16411. The same function as
    ``LGN.map_embedding`` up to float32 rounding (a few 1e-7 in probability). ``ok`` is False
    for a network laid out otherwise; the grounder then calls ``map_embedding`` as it is."""

    def __init__(self, net: LGN):
        self.net, cfg = net, net.cfg
        self.ok = False
        enc, pooler = net.map_encoder, net.pooler
        if not (isinstance(enc, torch.nn.Sequential) and len(enc) > 0 and isinstance(enc[0], torch.nn.Linear)
                and type(pooler).forward is RoIPooler.forward and hasattr(net.backbone, "channels")
                and all(getattr(type(net), f) is getattr(LGN, f) for f in ("map_embedding", "context", "query_sample"))):
            return  # laid out otherwise than LGN.map_embedding: not taken apart
        C, pairs = net.backbone.channels, pooler.pairs()
        n_pool = len(pairs) * C * 4
        n_ctx = C * cfg.context_bins ** 2 if cfg.context_box_m else 0
        n_qs = cfg.in_channels if cfg.query_sample else 0
        if enc[0].weight.shape[1] != n_pool + n_ctx + 2 + n_qs:
            return
        self.C, self.pairs, self.first, self.rest = C, pairs, enc[0], enc[1:]
        self.n_pool, self.n_ctx, self.n_qs = n_pool, n_ctx, n_qs
        self.ok = True

    def prepare(self, feats) -> tuple[torch.Tensor, tuple[bool, ...]]:
        """(per view the weights of the query inputs and, last, the constant row ``W_c context
        + b``: [V, K + 1, H1]; per pooled pair whether it goes through the cells)."""
        net, C = self.net, self.C
        W, bias = self.first.weight.detach(), self.first.bias.detach()
        levels = [v for k, v in feats.items() if k != "input"]
        V = levels[0].shape[0]
        const = bias.expand(V, -1)
        if self.n_ctx:
            const = net.context(feats) @ W[:, self.n_pool:self.n_pool + self.n_ctx].T + bias
        blocks, cells = [], []
        for j, (k, _side) in enumerate(self.pairs):
            w = W[:, j * C * 4:(j + 1) * C * 4]  # [H1, C * 4], column c * 4 + bin
            F = levels[k]
            n = F.shape[2] * F.shape[3]
            if n < C:  # G[v, s * 4 + b, h] = sum_c F[v, c, s] w[h, c * 4 + b]
                wc = w.reshape(-1, C, 4).permute(1, 2, 0).reshape(C, -1)  # [C, 4 * H1], column b * H1 + h
                blocks.append((F.flatten(2).transpose(1, 2) @ wc).reshape(V, n * 4, -1))
            else:
                blocks.append(w.T.expand(V, -1, -1))
            cells.append(n < C)
        o = self.n_pool + self.n_ctx
        blocks.append(W[:, o:o + 2 + self.n_qs].T.expand(V, -1, -1))  # offset, then the query sample
        blocks.append(const[:, None, :])  # times a row of ones: the constant inside the product
        return torch.cat(blocks, 1).contiguous(), tuple(cells)

    def __call__(self, lm: "_Landmark", v: int, q: torch.Tensor, out: torch.Tensor) -> None:
        """The head's relation-independent input of the queries ``q`` [n, 2] of view ``v``,
        written into ``out`` [n, H]."""
        net, pooler, feats = self.net, self.net.pooler, lm.feats
        levels = [f for k, f in feats.items() if k != "input"]
        b = torch.zeros((len(q), 1), dtype=q.dtype)
        qt = np.ascontiguousarray(q.numpy().T)
        x = torch.empty((lm.proj.shape[1], len(q)))  # the first layer's input and a row of ones, transposed
        o = 0
        for (k, side), cell in zip(self.pairs, lm.cells):
            h, F, scale = side / 2, levels[k], 1.0 / pooler.strides[k]
            rows = F.shape[1] * 4 if not cell else F.shape[2] * F.shape[3] * 4
            if cell and pooler.sr == 1:
                _cell_weights(qt, h, scale, *F.shape[2:], out=x[o:o + rows].numpy())
            else:
                if cell:  # roi_align's weight of each cell in each bin: roi_align of a one-hot map per cell
                    H, W = F.shape[2:]
                    F = torch.eye(H * W, dtype=q.dtype).reshape(1, H * W, H, W)
                else:
                    F = F[v:v + 1]
                boxes = torch.cat([b, q - h, q + h], dim=1)
                x[o:o + rows] = roi_align(F, boxes, output_size=2, spatial_scale=scale, sampling_ratio=pooler.sr,
                                          aligned=True).flatten(1).T
            o += rows
        x[o:o + 2] = ((q - net.cfg.window_px / 2.0) * (net.cfg.cell_m / 100.0)).T  # as in LGN.map_embedding
        o += 2
        if self.n_qs:
            boxes = torch.cat([b, q - 0.5, q + 0.5], dim=1)
            x[o:o + self.n_qs] = roi_align(feats["input"][v:v + 1], boxes, output_size=1, spatial_scale=1.0,
                                           sampling_ratio=2, aligned=True).flatten(1).T
            o += self.n_qs
        x[o] = 1.0
        h = torch.mm(x.T, lm.proj[v])
        z = self.rest(h)
        last = net.head_map
        if type(last) is torch.nn.Linear and last.bias is not None:
            torch.addmm(last.bias, z, last.weight.T, out=out)
        else:
            out.copy_(last(z))


class LGNGrounder:
    """A trained FP-LGN or C-LGN as a grounder (CPU, eval mode, no gradients), averaging its
    logits over ``views`` dihedral views (1: the map as it is)."""

    #: the kinds of landmark it grounds: those its weights were trained on (``meta["kinds"]``;
    #: weights without the entry know buildings only); another kind raises ``KindNotSupported``
    kinds: tuple[str, ...] = ("building",)
    CACHE_PYRAMIDS = 16
    CACHE_GRIDS = 2
    #: bytes of finished likelihood grids kept (one per landmark and relation, float32: within a
    #: few 1e-8 of the float64 computed): on a 200 m map at 1 m cells 2.2 MB a landmark with all
    #: 14 relations; 128 MB holds 59 landmarks
    CACHE_LIKELIHOOD_BYTES = 128 * 2 ** 20

    def __init__(self, net: LGN, meta: dict | None = None, threads: int | None = None, views: int = DEFAULT_VIEWS):
        if views not in (1, 2, 4, 8):
            raise ValueError(f"views must be 1, 2, 4 or 8, not {views}")
        self.net, self.meta = net, meta or {}
        self.name = net.cfg.arch
        self.kinds = tuple(self.meta.get("kinds", ("building",)))
        self.views = DIHEDRAL_VIEWS[:views]

        self._prior = None
        if net.cfg.expert_prior:  # the expert it was trained with rides in its metadata
            from chatsearch.ground.expert import ExpertGrounder

            try:
                self._prior = ExpertGrounder.from_dict(self.meta["expert"])
            except (KeyError, TypeError, ValueError):
                raise GrounderUnavailable(f"{self.name} weights with the expert prior but without the expert's "
                                          "parameters in their metadata; retrain them") from None
        self._rel = [dihedral_relation_index(k, mi) for k, mi in self.views]
        self._rel_t = [torch.from_numpy(r) for r in self._rel]
        self._encoder = _Encoder(net)
        self.path: Path | None = None
        # per landmark: the feature pyramids (about 5 MB each with 4 views), the full-grid head
        # inputs (about 80 MB each with 4 views on a 200 m map at 1 m cells) and, per landmark
        # and relation, the finished likelihood grid (160 kB there)
        self._pyramid_cache = MapLRU(self.CACHE_PYRAMIDS)
        self._grid_cache = MapLRU(self.CACHE_GRIDS)
        self._lik_cache = MapLRU(1 << 20, max_bytes=self.CACHE_LIKELIHOOD_BYTES)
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

    def _landmark(self, m: Map, name: str, relation: str | None = None):
        """The landmark ``name`` names on ``m`` (a building only, unless the weights know other
        kinds: ``KindNotSupported``); with ``relation``, ``RelationNotApplicable`` where it means
        nothing for that landmark."""
        if self.kinds == ("building",):
            lm = building_for(self.name, m, name)
        else:
            lm = m.landmark(name)
            if lm.kind not in self.kinds:
                raise KindNotSupported(self.name, name, lm.kind, lm.id)
        if relation is not None and lm.kind != "building":
            check_relation(relation, m, lm)
        return lm

    @torch.no_grad()
    def _pyramids(self, m: Map, landmark: str, anchor: int | None = None) -> _Landmark:
        """The landmark's window (or its ``anchor`` th along a followed street,
        ``window.street_anchors``), the pyramid of every view (one backbone pass over the views
        as a batch) and the query-independent encoder parts; cached per (map, landmark, window)."""
        b = self._landmark(m, landmark)

        def make():
            self._check(m)
            centre = None if anchor is None else street_anchors(m, b.id, self.net.cfg)[anchor]
            grid = landmark_window(m, b.id, self.net.cfg, centre)
            x = lgn_input(m, b.id, self.net.cfg, grid, centre)
            none = np.zeros((0, 2), np.float32)
            batch = np.stack([dihedral_window(x, none, k, mi)[0] for k, mi in self.views])
            feats = self.net.features(torch.from_numpy(batch))
            return _Landmark(grid, feats, self._encoder.prepare(feats) if self._encoder.ok else None)

        return self._pyramid_cache.get(m, b.id if anchor is None else (b.id, anchor), make)

    @torch.no_grad()
    def _map_pre(self, m: Map, landmark: str, x: np.ndarray, y: np.ndarray, should_stop=None) -> torch.Tensor:
        """Per view, the relation-independent head input of each point, [V, N, H], ``BATCH``
        points at a time, each point in its window (``window.anchor_of``); ``should_stop()``
        true between batches raises ``Interrupted``."""
        which = anchor_of(m, self._landmark(m, landmark).id, self.net.cfg, x, y)
        if which is None:
            return self._window_pre(self._pyramids(m, landmark), x, y, should_stop, landmark)
        out = torch.empty((len(self.views), len(x), self.net.cfg.head_hidden))
        for a in np.unique(which):
            i = np.flatnonzero(which == a)
            out[:, torch.from_numpy(i)] = self._window_pre(self._pyramids(m, landmark, int(a)), x[i], y[i], should_stop,
                                                           landmark)
        return out

    def _window_pre(self, lm: _Landmark, x: np.ndarray, y: np.ndarray, should_stop, landmark: str) -> torch.Tensor:
        """``_map_pre`` of points all seen in the one window ``lm``."""
        q0 = to_window_px(lm.window, x, y).astype(np.float32)
        out = torch.empty((len(self.views), len(q0), self.net.cfg.head_hidden))
        for v, (k, mi) in enumerate(self.views):
            q = torch.from_numpy(dihedral_points(q0, k, mi, self.net.cfg.window_px))
            for j in range(0, len(q), BATCH):
                if should_stop is not None and should_stop():
                    raise Interrupted(f"grounding {landmark} was interrupted")
                qj = q[j:j + BATCH]
                if self._encoder.ok:
                    self._encoder(lm, v, qj, out[v, j:j + BATCH])
                else:
                    out[v, j:j + BATCH] = self.net.map_embedding(lm.feats, torch.full((len(qj),), v), qj)
        return out

    def _relation_rows(self) -> torch.Tensor:
        """[14, H]: the relation half of the head's first layer for each relation (``LGN.head``
        computes it per point; it depends on the relation alone)."""
        net = self.net
        return net.head_rel(net.rel_encoder(torch.eye(len(RELATIONS))))

    def _mixed(self, logits: torch.Tensor, r: torch.Tensor, prior) -> np.ndarray:
        """The probability of the view-averaged ``logits`` [N] (relation indices ``r`` [N]):
        with the expert prior, mixed with the expert's logits (``prior`` = (kind, logits [N]),
        ``LGN.mix``)."""
        if self._prior is not None:
            kind, e = prior
            logits = self.net.mix(logits, r, torch.full_like(r, LANDMARK_KINDS.index(kind)), torch.from_numpy(e))
        return clip(torch.sigmoid(logits).double().numpy())

    def _prior_logits(self, m: Map, landmark: str, relations, x, y):
        """(kind, the expert's logit at each point for its relation) for ``_mixed``; None
        without the expert prior."""
        if self._prior is None:
            return None
        return m.landmark(landmark).kind, expert_logits(self._prior, m, landmark, relations, x, y)

    @torch.no_grad()
    def _logits(self, pre: torch.Tensor, r: torch.Tensor, prior=None) -> np.ndarray:
        """The view-averaged probability at each point of ``pre`` [V, N, H] for the relation
        indices ``r`` [N] (into ``RELATIONS``): ``LGN.head`` with its relation half computed
        once per relation, every view in one pass, ``HEAD_BATCH`` rows (view, point) at a time;
        the views' logits summed in view order, then averaged (and mixed: ``_mixed``)."""
        V, N, H = pre.shape
        rel = self._relation_rows()
        idx = torch.stack([t[r] for t in self._rel_t]) if N else torch.zeros((V, 0), dtype=torch.long)
        logits = torch.zeros(N)
        step = max(1, HEAD_BATCH // V)
        for j in range(0, N, step):
            h = torch.relu_(pre[:, j:j + step] + rel[idx[:, j:j + step]])
            lv = self.net.head_rest(h.reshape(-1, H)).view(V, -1)
            s = lv[0]
            for v in range(1, V):
                s = s + lv[v]
            logits[j:j + step] = s
        return self._mixed(logits / V, r, prior)

    @torch.no_grad()
    def _head(self, pre: torch.Tensor, relation: str, prior=None) -> np.ndarray:
        """``_logits`` for one relation at every point: each view adds its (relabelled)
        relation's row to all of its points."""
        r = RELATIONS.index(relation)
        rel = self._relation_rows()
        logits = None
        for v, p in enumerate(pre):
            row = rel[int(self._rel[v][r])]
            lv = torch.cat([self.net.head_rest(torch.relu_(p[k:k + HEAD_BATCH] + row)).squeeze(1)
                            for k in range(0, len(p), HEAD_BATCH)] or [torch.zeros(0)])
            logits = lv if logits is None else logits + lv
        return self._mixed(logits / len(pre), torch.full((len(logits),), r), prior)

    def _grid_pre(self, m: Map, landmark: str, grid: Grid, should_stop=None) -> torch.Tensor:
        """``_map_pre`` at every cell centre of ``grid`` (cached: the costly first call)."""
        def make():
            X, Y = grid.centers()
            return self._map_pre(m, landmark, X.ravel(), Y.ravel(), should_stop)

        return self._grid_cache.get(m, (landmark, grid), make)

    def likelihood(self, obs: Observation, m: Map, grid: Grid) -> np.ndarray:
        b = self._landmark(m, obs.landmark, obs.relation)

        def make():
            prior = None
            if self._prior is not None:
                p = self._prior.likelihood(Observation("target", obs.relation, b.id), m, grid).ravel()
                prior = b.kind, log_odds(p)
            return self._head(self._grid_pre(m, b.id, grid), obs.relation, prior).reshape(grid.shape).astype(np.float32)

        return self._lik_cache.get(m, (b.id, grid, obs.relation), make).astype(np.float64)

    def learn(self, m: Map, grid: Grid, landmark: str, should_stop=None) -> None:
        """Compute and keep ``landmark``'s likelihood for every relation on ``grid`` (one pass of
        the map encoder, then the head per relation), so that each later ``likelihood`` about it
        is a cache lookup. ``should_stop()`` true between batches stops it (``Interrupted``),
        keeping what is finished."""
        b = self._landmark(m, landmark)
        self._grid_pre(m, b.id, grid, should_stop)
        for r in relations_for(m, b):
            if should_stop is not None and should_stop():
                raise Interrupted(f"grounding {landmark} was interrupted")
            self.likelihood(Observation("target", r, b.id), m, grid)

    def holds(self, m: Map, grid: Grid, landmark: str) -> bool:
        """Whether every relation's likelihood about ``landmark`` on ``grid`` is kept."""
        b = self._landmark(m, landmark)
        return all((m, (b.id, grid, r)) in self._lik_cache for r in relations_for(m, b))

    def capacity(self, grid: Grid) -> int:
        """How many landmarks' likelihoods (every relation) the cache keeps on ``grid``."""
        return max(1, self.CACHE_LIKELIHOOD_BYTES // (len(RELATIONS) * 4 * grid.shape[0] * grid.shape[1]))

    def likelihood_at(self, relation, landmark, m, x, y) -> np.ndarray:
        self._landmark(m, landmark, relation)
        x, y = np.asarray(x, float), np.asarray(y, float)
        prior = self._prior_logits(m, landmark, [relation] * len(x), x, y)
        return self._head(self._map_pre(m, landmark, x, y), relation, prior)

    def likelihood_many(self, relations, landmark: str, m: Map, x, y) -> np.ndarray:
        """float64 (N,): ``likelihood_at`` of point ``i`` for ``relations[i]`` (a name per point),
        all on one landmark: the map embedding runs once per distinct point, the head once per
        distinct (point, relation)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        if len(x) == 0:
            return np.zeros(0)
        xy, inv = np.unique(np.stack([x, y], 1), axis=0, return_inverse=True)
        try:
            r = np.array([_REL_INDEX[str(s)] for s in np.asarray(relations)], np.int64)
        except KeyError as e:
            raise ValueError(f"{e.args[0]!r} is not a relation (one of {', '.join(RELATIONS)})") from None
        pr, back = np.unique(np.stack([inv.ravel(), r], 1), axis=0, return_inverse=True)
        pre = self._map_pre(m, landmark, xy[:, 0], xy[:, 1])
        prior = self._prior_logits(m, landmark, [RELATIONS[k] for k in pr[:, 1]], xy[pr[:, 0], 0], xy[pr[:, 0], 1])
        p = self._logits(pre[:, torch.from_numpy(pr[:, 0])], torch.from_numpy(pr[:, 1]), prior)
        return p[back.ravel()]


def make_fplgn(path: str | None = None, views: int = DEFAULT_VIEWS) -> LGNGrounder:
    return LGNGrounder.load("fplgn", path, views)


def make_fplgn_stage3only(path: str | None = None, views: int = DEFAULT_VIEWS) -> LGNGrounder:
    """The ablation: FP-LGN trained on stage 3 alone (no curriculum)."""
    try:
        g = LGNGrounder.load("fplgn", path or models_dir() / WEIGHT_FILES["fplgn_stage3only"], views)
    except GrounderUnavailable as e:
        raise GrounderUnavailable(str(e).replace("`chatsearch train --arch fplgn`", "`chatsearch train --arch fplgn "
                                                 "--stage 3 --name fplgn_stage3only`")) from None
    g.name = "fplgn_stage3only"
    return g


def make_clgn(path: str | None = None, views: int = DEFAULT_VIEWS) -> LGNGrounder:
    return LGNGrounder.load("clgn", path, views)
