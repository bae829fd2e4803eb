"""Training and evaluation data: the region split, query-point sampling, the simulated crowd
study (stage 3 and the test set), the synthetic curriculum stages 1 and 2 on procedural maps,
dihedral augmentation, and the on-disk cache. Everything is seeded.

- **Stage 1**: hard 0/1 labels from the expert decision boundary (``p > 0.5`` under the
  literature-default expert parameters, *not* fitted to the crowd) on procedural maps.
- **Stage 2**: soft labels: at each point, ``n`` repeated Bernoulli draws from a noisy semantics
  (the expert fields with per-map jittered lengths and sharpness, a per-map front convention and
  hull use) on other procedural maps; stored as (positives, trials). The fields' parameters are
  by default the expert's as fitted on the *training* crowd (``stage2_teacher="fitted"``), so
  stage 2 carries what the crowd's 21 training regions say onto 240 more towns; the literature
  defaults with ``"default"``.
- Stages 1 and 2 also label points around every building of the 21 crowd-*training* regions
  (``train_regions_in_synthetic``, the default; never a test region), so the synthetic stages
  already see the real maps that stage 3 fine-tunes on.
- **Stage 3**: simulated crowd judgements on the real regions, split by region (21 train,
  14 test), in the crowd CSV format of docs/architecture.md.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import shapely
import shapely.affinity

from chatsearch.errors import ChatsearchError, UnknownLandmark
from chatsearch.lab.crowd import Annotator, population, small_concave
from chatsearch.ground.geometry import LandmarkFeatures, features, others_union
from chatsearch.ground.semantics import LENGTH_PARAMS, SOFT_PARAMS, SPECS, default_params, field
from chatsearch.paths import cache_dir
from chatsearch.vocab import RELATIONS
from chatsearch.world.procedural import named_town, procedural_map
from chatsearch.world.regions import list_regions, load_region
from chatsearch.world.types import LANDMARK_KINDS, Map

DATA_VERSION = 2
CSV_COLUMNS = ("region", "landmark", "x", "y", "relation", "worker", "label")
Progress = Callable[[str, int, int], None]


class CrowdFileError(ChatsearchError):
    """A crowd CSV that cannot be used; the message names the row."""


# --- region split -------------------------------------------------------------------------

def crowd_split(seed: int = 0) -> tuple[list[str], list[str]]:
    """(21 training regions, 14 test regions): 21 Helsinki regions (13 train / 8 test) and
    14 Kotka regions (8 / 6), drawn with ``seed`` from the bundled ones. The other bundled
    regions take no part in the crowd study."""
    rng = np.random.default_rng(seed)
    names = list_regions()
    hel = [n for n in names if n.startswith("helsinki-")]
    kot = [n for n in names if n.startswith("kotka-")]
    hel = [hel[i] for i in rng.permutation(len(hel))][:21]
    kot = [kot[i] for i in rng.permutation(len(kot))][:14]
    return sorted(hel[:13] + kot[:8]), sorted(hel[13:] + kot[8:])


# --- sampling -----------------------------------------------------------------------------

def sample_points(m: Map, b, n: int, rng: np.random.Generator, near: float = 0.85,
                  margin: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` query points: with probability ``near`` uniform in the landmark's bounding box
    grown by ``margin`` metres, else uniform over the map; never inside another building (for a
    street, intersection or place: inside any building)."""
    blocked = others_union(m, b)
    x0, y0, x1, y1 = m.bounds
    bx0, by0, bx1, by1 = b.geometry.bounds
    bx0, by0, bx1, by1 = max(x0, bx0 - margin), max(y0, by0 - margin), min(x1, bx1 + margin), min(y1, by1 + margin)
    xs, ys = [], []
    while len(xs) < n:
        k = 2 * (n - len(xs)) + 4
        pick = rng.random(k) < near
        x = np.where(pick, rng.uniform(bx0, bx1, k), rng.uniform(x0, x1, k))
        y = np.where(pick, rng.uniform(by0, by1, k), rng.uniform(y0, y1, k))
        ok = np.ones(k, bool) if blocked is None else ~shapely.contains_xy(blocked, x, y)
        xs += list(x[ok]); ys += list(y[ok])
    return np.round(np.array(xs[:n]), 2), np.round(np.array(ys[:n]), 2)


# --- crowd data ---------------------------------------------------------------------------

@dataclass
class CrowdData:
    """One judgement per row (the crowd CSV of docs/architecture.md): columns as numpy arrays."""

    region: np.ndarray
    landmark: np.ndarray
    x: np.ndarray
    y: np.ndarray
    relation: np.ndarray
    worker: np.ndarray
    label: np.ndarray

    def __len__(self) -> int:
        return len(self.label)

    def groups(self) -> Iterable[tuple[tuple[str, str, str], np.ndarray]]:
        """((region, landmark, relation), row indices), in a stable order."""
        keys = np.char.add(np.char.add(np.char.add(self.region.astype(str), "\x1f"),
                                       np.char.add(self.landmark.astype(str), "\x1f")), self.relation.astype(str))
        uniq, inv = np.unique(keys, return_inverse=True)
        order = np.argsort(inv, kind="stable")
        bounds = np.searchsorted(inv[order], np.arange(len(uniq) + 1))
        for k, key in enumerate(uniq):
            yield tuple(str(key).split("\x1f")), order[bounds[k]:bounds[k + 1]]

    def subset(self, idx) -> "CrowdData":
        return CrowdData(*(getattr(self, c)[idx] for c in CSV_COLUMNS))

    def write_csv(self, path: Path) -> None:
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(CSV_COLUMNS)
            for row in zip(self.region, self.landmark, self.x, self.y, self.relation, self.worker, self.label):
                w.writerow([row[0], row[1], f"{row[2]:.2f}", f"{row[3]:.2f}", row[4], row[5], int(row[6])])
        tmp.replace(path)

    @staticmethod
    def concat(parts: list["CrowdData"]) -> "CrowdData":
        return CrowdData(*(np.concatenate([getattr(p, c) for p in parts]) for c in CSV_COLUMNS))


def load_crowd_csv(path: str | Path, maps: Callable[[str], Map] = load_region) -> CrowdData:
    """Read a crowd CSV (real or simulated) and check every row against its map.

    ``maps`` resolves a region name to its ``Map``. Raises ``CrowdFileError`` naming the row."""
    path = Path(path)
    if not path.is_file():
        raise CrowdFileError(f"{path}: no such file; give a crowd CSV with columns {','.join(CSV_COLUMNS)}")
    cols: dict[str, list] = {c: [] for c in CSV_COLUMNS}
    cache: dict[str, Map] = {}
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = [c for c in CSV_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise CrowdFileError(f"{path}: missing column(s) {', '.join(missing)}; the header must be "
                                 f"{','.join(CSV_COLUMNS)}")
        for line, row in enumerate(reader, start=2):
            where = f"{path}, row {line}"
            region = row["region"]
            if region not in cache:
                try:
                    cache[region] = maps(region)
                except ChatsearchError as e:
                    raise CrowdFileError(f"{where}: {e}") from None
            m = cache[region]
            try:
                lm = m.landmark(row["landmark"]).id
            except UnknownLandmark as e:
                raise CrowdFileError(f"{where}: {e}") from None
            try:
                x, y = float(row["x"]), float(row["y"])
            except (TypeError, ValueError):
                raise CrowdFileError(f"{where}: x and y must be numbers (metres), got {row['x']!r}, {row['y']!r}") from None
            b = m.bounds
            if not (b[0] <= x <= b[2] and b[1] <= y <= b[3]) or not (math.isfinite(x) and math.isfinite(y)):
                raise CrowdFileError(f"{where}: ({x}, {y}) lies outside region {region} "
                                     f"(x in [{b[0]:g}, {b[2]:g}], y in [{b[1]:g}, {b[3]:g}])")
            if row["relation"] not in RELATIONS:
                raise CrowdFileError(f"{where}: unknown relation {row['relation']!r}; use one of: {', '.join(RELATIONS)}")
            if row["label"] not in ("0", "1"):
                raise CrowdFileError(f"{where}: label must be 0 or 1, got {row['label']!r}")
            for c, v in zip(CSV_COLUMNS, (region, lm, x, y, row["relation"], row["worker"], int(row["label"]))):
                cols[c].append(v)
    if not cols["label"]:
        raise CrowdFileError(f"{path}: no judgements (only a header)")
    return CrowdData(*(np.asarray(cols[c], dtype=(np.float64 if c in "xy" else np.int8 if c == "label" else object))
                       for c in CSV_COLUMNS))


CROWD_MODELS = ("a", "b")


def crowd_population(crowd_model: str = "a", n: int = 56, seed: int = 0) -> list:
    """The simulated annotators of crowd ``crowd_model``: "a" (``chatsearch.lab.crowd``, around
    the expert's field families) or "b" (``chatsearch.lab.crowd_b``, other forms from the
    spatial-language literature). Both SIMULATED, not human data."""
    if crowd_model == "a":
        return population(n, seed=seed)
    if crowd_model == "b":
        from chatsearch.lab.crowd_b import population as population_b

        return population_b(n, seed=seed)
    raise ValueError(f"crowd_model must be one of {', '.join(CROWD_MODELS)}, not {crowd_model!r}")


def crowd_oracle(crowd_model: str = "a", n: int = 56, seed: int = 0):
    """The floor on crowd ``crowd_model``'s data: its population's mean probability."""
    if crowd_model == "b":
        from chatsearch.lab.crowd_b import CrowdBOracle

        return CrowdBOracle(crowd_population("b", n, seed))
    from chatsearch.lab.crowd import CrowdOracle

    return CrowdOracle(crowd_population(crowd_model, n, seed))


def _judged(m: Map, region: str, lm, rel: str, x, y, pool, who, rng) -> CrowdData:
    """The judgements of annotators ``who`` [n, reps] (indices into ``pool``) at points (x, y)
    about ``lm`` on ``m`` (region ``region``)."""
    sil = features(m, lm, x, y)
    hull = features(m, lm, x, y, hull=True) if small_concave(lm) else None
    labels = np.zeros_like(who, dtype=np.int8)
    for w in np.unique(who):
        rows, slots = np.nonzero(who == w)
        p = pool[w].probability(rel, sil, hull)[rows]
        labels[rows, slots] = rng.random(len(rows)) < p
    n, reps = who.shape
    return CrowdData(np.full(n * reps, region, object), np.full(n * reps, lm.id, object),
                     np.repeat(x, reps), np.repeat(y, reps), np.full(n * reps, rel, object),
                     np.array([pool[w].worker for w in who.ravel()], object), labels.ravel())


#: the kinds of landmark other than buildings that the simulated crowd judges (``simulate_kinds``)
OTHER_KINDS = ("street", "intersection", "place")


def simulate_kinds(regions: list[str], per_relation: int, kinds: tuple[str, ...] = OTHER_KINDS,
                   workers_per_location: int = 3, annotators: list | None = None, seed: int = 0,
                   progress: Progress | None = None, stage: str = "crowd kinds") -> CrowdData:
    """Simulated judgements about streets, intersections and places (crowd a): for each kind
    and each relation that applies to it (``semantics.relations_for``), ``per_relation``
    locations spread over the regions that have a landmark of that kind taking the relation,
    each judged by ``workers_per_location`` distinct simulated annotators."""
    from chatsearch.ground.semantics import relations_for

    pool = annotators or population(seed=seed)
    parts: list[CrowdData] = []
    maps = {r: load_region(r) for r in regions}
    for ki, kind in enumerate(kinds):
        rng = np.random.default_rng([seed, 100 + LANDMARK_KINDS.index(kind)])
        for rel in RELATIONS:
            offer = {r: [lm for lm in maps[r].landmarks(kind) if rel in relations_for(maps[r], lm)] for r in regions}
            have = [r for r in regions if offer[r]]
            if not have:
                continue
            counts = np.diff(np.linspace(0, per_relation, len(have) + 1).round().astype(int))
            for region, n_loc in zip(have, counts):
                lms = offer[region]
                lm_idx = rng.integers(len(lms), size=n_loc)
                for li in np.unique(lm_idx):
                    n = int((lm_idx == li).sum())
                    x, y = sample_points(maps[region], lms[li], n, rng)
                    who = np.array([rng.choice(len(pool), workers_per_location, replace=False) for _ in range(n)])
                    parts.append(_judged(maps[region], region, lms[li], rel, x, y, pool, who, rng))
        if progress:
            progress(stage, ki + 1, len(kinds))
    return CrowdData.concat(parts)


def simulate_crowd(regions: list[str], per_relation: int, workers_per_location: int = 3,
                   annotators: list[Annotator] | None = None, seed: int = 0,
                   progress: Progress | None = None, stage: str = "crowd", crowd_model: str = "a") -> CrowdData:
    """Simulated judgements about buildings: for each relation ``per_relation`` locations spread
    evenly over ``regions``, each judged by ``workers_per_location`` distinct simulated annotators
    (``annotators``, default crowd ``crowd_model``'s population for ``seed``). The other kinds of
    landmark: ``simulate_kinds``."""
    rng = np.random.default_rng(seed)
    pool = annotators or crowd_population(crowd_model, seed=seed)
    parts: list[CrowdData] = []
    counts = np.diff(np.linspace(0, per_relation, len(regions) + 1).round().astype(int))
    for k, (region, n_loc) in enumerate(zip(regions, counts)):
        m = load_region(region)
        for rel in RELATIONS:
            lm_idx = rng.integers(len(m.buildings), size=n_loc)
            for li in np.unique(lm_idx):
                b = m.buildings[li]
                n = int((lm_idx == li).sum())
                x, y = sample_points(m, b, n, rng)
                who = np.array([rng.choice(len(pool), workers_per_location, replace=False) for _ in range(n)])
                parts.append(_judged(m, region, b, rel, x, y, pool, who, rng))
        if progress:
            progress(stage, k + 1, len(regions))
    return CrowdData.concat(parts)


# --- synthetic stages ---------------------------------------------------------------------

@dataclass
class PointSet:
    """Training points: ``maps[map_idx]`` names the map ("procedural:SEED" or a region),
    ``relation`` indexes ``RELATIONS``; the label is ``pos`` yes out of ``n`` trials."""

    maps: list[str]
    map_idx: np.ndarray
    landmark: np.ndarray  # landmark id ("building 3", "Annankatu", ...), str
    relation: np.ndarray
    x: np.ndarray
    y: np.ndarray
    pos: np.ndarray
    n: np.ndarray
    meta: dict = dc_field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.pos)

    def save(self, path: Path) -> None:
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez_compressed(tmp, maps=np.array(self.maps), map_idx=self.map_idx, landmark=self.landmark,
                            relation=self.relation, x=self.x, y=self.y, pos=self.pos, n=self.n,
                            meta=np.array(json.dumps(self.meta)))
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> "PointSet":
        try:
            z = np.load(path, allow_pickle=False)
            lm = z["landmark"]
            if lm.dtype.kind in "iu":  # saved before other kinds: building numbers
                lm = np.char.add("building ", lm.astype(str))
            return cls([str(s) for s in z["maps"]], z["map_idx"], lm.astype(str), z["relation"], z["x"], z["y"],
                       z["pos"], z["n"], json.loads(str(z["meta"])))
        except (OSError, KeyError, ValueError) as e:
            raise ChatsearchError(f"{path}: corrupt training data ({e}); rebuild with `chatsearch data --force`") from None

    @staticmethod
    def concat(parts: list["PointSet"]) -> "PointSet":
        """One point set holding every part's maps and points (map indices renumbered)."""
        maps, idx = [], []
        for p in parts:
            idx.append(p.map_idx + len(maps))
            maps += list(p.maps)
        cat = lambda c: np.concatenate([getattr(p, c) for p in parts])  # noqa: E731
        return PointSet(maps, np.concatenate(idx).astype(np.int32), cat("landmark").astype(str), cat("relation"),
                        cat("x"), cat("y"), cat("pos"), cat("n"), {"parts": [p.meta for p in parts]})

    @classmethod
    def from_crowd(cls, crowd: CrowdData) -> "PointSet":
        """Judgements of the same (region, landmark, relation, x, y) pooled as (pos, n)."""
        maps = sorted(set(crowd.region))
        midx = {m: i for i, m in enumerate(maps)}
        rel_idx = {r: i for i, r in enumerate(RELATIONS)}
        agg: dict[tuple, list[int]] = {}
        for r, lm, x, y, rel, lab in zip(crowd.region, crowd.landmark, crowd.x, crowd.y, crowd.relation, crowd.label):
            key = (midx[r], str(lm), rel_idx[rel], float(x), float(y))
            a = agg.setdefault(key, [0, 0])
            a[0] += int(lab); a[1] += 1
        keys = list(agg)
        col = lambda i, dt: np.array([k[i] for k in keys], dtype=dt)  # noqa: E731
        return cls(maps, col(0, np.int32), col(1, str), col(2, np.int8), col(3, np.float32), col(4, np.float32),
                   np.array([agg[k][0] for k in keys], np.int16), np.array([agg[k][1] for k in keys], np.int16))


def resolve_map(key: str) -> Map:
    """The map a ``PointSet`` entry names: "procedural:SEED", "named:SEED" (``named_town``) or a region."""
    if key.startswith("procedural:"):
        return procedural_map(int(key.split(":")[1]))
    if key.startswith("named:"):
        return named_town(int(key.split(":")[1]))
    return load_region(key)


def _jittered(params: dict, rng) -> dict:
    out = {}
    for r, p in params.items():
        p = np.array(p, float)
        fam = SPECS[r].family
        scale, sharp = math.exp(rng.normal(0, 0.2)), math.exp(rng.normal(0, 0.3))
        for i in LENGTH_PARAMS[fam]:
            p[i] *= scale
        for i in SOFT_PARAMS[fam]:
            p[i] *= sharp
        out[r] = p
    return out


def synthetic_stage(stage: int, seeds: Iterable[int | str], points_per_relation: int, trials: int = 10,
                    seed: int = 0, progress: Progress | None = None, landmarks_per_map: int = 4,
                    base_params: dict | None = None) -> PointSet:
    """Stage 1 (hard expert labels) or stage 2 (``trials`` Bernoulli draws from a noisy
    semantics) on the maps ``seeds``: procedural maps (an int seed) or bundled regions (a name).
    Per procedural map, ``landmarks_per_map`` landmarks and, for each relation,
    ``points_per_relation`` points spread over them; on a region, every building is a landmark,
    at the same density of points per landmark. The semantics are the expert fields with
    ``base_params`` (default: the literature defaults)."""
    rng = np.random.default_rng([seed, stage])
    base = base_params or default_params()
    seeds = list(seeds)
    cols: dict[str, list] = {k: [] for k in ("map_idx", "landmark", "relation", "x", "y", "pos", "n")}
    for k, s in enumerate(seeds):
        m = procedural_map(s) if isinstance(s, (int, np.integer)) else load_region(s)
        if stage == 2:
            params = _jittered(base, rng)
            mode = "entrance" if rng.random() < 0.5 else "street"
            use_hull = rng.random() < 0.5
        else:
            params, mode, use_hull = base, "entrance", False
        if isinstance(s, str):  # a region: every building, at the procedural maps' density
            chosen = np.arange(len(m.buildings))
            per_rel = max(1, round(points_per_relation * len(chosen) / landmarks_per_map))
        else:
            chosen = rng.choice(len(m.buildings), size=min(landmarks_per_map, len(m.buildings)), replace=False)
            per_rel = points_per_relation
        for ri, rel in enumerate(RELATIONS):
            lm_idx = chosen[rng.integers(len(chosen), size=per_rel)]
            for li in np.unique(lm_idx):
                b = m.buildings[li]
                n = int((lm_idx == li).sum())
                x, y = sample_points(m, b, n, rng)
                f = LandmarkFeatures(m, b, x, y, hull=use_hull and small_concave(b))
                _label(cols, stage, field(rel, f, params[rel], front_mode=mode), trials, rng, k, b.id, ri, x, y)
        if progress:
            progress(f"stage {stage}", k + 1, len(seeds))
    return _point_set([s if isinstance(s, str) else f"procedural:{s}" for s in seeds], cols, {"stage": stage})


def _label(cols: dict, stage: int, p: np.ndarray, trials: int, rng, k: int, landmark: str, ri: int, x, y) -> None:
    """Append points (x, y) about ``landmark`` on map ``k`` for relation index ``ri``, labelled
    from the field's ``p``: stage 1 ``p > 0.5``, stage 2 ``trials`` Bernoulli draws."""
    n = len(p)
    if stage == 1:
        pos, tr = (p > 0.5).astype(np.int16), np.ones(n, np.int16)
    else:
        pos, tr = rng.binomial(trials, p).astype(np.int16), np.full(n, trials, np.int16)
    for c, v in (("map_idx", np.full(n, k)), ("landmark", np.full(n, landmark)), ("relation", np.full(n, ri)),
                 ("x", x), ("y", y), ("pos", pos), ("n", tr)):
        cols[c].append(v)


def _point_set(maps: list[str], cols: dict, meta: dict) -> PointSet:
    cat = {c: np.concatenate(v) for c, v in cols.items()}
    return PointSet(list(maps), cat["map_idx"].astype(np.int32), cat["landmark"].astype(str),
                    cat["relation"].astype(np.int8), cat["x"].astype(np.float32), cat["y"].astype(np.float32),
                    cat["pos"], cat["n"], meta)


def synthetic_kinds(stage: int, maps: list[str], points_per_relation: int, kind_params: dict | None = None,
                    trials: int = 10, seed: int = 0, landmarks_per_map: int = 4,
                    progress: Progress | None = None) -> PointSet:
    """Stages 1 and 2 for streets, intersections and places: on each map of ``maps`` (a
    ``resolve_map`` key: "named:SEED" towns or regions), up to ``landmarks_per_map`` landmarks of
    each kind (every one on a region), and per relation that applies ``points_per_relation``
    points spread over them, labelled as ``synthetic_stage`` labels buildings: stage 1 hard
    labels of the literature-default fields, stage 2 ``trials`` draws from the fields with
    ``kind_params`` (the expert's as fitted per kind, else the defaults) jittered per map."""
    from chatsearch.ground.semantics import relations_for

    rng = np.random.default_rng([seed, stage, 7])
    cols: dict[str, list] = {k: [] for k in ("map_idx", "landmark", "relation", "x", "y", "pos", "n")}
    for k, key in enumerate(maps):
        m = resolve_map(key)
        for kind in OTHER_KINDS:
            params = {r: default_params()[r] for r in RELATIONS}
            if stage == 2:
                params.update((kind_params or {}).get(kind, {}))
                params = _jittered(params, rng)
            lms = list(m.landmarks(kind))
            if not lms:
                continue
            if key.startswith("named:") and len(lms) > landmarks_per_map:
                lms = [lms[i] for i in rng.choice(len(lms), landmarks_per_map, replace=False)]
            per_rel = max(1, round(points_per_relation * len(lms) / landmarks_per_map))
            for ri, rel in enumerate(RELATIONS):
                ok = [lm for lm in lms if rel in relations_for(m, lm)]
                if not ok:
                    continue
                pick = rng.integers(len(ok), size=per_rel)
                for li in np.unique(pick):
                    lm, n = ok[li], int((pick == li).sum())
                    x, y = sample_points(m, lm, n, rng)
                    _label(cols, stage, field(rel, features(m, lm, x, y), params[rel]), trials, rng, k, lm.id, ri, x, y)
        if progress:
            progress(f"kinds stage {stage}", k + 1, len(maps))
    return _point_set(maps, cols, {"stage": stage, "kinds": list(OTHER_KINDS)})


# --- the whole curriculum, cached -----------------------------------------------------------

@dataclass(frozen=True)
class DataConfig:
    seed: int = 0
    stage1_maps: int = 240
    stage2_maps: int = 240
    points_per_relation: int = 24
    landmarks_per_map: int = 4
    stage2_trials: int = 10
    crowd_train_per_relation: int = 2400
    crowd_test_per_relation: int = 2800
    workers_per_location: int = 3
    annotators: int = 56
    #: stage 2's teacher: the expert fields with the parameters fitted by maximum likelihood on the
    #: training crowd ("fitted"; never the test crowd) or with the literature defaults ("default")
    stage2_teacher: str = "fitted"
    #: stages 1-2 also label points around every building of the 21 crowd *training* regions
    #: (the real maps stage 3 fine-tunes on; never a test region), placed before the procedural
    #: towns so that the last 10 % of maps, the stages' validation, stay procedural
    train_regions_in_synthetic: bool = True
    #: which SIMULATED crowd judges the real regions (stage 3, the test set, the fitted teacher):
    #: "a" (chatsearch.lab.crowd, the expert's families with twists) or "b" (chatsearch.lab.crowd_b,
    #: other forms from the spatial-language literature)
    crowd_model: str = "a"

    def digest(self) -> str:
        d = dict(self.__dict__)
        if d["crowd_model"] == "a":  # the digests of data built before the option
            del d["crowd_model"]
        if not d["train_regions_in_synthetic"]:  # the digests of data built before the option existed
            del d["train_regions_in_synthetic"]
        if d["stage2_teacher"] == "default":
            del d["stage2_teacher"]
        blob = json.dumps({**d, "version": DATA_VERSION}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class DataPaths:
    root: Path

    @property
    def stage1(self) -> Path: return self.root / "stage1.npz"
    @property
    def stage2(self) -> Path: return self.root / "stage2.npz"
    @property
    def crowd_train(self) -> Path: return self.root / "crowd_train.csv"
    @property
    def crowd_test(self) -> Path: return self.root / "crowd_test.csv"
    @property
    def meta(self) -> Path: return self.root / "meta.json"
    @property
    def kinds_train(self) -> Path: return self.root / "crowd_kinds_train.csv"
    @property
    def kinds_test(self) -> Path: return self.root / "crowd_kinds_test.csv"
    @property
    def kinds_meta(self) -> Path: return self.root / "kinds_meta.json"
    @property
    def kinds_stage1(self) -> Path: return self.root / "kinds_stage1.npz"
    @property
    def kinds_stage2(self) -> Path: return self.root / "kinds_stage2.npz"


#: judgements per relation and kind of landmark (streets, intersections, places), train and test
KINDS_PER_RELATION = (1200, 1400)
#: named towns (``named_town``) per synthetic stage about streets, intersections and places
KINDS_TOWNS = 120


def build_kinds(paths: DataPaths, cfg: DataConfig = DataConfig(), force: bool = False,
                progress: Progress | None = None) -> DataPaths:
    """The simulated crowd's judgements about streets, intersections and places
    (``simulate_kinds``, crowd a only) on the same region split as the buildings', written beside
    them in ``paths`` (reused unless ``force``)."""
    if cfg.crowd_model != "a":
        raise ChatsearchError("judgements about streets, intersections and places are simulated by crowd a only; "
                              "drop --crowd-model or use --crowd-model a")
    if paths.kinds_meta.exists() and paths.kinds_stage2.exists() and not force:
        return paths
    train, test = crowd_split(cfg.seed)
    pool = crowd_population("a", cfg.annotators, seed=cfg.seed)
    n_train, n_test = KINDS_PER_RELATION
    simulate_kinds(train, n_train, OTHER_KINDS, cfg.workers_per_location, pool, seed=cfg.seed + 11,
                   progress=progress, stage="kinds train").write_csv(paths.kinds_train)
    simulate_kinds(test, n_test, OTHER_KINDS, cfg.workers_per_location, pool, seed=cfg.seed + 12,
                   progress=progress, stage="kinds test").write_csv(paths.kinds_test)
    from chatsearch.ground.expert import fit_kinds  # stage 2's teacher: fitted on the training crowd only

    teacher = fit_kinds(load_crowd_csv(paths.kinds_train), restarts=1, seed=cfg.seed, init=default_params(),
                        progress=progress)[0]
    real = list(train) if cfg.train_regions_in_synthetic else []
    for stage, path, first in ((1, paths.kinds_stage1, 0), (2, paths.kinds_stage2, 100_000)):
        towns = [f"named:{s}" for s in range(first, first + KINDS_TOWNS)]
        synthetic_kinds(stage, real + towns, cfg.points_per_relation, teacher, trials=cfg.stage2_trials, seed=cfg.seed,
                        landmarks_per_map=cfg.landmarks_per_map, progress=progress).save(path)
    paths.kinds_meta.write_text(json.dumps({"kinds": list(OTHER_KINDS), "per_relation": list(KINDS_PER_RELATION),
                                            "train_regions": train, "test_regions": test, "version": DATA_VERSION,
                                            "synthetic_towns": KINDS_TOWNS,
                                            "stage2_teacher": {k: {r: [round(float(v), 6) for v in p] for r, p in d.items()}
                                                               for k, d in teacher.items()},
                                            "note": "simulated crowd a: not human data"}, indent=1) + "\n")
    return paths


def build_data(cfg: DataConfig = DataConfig(), root: Path | None = None, force: bool = False,
               progress: Progress | None = None) -> DataPaths:
    """Build (or reuse from the cache) every stage's data; returns where it lies."""
    if cfg.stage2_teacher not in ("default", "fitted"):
        raise ValueError(f"stage2_teacher must be 'default' or 'fitted', not {cfg.stage2_teacher!r}")
    if cfg.crowd_model not in CROWD_MODELS:
        raise ValueError(f"crowd_model must be one of {', '.join(CROWD_MODELS)}, not {cfg.crowd_model!r}")
    out = DataPaths(Path(root) if root else cache_dir() / f"data-{cfg.digest()}")
    if out.meta.exists() and not force:
        return out
    out.root.mkdir(parents=True, exist_ok=True)
    train, test = crowd_split(cfg.seed)
    pool = crowd_population(cfg.crowd_model, cfg.annotators, seed=cfg.seed)
    real = list(train) if cfg.train_regions_in_synthetic else []
    s1 = synthetic_stage(1, real + list(range(0, cfg.stage1_maps)), cfg.points_per_relation, seed=cfg.seed, progress=progress,
                         landmarks_per_map=cfg.landmarks_per_map)
    s1.save(out.stage1)
    crowd_train = simulate_crowd(train, cfg.crowd_train_per_relation, cfg.workers_per_location, pool,
                                 seed=cfg.seed + 1, progress=progress, stage="crowd train")
    crowd_train.write_csv(out.crowd_train)
    simulate_crowd(test, cfg.crowd_test_per_relation, cfg.workers_per_location, pool, seed=cfg.seed + 2,
                   progress=progress, stage="crowd test").write_csv(out.crowd_test)
    teacher = None
    if cfg.stage2_teacher == "fitted":
        from chatsearch.ground.expert import fit_expert

        teacher = fit_expert(crowd_train, restarts=2, seed=cfg.seed, progress=progress)[0].params
    s2 = synthetic_stage(2, real + list(range(100_000, 100_000 + cfg.stage2_maps)), cfg.points_per_relation,
                         trials=cfg.stage2_trials, seed=cfg.seed, progress=progress,
                         landmarks_per_map=cfg.landmarks_per_map, base_params=teacher)
    s2.save(out.stage2)
    out.meta.write_text(json.dumps({"config": cfg.__dict__, "digest": cfg.digest(), "version": DATA_VERSION,
                                    "train_regions": train, "test_regions": test,
                                    "stage2_teacher": None if teacher is None else
                                    {r: [round(float(v), 6) for v in p] for r, p in teacher.items()},
                                    "crowd_model": cfg.crowd_model,
                                    "note": "simulated crowd" + (" B (literature forms)" if cfg.crowd_model == "b" else "")
                                            + ": not human data"}, indent=1) + "\n")
    return out
