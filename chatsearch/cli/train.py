"""``chatsearch train``: fit the expert, train FP-LGN / C-LGN, or the parser's adapter.

Results go to a runs directory (``--out``, default ``$CHATSEARCH_RUNS`` or ``./runs``); only
``--install`` replaces the shipped weights."""

from __future__ import annotations

import json
import sys

from chatsearch.cli._common import RichProgress, build_data, data_args, data_config
from chatsearch.errors import ChatsearchError


def _train(args) -> int:
    import time
    from pathlib import Path

    from chatsearch.lab.data import load_crowd_csv
    from chatsearch.ground.expert import fit_expert
    from chatsearch.paths import runs_dir

    if args.kinds and args.arch not in ("expert", "fplgn", "clgn"):
        raise ChatsearchError("--kinds is for --arch expert, fplgn or clgn")
    if getattr(args, "expert_prior", False) and args.arch not in ("fplgn", "clgn"):
        raise ChatsearchError("--expert-prior is for --arch fplgn or clgn")
    if getattr(args, "follow_street", None) is not None and (args.arch not in ("fplgn", "clgn") or args.follow_street < 20):
        raise ChatsearchError("--follow-street M is for --arch fplgn or clgn, with M at least 20 (metres)")
    if args.arch == "parser":
        return _train_parser(args)
    if args.stage is None:  # a crowd of one's own: stage 3 from the shipped weights; else the curriculum
        args.stage = ("3" if args.crowd and args.arch != "expert" else
                      "2+3" if args.kinds and args.arch != "expert" else "all")
    if args.kinds and args.crowd:
        raise ChatsearchError("--kinds trains on the simulated crowd's judgements about every kind of landmark; "
                              "with --crowd FILE, train on the kinds that file holds (leave one of them out)")
    if args.crowd_test and args.arch == "expert":
        raise ChatsearchError("--crowd-test is for --arch fplgn or clgn; score the expert with "
                              "`chatsearch evaluate --crowd FILE`")
    crowd = crowd_test = None
    if args.crowd:  # every row checked before any long work
        crowd = load_crowd_csv(args.crowd)
    if args.crowd_test:
        crowd_test = load_crowd_csv(args.crowd_test)
    init = None
    if args.arch != "expert" and args.init:  # check the file before any long work
        from chatsearch.ground.fplgn import load_weights

        init = _init_state(args, *load_weights(args.init, args.arch))
    elif args.arch != "expert" and ((args.crowd and args.stage == "3") or (args.kinds and args.stage in ("3", "2+3"))):
        from chatsearch.ground.fplgn import WEIGHTS, load_weights
        from chatsearch.paths import models_dir

        shipped = models_dir() / WEIGHTS[args.arch]
        if not shipped.is_file():
            raise ChatsearchError(f"{shipped}: no shipped {args.arch} weights to start stage 3 from; "
                                  "give --init FILE or train the whole curriculum with --stage all")
        args.init = str(shipped)
        init = _init_state(args, *load_weights(shipped, args.arch))
    out = Path(args.out) if args.out else runs_dir()
    if args.arch != "expert" and crowd is not None and args.stage == "3":
        paths = None  # stage 3 on the user's crowd needs none of the simulated data
    else:
        paths = build_data(args)
    out.mkdir(parents=True, exist_ok=True)
    if args.kinds:
        return _train_kinds(args, paths, out, init)
    if args.arch == "expert":
        crowd = crowd or load_crowd_csv(paths.crowd_train)
        t = time.perf_counter()
        with RichProgress() as prog:
            ex, train_nll = fit_expert(crowd, restarts=args.restarts, seed=args.seed, progress=prog)
        wall = time.perf_counter() - t
        meta = json.loads(paths.meta.read_text())
        dest = out / "expert_params.json"
        ex.save(dest, {"data_digest": meta["digest"], "crowd_file": str(args.crowd or "simulated crowd_train.csv"),
                       "judgements": len(crowd), "seed": args.seed, "restarts": args.restarts,
                       "command": "chatsearch train --arch expert" + (f" --crowd {args.crowd}" if args.crowd else ""),
                       "wall_time_s": round(wall, 1), "train_nll": {k: round(v, 4) for k, v in train_nll.items()}})
        print(f"fitted expert parameters ({len(crowd)} judgements, {wall:.0f} s) -> {dest}")
        _install(args, dest)
        return 0
    made = _train_lgn(args, paths, out, init, crowd)
    if crowd_test is not None:
        _score(args, made, crowd_test)
    return _install(args, made)


def _train_kinds(args, paths, out, init) -> int:
    """--kinds: the expert's parameters for streets, intersections and places fitted on the
    simulated crowd's judgements about them (the shipped buildings' parameters kept, and each
    kind's fit started from them); FP-LGN / C-LGN from the shipped weights through stages 2 and 3
    (``--stage``: which) on the buildings' data and the other kinds' together (``--stage all``:
    the whole curriculum from scratch on both)."""
    import time

    from chatsearch.lab.data import CrowdData, build_kinds, load_crowd_csv
    from chatsearch.world.types import LANDMARK_KINDS

    with RichProgress() as prog:
        build_kinds(paths, data_config(args), progress=prog)
    kinds = load_crowd_csv(paths.kinds_train)
    if args.arch == "expert":
        from chatsearch.ground.expert import ExpertGrounder, fit_kinds

        shipped = _shipped_expert()
        base = ExpertGrounder.load(shipped)
        t = time.perf_counter()
        with RichProgress() as prog:
            params, train_nll = fit_kinds(kinds, restarts=args.restarts, seed=args.seed, init=base.params, progress=prog)
        wall = time.perf_counter() - t
        ex = ExpertGrounder(base.params, base.source, kind_params=params)
        dest = out / "expert_params.json"
        meta = {k: v for k, v in json.loads(shipped.read_text()).items() if k not in ("relations", "kinds", "source")}
        ex.save(dest, {**meta, "kinds_source": "fitted by maximum likelihood on the simulated crowd's judgements about "
                       "streets, intersections and places on its training regions (crowd a)",
                       "kinds_command": "chatsearch train --arch expert --kinds", "kinds_judgements": len(kinds),
                       "kinds_wall_time_s": round(wall, 1),
                       "kinds_train_nll": {k: {r: round(v, 4) for r, v in d.items()} for k, d in train_nll.items()}})
        print(f"fitted the expert for streets, intersections and places ({len(kinds)} judgements, {wall:.0f} s) -> {dest}")
        return _install(args, dest)
    crowd = CrowdData.concat([load_crowd_csv(paths.crowd_train), kinds])
    made = _train_lgn(args, paths, out, init, crowd, kinds=LANDMARK_KINDS)
    return _install(args, made)


def _shipped_expert():
    from chatsearch.ground.expert import PARAMS_FILE
    from chatsearch.paths import models_dir

    return models_dir() / PARAMS_FILE


def _score(args, made, crowd) -> None:
    """--crowd-test: the trained weights, the weights they started from and the shipped expert,
    scored on the held-out crowd file (mean NLL per judgement, lower is better)."""
    from chatsearch.ground.fplgn import LGNGrounder
    from chatsearch.lab.evaluate import evaluate
    from chatsearch.registry import create

    models = {f"{args.arch} (trained)": LGNGrounder.load(args.arch, str(made))}
    if args.init:
        models[f"{args.arch} (start: {args.init})"] = LGNGrounder.load(args.arch, args.init)
    try:
        models["expert (shipped)"] = create("grounder", "expert")
    except ChatsearchError as e:
        print(f"expert: not scored ({e})")
    with RichProgress() as prog:
        ev = evaluate(models, crowd, progress=prog)
    summary = ev.summary()
    print(f"held-out crowd {args.crowd_test}: {len(crowd)} judgements")
    for name, m in summary["models"].items():
        print(f"  {name:40s} mean NLL {m['mean_nll']:.4f} (sd {m['sd_nll']:.4f})")
    dest = made.with_suffix(".crowd-test.json")
    dest.write_text(json.dumps({"crowd_test": str(args.crowd_test), **summary}, indent=1) + "\n")
    print(f"scores -> {dest}")


def _install(args, made) -> int:
    """--install: the trained file replaces the shipped one (``paths.models_dir()``)."""
    import shutil

    from chatsearch.paths import models_dir

    if args.install:
        dest = models_dir() / made.name
        if dest.resolve() != made.resolve():
            shutil.copyfile(made, dest)
            print(f"installed as the shipped {made.name}: {dest}")
    return 0


def _train_parser(args) -> int:
    """The parser's LoRA adapter: written to <--runs>/parser; also copied to --out, and over the
    shipped adapter with --install."""
    import shutil
    from pathlib import Path

    from chatsearch.parse.finetune import TRAIN_DEFAULTS, train_adapter

    from chatsearch.paths import models_dir, runs_dir

    runs = Path(args.runs or runs_dir()) / "parser"
    kw = dict(TRAIN_DEFAULTS)
    if args.epochs:
        kw["epochs"] = float(args.epochs)
    if args.lr:
        kw["lr"] = args.lr
    meta = train_adapter(runs, seed=args.seed, log=lambda m: print(m, flush=True), **kw)
    made = runs / "parser-lora.gguf"
    print(f"adapter ({meta['steps']} steps, {meta['train_minutes']} min) -> {made}")
    for where in ([Path(args.out)] if args.out else []) + ([models_dir()] if args.install else []):
        dest = where / made.name
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(made, dest)
        (where / "parser-lora.json").write_text((runs / "train_meta.json").read_text())
        print(f"copied to {dest}")
    return 0


def _init_state(args, net, meta) -> dict:
    """The starting weights' state; weights with the expert prior keep it, and the expert they
    mix in (from their metadata)."""
    if net.cfg.expert_prior:
        args.expert_prior, args.prior_expert = True, meta.get("expert")
    if net.cfg.follow_m and not getattr(args, "follow_street", None):
        args.follow_street = net.cfg.follow_m
    return net.state_dict()


def _train_lgn(args, paths, out, init, crowd=None, kinds=("building",)):
    from pathlib import Path

    import torch
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from chatsearch.ground.fplgn import save_weights
    from chatsearch.lab.train import StageConfig, TrainConfig, train
    from chatsearch.paths import runs_dir

    if args.device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    elif args.device == "cuda" and not torch.cuda.is_available():
        raise ChatsearchError("--device cuda: no CUDA device here; use --device cpu (or auto)")
    else:
        device = args.device
    stages = {"all": (1, 2, 3), "2+3": (2, 3)}.get(args.stage) or (int(args.stage),)
    tcfg = TrainConfig(arch=args.arch, stages=stages, seed=args.seed, device=device, crowd=args.crowd,
                       kinds=tuple(kinds) != ("building",), follow_m=float(getattr(args, "follow_street", None) or 0.0))
    if tcfg.kinds and init is not None:  # fine-tuning on every kind: stage 3's rate as measured for crowd b
        tcfg.stage = {**tcfg.stage, 2: StageConfig(10, 5e-4, batch_images=2), 3: StageConfig(30, 5e-4, batch_images=2)}
    if args.epochs or args.lr:
        tcfg.stage = {k: StageConfig(args.epochs or v.epochs, args.lr or v.lr, v.patience, v.step, v.gamma,
                                     v.batch_images) for k, v in tcfg.stage.items()}
    if getattr(args, "small", False):
        tcfg.max_images = 16
    if getattr(args, "expert_prior", False):  # the starting weights' expert, else the shipped one's parameters,
        from chatsearch.ground.expert import make as make_expert  # kept in the weights' metadata

        tcfg.expert = getattr(args, "prior_expert", None) or make_expert().to_dict()
    name = args.name or args.arch
    from chatsearch.registry import file_digest

    common = {"arch": args.arch, "name": name, "stages": list(stages), "seed": args.seed, "kinds": list(kinds),
              "data_digest": json.loads(paths.meta.read_text())["digest"] if paths else None,
              "crowd_file": args.crowd, "crowd_digest": file_digest(args.crowd) if args.crowd else None,
              "init": args.init, "train_config": tcfg.to_dict(), "device": device,
              "command": "chatsearch " + " ".join(sys.argv[1:])}
    if tcfg.expert is not None:
        common["expert"] = tcfg.expert
    con = Console(stderr=True)
    net = history = wall = None
    with Progress(TextColumn("{task.description:<24}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.fields[info]}"), console=con) as prog:
        task = None
        for ev in train(paths, tcfg, init_state=init, crowd=crowd):  # --crowd: the file read once, above
            if ev["event"] == "stage":
                con.print(f"stage {ev['stage']}: {ev['train_images']} training images, {ev['val_images']} validation")
            elif ev["event"] == "mix":
                con.print(f"  the expert prior's weights fitted to the starting network: train NLL {ev['train_nll']:.4f}")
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
                ckpt = Path(args.runs or runs_dir()) / f"{name}.stage{ev['stage']}.best.safetensors"
                save_weights(ev["model"], ckpt, {**common, "stage": ev["stage"], "epoch": ev["epoch"],
                                                  "val_nll": ev["val_nll"], "history": ev["history"]})
            elif ev["event"] == "done":
                net, history, wall = ev["model"], ev["history"], ev["wall_s"]
    dest = out / f"{name}.safetensors"
    save_weights(net.cpu(), dest, {**common, "history": history, "wall_time_s": round(wall, 1)},
                 half=(args.arch == "clgn"))
    print(f"{name}: trained stages {', '.join(map(str, stages))} in {wall / 60:.1f} min -> {dest}")
    return dest


def add(sub) -> None:
    t = sub.add_parser("train", help="train or fit a grounder, or the parser's adapter")
    t.add_argument("--arch", choices=["fplgn", "clgn", "expert", "parser"], default="fplgn",
                   help="a grounder, or parser: the LoRA adapter of the LLM parser (needs the train extra)")
    t.add_argument("--stage", choices=["1", "2", "3", "2+3", "all"], default=None,
                   help="curriculum stage(s) to train (FP-LGN/C-LGN; default: all, 3 with --crowd, 2+3 with --kinds); "
                        "a single stage starts from --init, from the shipped weights (stage 3 with --crowd, 2+3 "
                        "with --kinds) or from scratch")
    t.add_argument("--init", default=None, help="start from these weights (a .safetensors file)")
    t.add_argument("--name", default=None, help="output file name (default: the arch), e.g. fplgn_stage3only")
    t.add_argument("--epochs", type=int, default=None, help="cap every stage at this many epochs")
    t.add_argument("--lr", type=float, default=None, help="initial learning rate for every stage trained "
                   "(default: 1e-3 for stages 1-2, 5e-5 for stage 3)")
    t.add_argument("--device", choices=["auto", "cpu", "cuda"], default="auto")
    t.add_argument("--runs", default=None, help="directory for checkpoints and the parser's run "
                   "(default: $CHATSEARCH_RUNS or ./runs)")
    t.add_argument("--out", default=None, help="where to write the weights/parameters (default: the runs directory)")
    t.add_argument("--install", action="store_true",
                   help="also replace the shipped weights/parameters of the installed package with the result")
    t.add_argument("--crowd", default=None, help="fit the expert, or train FP-LGN / C-LGN's stage 3, on this crowd "
                   "CSV (e.g. a real study) instead of the simulated training crowd; validation split by region")
    t.add_argument("--crowd-test", default=None, help="FP-LGN / C-LGN: after training, score the trained and the "
                   "starting weights and the shipped expert on this held-out crowd CSV")
    t.add_argument("--kinds", action="store_true", help="streets, intersections and places: fit the expert's "
                   "parameters for them (keeping the buildings'), or train FP-LGN / C-LGN's stage 3 from the shipped "
                   "weights on the SIMULATED crowd's judgements about every kind of landmark")
    t.add_argument("--expert-prior", action="store_true", help="FP-LGN / C-LGN: mix the network's logit with the "
                   "shipped expert's, a weight pair per kind of landmark and relation learnt with the network "
                   "(starting from weights without it: the head alone at first)")
    t.add_argument("--follow-street", type=float, default=None, metavar="M",
                   help="FP-LGN / C-LGN: see a street in windows along it, one per stretch of M metres, each "
                        "point in its stretch's window (default: one window at the street's centroid)")
    t.add_argument("--restarts", type=int, default=2, help="expert fit: optimiser starts per relation")
    t.add_argument("--seed", type=int, default=0)
    data_args(t)
    t.set_defaults(func=_train)
