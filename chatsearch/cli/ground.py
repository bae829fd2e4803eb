"""``chatsearch ground | data | evaluate``: likelihood maps, the curriculum data, Table I."""

from __future__ import annotations

import json

from chatsearch.cli._common import RichProgress, build_data, data_args, data_config, grounder_arg
from chatsearch.errors import ChatsearchError


def _data(args) -> int:
    from chatsearch.lab.data import PointSet, load_crowd_csv

    paths = build_data(args)
    meta = json.loads(paths.meta.read_text())
    s1, s2 = PointSet.load(paths.stage1), PointSet.load(paths.stage2)
    tr, te = load_crowd_csv(paths.crowd_train), load_crowd_csv(paths.crowd_test)
    print(f"data {meta['digest']} in {paths.root}")
    def where(ps):
        real = sum(not k.startswith("procedural:") for k in ps.maps)
        return f"{len(ps.maps) - real} procedural maps" + (f" and {real} training regions" if real else "")

    print(f"  stage 1 (hard expert labels): {len(s1)} points on {where(s1)}")
    teacher = "expert fitted on the training crowd" if meta.get("stage2_teacher") else "literature-default expert"
    print(f"  stage 2 (soft labels, {int(s2.n.max())} draws each from the {teacher}): {len(s2)} points on {where(s2)}")
    crowd = "SIMULATED crowd" + (" B" if meta.get("crowd_model") == "b" else "")
    print(f"  stage 3 ({crowd}, {len(meta['train_regions'])} regions): {len(tr)} judgements")
    print(f"  test    ({crowd}, {len(meta['test_regions'])} held-out regions): {len(te)} judgements")
    return 0


def _evaluate(args) -> int:
    from pathlib import Path

    from chatsearch.lab.data import load_crowd_csv
    from chatsearch.lab.evaluate import available_grounders, evaluate

    crowd_file = args.crowd or build_data(args).crowd_test
    crowd = load_crowd_csv(crowd_file)
    models, missing = available_grounders(args.views)
    models.update(_added_models(args.add, args.views))
    with RichProgress() as prog:
        # the models done, then a bar per model (judgements scored), all drawn from the start
        prog("evaluate", 0, len(models))
        for name in models:
            prog(name, 0, len(crowd))
        ev = evaluate(models, crowd, missing, progress=prog)
        ref = None
        if args.reference and not args.crowd:  # the simulator's own semantics: the floor on this data
            from chatsearch.lab.data import crowd_oracle
            cfg = data_config(args)

            def oracle_bar(stage: str, done: int, total: int) -> None:
                if stage != "evaluate":  # its own bar only; "evaluate" counts the table's models
                    prog(stage, done, total)

            oracle = crowd_oracle(cfg.crowd_model, cfg.annotators, seed=cfg.seed)
            ref = evaluate({oracle.name: oracle}, crowd, progress=oracle_bar)
    summary = ev.summary()
    summary["crowd"] = (str(crowd_file) if args.crowd else
                        f"simulated crowd{' B' if data_config(args).crowd_model == 'b' else ''}, 14 held-out regions")
    summary["views"] = {k: len(g.views) for k, g in models.items() if hasattr(g, "views")}
    if ref is not None:
        summary["reference"] = ref.summary()["models"]
    if args.nll:
        summary["nll_file"] = str(_write_nll(Path(args.nll), crowd, ev, ref))
    if args.png:
        from chatsearch.ui.figures import nll_histograms_png

        d = Path(args.png)
        d.mkdir(parents=True, exist_ok=True)
        summary["png"] = str(nll_histograms_png(ev.nll, d / "nll_histograms.png",
                                                f"per-judgement NLL on {summary['crowd']} (n={ev.n})"))
    if args.json:
        print(json.dumps(summary))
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


def _write_nll(path, crowd, ev, ref=None):
    """``--nll FILE.npz``: every model's per-judgement NLL (``nll/<name>``; the simulator's own
    semantics as ``reference/<name>``) with the judgement's region, landmark, relation, x, y and
    label, for tests of one's own (``scripts/gap_closed.py``)."""
    import numpy as np

    arrays = {f"nll/{k}": v for k, v in ev.nll.items()}
    arrays.update({f"reference/{k}": v for k, v in (ref.nll if ref else {}).items()})
    arrays.update(region=crowd.region.astype(str), landmark=crowd.landmark.astype(str),
                  relation=crowd.relation.astype(str), x=crowd.x, y=crowd.y, label=crowd.label)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            np.savez_compressed(f, **arrays)
    except OSError as e:
        raise ChatsearchError(f"--nll {path}: cannot write it ({e.strerror}); give a writable path") from None
    return path


def _added_models(specs: list[str] | None, views: int | None) -> dict:
    """``--add NAME=FILE``: trained weights (FP-LGN / C-LGN ``.safetensors``, the arch read from
    the file) or fitted expert parameters (``.json``) scored beside the shipped grounders; every
    file is checked before any scoring."""
    from pathlib import Path

    from chatsearch.ground.expert import ExpertGrounder
    from chatsearch.ground.fplgn import DEFAULT_VIEWS, LGNGrounder, load_weights

    out = {}
    for spec in specs or []:
        name, sep, file = spec.partition("=")
        if not sep or not name.strip() or not file.strip():
            raise ChatsearchError(f"--add {spec!r}: give NAME=FILE, e.g. --add 'expert refitted=runs/b/expert_params.json'")
        name, path = name.strip(), Path(file.strip())
        if name in out or name in ("fplgn", "expert", "clgn", "fplgn_stage3only", "chance"):
            raise ChatsearchError(f"--add {spec!r}: the name {name!r} is taken; choose another")
        if not path.is_file():
            raise ChatsearchError(f"--add {spec!r}: {path} is not a file")
        if path.suffix == ".json":
            out[name] = ExpertGrounder.load(path)
        elif path.suffix == ".safetensors":
            net, meta = load_weights(path)
            out[name] = LGNGrounder(net, meta, views=views or DEFAULT_VIEWS)
        else:
            raise ChatsearchError(f"--add {spec!r}: {path} is neither weights (.safetensors) nor expert "
                                  "parameters (.json)")
    return out


def _ground(args) -> int:
    from rich.console import Console

    from chatsearch.ground.base import get_grounder, observation_likelihood
    from chatsearch.ui.mapview import MapView
    from chatsearch.vocab import Observation, canonical_relation
    from chatsearch.world.regions import load_map
    from chatsearch.world.types import Grid

    m = load_map(args.map)
    rel, neg = canonical_relation(args.relation)
    lm = m.landmark(args.landmark)
    obs = Observation(args.target, rel, lm.id, negated=neg != args.negated)
    g = get_grounder(args.grounder)
    grid = Grid.for_map(m, args.cell)
    p = observation_likelihood(g, obs, m, grid)
    caption = (f"p({obs}) by {g.name}: min {p.min():.3f}, max {p.max():.3f}, "
               f"mean {p.mean():.3f} over {grid.shape[0]}x{grid.shape[1]} cells of {grid.cell:g} m")
    if lm.kind != "building" and g.name == "expert":
        caption += f"\n{lm.id} is a{'n' if lm.kind[0] in 'aeiou' else ''} {lm.kind}: the expert's parameters " \
                   "were fitted on judgements about buildings, not yet about this kind"
    Console().print(MapView(m, heat=p, heat_grid=grid, heat_max=1.0, highlight=lm.id, caption=caption))
    if args.png:
        from chatsearch.ui.figures import likelihood_png

        print(f"figure: {likelihood_png(m, grid, p, args.png, f'{m.name}: {obs} ({g.name})', highlight=lm.id)}")
    return 0


def add(sub) -> None:
    d = sub.add_parser("data", help="build the curriculum data and the simulated crowd study (cached)")
    data_args(d)
    d.add_argument("--force", action="store_true", help="rebuild even if cached")
    d.set_defaults(func=_data)

    g = sub.add_parser("ground", help="a likelihood as a heatmap over the map")
    g.add_argument("--landmark", required=True,
                   help="a building (building 5, its OSM name), a street, a corner (A and B) or a place")
    g.add_argument("--relation", required=True, help="a relation or a synonym (near, close to, outside ...)")
    g.add_argument("--negated", action="store_true")
    g.add_argument("--target", default="bag")
    g.add_argument("--map", default=None, help="bundled region or a map file (default: the default region)")
    grounder_arg(g, "expert", "expert")
    g.add_argument("--cell", type=float, default=1.0, help="grid cell size in metres")
    g.add_argument("--png", default=None, help="also write the likelihood as a PNG figure")
    g.set_defaults(func=_ground)

    e = sub.add_parser("evaluate", help="NLL of every available grounder on the held-out crowd (Table I)")
    e.add_argument("--json", action="store_true", help="one JSON object on stdout")
    e.add_argument("--png", default=None, metavar="DIR", help="write NLL histograms to DIR")
    e.add_argument("--crowd", default=None, help="evaluate on this crowd CSV (e.g. a real study)")
    e.add_argument("--reference", action="store_true",
                   help="also score the simulator's own mean semantics (the floor on simulated data)")
    e.add_argument("--views", type=int, choices=[1, 2, 4, 8], default=None,
                   help="dihedral views the learned grounders average (default: 4)")
    e.add_argument("--nll", default=None, metavar="FILE.npz",
                   help="also write every judgement's NLL per model (and the reference's) to this file")
    e.add_argument("--add", action="append", default=None, metavar="NAME=FILE",
                   help="also score these trained weights (.safetensors) or fitted expert parameters (.json) "
                        "under NAME; repeatable, e.g. --add 'fplgn fine-tuned=runs/b/fplgn.safetensors'")
    data_args(e)
    e.set_defaults(func=_evaluate)
