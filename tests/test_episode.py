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


# --- the SIMULATED operator's landmark kinds (streets, intersections, places) ----------------------

def _toy_world(target=(104.0, 55.0), places=True):
    """A toy map: building 1 east of the corner of Annankatu (y = 50) and Bulevardi (x = 100), a
    kiosk by the corner; one camera that sees the target (only what the positive path reads)."""
    from types import SimpleNamespace

    import shapely

    from chatsearch.world.types import Building, Map, Place, Road

    m = Map("toy", (0.0, 0.0, 300.0, 300.0),
            (Building("building 1", shapely.box(110.0, 60.0, 130.0, 80.0)),),
            roads=(Road(shapely.LineString([(0, 50), (300, 50)]), name="Annankatu"),
                   Road(shapely.LineString([(100, 0), (100, 300)]), name="Bulevardi")),
            places=(Place("Kiosk", "Kiosk", shapely.Point(106.0, 58.0), (("shop", "kiosk"),)),) if places else ())
    return SimpleNamespace(map=m, target_cell=(0, 0), camera_views=[np.ones((1, 1), bool)], grid=SimpleNamespace(shape=(1, 1)),
                           scenario=SimpleNamespace(target=target))


def _operator(kinds, seed=0):
    from chatsearch.lab.crowd import population
    from chatsearch.sim.operator import SimulatedOperator

    return SimulatedOperator(population()[3], np.random.default_rng(seed), interval=1, kinds=kinds)


def test_operator_names_a_street_when_it_is_the_only_option():
    """The buildings' reports all said, the (simulated) operator names the street or nothing."""
    world = _toy_world(places=False)
    op = _operator(("building", "street"))
    said = [op.observe(world, s) for s in range(60)]
    lms = [o.landmark for o in said if o is not None]
    assert "Annankatu" in lms and "Bulevardi" in lms and set(lms) <= {"building 1", "Annankatu", "Bulevardi"}
    assert op.reports["street"] == sum(lm != "building 1" for lm in lms) and said[-1] is None  # all said
    only = _operator(("street",))
    obs = only.observe(world, 0)
    assert obs.landmark in ("Annankatu", "Bulevardi") and not obs.negated
    assert obs.relation != "inside" and only.reports == {"street": 1}


def test_operator_kind_mix_is_respected():
    from chatsearch.sim.operator import KIND_MIX

    world = _toy_world()
    for kinds in (("building", "street", "intersection", "place"), ("street", "place")):
        op = _operator(kinds, seed=1)
        n = 3000
        for _ in range(n):
            op.said.clear()  # every report available every time
            op.observe(world, 0)
        total = sum(KIND_MIX[k] for k in kinds)
        for k in kinds:  # binomial SD under 0.01 at n = 3000
            assert abs(op.reports[k] / n - KIND_MIX[k] / total) < 0.03, (k, op.reports)


def test_operator_answers_about_a_street():
    from chatsearch.vocab import Observation

    world = _toy_world(target=(150.0, 51.0))
    op = _operator(("building", "street", "intersection", "place"))
    assert op.answer(world, Observation("bag", "at", "Annankatu")) == "yes"  # on the street
    assert op.answer(world, Observation("bag", "far from", "Annankatu")) == "no"
    assert op.answer(world, Observation("bag", "at", "Bulevardi")) == "no"   # 50 m away
    assert op.answer(world, Observation("bag", "inside", "Annankatu")) == "unsure"  # means nothing for a street
    assert op.answer(world, Observation("bag", "near", "Nowhere Street")) == "unsure"


def test_rendered_street_intersection_and_place_sentences():
    from chatsearch.parse.base import ParseContext
    from chatsearch.parse.rules import RuleParser
    from chatsearch.sim.operator import landmark_phrase, render
    from chatsearch.vocab import Observation

    m = _toy_world().map
    st, kiosk = m.landmark("Annankatu"), m.landmark("Kiosk")
    corner = m.landmark("corner of Annankatu and Bulevardi")
    assert landmark_phrase("at", st.id, st) == "on Annankatu"
    assert landmark_phrase("north of", st.id, st) == "north of Annankatu"
    assert landmark_phrase("at", corner.id, corner) == "at the corner of Annankatu and Bulevardi"
    assert landmark_phrase("near", kiosk.id, kiosk) == "near Kiosk"
    assert landmark_phrase("near", "building 1") == "near building 1"
    ctx, parser, rng = ParseContext.from_map(m, ("bag",)), RuleParser(), np.random.default_rng(0)
    for lm, rel in ((st, "at"), (st, "near"), (corner, "at"), (kiosk, "next to")):
        for neg in (False, True):
            obs = Observation("bag", rel, lm.id, neg)
            text = render(obs, rng, p_typo=0.0, landmark=lm)
            assert ctx.canonical_observations(parser.parse(text, ctx)) == [obs], text


def test_speaker_counts_a_refused_kind():
    """A grounder that takes buildings only: the street report is counted, not fused, no crash."""
    from chatsearch.errors import KindNotSupported
    from chatsearch.parse.rules import RuleParser
    from chatsearch.sim.operator import Speaker

    class BuildingsOnly:
        name = "buildings-only"

        def likelihood(self, obs, m, grid):
            lm = m.landmark(obs.landmark)
            if lm.kind != "building":
                raise KindNotSupported(self.name, obs.landmark, lm.kind, lm.id)
            return np.ones(grid.shape)

    world = _toy_world()
    speaker = Speaker(_operator(("street",)), RuleParser(), BuildingsOnly())
    assert speaker(world, 0, None) == [] and speaker.refused == 1 and speaker.reports == {"street": 1}
    assert len(speaker.transcript) == 1 and speaker.parse_errors == 0


def _old_observe(op, world, step):
    """The buildings-only operator of experiment version 9, verbatim but for its cache: the
    reference that ``kinds=("building",)`` must reproduce draw for draw."""
    import shapely

    from chatsearch.ground.geometry import LandmarkFeatures
    from chatsearch.lab.crowd import small_concave
    from chatsearch.sim.operator import MIN_VIEW_FRACTION, SAY_RELATIONS
    from chatsearch.vocab import Observation

    def p(b, x, y, rel):
        sil = LandmarkFeatures(world.map, b, x, y)
        hull = LandmarkFeatures(world.map, b, x, y, hull=True) if small_concave(b) else None
        return op.a.probability(rel, sil, hull)

    if step % op.interval:
        return None
    tr, tc = world.target_cell
    if any(v[tr, tc] for v in world.camera_views):
        tx, ty = world.scenario.target
        d = [shapely.distance(b.footprint, shapely.Point(tx, ty)) for b in world.map.buildings]
        found = []
        for bi in np.argsort(d)[:3]:
            b = world.map.buildings[int(bi)]
            for rel in SAY_RELATIONS:
                q = float(p(b, np.array([tx]), np.array([ty]), rel)[0])
                if q > 0.5:
                    found.append((Observation(op.target, rel, b.id), q ** 3))
        options = [(o, w) for o, w in found if o not in op.said]
        if not options:
            return None
        w = np.array([w for _, w in options])
        o = options[int(op.rng.choice(len(options), p=w / w.sum()))][0]
        op.said.add(o)
        return o
    k = int(op.rng.integers(len(world.camera_views))) if world.camera_views else None
    if k is None:
        return None
    view = world.camera_views[k] & world.reachable
    if not view.any():
        return None
    rows, cols = np.nonzero(world.reachable)
    keep = (rows % 3 == 0) & (cols % 3 == 0)
    rows, cols = rows[keep], cols[keep]
    x, y = world.grid.cell_to_world(rows, cols)
    in_view = view[rows, cols]
    cam = world.scenario.cameras[k]
    best = None
    for b in [b for b in world.map.buildings if b.footprint.distance(shapely.Point(cam.x, cam.y)) < cam.range_m]:
        for rel in SAY_RELATIONS:
            yes = p(b, x, y, rel) > 0.5
            if yes.sum() < 9:
                continue
            frac = float((yes & in_view).sum() / yes.sum())
            obs = Observation(op.target, rel, b.id, negated=True)
            if frac >= MIN_VIEW_FRACTION and obs not in op.said and (best is None or frac > best[0]):
                best = (frac, obs)
    if best:
        op.said.add(best[1])
        return best[1]
    return None


@pytest.mark.parametrize("seed", [3, 5])  # 3: no camera sees the target; 5: one does
def test_buildings_only_operator_is_the_old_one(seed):
    from chatsearch.sim.operator import SimulatedOperator

    world = World(random_scenario("helsinki-kaivokatu", seed))
    assert any(v[world.target_cell] for v in world.camera_views) == (seed == 5)
    new = SimulatedOperator.sample(seed, interval=1, kinds=("building",))
    old = SimulatedOperator.sample(seed, interval=1)
    got = [new.observe(world, s) for s in range(20)]
    want = [_old_observe(old, world, s) for s in range(20)]
    assert got == want and any(o is not None for o in got)
    assert new.rng.random() == old.rng.random()  # no extra draws
    mixed = SimulatedOperator.sample(seed, interval=1)
    assert [mixed.observe(world, s) for s in range(20)] != got  # every kind: other reports


def test_operator_kinds_option(capsys):
    from chatsearch.cli import main
    from chatsearch.errors import ChatsearchError
    from chatsearch.sim.experiment import ExperimentConfig

    assert ExperimentConfig(operator_kinds=("place", "building", "place")).operator_kinds == ("building", "place")
    with pytest.raises(ChatsearchError, match="unknown kind 'tree'"):
        ExperimentConfig(operator_kinds=("building", "tree"))
    with pytest.raises(ChatsearchError, match="at least one kind"):
        ExperimentConfig(operator_kinds=())
    assert main(["experiment", "--scenarios", "1", "--operator-kinds", "building,tree"]) == 2
    err = capsys.readouterr().err
    assert "unknown kind 'tree'" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
