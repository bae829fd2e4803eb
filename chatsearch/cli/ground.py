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
    if args.kinds:
        from chatsearch.lab.data import build_kinds

        with RichProgress() as prog:
            build_kinds(paths, data_config(args), force=args.force, progress=prog)
        ktr, kte = load_crowd_csv(paths.kinds_train), load_crowd_csv(paths.kinds_test)
        k1, k2 = PointSet.load(paths.kinds_stage1), PointSet.load(paths.kinds_stage2)
        towns = lambda ps: sum(k.startswith("named:") for k in ps.maps)  # noqa: E731
        print(f"  streets, intersections, places: stage 1 {len(k1)} points, stage 2 {len(k2)} points, each on "
              f"{towns(k1)} towns with named streets and {len(k1.maps) - towns(k1)} training regions")
        print(f"  streets, intersections, places ({crowd}): {len(ktr)} judgements on the training regions, "
              f"{len(kte)} on the held-out ones")
    return 0


def _evaluate(args) -> int:
    from pathlib import Path

    from chatsearch import registry
    from chatsearch.lab.data import load_crowd_csv
    from chatsearch.lab.evaluate import available_grounders, check_nll_path, evaluate, load_added, write_nll

    if args.reference and args.crowd:
        raise ChatsearchError("--reference scores a simulated crowd's own semantics; it has none for --crowd FILE "
                              "(leave one of them out)")
    nll_out = check_nll_path(args.nll) if args.nll else None  # every file checked before any long work
    added = load_added(args.add or [], taken=set(registry.names("grounder")), views=args.views)
    if args.kinds and args.crowd:
        raise ChatsearchError("--kinds scores the simulated crowd's judgements about every kind of landmark; "
                              "a --crowd FILE is scored on the kinds it holds (leave one of them out)")
    paths = None if args.crowd else build_data(args)
    crowd_file = args.crowd or paths.crowd_test
    crowd = load_crowd_csv(crowd_file)
    if args.kinds:
        from chatsearch.lab.data import CrowdData, build_kinds

        with RichProgress() as prog:
            build_kinds(paths, data_config(args), progress=prog)
        crowd = CrowdData.concat([crowd, load_crowd_csv(paths.kinds_test)])
    models, missing = available_grounders(args.views)
    clash = set(added) & (set(models) | set(missing))
    if clash:
        raise ChatsearchError(f"--add: the name {sorted(clash)[0]!r} is a shipped grounder's; choose another")
    models.update({name: g for name, (g, _) in added.items()})  # (a plug-in can add names the registry lacks)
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
                        f"simulated crowd{' B' if data_config(args).crowd_model == 'b' else ''}, 14 held-out regions"
                        + (", every kind of landmark" if args.kinds else ""))
    summary["views"] = {k: len(g.views) for k, g in models.items() if hasattr(g, "views")}
    if added:
        summary["added"] = {name: str(path) for name, (_, path) in added.items()}
    if ref is not None:
        summary["reference"] = ref.summary()["models"]
        if args.kinds:
            summary["reference_per_kind"] = {k: v["models"] for k, v in ref.per_kind().items()}
    if nll_out:
        summary["nll_file"] = str(write_nll(nll_out, crowd, ev, ref))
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
    for kind, v in summary.get("per_kind", {}).items():
        tk = Table(title=f"{kind}s (n = {v['n']})")
        tk.add_column("model")
        tk.add_column("mean NLL", justify="right")
        for k, mv in v["models"].items():
            tk.add_row(k, f"{mv['mean_nll']:.3f}")
        for k, mv in summary.get("reference_per_kind", {}).get(kind, {}).items():
            tk.add_row(f"[dim]{k} (the floor, not a model)[/dim]", f"[dim]{mv['mean_nll']:.3f}[/dim]")
        con.print(tk)
    if args.png:
        con.print(f"histograms: {summary['png']}")
    if nll_out:
        con.print(f"per-judgement NLL: {summary['nll_file']}")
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
    lm = m.landmark(args.landmark)
    obs = Observation(args.target, rel, lm.id, negated=neg != args.negated)
    g = get_grounder(args.grounder)
    grid = Grid.for_map(m, args.cell)
    p = observation_likelihood(g, obs, m, grid)
    caption = (f"p({obs}) by {g.name}: min {p.min():.3f}, max {p.max():.3f}, "
               f"mean {p.mean():.3f} over {grid.shape[0]}x{grid.shape[1]} cells of {grid.cell:g} m")
    if lm.kind != "building" and g.name == "expert" and obs.relation not in getattr(g, "kind_params", {}).get(lm.kind, {}):
        caption += f"\n{lm.id} is a{'n' if lm.kind[0] in 'aeiou' else ''} {lm.kind}: the expert's parameters " \
                   "for it were fitted on judgements about buildings, not about this kind"
    Console().print(MapView(m, heat=p, heat_grid=grid, heat_max=1.0, highlight=lm.id, caption=caption))
    if args.png:
        from chatsearch.ui.figures import likelihood_png

        print(f"figure: {likelihood_png(m, grid, p, args.png, f'{m.name}: {obs} ({g.name})', highlight=lm.id)}")
    return 0


def add(sub) -> None:
    d = sub.add_parser("data", help="build the curriculum data and the simulated crowd study (cached)")
    data_args(d)
    d.add_argument("--force", action="store_true", help="rebuild even if cached")
    d.add_argument("--kinds", action="store_true", help="also the SIMULATED crowd's judgements about streets, "
                   "intersections and places (crowd a)")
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
    e.add_argument("--kinds", action="store_true", help="score the judgements about every kind of landmark "
                   "(buildings, streets, intersections, places; crowd a), with a table per kind")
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
