"""FP-LGN and C-LGN: likelihood grounding networks (torch). Tensors in, tensors out.

Frames. A network sees a square *window* of ``WINDOW_PX`` x ``WINDOW_PX`` cells of
``WINDOW_CELL_M`` metres centred on the reference landmark's centroid (so every input is
landmark-centred), rasterised into the four channels of ``chatsearch.world.raster``
(``[reference, other buildings, entrances, roads]``, row 0 = south), four distance channels
(``distance_channels``: signed distance to the reference outline, distance to other buildings,
entrances and roads), so that the pooled features carry metric geometry, and, by default, two
reference channels (``reference_channels``: distance to the landmark's *own* entrances and to
its front road), which say which entrances and which street belong to the landmark, and four
pose channels (``pose_channels``: each cell's coordinates along and across the landmark's
entrance side and street side), which say which way it faces. A query location is
given in window pixel coordinates ``(px, py)`` = ((x - x0) / cell, (y - y0) / cell), the
window's south-west corner ``(x0, y0)`` being pixel (0, 0) (row index = py).

Parts (assembled by ``build_lgn`` from pieces passed in):

- **backbone**: map ``[B, C, S, S]`` -> feature maps ``{name: [B, C_l, S/s_l, S/s_l]}``;
  FP-LGN: four conv stages (strides 1, 2, 4, 8) feeding torchvision's
  ``FeaturePyramidNetwork``; C-LGN: torchvision ``resnet34`` (conv1 takes the input channels), its last
  stage only (stride 32).
- **pooler**: torchvision ``roi_align`` of a square box around each query on every level
  (box side ``ROI_BOXES_M[l]`` metres), 2 x 2 bins (the average pooling of the paper's 4 x 4
  ROI output in one step), flattened -> ``[N, L * C * 4]``.
- **map encoder**: dense layers over the pooled features, a query-independent *landmark
  context* (4 x 4 roi_align bins of a 96 m box around the landmark on the coarsest level: where
  its streets and entrances are) and the query's offset from the landmark centroid
  (metres / 100) -> ``[N, E]``.
- **relation encoder**: one-hot relation ``[N, 14]`` -> dense -> ``[N, R]``.
- **interaction head**: the two embeddings concatenated -> dense -> sigmoid ``[N]``.
- **expert prior** (``expert_prior``, off by default): before the sigmoid, the head's logit
  ``z`` becomes ``a z + b e``, ``e`` the fitted expert's logit at the query
  (``chatsearch.ground.expert``) and ``(a, b)`` a learnt pair per kind of landmark and group of
  relations (``PRIOR_GROUPS``: the four compass relations share one), so that the network
  learns what the expert's fields miss rather than the fields themselves.

The first head layer is split (``W [m; r] = W_m m + W_r r``) so a grounder can cache the
relation-independent half per (map, landmark, grid): identical maths, a fraction of the cost.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torchvision.ops import FeaturePyramidNetwork, roi_align

from chatsearch.vocab import RELATIONS
from chatsearch.world.types import LANDMARK_KINDS

WINDOW_PX = 96
WINDOW_CELL_M = 2.0
#: the expert prior's groups of relations: the four compass relations share their weights (a
#: dihedral turn of the window turns one into another), every other relation has its own
PRIOR_GROUPS = tuple(dict.fromkeys("compass" if r in ("north of", "south of", "east of", "west of") else r
                                   for r in RELATIONS))
PRIOR_GROUP = torch.tensor([PRIOR_GROUPS.index("compass" if r in ("north of", "south of", "east of", "west of")
                                               else r) for r in RELATIONS])


@dataclass(frozen=True)
class LGNConfig:
    arch: str = "fplgn"               # "fplgn" or "clgn"
    in_channels: int = 25             # 4 map + 4 distance + 2 reference + 4 pose + 5 facing + 6 compass (19, 14, 10, 8, 4: fewer)
    window_px: int = WINDOW_PX
    cell_m: float = WINDOW_CELL_M
    widths: tuple[int, ...] = (16, 32, 48, 64)   # FP-LGN conv stages
    fpn_channels: int = 24
    roi_boxes_m: tuple[float, ...] = (6.0, 16.0, 48.0, 128.0)
    context_box_m: float = 96.0       # a query-independent box around the landmark (0: none)
    context_bins: int = 4
    map_embed: int = 128
    rel_embed: int = 32
    head_hidden: int = 128
    sampling_ratio: int = 1
    query_sample: bool = True         # the input channels sampled at the query go to the map encoder too
    expert_prior: bool = False        # the logit mixes the head's with the expert's (``LGN.mix``)
    follow_m: float = 0.0             # > 0: a street is seen in windows along it, one per stretch this long

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "LGNConfig":
        d = dict(d)
        d.setdefault("query_sample", False)  # files written before the option existed
        d.setdefault("expert_prior", False)
        d.setdefault("follow_m", 0.0)
        for k in ("widths", "roi_boxes_m"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)


def _conv(cin, cout, stride=1):
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class FPNBackbone(nn.Module):
    """Four conv stages (strides 1, 2, 4, 8) + torchvision FPN. [B, 4, S, S] -> OrderedDict of
    [B, fpn_channels, S/s, S/s] for s in (1, 2, 4, 8)."""

    def __init__(self, widths=(16, 32, 48, 64), fpn_channels=24, in_ch=4):
        super().__init__()
        stages, cin = [], in_ch
        for k, w in enumerate(widths):
            stages.append(nn.Sequential(_conv(cin, w, 1 if k == 0 else 2), _conv(w, w)))
            cin = w
        self.stages = nn.ModuleList(stages)
        self.fpn = FeaturePyramidNetwork(list(widths), fpn_channels)
        self.strides = tuple(2 ** k for k in range(len(widths)))
        self.channels = fpn_channels

    def forward(self, x: torch.Tensor) -> "OrderedDict[str, torch.Tensor]":
        feats = OrderedDict()
        for k, st in enumerate(self.stages):
            x = st(x)
            feats[f"c{k}"] = x
        return self.fpn(feats)


class ResNetBackbone(nn.Module):
    """torchvision resnet34 (randomly initialised, conv1 over the input channels), last stage only:
    [B, C_in, S, S] -> {"c5": [B, 512, S/32, S/32]}."""

    def __init__(self, in_ch=4):
        super().__init__()
        from torchvision.models import resnet34

        r = resnet34(weights=None)
        r.conv1 = nn.Conv2d(in_ch, 64, 7, 2, 3, bias=False)
        self.body = nn.Sequential(r.conv1, r.bn1, r.relu, r.maxpool, r.layer1, r.layer2, r.layer3, r.layer4)
        self.strides = (32,)
        self.channels = 512

    def forward(self, x):
        return OrderedDict(c5=self.body(x))


class RoIPooler(nn.Module):
    """roi_align of a box of side ``boxes_m[l]`` around each query on level l (the last box
    size serves every remaining level when there are fewer sizes than levels, and every box
    is pooled on a single-level backbone). Output [N, n_boxes * C * 4]."""

    def __init__(self, strides, boxes_m, cell_m, sampling_ratio=1):
        super().__init__()
        self.strides, self.cell_m, self.sr = tuple(strides), cell_m, sampling_ratio
        self.boxes_px = tuple(b / cell_m for b in boxes_m)

    def pairs(self):
        if len(self.strides) == 1:
            return [(0, b) for b in self.boxes_px]
        return [(k, self.boxes_px[min(k, len(self.boxes_px) - 1)]) for k in range(len(self.strides))]

    def forward(self, feats: "OrderedDict[str, torch.Tensor]", batch_idx: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """batch_idx [N] (which image), q [N, 2] query (px, py) in window pixels -> [N, F]."""
        levels = [v for k, v in feats.items() if k != "input"]
        out = []
        b = batch_idx.to(q.dtype)[:, None]
        for k, side in self.pairs():
            h = side / 2
            # roi_align works in (x, y) image coordinates: x = column = px, y = row = py
            boxes = torch.cat([b, q - h, q + h], dim=1)
            out.append(roi_align(levels[k], boxes, output_size=2, spatial_scale=1.0 / self.strides[k],
                                 sampling_ratio=self.sr, aligned=True).flatten(1))
        return torch.cat(out, dim=1)


class LGN(nn.Module):
    """backbone -> pooler -> map encoder; relation encoder; interaction head -> p in (0, 1)."""

    def __init__(self, cfg: LGNConfig, backbone: nn.Module, pooler: RoIPooler, map_encoder: nn.Module,
                 rel_encoder: nn.Module, head_map: nn.Linear, head_rel: nn.Linear, head_rest: nn.Module):
        super().__init__()
        self.cfg = cfg
        self.backbone, self.pooler = backbone, pooler
        self.map_encoder, self.rel_encoder = map_encoder, rel_encoder
        self.head_map, self.head_rel, self.head_rest = head_map, head_rel, head_rest
        if cfg.expert_prior:  # per kind of landmark and group of relations: (head weight, expert weight)
            mix = torch.zeros(len(LANDMARK_KINDS), len(PRIOR_GROUPS), 2)
            mix[..., 0] = 1.0  # starts as the head alone: weights trained without the prior stay what they were
            self.prior_mix = nn.Parameter(mix)

    def mix(self, logits: torch.Tensor, relation: torch.Tensor, kind: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
        """With ``expert_prior``: ``a * logits + b * prior``, (a, b) = ``prior_mix[kind, group of
        relation]``; ``prior`` the expert's logit at each query for the relation as the map names
        it (a compass relation's group is the same in every dihedral view). [N] each."""
        w = self.prior_mix[kind.long(), PRIOR_GROUP.to(relation.device)[relation.long()]]
        return w[:, 0] * logits + w[:, 1] * prior

    def features(self, maps: torch.Tensor):
        """[B, C, S, S] -> pyramid (cacheable per map and landmark); with ``query_sample`` the
        input itself rides along under the key "input"."""
        feats = self.backbone(maps)
        if self.cfg.query_sample:
            feats["input"] = maps
        return feats

    def query_sample(self, feats, batch_idx: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """The input channels at each query: the mean over a one-cell box, [N, C]."""
        b = batch_idx.to(q.dtype)[:, None]
        boxes = torch.cat([b, q - 0.5, q + 0.5], dim=1)
        return roi_align(feats["input"], boxes, output_size=1, spatial_scale=1.0, sampling_ratio=2,
                         aligned=True).flatten(1)

    def context(self, feats) -> torch.Tensor | None:
        """Query-independent landmark context: ``context_bins`` x ``context_bins`` roi_align bins
        of a ``context_box_m`` box at the window centre (the landmark) on the coarsest level, so
        the head knows where the landmark's streets and entrances are. [B, C * bins^2]."""
        if not self.cfg.context_box_m:
            return None
        level = [v for k, v in feats.items() if k != "input"][-1]
        B = level.shape[0]
        c, h = self.cfg.window_px / 2.0, self.cfg.context_box_m / self.cfg.cell_m / 2.0
        boxes = torch.tensor([[float(b), c - h, c - h, c + h, c + h] for b in range(B)], dtype=level.dtype)
        return roi_align(level, boxes, output_size=self.cfg.context_bins,
                         spatial_scale=1.0 / self.pooler.strides[-1], sampling_ratio=2, aligned=True).flatten(1)

    def map_embedding(self, feats, batch_idx: torch.Tensor, q: torch.Tensor, context=None) -> torch.Tensor:
        """Relation-independent per-query pre-activation of the head's first layer, [N, H]."""
        pooled = self.pooler(feats, batch_idx, q)
        centre = self.cfg.window_px / 2.0
        offset = (q - centre) * (self.cfg.cell_m / 100.0)  # metres / 100 from the landmark centroid
        parts = [pooled, offset]
        ctx = self.context(feats) if context is None else context
        if ctx is not None:
            parts.insert(1, ctx[batch_idx.long()])
        if self.cfg.query_sample:
            parts.append(self.query_sample(feats, batch_idx, q))
        return self.head_map(self.map_encoder(torch.cat(parts, dim=1)))

    def head(self, map_pre: torch.Tensor, relation: torch.Tensor) -> torch.Tensor:
        """map_pre [N, H], relation [N] (index into RELATIONS) -> logits [N]."""
        onehot = nn.functional.one_hot(relation.long(), len(RELATIONS)).to(map_pre.dtype)
        h = torch.relu(map_pre + self.head_rel(self.rel_encoder(onehot)))
        return self.head_rest(h).squeeze(1)

    def forward(self, maps, batch_idx, q, relation, prior=None, kind=None) -> torch.Tensor:
        """maps [B, 4, S, S], batch_idx [N], q [N, 2] (window px), relation [N] -> logits [N];
        with ``expert_prior`` also ``prior`` [N] (the expert's logits) and ``kind`` [N] (index
        into ``LANDMARK_KINDS``)."""
        logits = self.head(self.map_embedding(self.features(maps), batch_idx, q), relation)
        if self.cfg.expert_prior:
            if prior is None or kind is None:
                raise ValueError("a network with expert_prior needs the expert's logits and the landmark kinds")
            logits = self.mix(logits, relation, kind, prior)
        return logits


def build_lgn(cfg: LGNConfig = LGNConfig()) -> LGN:
    """Assemble FP-LGN or C-LGN from its parts."""
    if cfg.arch == "fplgn":
        backbone = FPNBackbone(cfg.widths, cfg.fpn_channels, cfg.in_channels)
    elif cfg.arch == "clgn":
        backbone = ResNetBackbone(cfg.in_channels)
    else:
        raise ValueError(f"unknown architecture {cfg.arch!r}; use fplgn or clgn")
    pooler = RoIPooler(backbone.strides, cfg.roi_boxes_m, cfg.cell_m, cfg.sampling_ratio)
    n_in = len(pooler.pairs()) * backbone.channels * 4 + 2
    if cfg.context_box_m:
        n_in += backbone.channels * cfg.context_bins ** 2
    if cfg.query_sample:
        n_in += cfg.in_channels
    map_encoder = nn.Sequential(nn.Linear(n_in, 256), nn.ReLU(inplace=True), nn.Linear(256, cfg.map_embed),
                                nn.ReLU(inplace=True))
    rel_encoder = nn.Sequential(nn.Linear(len(RELATIONS), cfg.rel_embed), nn.ReLU(inplace=True),
                                nn.Linear(cfg.rel_embed, cfg.rel_embed), nn.ReLU(inplace=True))
    head_map = nn.Linear(cfg.map_embed, cfg.head_hidden)
    head_rel = nn.Linear(cfg.rel_embed, cfg.head_hidden, bias=False)
    head_rest = nn.Sequential(nn.Linear(cfg.head_hidden, 64), nn.ReLU(inplace=True), nn.Linear(64, 1))
    return LGN(cfg, backbone, pooler, map_encoder, rel_encoder, head_map, head_rel, head_rest)
