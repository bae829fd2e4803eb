"""The collaborative target-search experiment (the paper's Table II and success-rate figure):
scenarios over the bundled regions, each run in every mode; results cached per scenario so an
interrupted run resumes; a process pool across scenarios."""

from __future__ import annotations

import hashlib
import json
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from itertools import combinations
from pathlib import Path
from typing import Iterator

import numpy as np
from scipy import stats

from chatsearch.errors import ChatsearchError
from chatsearch.paths import cache_dir
from chatsearch.fusion.detector import Detector
from chatsearch.sim.episode import ALL_MODES, ASK_MODES, POLICIES, STEP_LIMIT, World, run_episode
from chatsearch.sim.scenario import N_CAMERAS, random_scenario
from chatsearch.world.regions import list_regions

EXPERIMENT_VERSION = 10  # +1 whenever a result would change for the same config (9: the cameras question, asked first, and camera_sees_target; 10: the operator names streets, intersections and places, operator_kinds)


@dataclass(frozen=True)
class ExperimentConfig:
    scenarios: int = 150
    modes: tuple[str, ...] = ALL_MODES
    step_limit: int = STEP_LIMIT
    parser: str = "rules"
    grounder: str = "fplgn"
    epsilon: float = 0.05
    interval: int = 30
    seed: int = 0
    policy: str = "map"
    cameras: int = N_CAMERAS
    tpr: float = 0.8
    tnr: float = 0.8
    scenario_file: str | None = None  # run these scenarios (a JSON list) instead of random ones
    ask_score: str = "steps"          # human-robot-ask: how questions are scored (steps | eig)
    ask_threshold: float | None = None  # ... the score a question needs (None: the score's default)
    ask_gap: int = 5                  # ... fewest steps between two questions
    ask_delay: int = 3                # ... steps the simulated operator takes to answer
    ask_cameras: str = "first"        # ... when "Does any camera show the bag?" is asked (first | scored | never)
    # the kinds of landmark the SIMULATED operator names (("building",): the operator of version 9)
    operator_kinds: tuple[str, ...] = ("building", "street", "intersection", "place")

    def __post_init__(self):
        from chatsearch.settings import check

        check(scenarios=self.scenarios, seed=self.seed, interval=self.interval, cameras=self.cameras,
              step_limit=self.step_limit, epsilon=self.epsilon, tpr=self.tpr, tnr=self.tnr)
        bad = [m for m in self.modes if m not in ALL_MODES]
        if bad:
            raise ChatsearchError(f"unknown mode(s) {', '.join(bad)}; use: {', '.join(ALL_MODES)}")
        from chatsearch.agent.questions import SCORES

        if self.ask_score not in SCORES:
            raise ChatsearchError(f"--ask-score {self.ask_score}: use one of {', '.join(SCORES)}")
        from chatsearch.agent.questions import CAMERA_MODES

        if self.ask_cameras not in CAMERA_MODES:
            raise ChatsearchError(f"--ask-cameras {self.ask_cameras}: use one of {', '.join(CAMERA_MODES)}")
        if self.ask_gap < 1 or self.ask_delay < 0:
            raise ChatsearchError("--ask-gap needs 1 or more steps and --ask-delay 0 or more")
        if self.ask_threshold is not None and not np.isfinite(self.ask_threshold):
            raise ChatsearchError(f"--ask-threshold {self.ask_threshold}: give a finite number")
        if self.policy not in POLICIES:
            raise ChatsearchError(f"--policy {self.policy}: use one of {', '.join(POLICIES)}")
        from chatsearch.sim.operator import operator_kinds

        object.__setattr__(self, "operator_kinds", operator_kinds(self.operator_kinds))  # checked, in kind order

    def digest(self) -> str:
        d = {k: v for k, v in asdict(self).items() if k not in ("scenarios", "scenario_file")}
        # everything that changes a result: the grounder's parameters or weights, the parser's
        # model, adapter, prompt and grammar, and the code version (``registry.fingerprint``)
        from chatsearch.registry import fingerprint

        parser, grounder = _parts(self)
        d["parts"] = {"parser": fingerprint(parser), "grounder": fingerprint(grounder)}
        if any(m in ASK_MODES for m in self.modes):
            d["parts"]["chooser"] = fingerprint(_chooser_grounder())
        if self.scenario_file:  # keyed by the file's content, not its name
            d["scenario_file"] = [s.to_dict() for s in _file_scenarios(self.scenario_file)]
        return hashlib.sha256(json.dumps({**d, "v": EXPERIMENT_VERSION}, sort_keys=True).encode()).hexdigest()[:12]


def scenario_list(cfg: ExperimentConfig):
    if cfg.scenario_file:
        return _file_scenarios(cfg.scenario_file)[:cfg.scenarios]
    regions = list_regions()
    return [random_scenario(regions[k % len(regions)], cfg.seed * 100_000 + k, n_cameras=cfg.cameras)
            for k in range(cfg.scenarios)]


_FILES: dict = {}


def _file_scenarios(path: str):
    """A scenario file, loaded and validated once per process (``ScenarioError`` if bad)."""
    from chatsearch.sim.scenario import load_scenarios

    try:
        key = (path, hashlib.sha256(Path(path).read_bytes()).hexdigest())
    except OSError:
        key = (path, None)  # load_scenarios says what is wrong with it
    if key not in _FILES:
        _FILES[key] = load_scenarios(path)
    return _FILES[key]


_PARTS: dict = {}  # parser and grounder per worker process, loaded once


def _parts(cfg: ExperimentConfig):
    from chatsearch.ground.base import get_grounder
    from chatsearch.parse.base import get_parser

    key = (cfg.parser, cfg.grounder)
    if key not in _PARTS:
        # one llama.cpp thread per worker too: a pool of workers must not oversubscribe the cores
        from chatsearch.registry import supported

        _PARTS[key] = (get_parser(cfg.parser, **supported("parser", cfg.parser, n_threads=1)),
                       get_grounder(cfg.grounder))
    if "torch" in sys.modules:  # one thread wherever it runs: identical likelihoods, whatever the worker
        sys.modules["torch"].set_num_threads(1)
    return _PARTS[key]


def _chooser_grounder():
    """The grounder the robot scores its questions with: the fitted expert (fast), loaded once."""
    if "chooser" not in _PARTS:
        from chatsearch.ground.base import get_grounder

        _PARTS["chooser"] = get_grounder("expert")
    return _PARTS["chooser"]


def run_scenario(cfg: ExperimentConfig, index: int) -> dict:
    """Every mode of scenario ``index``: {"scenario", "map", mode: {"steps", "found", ...}}.
    Runs torch on one thread wherever it runs (in-process, pool, Ray), so a learned grounder
    gives bit-identical likelihoods and the cached results never depend on the worker."""
    from chatsearch.sim.operator import Asker, SimulatedOperator, Speaker

    regions = list_regions()
    scen = (_file_scenarios(cfg.scenario_file)[index] if cfg.scenario_file else
            random_scenario(regions[index % len(regions)], cfg.seed * 100_000 + index, n_cameras=cfg.cameras))
    world = World(scen, Detector(tpr=cfg.tpr, tnr=cfg.tnr))
    out = {"scenario": index, "map": scen.map_name,
           "camera_sees_target": bool(any(v[world.target_cell] for v in world.camera_views))}
    said_yes: dict = {}  # the operator's judgements on this map, shared by its two modes
    for mode in cfg.modes:
        # a mode's detector draws never depend on which other modes run; human-robot-ask draws the
        # same readings as human-robot (common random numbers: the pair differs only by the asking)
        mi = ALL_MODES.index("human-robot" if mode in ASK_MODES else mode)
        speaker = asker = None
        if mode in ("human-robot", "human-only", "human-robot-ask"):
            parser, grounder = _parts(cfg)
            op = SimulatedOperator.sample(scen.seed, interval=cfg.interval, cache=said_yes, kinds=cfg.operator_kinds)
            speaker = Speaker(op, parser, grounder)
            if mode in ASK_MODES:
                asker = Asker(op, parser, grounder, _chooser_grounder(), score=cfg.ask_score,
                              threshold=cfg.ask_threshold, gap=cfg.ask_gap, delay=cfg.ask_delay, epsilon=cfg.epsilon,
                              cameras=cfg.ask_cameras)
        res = run_episode(world, mode, np.random.default_rng([scen.seed, mi]), speak=speaker,
                          step_limit=cfg.step_limit, epsilon=cfg.epsilon, policy=cfg.policy, ask=asker)
        out[mode] = {"steps": res.steps, "found": res.found,
                     "sentences": len(speaker.transcript) if speaker else 0,
                     "parse_errors": (speaker.parse_errors if speaker else 0) + (asker.parse_errors if asker else 0)}
        if speaker is not None:  # the operator's reports per kind of landmark, and those the grounder refused
            out[mode].update(reports=speaker.reports, refused=speaker.refused)
        if asker is not None:  # the questions asked and the answers given (SIMULATED operator)
            out[mode].update(questions=len(asker.dialogue), replies=dict(asker.replies),
                             camera_replies=dict(asker.camera_replies), dialogue=asker.dialogue)
    world.map._cache.clear()  # the map is shared across scenarios: drop this one's grounder caches
    return out


def _ray_results(cfg: ExperimentConfig, todo: list[int], address: str, workers: int):
    """(index, result) pairs as Ray tasks finish. ``address`` "local" starts a local Ray
    instance with ``workers`` CPUs; anything else is a cluster address (``ray://host:10001``
    or ``auto``)."""
    try:
        import ray
    except ImportError:
        raise ChatsearchError("--ray needs Ray: pip install 'chatsearch[ray]' (or pip install ray)") from None
    started = not ray.is_initialized()
    if started:
        try:
            if address == "local":
                ray.init(num_cpus=max(1, workers), include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=address, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise ChatsearchError(f"--ray {address}: cannot connect to a Ray cluster ({e}); "
                                  "give its address (ray://HOST:10001 or auto) or 'local'") from None
    try:
        task = ray.remote(run_scenario)
        pending = {task.remote(cfg, k): k for k in todo}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def run_experiment(cfg: ExperimentConfig, workers: int = 1, root: Path | None = None,
                   ray_address: str | None = None) -> Iterator[dict]:
    """Yields ``{"event": "scenario", "done", "total", "result"}`` as scenarios finish (cached
    ones first), then ``{"event": "done", "results": [...]}``. Scenarios run in this process
    (``workers`` 1), a process pool (``workers`` > 1), or as Ray tasks (``ray_address``)."""
    root = Path(root) if root else cache_dir() / f"experiment-{cfg.digest()}"
    root.mkdir(parents=True, exist_ok=True)
    results: dict[int, dict] = {}
    todo = []
    for k in range(cfg.scenarios):
        f = root / f"scenario-{k:05d}.json"
        if f.exists():
            try:
                results[k] = json.loads(f.read_text())
                yield {"event": "scenario", "done": len(results), "total": cfg.scenarios, "result": results[k],
                       "cached": True}
                continue
            except json.JSONDecodeError:
                pass  # a half-written file from an interrupted run: redo it
        todo.append(k)

    def keep(k, r):
        results[k] = r
        tmp = root / f"scenario-{k:05d}.json.tmp"
        tmp.write_text(json.dumps(r))
        tmp.replace(root / f"scenario-{k:05d}.json")

    if ray_address:
        for k, r in _ray_results(cfg, todo, ray_address, workers):
            keep(k, r)
            yield {"event": "scenario", "done": len(results), "total": cfg.scenarios, "result": r}
    elif workers <= 1:
        for k in todo:
            keep(k, run_scenario(cfg, k))
            yield {"event": "scenario", "done": len(results), "total": cfg.scenarios, "result": results[k]}
    else:
        with ProcessPoolExecutor(workers) as pool:
            futs = {pool.submit(run_scenario, cfg, k): k for k in todo}
            for f in as_completed(futs):
                keep(futs[f], f.result())
                yield {"event": "scenario", "done": len(results), "total": cfg.scenarios,
                       "result": results[futs[f]]}
    yield {"event": "done", "results": [results[k] for k in sorted(results)]}


def summarize(cfg: ExperimentConfig, results: list[dict]) -> dict:
    """Table II (mean and SD of steps; an unfound target counts the step limit), success rates,
    and paired t / Wilcoxon tests between modes on the same scenarios."""
    modes = {}
    steps = {m: np.array([r[m]["steps"] for r in results], float) for m in cfg.modes}
    for m in cfg.modes:
        found = np.array([r[m]["found"] for r in results])
        modes[m] = {"mean_steps": float(steps[m].mean()), "sd_steps": float(steps[m].std(ddof=1)) if len(results) > 1 else 0.0,
                    "success_rate": float(found.mean()),
                    "sentences": int(sum(r[m]["sentences"] for r in results)),
                    "parse_errors": int(sum(r[m]["parse_errors"] for r in results))}
        if any("reports" in r[m] for r in results):  # the SIMULATED operator's reports per landmark kind
            rep = {k: int(sum(r[m].get("reports", {}).get(k, 0) for r in results)) for k in cfg.operator_kinds}
            total = sum(rep.values())
            modes[m].update(reports_by_kind=rep,
                            report_share={k: (v / total if total else 0.0) for k, v in rep.items()},
                            refused=int(sum(r[m].get("refused", 0) for r in results)))
        if all("camera_sees_target" in r for r in results):  # where a camera sees the target, and not
            seen = np.array([r["camera_sees_target"] for r in results])
            modes[m]["by_cameras"] = {k: {"scenarios": int(w.sum()),
                                          "mean_steps": float(steps[m][w].mean()) if w.any() else None}
                                      for k, w in (("seen", seen), ("unseen", ~seen))}
        if m in ASK_MODES:
            q = np.array([r[m].get("questions", 0) for r in results], float)
            unsure = sum(r[m].get("replies", {}).get("unsure", 0) for r in results)
            modes[m].update(questions=int(q.sum()), questions_per_scenario=float(q.mean()),
                            sd_questions=float(q.std(ddof=1)) if len(results) > 1 else 0.0,
                            replies={k: int(sum(r[m].get("replies", {}).get(k, 0) for r in results))
                                     for k in ("yes", "no", "unsure", "sentence")},
                            camera_replies={k: int(sum(r[m].get("camera_replies", {}).get(k, 0) for r in results))
                                            for k in ("yes", "no", "unsure")},
                            not_sure_share=float(unsure / q.sum()) if q.sum() else 0.0)
    tests = {}
    if len(results) > 1:
        for a, b in combinations(cfg.modes, 2):
            d = steps[a] - steps[b]
            t = stats.ttest_rel(steps[a], steps[b]) if d.any() else None
            w = stats.wilcoxon(steps[a], steps[b]) if d.any() else None
            tests[f"{a}_vs_{b}"] = {"p": float(t.pvalue) if t else 1.0, "p_wilcoxon": float(w.pvalue) if w else 1.0}
    return {"scenarios": len(results), "step_limit": cfg.step_limit, "modes": modes, "tests": tests,
            "parser": cfg.parser, "grounder": cfg.grounder, "epsilon": cfg.epsilon, "policy": cfg.policy,
            "cameras": cfg.cameras, "tpr": cfg.tpr, "tnr": cfg.tnr, "operator_kinds": list(cfg.operator_kinds),
            **({"ask": {"score": cfg.ask_score, "threshold": cfg.ask_threshold, "gap": cfg.ask_gap,
                        "delay": cfg.ask_delay, "cameras": cfg.ask_cameras}} if any(m in ASK_MODES for m in cfg.modes) else {}),
            "note": "simulated operator and simulated search world"}


def success_curve(results: list[dict], mode: str, limits: np.ndarray) -> np.ndarray:
    """Fraction of scenarios whose target was found within each step limit."""
    s = np.array([r[mode]["steps"] if r[mode]["found"] else np.inf for r in results])
    return np.array([(s <= L).mean() for L in limits])
