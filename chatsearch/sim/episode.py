"""One search episode: the environment owns the truth, the robot sees only its belief.

Each step (1 s): the robot senses (its 360° detector; a reading is drawn from the detector
model and fused unless the mode ignores the robot), the operator may speak (modes with the
human: the sentence is parsed and grounded and fused), the robot picks a goal from its belief,
re-plans with A* when the goal has moved (or its path ran out), and moves one cell.
Success: the target lies within the robot's field of view (25 m, unoccluded).

Goal rules (``policy``):

- ``map`` (default; the paper's): the belief's MAP cell, every step. With a flat belief the MAP
  is a tie broken by cell order, so the robot crosses the map to a corner and sweeps from
  there, and a false detection (20 % of steps) pulls it back to cells it has already seen.
- ``mass`` (beyond the paper): the reachable cell where the belief smoothed over a
  few metres (Gaussian, sigma 3 m) is highest once discounted by the straight-line distance
  to get there (``exp(-d / 40 m)``); chosen every 5 steps and after each sentence. A flat
  belief makes it a sweep of the nearest unsearched space; a concentrated one, a dash to it.
  The goal cell is in view on arrival, so its mass always falls: the robot cannot park.

Modes: ``human-robot`` (both fused), ``human-robot-ask`` (as human-robot, and the robot asks the
operator yes/no questions worth asking: the ``ask`` callback, ``sim.operator.Asker``), ``robot-only``, ``human-only`` (detections are not fused;
the robot still moves and can find the target by seeing it), ``uninformed`` (nothing fused:
the robot sweeps the map: it heads for the nearest (straight-line) free cell it has not yet
seen and keeps that goal until it has seen it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.ndimage import gaussian_filter

from chatsearch.fusion.belief import Belief, ZeroEvidence
from chatsearch.fusion.detector import Detector, RayTable
from chatsearch.sim.planner import GridPlanner
from chatsearch.sim.scenario import SIM_CELL_M, Scenario, blocked_cells, reachable_from, validate
from chatsearch.world.regions import load_map
from chatsearch.world.types import Grid

MODES = ("human-robot", "robot-only", "human-only", "uninformed")
ASK_MODES = ("human-robot-ask",)  # the robot also asks (docs/conversation.md)
ALL_MODES = MODES + ASK_MODES
STEP_LIMIT = 10_000
REPLAN_M = 3.0  # re-plan when the goal moved more than this (metres)
POLICIES = ("map", "mass")
SMOOTH_M = 3.0     # Gaussian smoothing (sigma) of the belief in the ``mass`` policy
GOAL_EVERY = 5     # steps between goal choices of the ``mass`` policy (and after every sentence)
DISCOUNT_M = 40.0  # distance discount of the ``mass`` policy


@dataclass
class EpisodeResult:
    scenario: int
    mode: str
    steps: int
    found: bool
    sentences: list[str] = field(default_factory=list)
    parse_errors: int = 0

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class World:
    """Ground truth of one scenario on the 1 m simulation grid."""

    def __init__(self, scenario: Scenario, detector: Detector = Detector()):
        self.scenario = scenario
        self.map = load_map(scenario.map_name)
        self.grid = Grid.for_map(self.map, SIM_CELL_M)
        validate(scenario, self.map, self.grid)
        self.blocked = blocked_cells(self.map, self.grid)
        self.detector = detector
        self.target_cell = self.grid.world_to_cell(*scenario.target)
        self.camera_views = [c.view(self.grid, self.blocked) for c in scenario.cameras]
        self.reachable = reachable_from(self.blocked, self.start_cell())
        self.rays = RayTable(self.grid.cell, detector.range_m)
        self._views: dict = {}
        self.planner = GridPlanner(self.blocked)

    def view(self, cell: tuple[int, int]) -> np.ndarray:
        """What the robot's camera covers from ``cell`` (occlusion always applies to success);
        each cell's view is computed once per world (flat indices) and shared by all modes."""
        idx = self._views.get(cell)
        if idx is None:
            idx = self._views[cell] = np.flatnonzero(self.rays.view(self.blocked, *cell)).astype(np.int32)
        out = np.zeros(self.grid.shape, bool)
        out.flat[idx] = True
        return out

    def start_cell(self) -> tuple[int, int]:
        r, c = self.grid.world_to_cell(*self.scenario.start)
        if self.blocked[r, c]:  # validated: a free neighbour exists
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    if self.grid.contains_cell(r + dr, c + dc) and not self.blocked[r + dr, c + dc]:
                        return r + dr, c + dc
        return r, c


def run_episode(world: World, mode: str, rng: np.random.Generator,
                speak: Callable[[World, int, Belief], list] | None = None,
                step_limit: int = STEP_LIMIT, epsilon: float = 0.05, policy: str = "map",
                ask: Callable | None = None) -> EpisodeResult:
    """Run until the target is in view or ``step_limit``. ``speak(world, step, belief)`` returns
    the likelihood arrays of what the simulated operator says this step (``[]`` when silent);
    it may offer ``next_turn(step)``, the next step at which it could speak, so a robot with
    nothing to do (human-only, parked at its goal) skips the silent steps in between.
    ``ask(world, step, belief, cell)`` (mode ``human-robot-ask``) may pose the robot's question
    and returns the likelihood arrays of the answers that arrive this step."""
    if mode not in ALL_MODES:
        raise ValueError(f"unknown mode {mode!r}; use one of {', '.join(ALL_MODES)}")
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r}; use one of {', '.join(POLICIES)}")
    belief = Belief(world.reachable)  # the target is somewhere the robot can get to
    seen = np.zeros(world.grid.shape, bool)
    cell = world.start_cell()
    path: list = []
    goal = None
    res = EpisodeResult(world.scenario.seed, mode, 0, False)
    uses_robot = mode in ("human-robot", "robot-only", "human-robot-ask")
    uses_human = mode in ("human-robot", "human-only", "human-robot-ask")
    next_turn = getattr(speak, "next_turn", None)
    step, last_goal_step = 0, -GOAL_EVERY
    while True:
        view = world.view(cell)
        seen |= view
        if view[world.target_cell]:
            res.steps, res.found = step, True
            return res
        if step >= step_limit:
            break
        changed = False
        if uses_robot:
            reading = world.detector.read(False, rng)  # the target is not in view here
            try:
                belief.update(world.detector.likelihood(reading, view))
            except ZeroEvidence:
                pass
        if uses_human and speak is not None:
            for L in speak(world, step, belief):
                try:
                    belief.human_update([L], epsilon)
                    changed = True
                except ZeroEvidence:
                    pass
        if mode in ASK_MODES and ask is not None:
            for L in ask(world, step, belief, cell):
                try:
                    belief.human_update([L], epsilon)
                    changed = True
                except ZeroEvidence:
                    pass
        if mode == "uninformed":  # keeps its goal until it has seen it (no dithering at walls)
            new_goal = goal if goal is not None and path and not seen[goal] else _nearest_unseen(world, seen, cell)
        else:
            new_goal, last_goal_step = next_goal(policy, belief, world.reachable, cell, goal, path, step,
                                                 last_goal_step, changed)
        if needs_replan(goal, new_goal, path, world.grid.cell):
            goal = new_goal
            path = (world.planner.plan(cell, goal) or [cell])[1:]
        if path:
            cell = path.pop(0)
        elif not uses_robot and mode != "uninformed" and next_turn is not None and not changed:
            # parked at the goal with a belief nothing but the operator can change: nothing
            # happens until the operator's next turn (exact, no randomness is skipped)
            step = max(step + 1, min(next_turn(step + 1), step_limit))
            continue
        step += 1
    res.steps = step_limit
    return res


def next_goal(policy: str, belief: Belief, reachable: np.ndarray, cell, goal, path, step: int, goal_step: int,
              fresh: bool) -> tuple[tuple[int, int], int]:
    """(goal, step it was chosen) under ``policy``: ``map`` every step; ``mass`` every
    ``GOAL_EVERY`` steps, when the path ran out, or when ``fresh`` (a sentence was fused)."""
    if policy == "map":
        return belief.map_estimate(), goal_step
    if fresh or not path or step - goal_step >= GOAL_EVERY or goal is None:
        return mass_goal(belief.posterior, reachable, cell), step
    return goal, goal_step


def needs_replan(goal, new_goal, path, cell_m: float) -> bool:
    """Re-plan when there is no goal or path yet, or the goal moved more than ``REPLAN_M``."""
    return goal is None or not path or (new_goal != goal and math.hypot(new_goal[0] - goal[0],
                                                                        new_goal[1] - goal[1]) * cell_m > REPLAN_M)


def mass_goal(p: np.ndarray, reachable: np.ndarray, cell: tuple[int, int], cell_m: float = 1.0) -> tuple[int, int]:
    """The ``mass`` policy's goal (see the module docstring): the reachable cell maximising
    the belief smoothed over ``SMOOTH_M`` times ``exp(-distance / DISCOUNT_M)``."""
    smooth = gaussian_filter(p, SMOOTH_M / cell_m, mode="constant")
    r, c = np.ogrid[0:p.shape[0], 0:p.shape[1]]
    score = smooth * np.exp(-np.hypot(r - cell[0], c - cell[1]) * (cell_m / DISCOUNT_M))
    score[~reachable] = -1.0
    return tuple(int(v) for v in np.unravel_index(int(np.argmax(score)), score.shape))


def _nearest_unseen(world: World, seen: np.ndarray, cell) -> tuple[int, int]:
    """The free cell not yet seen that is nearest (straight line) to the robot."""
    cand = np.argwhere(~seen & world.reachable)
    if not len(cand):
        return cell
    d = (cand[:, 0] - cell[0]) ** 2 + (cand[:, 1] - cell[1]) ** 2
    return tuple(int(v) for v in cand[int(np.argmin(d))])
