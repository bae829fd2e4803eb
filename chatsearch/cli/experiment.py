"""``chatsearch experiment``: the collaborative search experiment (Table II; SIMULATED operator)."""

from __future__ import annotations

import json
from chatsearch.cli._common import RichProgress, grounder_arg
from chatsearch.errors import ChatsearchError


def _experiment(args) -> int:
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
                           scenario_file=args.scenario_file, ask_score=args.ask_score,
                           ask_threshold=args.ask_threshold, ask_gap=args.ask_gap, ask_delay=args.ask_delay,
                           ask_cameras=args.ask_cameras,
                           operator_kinds=tuple(k.strip() for k in args.operator_kinds.split(",") if k.strip()))
    results = None
    with RichProgress() as prog:
        for ev in run_experiment(cfg, workers=args.workers, ray_address=args.ray):
            if ev["event"] == "scenario":
                prog("scenarios", ev["done"], ev["total"])
            else:
                results = ev["results"]
    summary = summarize(cfg, results)
    if args.dialogues:  # the questions asked and the answers given, one line per scenario (SIMULATED)
        from pathlib import Path

        from chatsearch.sim.episode import ASK_MODES

        try:
            with open(Path(args.dialogues), "w", encoding="utf-8") as f:
                for r in results:
                    for m in cfg.modes:
                        if m in ASK_MODES:
                            f.write(json.dumps({"scenario": r["scenario"], "map": r["map"], "mode": m,
                                                "steps": r[m]["steps"], "dialogue": r[m].get("dialogue", []),
                                                "note": "simulated operator"}) + "\n")
        except OSError as e:
            raise ChatsearchError(f"cannot write --dialogues {args.dialogues}: {e.strerror or e}") from None
        summary["dialogues"] = str(args.dialogues)
    limits = np.linspace(0, cfg.step_limit, 101)
    curves = {m: (limits, success_curve(results, m, limits)) for m in cfg.modes}
    if args.png:
        from chatsearch.ui.figures import success_png

        summary["png"] = str(success_png(curves, args.png, f"success rate vs step limit, {len(results)} "
                                         "scenarios (simulated operator and world)"))
    if args.json:
        print(json.dumps(summary))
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
    for m, v in summary["modes"].items():
        if v.get("reports_by_kind"):
            con.print(f"{m}: operator reports by landmark kind {v['reports_by_kind']}"
                      + (f"; {v['refused']} refused by the grounder (not fused)" if v.get("refused") else "")
                      + " (SIMULATED operator)")
        if "questions" in v:
            con.print(f"{m}: {v['questions_per_scenario']:.1f} questions per scenario ({v['questions']} in all); "
                      f"answered {v['replies']}; {v['not_sure_share']:.0%} \"not sure\" (SIMULATED operator)")
    con.print(line_plot(curves, width=min(70, con.width - 10), y_label="success rate", x_label="step limit"))
    for k, v in summary["tests"].items():
        con.print(f"{k.replace('_vs_', ' vs ')}: paired t p = {v['p']:.2g}, Wilcoxon p = {v['p_wilcoxon']:.2g}")
    return 0


def add(sub) -> None:
    from chatsearch import registry

    ex = sub.add_parser("experiment", help="the collaborative search experiment (Table II)")
    ex.add_argument("--scenarios", type=int, default=None, help="how many (default 150, or all of --scenario-file)")
    ex.add_argument("--scenario-file", default=None, metavar="FILE.json",
                    help="run these scenarios (a JSON list of scenario records) instead of random ones")
    from chatsearch.sim.episode import ALL_MODES

    ex.add_argument("--modes", nargs="+", default=list(ALL_MODES), choices=list(ALL_MODES),
                    help="modes to run (default all; human-robot-ask: the robot also asks the simulated operator)")
    ex.add_argument("--workers", type=int, default=1)
    ex.add_argument("--step-limit", type=int, default=10_000)
    ex.add_argument("--parser", default="rules", choices=registry.names("parser"),
                    help="parser of the simulated operator's sentences (default rules, as Table II was measured)")
    grounder_arg(ex, "fplgn", "fplgn")
    ex.add_argument("--epsilon", type=float, default=0.05)
    ex.add_argument("--seed", type=int, default=0)
    ex.add_argument("--policy", default="map", choices=["map", "mass"],
                    help="robot goal rule: map (default, the paper's: the MAP cell) or mass (see docs/results.md)")
    ex.add_argument("--cameras", type=int, default=24, help="security cameras per scenario")
    ex.add_argument("--tpr", type=float, default=0.8, help="detector true-positive rate")
    ex.add_argument("--tnr", type=float, default=0.8, help="detector true-negative rate")
    ex.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run scenarios as Ray tasks on this cluster (ray://HOST:10001, auto) or 'local'")
    ex.add_argument("--ask-score", default="steps", choices=["steps", "eig"],
                    help="human-robot-ask: score questions by expected steps saved (default) or expected "
                         "information gain")
    ex.add_argument("--ask-threshold", type=float, default=None,
                    help="human-robot-ask: the score a question needs (default 0.3 steps / 0.05 bits)")
    ex.add_argument("--ask-gap", type=int, default=5, help="human-robot-ask: fewest steps between questions")
    ex.add_argument("--ask-delay", type=int, default=3, help="human-robot-ask: steps the operator takes to answer")
    ex.add_argument("--ask-cameras", default="first", choices=["first", "scored", "never"],
                    help='human-robot-ask: "Does any camera show the bag?" asked first (default), '
                         "when it scores best, or never")
    ex.add_argument("--operator-kinds", default="building,street,intersection,place", metavar="KINDS",
                    help="the kinds of landmark the simulated operator names, comma-separated (default all four; "
                         "building: the buildings-only operator of experiment version 9)")
    ex.add_argument("--dialogues", default=None, metavar="FILE.jsonl",
                    help="write the questions asked and answers given, one line per scenario")
    ex.add_argument("--json", action="store_true")
    ex.add_argument("--png", default=None, metavar="FILE")
    ex.set_defaults(func=_experiment)
