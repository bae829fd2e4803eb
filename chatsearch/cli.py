"""The command line. The only place that prints results and sets exit codes:
0 success, 2 bad input (one line on stderr, no traceback)."""

from __future__ import annotations

import argparse
import json
import sys

from chatsearch.errors import ChatsearchError


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line (exit 2)."""

    def error(self, message: str):  # noqa: D401
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def _maps_list(args) -> int:
    from chatsearch.world.regions import DEFAULT_MAP, list_regions, load_region

    rows = []
    for name in list_regions():
        m = load_region(name)
        rows.append({"name": name, "width_m": round(m.width, 1), "height_m": round(m.height, 1),
                     "buildings": len(m.buildings), "entrances": len(m.entrances), "roads": len(m.roads),
                     "default": name == DEFAULT_MAP})
    if args.json:
        print(json.dumps({"n": len(rows), "default": DEFAULT_MAP, "maps": rows}))
        return 0
    from rich.console import Console
    from rich.table import Table

    t = Table(title=f"{len(rows)} bundled regions (real OpenStreetMap data, ODbL)")
    for col in ("name", "size", "buildings", "entrances", "roads"):
        t.add_column(col, justify="left" if col == "name" else "right")
    for r in rows:
        mark = " (default)" if r["default"] else ""
        t.add_row(r["name"] + mark, f"{r['width_m']:.0f} x {r['height_m']:.0f} m", str(r["buildings"]),
                  str(r["entrances"]), str(r["roads"]))
    Console().print(t)
    return 0


def _maps_show(args) -> int:
    from rich.console import Console

    from chatsearch.ui.mapview import MapView
    from chatsearch.world.regions import load_map

    m = load_map(args.map)
    if args.width is not None and args.width < 8:
        raise ChatsearchError(f"--width {args.width} is too narrow; give at least 8 columns")
    Console().print(MapView(m, max_width=args.width))
    return 0


class _RichProgress:
    """A progress callback ``(stage, done, total)`` drawn as rich bars on stderr."""

    def __enter__(self):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.p = Progress(TextColumn("{task.description:<16}"), BarColumn(), MofNCompleteColumn(),
                          TimeElapsedColumn(), console=Console(stderr=True), transient=False)
        self.tasks: dict[str, int] = {}
        self.p.__enter__()
        return self

    def __call__(self, stage: str, done: int, total: int) -> None:
        if stage not in self.tasks:
            self.tasks[stage] = self.p.add_task(stage, total=total)
        self.p.update(self.tasks[stage], completed=done, total=total)

    def __exit__(self, *exc):
        self.p.__exit__(*exc)


def _data_config(args):
    from chatsearch.ground.data import DataConfig

    teacher = getattr(args, "stage2_teacher", "fitted")
    if getattr(args, "small", False):  # a quick, tiny configuration (tests, smoke runs): procedural maps only
        return DataConfig(stage1_maps=6, stage2_maps=6, points_per_relation=8, crowd_train_per_relation=105,
                          crowd_test_per_relation=140, stage2_teacher=teacher, train_regions_in_synthetic=False)
    return DataConfig(stage2_teacher=teacher, train_regions_in_synthetic=not getattr(args, "procedural_only", False))


def _build_data(args):
    from chatsearch.ground.data import build_data

    with _RichProgress() as prog:
        return build_data(_data_config(args), root=getattr(args, "data_dir", None), force=getattr(args, "force", False),
                          progress=prog)


def _data(args) -> int:
    import json as _json

    from chatsearch.ground.data import PointSet, load_crowd_csv

    paths = _build_data(args)
    meta = _json.loads(paths.meta.read_text())
    s1, s2 = PointSet.load(paths.stage1), PointSet.load(paths.stage2)
    tr, te = load_crowd_csv(paths.crowd_train), load_crowd_csv(paths.crowd_test)
    print(f"data {meta['digest']} in {paths.root}")
    def where(ps):
        real = sum(not k.startswith("procedural:") for k in ps.maps)
        return f"{len(ps.maps) - real} procedural maps" + (f" and {real} training regions" if real else "")

    print(f"  stage 1 (hard expert labels): {len(s1)} points on {where(s1)}")
    teacher = "expert fitted on the training crowd" if meta.get("stage2_teacher") else "literature-default expert"
    print(f"  stage 2 (soft labels, {int(s2.n.max())} draws each from the {teacher}): {len(s2)} points on {where(s2)}")
    print(f"  stage 3 (SIMULATED crowd, {len(meta['train_regions'])} regions): {len(tr)} judgements")
    print(f"  test    (SIMULATED crowd, {len(meta['test_regions'])} held-out regions): {len(te)} judgements")
    return 0


def _train(args) -> int:
    import json as _json
    import time
    from pathlib import Path

    from chatsearch.ground.data import load_crowd_csv
    from chatsearch.ground.evaluate import fit_expert
    from chatsearch.paths import models_dir

    if args.arch == "parser":
        return _train_parser(args)
    init = None
    if args.arch != "expert" and args.init:  # check the file before any long work
        from chatsearch.ground.fplgn import load_weights

        init = load_weights(args.init, args.arch)[0].state_dict()
    paths = _build_data(args)
    out = Path(args.out) if args.out else models_dir()
    out.mkdir(parents=True, exist_ok=True)
    if args.arch == "expert":
        crowd = load_crowd_csv(args.crowd or paths.crowd_train)
        t = time.perf_counter()
        with _RichProgress() as prog:
            ex, train_nll = fit_expert(crowd, restarts=args.restarts, seed=args.seed, progress=prog)
        wall = time.perf_counter() - t
        meta = _json.loads(paths.meta.read_text())
        dest = out / "expert_params.json"
        ex.save(dest, {"data_digest": meta["digest"], "crowd_file": str(args.crowd or "simulated crowd_train.csv"),
                       "judgements": len(crowd), "seed": args.seed, "restarts": args.restarts,
                       "command": "chatsearch train --arch expert" + (f" --crowd {args.crowd}" if args.crowd else ""),
                       "wall_time_s": round(wall, 1), "train_nll": {k: round(v, 4) for k, v in train_nll.items()}})
        print(f"fitted expert parameters ({len(crowd)} judgements, {wall:.0f} s) -> {dest}")
        return 0
    return _train_lgn(args, paths, out, init)


def _train_parser(args) -> int:
    """The parser's LoRA adapter: written to --runs (default runs/parser); copied over the shipped
    one only with --out."""
    import shutil
    from pathlib import Path

    from chatsearch.parse.finetune import TRAIN_DEFAULTS, train_adapter

    runs = Path(args.runs if args.runs != "runs" else "runs/parser")
    kw = dict(TRAIN_DEFAULTS)
    if args.epochs:
        kw["epochs"] = float(args.epochs)
    if args.lr:
        kw["lr"] = args.lr
    meta = train_adapter(runs, seed=args.seed, log=lambda m: print(m, flush=True), **kw)
    made = runs / "parser-lora.gguf"
    print(f"adapter ({meta['steps']} steps, {meta['train_minutes']} min) -> {made}")
    if args.out:
        dest = Path(args.out) / made.name
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(made, dest)
        (Path(args.out) / "parser-lora.json").write_text((runs / "train_meta.json").read_text())
        print(f"copied to {dest}")
    return 0


def _train_lgn(args, paths, out, init) -> int:
    import json as _json
    import sys as _sys
    from pathlib import Path

    import torch
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from chatsearch.ground.fplgn import save_weights
    from chatsearch.ground.train import StageConfig, TrainConfig, train

    if args.device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    elif args.device == "cuda" and not torch.cuda.is_available():
        raise ChatsearchError("--device cuda: no CUDA device here; use --device cpu (or auto)")
    else:
        device = args.device
    stages = (1, 2, 3) if args.stage == "all" else (int(args.stage),)
    tcfg = TrainConfig(arch=args.arch, stages=stages, seed=args.seed, device=device)
    if args.epochs or args.lr:
        tcfg.stage = {k: StageConfig(args.epochs or v.epochs, args.lr or v.lr, v.patience, v.step, v.gamma,
                                     v.batch_images) for k, v in tcfg.stage.items()}
    if getattr(args, "small", False):
        tcfg.max_images = 16
    name = args.name or args.arch
    meta = _json.loads(paths.meta.read_text())
    common = {"arch": args.arch, "name": name, "stages": list(stages), "seed": args.seed,
              "data_digest": meta["digest"], "train_config": tcfg.to_dict(), "device": device,
              "command": "chatsearch " + " ".join(_sys.argv[1:])}
    con = Console(stderr=True)
    net = history = wall = None
    with Progress(TextColumn("{task.description:<24}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[info]}"), console=con) as prog:
        task = None
        for ev in train(paths, tcfg, init_state=init):
            if ev["event"] == "stage":
                con.print(f"stage {ev['stage']}: {ev['train_images']} training images, {ev['val_images']} validation")
            elif ev["event"] == "batch":
                desc = f"stage {ev['stage']} epoch {ev['epoch']}"
                if task is None:
                    task = prog.add_task(desc, total=ev["total"], info="")
                prog.update(task, description=desc, completed=ev["done"], total=ev["total"])
            elif ev["event"] == "epoch":
                prog.update(task, info=f"train {ev['train_nll']:.4f} val {ev['val_nll']:.4f} best {ev['best']:.4f}")
                con.print(f"  stage {ev['stage']} epoch {ev['epoch']:3d}  train NLL {ev['train_nll']:.4f}  "
                          f"val NLL {ev['val_nll']:.4f}  lr {ev['lr']:.2g}  {ev['wall_s']:.0f} s")
            elif ev["event"] == "checkpoint":  # the stage's best so far, resumable with --init
                ckpt = Path(args.runs) / f"{name}.stage{ev['stage']}.best.safetensors"
                save_weights(ev["model"], ckpt, {**common, "stage": ev["stage"], "epoch": ev["epoch"],
                                                  "val_nll": ev["val_nll"], "history": ev["history"]})
            elif ev["event"] == "done":
                net, history, wall = ev["model"], ev["history"], ev["wall_s"]
    dest = out / f"{name}.safetensors"
    save_weights(net.cpu(), dest, {**common, "history": history, "wall_time_s": round(wall, 1)},
                 half=(args.arch == "clgn"))
    print(f"{name}: trained stages {', '.join(map(str, stages))} in {wall / 60:.1f} min -> {dest}")
    return 0


def _available_grounders(views: int | None = None):
    """name -> grounder, and name -> why it is missing, for the evaluation (the learned ones
    averaging ``views`` dihedral views; default: the grounder's)."""
    from chatsearch.ground.base import get_grounder, grounder_names
    from chatsearch.ground.chance import ChanceGrounder

    found, missing = {}, {}
    for name in ("fplgn", "expert", "clgn", "fplgn_stage3only"):
        if name not in grounder_names():
            missing[name] = "not implemented yet"
            continue
        try:
            g = get_grounder(name, **({"views": views} if views and name != "expert" else {}))
        except ChatsearchError as e:
            missing[name] = str(e)
            continue
        if name == "expert" and not g.fitted:
            missing[name] = "no fitted parameters (models/expert_params.json); run `chatsearch train --arch expert`"
            continue
        found[name] = g
    found["chance"] = ChanceGrounder(seed=0)
    return found, missing


def _evaluate(args) -> int:
    import json as _json
    from pathlib import Path

    from chatsearch.ground.data import load_crowd_csv
    from chatsearch.ground.evaluate import evaluate

    crowd_file = args.crowd or _build_data(args).crowd_test
    crowd = load_crowd_csv(crowd_file)
    models, missing = _available_grounders(args.views)
    with _RichProgress() as prog:
        ev = evaluate(models, crowd, missing, progress=prog)
        ref = None
        if args.reference and not args.crowd:  # the simulator's own semantics: the floor on this data
            from chatsearch.ground.crowd import CrowdOracle, population
            cfg = _data_config(args)
            ref = evaluate({"crowd-oracle": CrowdOracle(population(cfg.annotators, seed=cfg.seed))}, crowd)
    summary = ev.summary()
    summary["crowd"] = str(crowd_file) if args.crowd else "simulated crowd, 14 held-out regions"
    summary["views"] = {k: len(g.views) for k, g in models.items() if hasattr(g, "views")}
    if ref is not None:
        summary["reference"] = ref.summary()["models"]
    if args.png:
        from chatsearch.ui.figures import nll_histograms_png

        d = Path(args.png)
        d.mkdir(parents=True, exist_ok=True)
        summary["png"] = str(nll_histograms_png(ev.nll, d / "nll_histograms.png",
                                                f"per-judgement NLL on {summary['crowd']} (n={ev.n})"))
    if args.json:
        print(_json.dumps(summary))
        return 0
    from rich.console import Console
    from rich.table import Table

    con = Console()
    t = Table(title=f"NLL per judgement, {summary['crowd']} (n = {ev.n})")
    t.add_column("model")
    t.add_column("mean NLL", justify="right")
    t.add_column("SD", justify="right")
    for k, v in summary["models"].items():
        t.add_row(k, f"{v['mean_nll']:.3f}", f"{v['sd_nll']:.3f}")
    for k, why in missing.items():
        t.add_row(k, "missing", why)
    for k, v in summary.get("reference", {}).items():
        t.add_row(f"[dim]{k} (simulator's own semantics: the floor, not a model)[/dim]",
                  f"[dim]{v['mean_nll']:.3f}[/dim]", f"[dim]{v['sd_nll']:.3f}[/dim]")
    con.print(t)
    tt = Table(title="paired tests (per judgement)")
    for c in ("pair", "mean diff", "t-test p", "Wilcoxon p"):
        tt.add_column(c, justify="left" if c == "pair" else "right")
    for k, v in summary["tests"].items():
        tt.add_row(k.replace("_vs_", " vs "), f"{v['mean_diff']:+.4f}", f"{v['p']:.2g}", f"{v['p_wilcoxon']:.2g}")
    con.print(tt)
    if args.png:
        con.print(f"histograms: {summary['png']}")
    return 0


def _ground(args) -> int:
    from rich.console import Console

    from chatsearch.ground.base import get_grounder, observation_likelihood
    from chatsearch.ui.mapview import MapView
    from chatsearch.vocab import Observation, canonical_relation
    from chatsearch.world.regions import load_map
    from chatsearch.world.types import Grid

    m = load_map(args.map)
    rel, neg = canonical_relation(args.relation)
    b = m.building(args.landmark)
    obs = Observation(args.target, rel, b.id, negated=neg != args.negated)
    g = get_grounder(args.grounder)
    grid = Grid.for_map(m, args.cell)
    p = observation_likelihood(g, obs, m, grid)
    caption = (f"p({obs}) by {g.name}: min {p.min():.3f}, max {p.max():.3f}, "
               f"mean {p.mean():.3f} over {grid.shape[0]}x{grid.shape[1]} cells of {grid.cell:g} m")
    Console().print(MapView(m, heat=p, heat_grid=grid, heat_max=1.0, highlight=b.id, caption=caption))
    if args.png:
        from chatsearch.ui.figures import likelihood_png

        print(f"figure: {likelihood_png(m, grid, p, args.png, f'{m.name}: {obs} ({g.name})', highlight=b.id)}")
    return 0


def _make_parser(name: str, llm: str | None = None):
    """The named parser. ``llm`` (the default) falls back to the rule-based parser, with a
    warning, only when no model was asked for and the default one cannot load; a model given
    with --llm or CHATSEARCH_LLM that cannot load is an error (exit 2)."""
    import os

    from chatsearch.parse.base import get_parser

    if name not in ("llm", "llm-frontend"):
        return get_parser(name)
    try:
        return get_parser(name, model_path=llm)
    except ImportError as e:
        err: ChatsearchError = ChatsearchError(f"llama-cpp-python is not installed ({e}); run `make install`")
    except ChatsearchError as e:
        err = e
    if llm or os.environ.get("CHATSEARCH_LLM"):
        raise err
    print(f"chatsearch: the LLM parser is unavailable ({err}); using the rule-based parser", file=sys.stderr)
    return get_parser("rules")


def _landmark_names(spec: str) -> tuple[str, ...]:
    """--landmarks: comma-separated names, or a JSON file (a list, or an object with "landmarks",
    such as one benchmark record)."""
    import json as _json
    from pathlib import Path

    if spec.endswith(".json"):
        p = Path(spec)
        if not p.is_file():
            raise ChatsearchError(f"--landmarks {spec}: no such file; give 'a,b,c' or a JSON file of names")
        try:
            d = _json.loads(p.read_text(encoding="utf-8"))
        except (_json.JSONDecodeError, UnicodeDecodeError) as e:
            raise ChatsearchError(f"--landmarks {spec}: not JSON ({e})") from None
        names = d.get("landmarks") if isinstance(d, dict) else d
        if not isinstance(names, list) or not all(isinstance(x, str) for x in names):
            raise ChatsearchError(f"--landmarks {spec}: expected a list of names or {{\"landmarks\": [...]}}")
    else:
        names = spec.split(",")
    names = [" ".join(x.lower().split()) for x in names if x.strip()]
    if not names:
        raise ChatsearchError("--landmarks: no names given; use 'building 1,city library,...'")
    return tuple(dict.fromkeys(names))


def _parse(args) -> int:
    import json as _json

    from chatsearch.parse.base import ParseContext
    from chatsearch.parse.evaluate import utterance_of

    targets = tuple(t.strip().lower() for t in args.targets.split(",") if t.strip())
    if not targets:
        raise ChatsearchError("--targets: give at least one target, e.g. --targets bag,person")
    if args.landmarks:
        if args.map:
            raise ChatsearchError("give --map or --landmarks, not both")
        if args.landmarks.endswith(".json") and args.targets == "bag":  # a benchmark record names its targets
            import json as _j
            from pathlib import Path as _P

            try:
                d = _j.loads(_P(args.landmarks).read_text(encoding="utf-8"))
                if isinstance(d, dict) and isinstance(d.get("targets"), list) and d["targets"]:
                    targets = tuple(str(t).lower() for t in d["targets"])
            except (OSError, ValueError):
                pass  # _landmark_names says what is wrong
        ctx = ParseContext(_landmark_names(args.landmarks), targets)
    else:
        from chatsearch.world.regions import load_map

        ctx = ParseContext.from_map(load_map(args.map), targets)
    parser = _make_parser(args.parser, args.llm)
    lines = args.sentences or [ln.rstrip("\n") for ln in sys.stdin]
    status = 0
    for text in lines:
        u = utterance_of(parser, text, ctx)
        obs = [type(o)(o.target, o.relation, ctx.canonical(o.landmark), o.negated) for o in u.fusable()]
        if u.unknown and not obs:
            status = 2
        if args.json:
            print(_json.dumps({"sentence": text, **u.to_dict(), "observations": [o.to_dict() for o in obs]},
                              ensure_ascii=False))
            continue
        print(f"{text}\n  [{u.kind}]")
        for o in obs:
            print(f"  - {o}")
        for o in u.about:
            print(f"  ? {o}")
        for c in u.corrections:
            print(f"  ~ {c.target} {'not ' if c.negated else ''}{c.relation} {c.place}")
        for n in u.notes():
            print(f"  ! {n}")
        if not obs and not u.notes() and not u.corrections:
            print("  (no location information)")
    return status


def _parse_eval(args) -> int:
    import json as _json

    from chatsearch.parse.evaluate import FIELDS, evaluate_parser, load_benchmark

    records = load_benchmark(args.file)
    parser = _make_parser(args.parser, args.llm)
    if hasattr(parser, "warm_up"):  # the prompt prefix cached: the first record's latency is like the rest
        parser.warm_up(records[0].context)
    with _RichProgress() as prog:
        rep = evaluate_parser(parser, records, progress=prog)
    s = rep.summary(parser.name, getattr(parser, "model_path", None))
    if args.details:
        from pathlib import Path

        Path(args.details).write_text("".join(_json.dumps(d, ensure_ascii=False) + "\n" for d in rep.details),
                                      encoding="utf-8")
    if args.json:
        print(_json.dumps(s))
        return 0
    from rich.console import Console
    from rich.table import Table

    con = Console()
    con.print(f"[bold]{parser.name}[/bold] on {args.file}: exact-record accuracy {s['accuracy']:.1%} "
              f"({rep.correct}/{rep.n}); latency median {s['latency_ms']['median']:.1f} ms, "
              f"p95 {s['latency_ms']['p95']:.1f} ms; dangerous errors {rep.dangerous}"
              + (f"; kind accuracy {s['kind_accuracy']:.1%}" if s["kind_accuracy"] is not None else ""))
    con.print("per-field accuracy: " + ", ".join(f"{f} {s['field_accuracy'][f]:.1%}" for f in FIELDS))
    rels = sorted({e for e, _ in rep.confusion} | {g for _, g in rep.confusion})
    t = Table(title="relation confusion (rows: expected, columns: predicted)")
    t.add_column("")
    for r in rels:
        t.add_column(r[:6], justify="right")
    for e in rels:
        if any(rep.confusion[(e, g)] for g in rels):
            t.add_row(e, *[str(rep.confusion[(e, g)] or "") for g in rels])
    con.print(t)
    for f in rep.failures[:20]:
        con.print(f"[red]x[/red] {f['id']}: {f['sentence']!r}: expected {f['expected']}, got {f['got']}")
    return 0


def _experiment(args) -> int:
    import json as _json

    args.scenarios_given = args.scenarios is not None
    args.scenarios = 150 if args.scenarios is None else args.scenarios

    import numpy as np

    from chatsearch.sim.experiment import ExperimentConfig, run_experiment, success_curve, summarize

    grounder = args.grounder
    if args.scenario_file:
        from chatsearch.sim.experiment import _file_scenarios

        n = len(_file_scenarios(args.scenario_file))  # a bad file stops here, one line, exit 2
        if n == 0:
            raise ChatsearchError(f"{args.scenario_file}: no scenarios in the file")
        args.scenarios = min(args.scenarios, n) if args.scenarios_given else n
    cfg = ExperimentConfig(scenarios=args.scenarios, modes=tuple(args.modes), step_limit=args.step_limit,
                           parser=args.parser, grounder=grounder, epsilon=args.epsilon, seed=args.seed,
                           policy=args.policy, cameras=args.cameras, tpr=args.tpr, tnr=args.tnr,
                           scenario_file=args.scenario_file)
    results = None
    with _RichProgress() as prog:
        for ev in run_experiment(cfg, workers=args.workers, ray_address=args.ray):
            if ev["event"] == "scenario":
                prog("scenarios", ev["done"], ev["total"])
            else:
                results = ev["results"]
    summary = summarize(cfg, results)
    limits = np.linspace(0, cfg.step_limit, 101)
    curves = {m: (limits, success_curve(results, m, limits)) for m in cfg.modes}
    if args.png:
        from chatsearch.ui.figures import success_png

        summary["png"] = str(success_png(curves, args.png, f"success rate vs step limit, {len(results)} "
                                         "scenarios (simulated operator and world)"))
    if args.json:
        print(_json.dumps(summary))
        return 0
    from rich.console import Console
    from rich.table import Table

    from chatsearch.ui.plot import line_plot

    con = Console()
    t = Table(title=f"steps to find the target, {len(results)} scenarios (SIMULATED operator), "
                    f"limit {cfg.step_limit}")
    for c in ("mode", "mean steps", "SD", "success", "sentences", "parse errors"):
        t.add_column(c, justify="left" if c == "mode" else "right")
    for m, v in summary["modes"].items():
        t.add_row(m, f"{v['mean_steps']:.0f}", f"{v['sd_steps']:.0f}", f"{v['success_rate']:.0%}",
                  str(v["sentences"]), str(v["parse_errors"]))
    con.print(t)
    con.print(line_plot(curves, width=min(70, con.width - 10), y_label="success rate", x_label="step limit"))
    for k, v in summary["tests"].items():
        con.print(f"{k.replace('_vs_', ' vs ')}: paired t p = {v['p']:.2g}, Wilcoxon p = {v['p_wilcoxon']:.2g}")
    return 0


def _default_grounder(name: str | None):
    """The named grounder; by default FP-LGN when its weights load, else the expert model."""
    from chatsearch.ground.base import get_grounder

    if name:
        return get_grounder(name)
    try:
        return get_grounder("fplgn")
    except ChatsearchError as e:
        print(f"chatsearch: FP-LGN unavailable ({e}); using the expert model", file=sys.stderr)
        return get_grounder("expert")


def _session_parts(args, grounder: str | None = None):
    return _make_parser(args.parser, args.llm), _default_grounder(args.grounder or grounder)


def _check_session_args(args) -> None:
    if args.seed < 0:
        raise ChatsearchError(f"--seed {args.seed}: give a seed of 0 or more")
    if getattr(args, "steps", 0) < 0:
        raise ChatsearchError(f"--steps {args.steps}: give 0 or more robot steps per sentence")
    if not 0.0 <= getattr(args, "epsilon", 0.05) <= 1.0:
        raise ChatsearchError(f"--epsilon {args.epsilon}: human reliability mixing lies in [0, 1]")
    if getattr(args, "interval", 1) < 1:
        raise ChatsearchError(f"--interval {args.interval}: the operator needs at least 1 step between sentences")
    if getattr(args, "max_steps", 1) < 1:
        raise ChatsearchError(f"--max-steps {args.max_steps}: give at least 1 step")


def _chat(args) -> int:
    import time as _time
    from pathlib import Path

    from rich.console import Console

    from chatsearch.paths import cache_dir
    from chatsearch.sim.scenario import random_scenario
    from chatsearch.sim.session import SearchSession, SessionLog, read_log
    from chatsearch.ui.chat import ChatLoop
    from chatsearch.world.regions import DEFAULT_MAP

    _check_session_args(args)
    if args.script and args.script != "-":
        try:
            lines = open(args.script, encoding="utf-8", errors="replace").read().splitlines()
        except OSError as e:
            raise ChatsearchError(f"cannot read the script {args.script}: {e.strerror or e}") from None
    else:
        lines = None
    header = read_log(args.resume)[0] if args.resume else None  # a corrupt log stops here, untouched
    parser, grounder = _session_parts(args, header.get("grounder") if header else None)
    log_path = args.log or args.resume or str(cache_dir() / "sessions" / _time.strftime("chat-%Y%m%d-%H%M%S.jsonl"))
    if args.resume:
        session = SearchSession.resume(args.resume, parser, grounder)
        same = Path(log_path).resolve() == Path(args.resume).resolve()
        if not same:  # a new log starts with everything the old one holds
            try:
                Path(log_path).parent.mkdir(parents=True, exist_ok=True)
                Path(log_path).write_text(Path(args.resume).read_text(encoding="utf-8"), encoding="utf-8")
            except OSError as e:
                raise ChatsearchError(f"cannot write the session log {log_path}: {e.strerror or e}") from None
        session.log = SessionLog(log_path)
    else:
        spec = args.map or DEFAULT_MAP
        if Path(spec).is_file():  # the log names the file so a resume elsewhere finds it
            spec = str(Path(spec).resolve())
        log = SessionLog(log_path)
        scen = random_scenario(spec, args.seed)
        session = SearchSession(scen, parser, grounder, epsilon=args.epsilon, policy=args.policy, seed=args.seed,
                                log=log)
        log.write(session.header())
    interactive = lines is None and args.script != "-" and sys.stdin.isatty()
    con = Console()
    print(f"session log: {log_path}" + (f" (resumed at step {session.step}; scenario and settings from the log)"
                                        if args.resume else ""), file=sys.stderr)
    loop = ChatLoop(session, con, steps_per_sentence=args.steps, live=interactive and con.is_terminal)
    if interactive:
        loop.run_interactive(cache_dir() / "chat_history")
    else:
        if lines is None:
            sys.stdin.reconfigure(errors="replace")  # a binary paste must not end the session
        loop.run_script(lines if lines is not None else (ln.rstrip("\n") for ln in sys.stdin))
    session.log.close()
    return 0


def _demo(args) -> int:
    import time as _time

    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    from chatsearch.sim.operator import SimulatedOperator, render
    from chatsearch.sim.scenario import random_scenario
    from chatsearch.sim.session import SearchSession
    from chatsearch.ui.chat import ChatLoop
    from chatsearch.world.regions import DEFAULT_MAP

    _check_session_args(args)
    parser, grounder = _session_parts(args)
    scen = random_scenario(DEFAULT_MAP, args.seed)
    session = SearchSession(scen, parser, grounder, policy=args.policy, seed=args.seed)
    op = SimulatedOperator.sample(args.seed, interval=args.interval)
    con = Console()
    loop = ChatLoop(session, con)
    t0 = _time.perf_counter()
    con.print(Text(f"chatsearch demo (SIMULATED operator and world) on {DEFAULT_MAP}, seed {args.seed}: "
                   f"parser {parser.name}, grounder {grounder.name}", style="bold"))
    loop.announce()
    live = Live(loop.screen(), console=con, refresh_per_second=10) if con.is_terminal else None
    if live:
        live.start()
    try:
        while not session.found and session.step < args.max_steps:
            obs = op.observe(session.world, session.step)
            if obs is not None:
                text = render(obs, op.rng)
                res = session.say(text)
                said = "; ".join(str(o) for o in res.observations) or "nothing"
                con.print(Text(f"[step {session.step}] operator (simulated) types: {text!r} -> "
                               f"{said}{'' if res.fused else ' (not fused: ' + str(res.error) + ')'}"))
                if not live:
                    con.print(loop.screen())
            for _ in session.steps(1):
                pass
            if live and session.step % 2 == 0:
                live.update(loop.screen())
    finally:
        if live:
            live.update(loop.screen())
            live.stop()
    status = loop.found_message() if session.found else f"not found within {args.max_steps} steps"
    if not live:
        con.print(loop.screen(status=status))
    con.print(Text(f"{status} ({_time.perf_counter() - t0:.1f} s wall)", style="bold green" if session.found else "bold"))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="chatsearch", description="Tell a search robot, in plain language, where to look.")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)
    maps = sub.add_parser("maps", help="list the bundled maps or draw one")
    msub = maps.add_subparsers(dest="maps_command", parser_class=_Parser)
    ml = msub.add_parser("list", help="the bundled regions: name, size, buildings")
    ml.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ml.set_defaults(func=_maps_list)
    ms = msub.add_parser("show", help="draw a map in the terminal")
    ms.add_argument("map", nargs="?", default=None,
                    help="bundled region name or a .geojson/.osm/.osm.pbf file (default: the default region)")
    ms.add_argument("--width", type=int, default=None, help="at most this many columns (default: terminal width)")
    ms.set_defaults(func=_maps_show)
    maps.set_defaults(func=_maps_list, json=False)

    def parser_args(sp):
        sp.add_argument("--parser", default="llm", choices=["llm", "llm-frontend", "rules"],
                        help="llm (default: the tuned model under a per-sentence grammar), llm-frontend (the "
                        "untuned model behind a rule front end) or rules (the deterministic baseline)")
        sp.add_argument("--llm", default=None, metavar="FILE.gguf",
                        help="GGUF for --parser llm (default: $CHATSEARCH_LLM, else the bundled SmolLM2-135M)")

    def session_args(sp):
        parser_args(sp)
        sp.add_argument("--grounder", default=None, help="fplgn or expert (default: fplgn when its weights load)")
        sp.add_argument("--seed", type=int, default=0, help="scenario and detector seed")
        sp.add_argument("--policy", default="mass", choices=["mass", "map"], help="robot goal rule (default mass)")

    ch = sub.add_parser("chat", help="the interactive search (the default command)")
    session_args(ch)
    ch.add_argument("--map", default=None, help="bundled region or map file (default: the default region)")
    ch.add_argument("--script", default=None, metavar="FILE", help="read the lines from FILE ('-' = stdin)")
    ch.add_argument("--log", default=None, metavar="FILE.jsonl", help="session log (default: a new file in the cache)")
    ch.add_argument("--resume", default=None, metavar="FILE.jsonl", help="replay this log and go on appending to it")
    ch.add_argument("--steps", type=int, default=10, help="robot steps after each fused sentence (default 10)")
    ch.add_argument("--epsilon", type=float, default=0.05, help="human reliability mixing (default 0.05)")
    ch.set_defaults(func=_chat)
    de = sub.add_parser("demo", help="a non-interactive search with the simulated operator typing")
    session_args(de)
    de.add_argument("--interval", type=int, default=30, help="steps between operator sentences")
    de.add_argument("--max-steps", type=int, default=3000)
    de.set_defaults(func=_demo)

    pa = sub.add_parser("parse", help="parse sentences (arguments, or stdin lines) into observations")
    pa.add_argument("sentences", nargs="*")
    pa.add_argument("--map", default=None, help="the map whose places the sentences name (default: the default region)")
    pa.add_argument("--landmarks", default=None, metavar="NAMES|FILE.json",
                    help="the place names to use instead of a map: 'a,b,c', or a JSON file with a list of names "
                    "(or an object with \"landmarks\")")
    pa.add_argument("--targets", default="bag", help="comma-separated targets of the scenario")
    parser_args(pa)
    pa.add_argument("--json", action="store_true", help="JSON lines")
    pa.set_defaults(func=_parse)
    pe = sub.add_parser("parse-eval", help="batch-evaluate a parser on a JSONL benchmark")
    pe.add_argument("file")
    parser_args(pe)
    pe.add_argument("--json", action="store_true")
    pe.add_argument("--details", default=None, metavar="FILE.jsonl", help="write every record's result to FILE")
    pe.set_defaults(func=_parse_eval)

    ex = sub.add_parser("experiment", help="the collaborative search experiment (Table II)")
    ex.add_argument("--scenarios", type=int, default=None, help="how many (default 150, or all of --scenario-file)")
    ex.add_argument("--scenario-file", default=None, metavar="FILE.json",
                    help="run these scenarios (a JSON list of scenario records) instead of random ones")
    ex.add_argument("--modes", nargs="+", default=["human-robot", "robot-only", "human-only", "uninformed"])
    ex.add_argument("--workers", type=int, default=1)
    ex.add_argument("--step-limit", type=int, default=10_000)
    ex.add_argument("--parser", default="rules", choices=["llm", "llm-frontend", "rules"],
                    help="parser of the simulated operator's sentences (default rules, as Table II was measured)")
    ex.add_argument("--grounder", default="fplgn", help="fplgn (default) or expert, ...")
    ex.add_argument("--epsilon", type=float, default=0.05)
    ex.add_argument("--seed", type=int, default=0)
    ex.add_argument("--policy", default="map", choices=["map", "mass"],
                    help="robot goal rule: map (default, the paper's: the MAP cell) or mass (see README)")
    ex.add_argument("--cameras", type=int, default=24, help="security cameras per scenario")
    ex.add_argument("--tpr", type=float, default=0.8, help="detector true-positive rate")
    ex.add_argument("--tnr", type=float, default=0.8, help="detector true-negative rate")
    ex.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run scenarios as Ray tasks on this cluster (ray://HOST:10001, auto) or 'local'")
    ex.add_argument("--json", action="store_true")
    ex.add_argument("--png", default=None, metavar="FILE")
    ex.set_defaults(func=_experiment)

    def data_args(sp):
        sp.add_argument("--data-dir", default=None, help="data directory (default: the cache, keyed by the config)")
        sp.add_argument("--small", action="store_true", help="a tiny configuration for smoke runs")
        sp.add_argument("--stage2-teacher", choices=["fitted", "default"], default="fitted",
                        help="stage 2's soft labels from the expert fitted on the training crowd (default) or "
                             "with the literature-default parameters")
        sp.add_argument("--procedural-only", action="store_true",
                        help="stages 1-2 on procedural towns only, not also on the crowd's training regions "
                             "(the data before session 5)")

    d = sub.add_parser("data", help="build the curriculum data and the simulated crowd study (cached)")
    data_args(d)
    d.add_argument("--force", action="store_true", help="rebuild even if cached")
    d.set_defaults(func=_data)

    g = sub.add_parser("ground", help="a likelihood as a heatmap over the map")
    g.add_argument("--landmark", required=True, help="building id (building 5) or OSM name")
    g.add_argument("--relation", required=True, help="a relation or a synonym (near, close to, outside ...)")
    g.add_argument("--negated", action="store_true")
    g.add_argument("--target", default="bag")
    g.add_argument("--map", default=None, help="bundled region or a map file (default: the default region)")
    g.add_argument("--grounder", default="expert")
    g.add_argument("--cell", type=float, default=1.0, help="grid cell size in metres")
    g.add_argument("--png", default=None, help="also write the likelihood as a PNG figure")
    g.set_defaults(func=_ground)

    t = sub.add_parser("train", help="train or fit a grounder")
    t.add_argument("--arch", choices=["fplgn", "clgn", "expert", "parser"], default="fplgn",
                   help="a grounder, or parser: the LoRA adapter of the LLM parser (needs the train extra)")
    t.add_argument("--stage", choices=["1", "2", "3", "all"], default="all",
                   help="curriculum stage(s) to train (FP-LGN/C-LGN); a single stage starts from --init or scratch")
    t.add_argument("--init", default=None, help="start from these weights (a .safetensors file)")
    t.add_argument("--name", default=None, help="output file name (default: the arch), e.g. fplgn_stage3only")
    t.add_argument("--epochs", type=int, default=None, help="cap every stage at this many epochs")
    t.add_argument("--lr", type=float, default=None, help="initial learning rate for every stage trained "
                   "(default: 1e-3 for stages 1-2, 5e-5 for stage 3)")
    t.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto")
    t.add_argument("--runs", default="runs", help="directory for per-stage best checkpoints (default: runs/)")
    t.add_argument("--out", default=None, help="where to write the weights/parameters (default: models/)")
    t.add_argument("--crowd", default=None, help="fit on this crowd CSV instead of the simulated training crowd")
    t.add_argument("--restarts", type=int, default=2, help="expert fit: optimiser starts per relation")
    t.add_argument("--seed", type=int, default=0)
    data_args(t)
    t.set_defaults(func=_train)

    e = sub.add_parser("evaluate", help="NLL of every available grounder on the held-out crowd (Table I)")
    e.add_argument("--json", action="store_true", help="one JSON object on stdout")
    e.add_argument("--png", default=None, metavar="DIR", help="write NLL histograms to DIR")
    e.add_argument("--crowd", default=None, help="evaluate on this crowd CSV (e.g. a real study)")
    e.add_argument("--reference", action="store_true",
                   help="also score the simulator's own mean semantics (the floor on simulated data)")
    e.add_argument("--views", type=int, choices=[1, 2, 4, 8], default=None,
                   help="dihedral views the learned grounders average (default: %d)" % 4)
    data_args(e)
    e.set_defaults(func=_evaluate)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv or ["chat"])  # plain `chatsearch` is `chatsearch chat`
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except ChatsearchError as e:
        print(f"chatsearch: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("chatsearch: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as e:  # e.g. a --png path in a folder that does not exist
        where = f"{e.filename}: " if e.filename else ""
        print(f"chatsearch: {where}{e.strerror or e}; check the path and its permissions", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
