import json

import numpy as np
import pytest

from chatsearch.sim.scenario import (Camera, Scenario, ScenarioError, blocked_cells, load_scenarios,
                                     random_scenario, validate, N_CAMERAS)
from chatsearch.world.regions import DEFAULT_MAP, load_map
from chatsearch.world.types import Grid


def test_random_scenarios_are_valid_and_seeded():
    a, b = random_scenario(DEFAULT_MAP, 3), random_scenario(DEFAULT_MAP, 3)
    assert a == b and a != random_scenario(DEFAULT_MAP, 4)
    m = load_map(DEFAULT_MAP)
    for seed in range(10):
        s = random_scenario(DEFAULT_MAP, seed)
        validate(s, m)
        assert np.hypot(s.target[0] - s.start[0], s.target[1] - s.start[1]) >= 60.0
        assert len(s.cameras) == N_CAMERAS
    assert len(random_scenario(DEFAULT_MAP, 0, n_cameras=3).cameras) == 3


def test_cameras_hang_on_walls_and_look_away_from_them():
    m = load_map(DEFAULT_MAP)
    grid = Grid.for_map(m, 1.0)
    blocked = blocked_cells(m, grid)
    for cam in random_scenario(DEFAULT_MAP, 5).cameras:
        r, c = grid.world_to_cell(cam.x, cam.y)
        assert not blocked[r, c] and blocked[r - 1:r + 2, c - 1:c + 2].any()  # a free cell on a wall
        assert -180.0 <= cam.heading_deg < 180.0
    # looking away from their walls, the cameras see open space: their views are not mostly walls
    views = [c.view(grid, blocked) for c in random_scenario(DEFAULT_MAP, 5).cameras]
    assert np.median([v.sum() for v in views]) > 0.1 * np.pi * 80 ** 2 * 45 / 360  # reversed: ~1 cell


def test_cameras_see_cones_occluded_by_buildings():
    m = load_map(DEFAULT_MAP)
    grid = Grid.for_map(m, 1.0)
    blocked = blocked_cells(m, grid)
    s = random_scenario(DEFAULT_MAP, 1)
    views = [c.view(grid, blocked) for c in s.cameras]
    assert all(v.any() for v in views)
    cone = Camera(100.0, 100.0, 0.0, range_m=60.0).view(grid, np.zeros_like(blocked))
    assert cone.sum() == pytest.approx(np.pi * 60 ** 2 * 45 / 360, rel=0.1)  # a 45° sector of 60 m
    cone = Camera(100.0, 100.0, 0.0).view(grid, np.zeros_like(blocked))
    assert (Camera(100.0, 100.0, 0.0).view(grid, blocked) <= cone).all()


def test_bad_scenarios(tmp_path):
    m = load_map(DEFAULT_MAP)
    inside = m.buildings[0].footprint.representative_point()
    with pytest.raises(ScenarioError, match="target .* is inside a building"):
        validate(Scenario(DEFAULT_MAP, (inside.x, inside.y), (1.0, 1.0)), m)
    with pytest.raises(ScenarioError, match="is off map"):
        validate(Scenario(DEFAULT_MAP, (500.0, 5.0), (1.0, 1.0)), m)
    big = max(m.buildings, key=lambda b: b.footprint.area).footprint.representative_point()
    with pytest.raises(ScenarioError, match="no free cell around it"):
        validate(Scenario(DEFAULT_MAP, (1.0, 1.0), (big.x, big.y)), m)
    p = tmp_path / "s.json"
    p.write_text(json.dumps([random_scenario(DEFAULT_MAP, 0).to_dict()]))
    assert load_scenarios(p)[0] == random_scenario(DEFAULT_MAP, 0)
    p.write_text("{broken")
    with pytest.raises(ScenarioError, match="not a list of scenarios"):
        load_scenarios(p)
