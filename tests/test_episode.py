import numpy as np
import pytest

from chatsearch.sim.episode import MODES, World, run_episode
from chatsearch.sim.scenario import random_scenario
from chatsearch.world.regions import DEFAULT_MAP


@pytest.fixture(scope="module")
def world():
    return World(random_scenario(DEFAULT_MAP, 2))


@pytest.mark.parametrize("mode", [pytest.param("robot-only", marks=pytest.mark.slow), "uninformed"])
def test_episode_finds_the_target(world, mode):
    res = run_episode(world, mode, np.random.default_rng(0), step_limit=3000)
    assert res.found and 0 < res.steps <= 3000 and res.mode == mode


@pytest.mark.slow
def test_truthful_human_helps(world):
    """A (simulated) operator who says 'near the target' once beats searching blind."""
    tr, tc = world.target_cell
    X, Y = world.grid.centers()
    tx, ty = world.scenario.target
    near = 1.0 / (1.0 + np.exp((np.hypot(X - tx, Y - ty) - 15.0) / 3.0))

    def speak(w, step, belief):
        return [near] if step == 0 else []

    blind = run_episode(world, "robot-only", np.random.default_rng(1), step_limit=3000)
    told = run_episode(world, "human-robot", np.random.default_rng(1), speak=speak, step_limit=3000)
    assert told.found and told.steps < blind.steps


def test_step_limit_and_bad_mode(world):
    res = run_episode(world, "robot-only", np.random.default_rng(0), step_limit=3)
    assert not res.found and res.steps == 3
    with pytest.raises(ValueError, match="unknown mode"):
        run_episode(world, "telepathy", np.random.default_rng(0))
    assert set(MODES) == {"human-robot", "robot-only", "human-only", "uninformed"}


@pytest.mark.slow
def test_operator_text_parses_and_helps(world):
    from chatsearch.ground.expert import ExpertGrounder
    from chatsearch.parse.rules import RuleParser
    from chatsearch.sim.operator import SimulatedOperator, Speaker, render
    from chatsearch.vocab import Observation

    rng = np.random.default_rng(0)
    texts = [render(Observation("bag", "in front of", "building 5", negated=k % 2 == 1), rng) for k in range(200)]
    assert any("'s" in t for t in texts) and any(t.startswith(("there", "There")) for t in texts)
    assert any(" was " in t for t in texts)
    op = SimulatedOperator.sample(3, interval=25)
    speaker = Speaker(op, RuleParser(), ExpertGrounder())
    res = run_episode(world, "human-robot", np.random.default_rng(0), speak=speaker, step_limit=3000)
    assert res.found and speaker.transcript  # the (simulated) operator said something
    assert speaker.parse_errors <= len(speaker.transcript)


@pytest.mark.slow
def test_experiment_runs_caches_and_resumes(tmp_path):
    from chatsearch.sim.experiment import ExperimentConfig, run_experiment, success_curve, summarize

    cfg = ExperimentConfig(scenarios=2, modes=("robot-only", "uninformed"), step_limit=400)
    events = list(run_experiment(cfg, root=tmp_path))
    results = events[-1]["results"]
    assert len(results) == 2 and len(list(tmp_path.glob("scenario-*.json"))) == 2
    s = summarize(cfg, results)
    assert set(s["modes"]) == {"robot-only", "uninformed"} and s["step_limit"] == 400
    for mode, v in s["modes"].items():  # the rate is the share of scenarios found within the limit
        assert v["success_rate"] == sum(bool(r[mode]["found"]) for r in results) / len(results)
    again = list(run_experiment(cfg, root=tmp_path))
    assert all(e.get("cached") for e in again if e["event"] == "scenario")
    assert again[-1]["results"] == results
    curve = success_curve(results, "robot-only", np.array([0, 400]))
    assert curve[0] == 0 and curve[1] == s["modes"]["robot-only"]["success_rate"]


def test_experiment_bad_config():
    from chatsearch.errors import ChatsearchError
    from chatsearch.sim.experiment import ExperimentConfig

    with pytest.raises(ChatsearchError, match="at least 1 scenario"):
        ExperimentConfig(scenarios=0)
    with pytest.raises(ChatsearchError, match="unknown mode"):
        ExperimentConfig(modes=("telepathy",))


@pytest.mark.slow
def test_experiment_cli(tmp_path, monkeypatch, capsys):
    import json

    from chatsearch.cli import main

    monkeypatch.setenv("CHATSEARCH_CACHE", str(tmp_path))
    png = tmp_path / "success.png"
    assert main(["experiment", "--scenarios", "2", "--step-limit", "60", "--modes", "robot-only", "uninformed",
                 "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenarios"] == 2 and out["step_limit"] == 60 and set(out["modes"]) == {"robot-only", "uninformed"}
    assert {"mean_steps", "sd_steps", "success_rate"} <= set(out["modes"]["robot-only"]) and png.exists()
    assert main(["experiment", "--scenarios", "0"]) == 2
    assert "at least 1 scenario" in capsys.readouterr().err


@pytest.mark.ray
@pytest.mark.slow
def test_experiment_on_a_local_ray_instance(tmp_path):
    """--ray: the same scenarios as Ray tasks give the same results as in-process."""
    pytest.importorskip("ray", reason="Ray is part of the test install (pip install -e .[test,ray])")
    from chatsearch.sim.experiment import ExperimentConfig, run_experiment

    cfg = ExperimentConfig(scenarios=2, modes=("human-robot", "robot-only", "uninformed"), step_limit=300,
                           grounder="expert")
    here = list(run_experiment(cfg, root=tmp_path / "here"))[-1]["results"]
    on_ray = list(run_experiment(cfg, workers=2, root=tmp_path / "ray", ray_address="local"))[-1]["results"]
    assert on_ray == here and len(list((tmp_path / "ray").glob("scenario-*.json"))) == 2


@pytest.mark.ray
@pytest.mark.slow
def test_experiment_ray_bad_address(tmp_path):
    pytest.importorskip("ray")
    from chatsearch.errors import ChatsearchError
    from chatsearch.sim.experiment import ExperimentConfig, run_experiment

    cfg = ExperimentConfig(scenarios=1, modes=("uninformed",), step_limit=10)
    with pytest.raises(ChatsearchError, match="cannot connect to a Ray cluster"):
        list(run_experiment(cfg, root=tmp_path, ray_address="ray://127.0.0.1:1"))


@pytest.mark.slow
def test_experiment_scenario_file(tmp_path, monkeypatch, capsys):
    import json

    import shapely

    from chatsearch.cli import main
    from chatsearch.sim.scenario import random_scenario
    from chatsearch.world.regions import load_map

    monkeypatch.setenv("CHATSEARCH_CACHE", str(tmp_path))
    good = [random_scenario(DEFAULT_MAP, k).to_dict() for k in (1, 2)]
    f = tmp_path / "s.json"
    f.write_text(json.dumps(good))
    assert main(["experiment", "--scenario-file", str(f), "--step-limit", "50", "--modes", "uninformed",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenarios"] == 2
    inside = shapely.point_on_surface(load_map(DEFAULT_MAP).buildings[0].footprint)
    bad = dict(good[0], target=[inside.x, inside.y])
    cases = [(bad, "inside a building"), (dict(good[0], target=[-50.0, 10.0]), "off map"),
             (dict(good[0], start=[inside.x, inside.y]), "robot start")]
    for rec, msg in cases:
        f.write_text(json.dumps([good[1], rec]))
        assert main(["experiment", "--scenario-file", str(f), "--modes", "uninformed"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and msg in err[0], err
    f.write_text("{not json")
    assert main(["experiment", "--scenario-file", str(f)]) == 2
    assert "not a list of scenarios" in capsys.readouterr().err
