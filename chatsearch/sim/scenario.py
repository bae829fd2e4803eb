"""Search scenarios: a map, a hidden static target (the bag) in free space, a robot start and the
security cameras, all drawn from a seed; plus the checks that reject impossible ones."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from chatsearch.errors import ChatsearchError
from chatsearch.fusion.detector import visibility
from chatsearch.world.raster import building_index
from chatsearch.world.regions import load_map
from chatsearch.world.types import Grid, Map

SIM_CELL_M = 1.0          # the robot moves one cell (1 m) per 1 s step
CAMERA_RANGE_M = 80.0
N_CAMERAS = 24
CAMERA_FOV_DEG = 45.0


class ScenarioError(ChatsearchError):
    pass


#: the largest map side a search runs on: the belief grid, the cameras' ray tables and the planner
#: grow with the area (the bundled regions are 200 m a side)
MAX_SEARCH_SIDE_M = 600.0


def check_search_size(m, spec: str | None = None) -> None:
    """``ScenarioError`` saying how to cut a region when ``m`` (loaded from ``spec``) is too large
    to search."""
    if max(m.width, m.height) > MAX_SEARCH_SIDE_M:
        raise ScenarioError(
            f"map {m.name!r} is {m.width:.0f} m x {m.height:.0f} m; a search runs on at most "
            f"{MAX_SEARCH_SIDE_M:.0f} m a side. Cut a region first: `chatsearch maps cut {spec or m.name} --around "
            "'building 1' --size 200 --out region.geojson` (or --at X,Y in metres), then --map region.geojson")


@dataclass(frozen=True)
class Camera:
    """A fixed security camera: position (metres), heading (degrees, 0 = east, counter-clockwise)."""

    x: float
    y: float
    heading_deg: float
    fov_deg: float = CAMERA_FOV_DEG
    range_m: float = CAMERA_RANGE_M

    def view(self, grid: Grid, blocked: np.ndarray) -> np.ndarray:
        return visibility(grid, (self.x, self.y), self.range_m, blocked, self.heading_deg, self.fov_deg)


@dataclass(frozen=True)
class Scenario:
    map_name: str
    target: tuple[float, float]
    start: tuple[float, float]
    cameras: tuple[Camera, ...] = ()
    seed: int = 0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["cameras"] = [asdict(c) for c in self.cameras]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Scenario":
        return cls(d["map_name"], tuple(d["target"]), tuple(d["start"]),
                   tuple(Camera(**c) for c in d.get("cameras", [])), int(d.get("seed", 0)))


def blocked_cells(m: Map, grid: Grid) -> np.ndarray:
    """bool [H, W]: cells whose centre lies in a building."""
    return building_index(m, grid) > 0


def reachable_from(blocked: np.ndarray, cell: tuple[int, int]) -> np.ndarray:
    """bool [H, W]: free cells connected to ``cell`` by 4-neighbour moves (a subset of what A*
    can reach, so every goal in it has a path)."""
    from scipy.ndimage import label

    lab, _ = label(~blocked)
    return lab == lab[cell] if lab[cell] else np.zeros_like(blocked)


def validate(s: Scenario, m: Map, grid: Grid | None = None) -> None:
    """Raise ``ScenarioError`` for a target inside a building or off the map, or a start with no
    free cell around it."""
    grid = grid or Grid.for_map(m, SIM_CELL_M)
    blocked = blocked_cells(m, grid)
    for what, (x, y) in (("target", s.target), ("robot start", s.start)):
        r, c = grid.world_to_cell(x, y)
        if not grid.contains_cell(r, c):
            raise ScenarioError(f"scenario {s.seed}: the {what} ({x:.1f}, {y:.1f}) is off map {m.name!r} "
                                f"({m.width:.0f} m x {m.height:.0f} m); move it inside")
        if what == "target" and blocked[r, c]:
            raise ScenarioError(f"scenario {s.seed}: the target ({x:.1f}, {y:.1f}) is inside a building; "
                                "put it in free space")
        if what == "robot start":
            win = blocked[max(0, r - 1):r + 2, max(0, c - 1):c + 2]
            if win.all():
                raise ScenarioError(f"scenario {s.seed}: the robot start ({x:.1f}, {y:.1f}) has no free cell "
                                    "around it; move it into the open")
    start = grid.world_to_cell(*s.start)
    if not blocked[start] and not reachable_from(blocked, start)[grid.world_to_cell(*s.target)]:
        raise ScenarioError(f"scenario {s.seed}: the target cannot be reached from the robot start "
                            "(an enclosed courtyard?); move one of them")


def random_scenario(map_name: str, seed: int, n_cameras: int = N_CAMERAS, camera_range_m: float = CAMERA_RANGE_M,
                    min_separation_m: float = 60.0) -> Scenario:
    """Target and start uniform over the main open space (at least ``min_separation_m`` apart
    when the map allows); security cameras mounted on building walls (a free cell next to a
    building), each looking away from its wall (+- 60°), with ``camera_range_m`` of range."""
    m = load_map(map_name)
    check_search_size(m, map_name)
    grid = Grid.for_map(m, SIM_CELL_M)
    blocked = blocked_cells(m, grid)
    rng = np.random.default_rng(seed)
    from scipy.ndimage import binary_dilation, label

    lab, n = label(~blocked)
    if n == 0:
        raise ScenarioError(f"map {m.name!r} has no free space for a search")
    biggest = 1 + int(np.argmax(np.bincount(lab.ravel())[1:]))
    main = lab == biggest  # the open space, not enclosed courtyards
    free = np.argwhere(main)
    if len(free) < 2:
        raise ScenarioError(f"map {m.name!r} has no free space for a search")
    t = free[rng.integers(len(free))]
    tx, ty = grid.cell_to_world(*t)
    fx, fy = grid.cell_to_world(free[:, 0], free[:, 1])
    far = free[np.hypot(fx - tx, fy - ty) >= min_separation_m]
    pool = far if len(far) else free[np.any(free != t, axis=1)]
    s = pool[rng.integers(len(pool))]
    wall = np.argwhere(main & binary_dilation(blocked))
    cams = []
    for _ in range(n_cameras if len(wall) else 0):
        r, c = wall[rng.integers(len(wall))]
        r0, c0 = max(0, r - 3), max(0, c - 3)
        br, bc = np.nonzero(blocked[r0:r + 4, c0:c + 4])  # the wall it hangs on
        away = np.degrees(np.arctan2(-(br + r0 - r).mean(), -(bc + c0 - c).mean()))  # rows point north
        x, y = grid.cell_to_world(r, c)
        cams.append(Camera(round(float(x), 2), round(float(y), 2), round(float((away + rng.uniform(-60, 60) + 180.0) % 360.0 - 180.0), 1),
                           range_m=camera_range_m))
    return Scenario(map_name, (round(float(tx), 2), round(float(ty), 2)),
                    tuple(round(float(v), 2) for v in grid.cell_to_world(*s)), tuple(cams), seed)


def load_scenarios(path: str | Path) -> list[Scenario]:
    """Scenarios from a JSON list (``Scenario.to_dict`` records), each validated."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
        scen = [Scenario.from_dict(d) for d in raw]
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise ScenarioError(f"{path}: not a list of scenarios ({e})") from None
    for s in scen:
        validate(s, load_map(s.map_name))
    return scen
