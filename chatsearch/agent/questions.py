"""The robot's questions: which yes/no question to ask the operator, and whether it is worth it.

A question is "Is the bag <relation> <landmark>?" for a (landmark, relation) pair. Candidates
are the ``ASK_RELATIONS`` of the ``max_buildings`` buildings with the most belief within
``NEAR_M`` of them (every building on a small map). Each candidate is scored under the current
belief ``b`` by what the robot would *do* with the answer:

- the answer model: the operator watches the security cameras (the robot knows where they look:
  ``camera_views``). Where a camera sees the target, the operator answers yes with probability
  ``L'(x) = (1 - eps) L(x) + eps / 2`` (``L`` the grounder's likelihood of the relation) and no
  otherwise; where none does, the answer is "no" if the cameras cover at least
  ``MIN_VIEW_FRACTION`` of the region where the relation holds (``L > 0.5``), else "not sure";
- the update: "yes" fuses ``L'``, "no" fuses ``1 - L'`` (the negated observation, as the
  session fuses a sentence); the first "not sure" fuses "the target is in no camera's view"
  (``unseen_likelihood``: an operator who watches the feeds would have said yes or no had a
  camera shown it), mixed with the same ``eps``; a later "not sure" fuses nothing;
- ``score="eig"``: the expected reduction of the belief's entropy in bits,
  ``sum_a P(a) [H(b) - H(b | a)]`` (a "not sure" gains 0);
- ``score="steps"`` (the default: it measured better, docs/conversation.md): the expected
  reduction of a search-cost proxy in steps (metres),
  ``C(b) = min_g [d(robot, g) + sum_x b(x) |x - g|]`` (go to the best place, then search around
  it), on a coarse grid.

One more candidate where the world has cameras: "Does any camera show the bag?" (``kind``
``"cameras"``), which the operator can always answer: "yes" fuses "the target is in a camera's
view" (``seen_likelihood``), "no" fuses "in no camera's view" (as a first "not sure" does). It is
scored by the same rule (its answer is certain: ``P(yes)`` is the belief mass the cameras see)
and, with ``cameras="first"`` (the default), asked before any other, whatever its score: the
``steps`` proxy values ruling out scattered camera views at almost nothing, yet asking it first
measured fewer search steps (docs/conversation.md); ``"scored"`` asks it when it scores best,
``"never"`` leaves it out. It is a candidate until it was asked or a "not sure" told the same.

The robot asks when the best candidate's score reaches ``threshold`` and never asks the same
question twice (``asked`` holds the asked questions' observations, ``None`` for the cameras
question). Likelihoods come from ``grounder`` (the fitted expert in the chat and the
experiment: 4 ms a likelihood, where FP-LGN takes a second), are computed once per candidate
and cached, and are averaged over 2 x 2 blocks, so choosing is a handful of matrix-vector
products (``benchmarks/bench_ask.py``). The question that is asked is fused with the session's
own grounder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from chatsearch.vocab import Observation

#: the relations a question may use: the ones the simulated operator reports with
#: (``chatsearch.sim.operator.SAY_RELATIONS``), so both sides speak the same words
ASK_RELATIONS = ("near", "next to", "by", "in front of", "behind", "across from", "north of", "south of",
                 "east of", "west of", "at", "around")
SCORES = ("eig", "steps")
CAMERAS = "cameras"  # the kind of the question "Does any camera show the bag?"
CAMERA_MODES = ("first", "scored", "never")  # when the cameras question is asked (module docstring)
#: default thresholds: bits for ``eig``, steps for ``steps`` (tuned on 20 scenarios, docs/conversation.md)
THRESHOLDS = {"eig": 0.05, "steps": 0.3}
MIN_VIEW_FRACTION = 0.8  # the cameras must cover this share of a region for a "no" without seeing the target
NEAR_M = 30.0            # belief within this distance of a building makes it a candidate
BLOCK = 2                # cells per side of the blocks the scores are computed on
COST_BLOCK_M = 8.0       # the coarse grid of the ``steps`` cost proxy


@dataclass(frozen=True)
class Question:
    """A yes/no question the robot asks: "Is the bag near building 7?"."""

    observation: Observation | None  # the positive fact a "yes" confirms (None: the cameras question)
    gain: float               # its score when chosen (bits or steps)
    score: str = "steps"
    step: int = 0             # the robot's step when it asked
    target: str = ""          # the cameras question's target (a relation question's is in its observation)

    @property
    def kind(self) -> str:
        """``relation`` ("Is the bag near building 7?") or ``cameras`` ("Does any camera show the bag?")."""
        return CAMERAS if self.observation is None else "relation"

    @property
    def text(self) -> str:
        o = self.observation
        if o is None:
            return f"Does any camera show the {self.target}?"
        return f"Is the {o.target} {o.relation} {o.landmark}?"

    def to_dict(self) -> dict:
        d = {"text": self.text, "gain": float(self.gain), "score": self.score, "step": int(self.step)}
        if self.observation is None:
            return {**d, "kind": CAMERAS, "target": self.target}
        return {**d, "observation": self.observation.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "Question":
        if d.get("kind") == CAMERAS:
            return cls(None, float(d["gain"]), str(d.get("score", "steps")), int(d.get("step", 0)),
                       target=str(d["target"]))
        return cls(Observation.from_dict(d["observation"]), float(d["gain"]), str(d.get("score", "steps")),
                   int(d.get("step", 0)))


def unseen_likelihood(camera_views, shape) -> np.ndarray:
    """What a "not sure" says: 0 where a camera sees, 1 elsewhere (mixed with epsilon when fused)."""
    return 1.0 - seen_likelihood(camera_views, shape)


def seen_likelihood(camera_views, shape) -> np.ndarray:
    """What "yes" to the cameras question says: 1 where a camera sees, 0 elsewhere."""
    seen = np.zeros(shape, bool)
    for v in camera_views:
        seen |= v
    return np.where(seen, 1.0, 0.0)


def _mv(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``M @ v`` on one thread (einsum): a multi-threaded BLAS call on a busy machine took 10x
    longer for these small products (benchmarks/bench_ask.py)."""
    return np.einsum("ij,j->i", M, v).astype(float)


def _blocks(a: np.ndarray, k: int, how: str = "sum") -> np.ndarray:
    """``a`` [H, W] summed (or averaged) over k x k blocks (edges padded with zeros)."""
    H, W = a.shape
    h, w = -(-H // k), -(-W // k)
    pad = np.zeros((h * k, w * k), dtype=float)
    pad[:H, :W] = a
    out = pad.reshape(h, k, w, k).sum(axis=(1, 3))
    return out / (k * k) if how == "mean" else out


class QuestionChooser:
    """Scores the candidate questions of one world under a belief (module docstring)."""

    def __init__(self, m, grid, reachable: np.ndarray, grounder, *, target: str = "bag", camera_views=(),
                 epsilon: float = 0.05, score: str = "steps", threshold: float | None = None,
                 relations: tuple[str, ...] = ASK_RELATIONS, max_buildings: int = 12, cameras: str = "first"):
        if score not in SCORES:
            raise ValueError(f"score must be one of {', '.join(SCORES)}, got {score!r}")
        if cameras not in CAMERA_MODES:
            raise ValueError(f"cameras must be one of {', '.join(CAMERA_MODES)}, got {cameras!r}")
        self.m, self.grid, self.grounder, self.target = m, grid, grounder, target
        self.reachable = np.asarray(reachable, bool)
        self.epsilon, self.score, self.relations, self.max_buildings = epsilon, score, relations, max_buildings
        self.threshold = THRESHOLDS[score] if threshold is None else float(threshold)
        self.cameras = cameras
        cams = np.zeros(grid.shape, bool)
        for v in camera_views:
            cams |= v
        self.cams = cams & self.reachable
        k = BLOCK
        self._w = _blocks(self.reachable.astype(float), k)  # reachable cells per block
        self._keep = np.flatnonzero(self._w.ravel() > 0)
        self._cam_share = (_blocks(self.cams.astype(float), k).ravel()[self._keep]
                           / self._w.ravel()[self._keep])
        self._row: dict[tuple[str, str], int] = {}          # candidate -> its row in the stacks
        # rows of L', L' log L' and (1 - L') log(1 - L'), one per prepared candidate
        self._stack = [np.zeros((0, len(self._keep)), np.float32) for _ in range(3)]
        self._cov: dict[tuple[str, str], float] = {}        # camera share of the region L > 0.5
        self._full: dict[tuple[str, str], np.ndarray] = {}  # full-grid likelihood (for answers)
        self._near_idx = None
        self._cost = None
        # a fused reply said whether a camera shows the target (a first "not sure", or an answer to
        # the cameras question): a later "not sure" fuses nothing, the cameras question is no candidate
        self.unseen_fused = False

    # -- likelihoods -----------------------------------------------------------------------
    def likelihood(self, landmark: str, relation: str) -> np.ndarray:
        """The chooser grounder's likelihood of "target <relation> <landmark>" (cached)."""
        from chatsearch.ground.base import observation_likelihood

        key = (landmark, relation)
        if key not in self._full:
            L = observation_likelihood(self.grounder, Observation(self.target, relation, landmark), self.m, self.grid)
            self._full[key] = np.asarray(L, np.float32)
        return self._full[key]

    def region(self, landmark: str, relation: str) -> np.ndarray:
        """bool [H, W]: reachable cells where the relation holds (likelihood above 0.5)."""
        return (self.likelihood(landmark, relation) > 0.5) & self.reachable

    def _prepare(self, key) -> None:
        if key in self._row:
            return
        L = self.likelihood(*key).astype(float)
        R = (L > 0.5) & self.reachable
        self._cov[key] = float((R & self.cams).sum() / R.sum()) if R.any() else 0.0
        Lc = _blocks(np.where(self.reachable, L, 0.0), BLOCK).ravel()[self._keep] / self._w.ravel()[self._keep]
        Lp = np.clip((1.0 - self.epsilon) * Lc + self.epsilon / 2.0, 1e-6, 1.0 - 1e-6)
        n = len(self._row)
        if n == len(self._stack[0]):  # grow the stacks by doubling
            for j, a in enumerate(self._stack):
                grown = np.zeros((max(64, 2 * n), a.shape[1]), np.float32)
                grown[:n] = a[:n]
                self._stack[j] = grown
        for a, v in zip(self._stack, (Lp, Lp * np.log(Lp), (1.0 - Lp) * np.log1p(-Lp))):
            a[n] = v
        self._row[key] = n

    def warm_up(self, keys=None) -> None:
        """Ground every candidate of every building now (the chat does it at start)."""
        for key in keys or [(b.id, r) for b in self.m.buildings for r in self.relations]:
            self._prepare(key)

    # -- candidates ------------------------------------------------------------------------
    def _nearest(self):
        """Per cell: the index of the nearest building and the distance to it (metres)."""
        if self._near_idx is None:
            from scipy.ndimage import distance_transform_edt

            from chatsearch.world.raster import building_index

            idx = building_index(self.m, self.grid)
            if not (idx > 0).any():
                self._near_idx = (np.full(self.grid.shape, -1), np.full(self.grid.shape, np.inf))
            else:
                d, (ri, ci) = distance_transform_edt(idx == 0, return_indices=True)
                self._near_idx = (idx[ri, ci] - 1, d * self.grid.cell)
        return self._near_idx

    def candidates(self, p: np.ndarray, asked=()) -> list[tuple[str, str]]:
        """(landmark, relation) pairs worth scoring: the relations of the buildings with the
        most belief within ``NEAR_M``, minus those already asked."""
        nb, d = self._nearest()
        if not self.m.buildings:
            return []
        near = (d <= NEAR_M) & (nb >= 0)
        mass = np.bincount(nb[near], weights=p[near], minlength=len(self.m.buildings))
        order = [int(i) for i in np.argsort(-mass, kind="stable")[:self.max_buildings] if mass[i] > 0]
        asked = {(o.landmark, o.relation) for o in asked if o is not None}
        return [(self.m.buildings[i].id, r) for i in order for r in self.relations
                if (self.m.buildings[i].id, r) not in asked]

    # -- scores ----------------------------------------------------------------------------
    def scores(self, p: np.ndarray, cell=None, asked=()) -> tuple[list[tuple[str, str]], np.ndarray]:
        """(candidates, their scores) under the belief ``p`` [H, W] with the robot at ``cell``."""
        keys = self.candidates(p, asked)
        if not keys:
            return [], np.zeros(0)
        for k in keys:
            self._prepare(k)
        b = _blocks(p, BLOCK).ravel()[self._keep]
        b = b / b.sum()
        rows = np.array([self._row[k] for k in keys])
        n = len(self._row)
        Lp, A, B = (a[:n] for a in self._stack)            # every prepared candidate (no copies)
        cov = np.array([self._cov[k] for k in keys])
        bc = (b * self._cam_share).astype(np.float32)       # mass a camera sees
        bn = float(b.sum() - bc.sum())
        p_yes = _mv(Lp, bc)[rows]               # P(yes | x) = L'(x) where a camera sees x
        p_no = (float(bc.sum()) - p_yes) + np.where(cov >= MIN_VIEW_FRACTION, bn, 0.0)
        p_uns = np.clip(1.0 - p_yes - p_no, 0.0, 1.0)
        # a first "not sure" fuses "in no camera's view": the same posterior for every candidate
        cs = self._cam_share
        Lu = (1.0 - self.epsilon) * (1.0 - cs) + self.epsilon / 2.0
        if self.score == "eig":
            gain = self._eig(b, Lp, A, B, rows, p_yes, p_no)
            if not self.unseen_fused:
                bu = b * Lu / float((b * Lu).sum())
                with np.errstate(divide="ignore", invalid="ignore"):
                    hb = -float(np.where(b > 0, b * np.log(b), 0.0).sum())
                    hu = -float(np.where(bu > 0, bu * np.log(bu), 0.0).sum())
                gain = gain + p_uns * (hb - hu) / math.log(2.0)
        else:
            gain = self._steps(b, Lp[rows], p_yes, p_no, cell, None if self.unseen_fused else (p_uns, Lu))
        return keys, gain

    @staticmethod
    def _eig(b, Lp, A, B, rows, p_yes, p_no) -> np.ndarray:
        """sum_a P(a) [H(b) - H(b | a)] in bits, b | a the belief after fusing answer a."""
        with np.errstate(divide="ignore", invalid="ignore"):
            blogb = np.where(b > 0, b * np.log(b), 0.0)
        h0 = -blogb.sum()
        b32, bl32 = b.astype(np.float32), blogb.astype(np.float32)
        z_yes = _mv(Lp, b32)[rows]
        z_no = 1.0 - z_yes
        # H(b M / Z) = log Z - (sum_x b M log b + sum_x b M log M) / Z, M = L' or 1 - L'
        lb = _mv(Lp, bl32)[rows]
        s_yes = lb + _mv(A, b32)[rows]
        s_no = (float(bl32.sum()) - lb) + _mv(B, b32)[rows]
        h_yes = np.log(z_yes) - s_yes / z_yes
        h_no = np.log(z_no) - s_no / z_no
        return (p_yes * (h0 - h_yes) + p_no * (h0 - h_no)) / math.log(2.0)

    def _cost_grid(self):
        if self._cost is None:
            H, W = self.grid.shape
            k = max(1, int(round(COST_BLOCK_M / (self.grid.cell * BLOCK))))  # blocks per coarse cell
            h, w = self._w.shape
            rr, cc = np.unravel_index(self._keep, (h, w))
            coarse = (rr // k) * (-(-w // k)) + (cc // k)
            ids, inv = np.unique(coarse, return_inverse=True)
            cr, ccol = np.divmod(ids, -(-w // k))
            m = BLOCK * k * self.grid.cell
            cx, cy = (cr + 0.5) * m, (ccol + 0.5) * m  # metres, in (row, col) order
            D = np.hypot(cx[:, None] - cx[None, :], cy[:, None] - cy[None, :]).astype(np.float32)
            from scipy.sparse import csr_matrix

            agg = csr_matrix((np.ones(len(inv), np.float32), (np.arange(len(inv)), inv)), shape=(len(inv), len(ids)))
            self._cost = (agg, len(ids), cx, cy, D)
        return self._cost

    def _robot_distance(self, cell) -> np.ndarray:
        """Metres from the robot at ``cell`` to each coarse cell of the cost grid (0 without one)."""
        _, n, cx, cy, _ = self._cost_grid()
        if cell is None:
            return np.zeros(n)
        m = self.grid.cell
        return np.hypot(cx - (cell[0] + 0.5) * m, cy - (cell[1] + 0.5) * m)

    def _steps(self, b, Lp, p_yes, p_no, cell, unsure=None) -> np.ndarray:
        """Expected reduction of ``C(b) = min_g [d(robot, g) + E_b |x - g|]`` (module docstring)."""
        agg_m, n, cx, cy, D = self._cost_grid()
        dr = self._robot_distance(cell)

        def agg(M):  # [n_cand, X] -> [n_cand, coarse cells]
            return np.asarray((agg_m.T @ M.T).T, dtype=np.float32)

        b0 = agg(b[None, :])[0]
        c0 = float(np.min(dr + D @ b0))
        dr = dr.astype(np.float32)
        b32 = b.astype(np.float32)
        uy, un = agg(Lp * b32), agg((1.0 - Lp) * b32)
        zy, zn = uy.sum(1), un.sum(1)
        cy_ = np.min(dr[None, :] + (uy @ D.T) / zy[:, None], axis=1)
        cn = np.min(dr[None, :] + (un @ D.T) / zn[:, None], axis=1)
        gain = p_yes * (c0 - cy_) + p_no * (c0 - cn)
        if unsure is not None:
            p_uns, Lu = unsure
            u = agg((b * Lu)[None, :].astype(np.float32))[0]
            gain = gain + p_uns * (c0 - float(np.min(dr + (D @ u) / u.sum())))
        return gain

    def camera_gain(self, p: np.ndarray, cell=None, asked=()) -> float | None:
        """The score of "Does any camera show the target?" under ``p``; None when it is no
        candidate (no cameras, asked already, or a "not sure" has told the same)."""
        if self.cameras == "never" or not self.cams.any() or self.unseen_fused or any(o is None for o in asked):
            return None
        b = _blocks(p, BLOCK).ravel()[self._keep]
        b = b / b.sum()
        cs, e = self._cam_share, self.epsilon
        p_yes = float((b * cs).sum())  # the operator sees whether a camera shows it: no "not sure"
        posts = (b * ((1.0 - e) * cs + e / 2.0), b * ((1.0 - e) * (1.0 - cs) + e / 2.0))
        if self.score == "eig":
            def h(u):
                u = u / u.sum()
                return -float(np.where(u > 0, u * np.log(np.where(u > 0, u, 1.0)), 0.0).sum())
            h0 = h(b)
            return (p_yes * (h0 - h(posts[0])) + (1.0 - p_yes) * (h0 - h(posts[1]))) / math.log(2.0)
        cost = self._cost_fn(cell)
        c0 = cost(b)
        return p_yes * (c0 - cost(posts[0])) + (1.0 - p_yes) * (c0 - cost(posts[1]))

    def _cost_fn(self, cell):
        """``u`` (block masses) -> ``C(u / sum u)`` with the robot at ``cell`` (``_steps``)."""
        agg_m, _, _, _, D = self._cost_grid()
        dr = self._robot_distance(cell)

        def cost(u):
            c = np.asarray(agg_m.T @ np.asarray(u, np.float32), dtype=np.float64)
            return float(np.min(dr + (D @ c) / c.sum()))
        return cost

    def choose(self, p: np.ndarray, cell=None, asked=(), step: int = 0, force: bool = False) -> Question | None:
        """The best question under ``p`` if its score reaches the threshold (or ``force``)."""
        cam = self.camera_gain(p, cell, asked)
        if cam is not None and self.cameras == "first":
            return Question(None, cam, self.score, int(step), target=self.target)
        keys, gain = self.scores(p, cell, asked)
        if not keys and cam is None:
            return None
        i = int(np.argmax(gain)) if keys else -1
        best = float(gain[i]) if keys else -math.inf
        if cam is not None and cam > best:
            best, i = cam, -1
        if not force and not best >= self.threshold:
            return None
        if i < 0:
            return Question(None, best, self.score, int(step), target=self.target)
        lm, rel = keys[i]
        return Question(Observation(self.target, rel, lm), best, self.score, int(step))
