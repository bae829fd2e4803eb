"""Curriculum training of FP-LGN / C-LGN (stage 1 -> 2 -> 3), as a generator of progress events.

Loss: the NLL of the yes/no labels, i.e. binary cross-entropy of the predicted probability,
weighted by the number of judgements behind each point (soft targets ``pos / n``). Adam,
StepLR (step 10, factor 0.6), early stopping on the validation NLL (patience 20); each stage
starts from the previous one's best weights; stages 1-3 step every 2 images. Validation: the
last 10 % of procedural maps (stages 1-2); three of the 21 training regions (stage 3). Every
stage's training images get a random dihedral augmentation (flip + quarter turns, compass
relations relabelled), drawn per image and epoch (``dihedral_image``); validation images never.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Iterator

import numpy as np
import torch

from chatsearch.errors import ChatsearchError
from chatsearch.ground.dihedral import dihedral_map, dihedral_relation, dihedral_relation_index, dihedral_window
from chatsearch.lab.data import CrowdData, DataPaths, PointSet, load_crowd_csv, resolve_map
from chatsearch.ground.expert import expert_logits
from chatsearch.ground.lgn import LGN, LGNConfig, build_lgn
from chatsearch.ground.window import anchor_of, landmark_window, lgn_input, street_anchors, to_window_px
from chatsearch.vocab import RELATIONS
from chatsearch.world.types import LANDMARK_KINDS

REL_INDEX = {r: i for i, r in enumerate(RELATIONS)}


@dataclass
class Image:
    """One network input and the labelled queries on it."""

    raster: np.ndarray   # float16 [C, S, S] (``lgn_input``)
    q: np.ndarray        # float32 [n, 2] window px
    rel: np.ndarray      # int64 [n]
    pos: np.ndarray      # float32 [n]
    n: np.ndarray        # float32 [n]
    kind: int = 0        # index into LANDMARK_KINDS
    prior: np.ndarray | None = None  # float32 [n]: the expert's logit (``expert_prior`` networks)


def images_from(points: PointSet, cfg: LGNConfig, keep_maps: set[int] | None = None,
                dihedral: tuple[int, bool] = (0, False), expert=None) -> list[Image]:
    """Group a ``PointSet`` by (map, landmark) into rasterised images. ``dihedral`` rasterises
    the turned map itself: training turns images with the cheaper ``dihedral_image``, and this
    slow path is the reference the tests hold it to. With ``cfg.expert_prior`` each image also
    carries ``expert`` 's logits at its points (``expert_logits``, on the map as it is)."""
    if cfg.expert_prior and expert is None:
        raise ValueError("an expert_prior network's images need the expert (images_from(..., expert=...))")
    out = []
    names, code = np.unique(points.landmark.astype(str), return_inverse=True)
    rank = np.empty(len(names), np.int64)  # buildings by number first (the order of older data), then the rest by id
    rank[sorted(range(len(names)), key=lambda i: _landmark_order(str(names[i])))] = np.arange(len(names))
    key = points.map_idx.astype(np.int64) * len(names) + rank[code.ravel()]
    by_rank = names[np.argsort(rank)]
    for k in np.unique(key):
        mi, lm = int(k // len(names)), str(by_rank[k % len(names)])
        if keep_maps is not None and mi not in keep_maps:
            continue
        idx = np.flatnonzero(key == k)
        m = resolve_map(points.maps[mi])
        x, y = points.x[idx].astype(float), points.y[idx].astype(float)
        rels = [RELATIONS[r] for r in points.relation[idx]]
        kind = LANDMARK_KINDS.index(m.landmark(lm).kind)
        prior = expert_logits(expert, m, lm, rels, x, y) if cfg.expert_prior else None
        anchors, which = street_anchors(m, lm, cfg), anchor_of(m, lm, cfg, x, y)
        rot, mirror = dihedral
        if rot or mirror:
            m, tf = dihedral_map(m, rot, mirror)
            x, y = tf(x, y)
            rels = [dihedral_relation(r, rot, mirror) for r in rels]
            if anchors is not None:
                anchors = np.stack(tf(anchors[:, 0], anchors[:, 1]), 1)
        rel_idx = np.array([REL_INDEX[r] for r in rels], np.int64)
        pos, n = points.pos[idx].astype(np.float32), points.n[idx].astype(np.float32)
        # one image per window: the landmark's, or (a street followed) each stretch's with its points
        for a in ([None] if anchors is None else np.unique(which)):
            sel = slice(None) if a is None else which == a
            anchor = None if a is None else anchors[a]
            grid = landmark_window(m, lm, cfg, anchor)
            out.append(Image(lgn_input(m, lm, cfg, grid, anchor).astype(np.float16),
                             to_window_px(grid, x[sel], y[sel]).astype(np.float32), rel_idx[sel], pos[sel], n[sel], kind,
                             None if prior is None else prior[sel]))
    return out


def _landmark_order(name: str) -> tuple:
    kind, _, num = name.partition(" ")
    return (0, int(num), "") if kind == "building" and num.isdigit() else (1, 0, name)


#: the relation index each relation index becomes under (quarter turns k, mirror)
_REL_MAP = {(k, mi): dihedral_relation_index(k, mi) for k in range(4) for mi in (False, True)}


def dihedral_image(img: Image, k: int, mirror: bool) -> Image:
    """``img`` as it would be rasterised from the map mirrored (x -> -x, first) and turned ``k``
    quarter turns counter-clockwise (``dihedral.dihedral_map``), without rasterising again
    (``dihedral.dihedral_window``), with its compass labels relabelled."""
    r, q = dihedral_window(img.raster, img.q, k, mirror)
    return Image(r, q, _REL_MAP[(k % 4, bool(mirror))][img.rel], img.pos, img.n, img.kind, img.prior)


def collate(batch: list[Image], device) -> tuple:
    maps = torch.from_numpy(np.stack([b.raster for b in batch])).float()
    bi = torch.from_numpy(np.concatenate([np.full(len(b.q), k) for k, b in enumerate(batch)]))
    q = torch.from_numpy(np.concatenate([b.q for b in batch]))
    rel = torch.from_numpy(np.concatenate([b.rel for b in batch]))
    pos = torch.from_numpy(np.concatenate([b.pos for b in batch]))
    n = torch.from_numpy(np.concatenate([b.n for b in batch]))
    kind = torch.from_numpy(np.concatenate([np.full(len(b.q), b.kind) for b in batch]))
    prior = (torch.from_numpy(np.concatenate([b.prior for b in batch])) if all(b.prior is not None for b in batch)
             else torch.zeros(len(q)))
    return tuple(t.to(device) for t in (maps, bi, q, rel, pos, n, kind, prior))


def batch_nll(net: LGN, batch, device) -> tuple[torch.Tensor, float]:
    """(sum of per-judgement NLL, number of judgements)."""
    maps, bi, q, rel, pos, n, kind, prior = collate(batch, device)
    if net.cfg.expert_prior and any(b.prior is None for b in batch):
        raise ValueError("an expert_prior network needs images with the expert's logits")
    logits = net(maps, bi, q, rel, prior, kind)
    target = pos / n
    loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, target, weight=n, reduction="sum")
    return loss, float(n.sum())


@torch.no_grad()
def evaluate_images(net: LGN, images: list[Image], device, batch_images: int) -> float:
    """Mean per-judgement NLL. (Soft-target BCE counts the entropy of the pooled labels too, so
    it is exactly the per-judgement NLL.)"""
    net.eval()
    tot, cnt = 0.0, 0.0
    for k in range(0, len(images), batch_images):
        loss, n = batch_nll(net, images[k:k + batch_images], device)
        tot += float(loss); cnt += n
    return tot / max(cnt, 1.0)


def fit_prior_mix(net: LGN, images: list[Image], device, batch_images: int) -> float:
    """Set an ``expert_prior`` network's mix (``LGN.prior_mix``) to the maximum-likelihood weight
    pairs for its head's logits as they are, on ``images`` (the network itself unchanged):
    where weights trained without the prior start, so that training begins from the best
    combination of the two instead of the head alone. Returns the training NLL it reaches."""
    net.eval()
    parts = []
    with torch.no_grad():
        for k in range(0, len(images), batch_images):
            maps, bi, q, rel, pos, n, kind, prior = collate(images[k:k + batch_images], device)
            parts.append((net.head(net.map_embedding(net.features(maps), bi, q), rel), rel, kind, prior, pos, n))
    logits, rel, kind, prior, pos, n = (torch.cat(t) for t in zip(*parts))
    target = pos / n
    opt = torch.optim.LBFGS([net.prior_mix], max_iter=200, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = torch.nn.functional.binary_cross_entropy_with_logits(net.mix(logits, rel, kind, prior), target,
                                                                    weight=n, reduction="sum") / n.sum()
        loss.backward()
        return loss

    opt.step(closure)
    final = float(closure().detach())
    net.prior_mix.grad = None
    return final


@dataclass
class StageConfig:
    epochs: int
    lr: float
    patience: int = 20
    step: int = 10
    gamma: float = 0.6
    batch_images: int | None = None  # images per optimiser step (default: TrainConfig.batch_images)


@dataclass
class TrainConfig:
    arch: str = "fplgn"
    stages: tuple[int, ...] = (1, 2, 3)
    stage: dict = field(default_factory=lambda: {1: StageConfig(16, 1e-3, batch_images=2),
                                                  2: StageConfig(10, 1e-3, batch_images=2),
                                                  3: StageConfig(60, 5e-5, batch_images=2)})
    batch_images: int = 8
    seed: int = 0
    device: str = "cpu"
    val_regions: int = 3
    augment: tuple[int, ...] = (1, 2, 3)  # stages whose training images get a random dihedral turn
    max_images: int | None = None   # cap per stage (tests)
    threads: int | None = None
    crowd: str | None = None  # stage 3's judgements: a crowd CSV (default: the simulated training crowd)
    kinds: bool = False  # stages 1-2 also on the synthetic data about streets, intersections and places
    follow_m: float = 0.0  # > 0: streets seen in windows along them (``LGNConfig.follow_m``)
    expert: dict | None = None  # expert_prior networks: the expert's parameters (``ExpertGrounder.to_dict``)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["expert"] = d["expert"] is not None  # the parameters themselves ride in the weights' own "expert" entry
        d["stage"] = {str(k): asdict(v) if not isinstance(v, dict) else v for k, v in self.stage.items()}
        return d


def stage_data(stage: int, paths: DataPaths, lcfg: LGNConfig, tcfg: TrainConfig, crowd: CrowdData | None = None):
    """(training images or a per-epoch image factory, validation images) for one stage; stage 3
    uses ``crowd`` when given (``tcfg.crowd`` already read), else reads ``tcfg.crowd`` or the
    simulated training crowd."""
    rng = np.random.default_rng([tcfg.seed, stage])
    expert = None
    if lcfg.expert_prior:
        from chatsearch.ground.expert import ExpertGrounder

        if tcfg.expert is None:
            raise ChatsearchError("an expert_prior network trains with the expert's parameters (TrainConfig.expert)")
        expert = ExpertGrounder.from_dict(tcfg.expert)
    if stage in (1, 2):
        files = [paths.stage1 if stage == 1 else paths.stage2]
        if tcfg.kinds:  # each file's last 10 % of maps (towns) validates
            files.append(paths.kinds_stage1 if stage == 1 else paths.kinds_stage2)
        train, val = [], []
        for f in files:
            ps = PointSet.load(f)
            n_maps = len(ps.maps)
            n_val = max(1, n_maps // 10)
            train += images_from(ps, lcfg, set(range(n_maps - n_val)), expert=expert)
            val += images_from(ps, lcfg, set(range(n_maps - n_val, n_maps)), expert=expert)
        if tcfg.max_images:
            train, val = train[:tcfg.max_images], val[:max(2, tcfg.max_images // 4)]
        return (lambda epoch: train), val
    crowd = crowd if crowd is not None else load_crowd_csv(tcfg.crowd or paths.crowd_train)
    ps = PointSet.from_crowd(crowd)
    regions = list(ps.maps)
    if len(regions) < 2:
        raise ChatsearchError(f"{tcfg.crowd or paths.crowd_train}: stage 3 needs judgements on at least 2 regions "
                              f"(its validation split is by region); this file has {len(regions)}")
    val_idx = set(rng.choice(len(regions), size=min(tcfg.val_regions, len(regions) - 1), replace=False).tolist())
    tr_idx = set(range(len(regions))) - val_idx
    val = images_from(ps, lcfg, val_idx, expert=expert)
    train = images_from(ps, lcfg, tr_idx, expert=expert)
    if tcfg.max_images:
        train, val = train[:tcfg.max_images], val[:max(2, tcfg.max_images // 4)]
    return (lambda epoch: train), val


def train(paths: DataPaths, tcfg: TrainConfig, lcfg: LGNConfig | None = None,
          init_state: dict | None = None, crowd: CrowdData | None = None) -> Iterator[dict]:
    """Train through ``tcfg.stages``; yields events:

    ``{"event": "stage", "stage", "train_images", "val_images"}``,
    ``{"event": "mix", "stage", "train_nll"}`` (an ``expert_prior`` network from weights without
    the prior: its mix fitted to them on the stage's training images, ``fit_prior_mix``),
    ``{"event": "batch", "stage", "epoch", "done", "total"}``,
    ``{"event": "epoch", "stage", "epoch", "train_nll", "val_nll", "best", "lr"}``,
    ``{"event": "checkpoint", "stage", "epoch", "val_nll", "model", "history"}`` (a new best),
    ``{"event": "done", "model": LGN, "history": [...], "wall_s"}``."""
    lcfg = lcfg or LGNConfig(arch=tcfg.arch, expert_prior=tcfg.expert is not None, follow_m=tcfg.follow_m)
    torch.manual_seed(tcfg.seed)
    np.random.seed(tcfg.seed)
    if tcfg.threads:
        torch.set_num_threads(tcfg.threads)
    device = torch.device(tcfg.device)
    net = build_lgn(lcfg).to(device)
    fit_mix = False
    if init_state:
        if lcfg.expert_prior and "prior_mix" not in init_state:  # weights trained without the prior: its mix
            init_state = {**init_state, "prior_mix": net.prior_mix.detach().clone()}  # fitted first (fit_prior_mix)
            fit_mix = True
        net.load_state_dict(init_state)
    history = []
    t0 = time.perf_counter()
    for stage in tcfg.stages:
        sc = tcfg.stage[stage]
        get_train, val = stage_data(stage, paths, lcfg, tcfg, crowd)
        first = get_train(0)
        yield {"event": "stage", "stage": stage, "train_images": len(first), "val_images": len(val)}
        if fit_mix:  # on the training images (fitted on the 3 validation regions instead, the pairs scattered
            nll = fit_prior_mix(net, first, device, tcfg.batch_images)  # and the held-out NLL was worse)
            fit_mix = False
            yield {"event": "mix", "stage": stage, "train_nll": nll}
        opt = torch.optim.Adam(net.parameters(), lr=sc.lr)
        sched = torch.optim.lr_scheduler.StepLR(opt, step_size=sc.step, gamma=sc.gamma)
        best, best_state, since = float("inf"), None, 0
        rng = np.random.default_rng([tcfg.seed, 10 + stage])
        for epoch in range(1, sc.epochs + 1):
            imgs = get_train(epoch)
            if stage in tcfg.augment:  # each image in one of its 8 dihedral variants, drawn per epoch
                turns = rng.integers(0, 8, size=len(imgs))
                imgs = [dihedral_image(im, int(t) % 4, bool(t // 4)) for im, t in zip(imgs, turns)]
            order = rng.permutation(len(imgs))
            net.train()
            tot, cnt = 0.0, 0.0
            bs = sc.batch_images or tcfg.batch_images
            nb = (len(imgs) + bs - 1) // bs
            for b in range(nb):
                batch = [imgs[i] for i in order[b * bs:(b + 1) * bs]]
                loss, n = batch_nll(net, batch, device)
                opt.zero_grad()
                (loss / n).backward()
                opt.step()
                tot += float(loss.detach()); cnt += n
                yield {"event": "batch", "stage": stage, "epoch": epoch, "done": b + 1, "total": nb}
            sched.step()
            v = evaluate_images(net, val, device, tcfg.batch_images)
            improved = v < best - 1e-5
            if improved:
                best, since = v, 0
                best_state = {k: t.detach().clone() for k, t in net.state_dict().items()}
            else:
                since += 1
            rec = {"event": "epoch", "stage": stage, "epoch": epoch, "train_nll": tot / max(cnt, 1), "val_nll": v,
                   "best": best, "lr": opt.param_groups[0]["lr"], "wall_s": time.perf_counter() - t0}
            history.append({k: rec[k] for k in ("stage", "epoch", "train_nll", "val_nll", "lr", "wall_s")})
            yield rec
            if improved:
                yield {"event": "checkpoint", "stage": stage, "epoch": epoch, "val_nll": v, "model": net,
                       "history": list(history)}
            if since >= sc.patience:
                break
        if best_state is not None:
            net.load_state_dict(best_state)
    yield {"event": "done", "model": net, "history": history, "wall_s": time.perf_counter() - t0}
