"""One search episode: the environment owns the truth, the robot sees only its belief.

Each step (1 s): the robot senses (its 360° detector; a reading is drawn from the detector
model and fused unless the mode ignores the robot), the operator may speak (modes with the
human: the sentence is parsed and grounded and fused), the robot re-plans with A* toward the
belief's MAP cell when that cell has moved (or its path ran out), and moves one cell.
Success: the target lies within the robot's field of view (25 m, unoccluded).

Modes: ``human-robot`` (both fused), ``robot-only``, ``human-only`` (detections are not fused;
the robot still moves and can find the target by seeing it), ``uninformed`` (nothing fused:
the robot sweeps the map by always heading for the nearest free cell it has not yet seen).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from chatsearch.fusion.belief import Belief, ZeroEvidence
from chatsearch.fusion.detector import Detector, RayTable
from chatsearch.sim.planner import astar
from chatsearch.sim.scenario import SIM_CELL_M, Scenario, blocked_cells, reachable_from, validate
from chatsearch.world.regions import load_map
from chatsearch.world.types import Grid

MODES = ("human-robot", "robot-only", "human-only", "uninformed")
STEP_LIMIT = 10_000
REPLAN_M = 3.0  # re-plan when the MAP cell moved more than this (metres)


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

    def view(self, cell: tuple[int, int]) -> np.ndarray:
        """What the robot's camera covers from ``cell`` (occlusion always applies to success)."""
        return self.rays.view(self.blocked, *cell)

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
                step_limit: int = STEP_LIMIT, epsilon: float = 0.05) -> EpisodeResult:
    """Run until the target is in view or ``step_limit``. ``speak(world, step, belief)`` returns
    the likelihood arrays of what the simulated operator says this step (``[]`` when silent)."""
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; use one of {', '.join(MODES)}")
    belief = Belief(world.reachable)  # the target is somewhere the robot can get to
    seen = np.zeros(world.grid.shape, bool)
    cell = world.start_cell()
    path: list = []
    goal = None
    res = EpisodeResult(world.scenario.seed, mode, 0, False)
    uses_robot = mode in ("human-robot", "robot-only")
    uses_human = mode in ("human-robot", "human-only")
    for step in range(step_limit + 1):
        view = world.view(cell)
        seen |= view
        if view[world.target_cell]:
            res.steps, res.found = step, True
            return res
        if step == step_limit:
            break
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
                except ZeroEvidence:
                    pass
        if mode == "uninformed":
            new_goal = _nearest_unseen(world, seen, cell)
        else:
            new_goal = belief.map_estimate()
        if goal is None or not path or (new_goal != goal and np.hypot(new_goal[0] - goal[0], new_goal[1] - goal[1])
                                         * world.grid.cell > REPLAN_M):
            goal = new_goal
            path = (astar(world.blocked, cell, goal) or [cell])[1:]
        if path:
            cell = path.pop(0)
    res.steps = step_limit
    return res


def _nearest_unseen(world: World, seen: np.ndarray, cell) -> tuple[int, int]:
    """The free cell not yet seen that is nearest (straight line) to the robot."""
    cand = np.argwhere(~seen & world.reachable)
    if not len(cand):
        return cell
    d = (cand[:, 0] - cell[0]) ** 2 + (cand[:, 1] - cell[1]) ** 2
    return tuple(int(v) for v in cand[int(np.argmin(d))])
