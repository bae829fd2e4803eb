"""Beyond the paper: how the search depends on the human reliability parameter epsilon and on
the robot's detector rates (SIMULATED operator and world). Each point is a ``chatsearch
experiment`` run (human-robot and robot-only, cached like any other run); prints a table,
writes JSON and a PNG.

    .venv/bin/python scripts/sweep.py [--scenarios 50] [--workers 2] [--json docs/sweep.json]
                                      [--png docs/figures/sweep.png]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from rich.console import Console
from rich.progress import Progress

from chatsearch.sim.experiment import ExperimentConfig, run_experiment, summarize

EPSILONS = (0.01, 0.05, 0.2, 0.5)
RATES = (0.6, 0.7, 0.8, 0.9)
MODES = ("human-robot", "robot-only")


def point(cfg: ExperimentConfig, workers: int, prog, task) -> dict:
    results = None
    for ev in run_experiment(cfg, workers=workers):
        if ev["event"] == "scenario":
            prog.update(task, completed=ev["done"], total=ev["total"])
        else:
            results = ev["results"]
    s = summarize(cfg, results)
    within = {m: sum(r[m]["found"] and r[m]["steps"] <= 2000 for r in results) / len(results) for m in cfg.modes}
    return {"epsilon": cfg.epsilon, "rate": cfg.tpr,
            **{m: {**s["modes"][m], "success_within_2000": within[m]} for m in cfg.modes},
            "p_hr_vs_ro": s["tests"]["human-robot_vs_robot-only"]["p"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=50)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default="docs/sweep.json")
    ap.add_argument("--png", default="docs/figures/sweep.png")
    args = ap.parse_args()
    t0 = time.perf_counter()
    configs = [("epsilon", ExperimentConfig(scenarios=args.scenarios, modes=MODES, epsilon=e)) for e in EPSILONS]
    configs += [("detector", ExperimentConfig(scenarios=args.scenarios, modes=MODES, tpr=r, tnr=r)) for r in RATES]
    out = {"scenarios": args.scenarios, "note": "simulated operator and simulated search world", "epsilon": [],
           "detector": []}
    with Progress() as prog:
        for kind, cfg in configs:
            label = f"epsilon {cfg.epsilon}" if kind == "epsilon" else f"TPR = TNR = {cfg.tpr}"
            task = prog.add_task(label, total=cfg.scenarios)
            out[kind].append(point(cfg, args.workers, prog, task))
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    con = Console()
    for kind, key in (("epsilon", "epsilon"), ("detector", "rate")):
        con.print(f"[bold]{kind} sweep[/bold] ({args.scenarios} scenarios; mean steps, success within 2,000 steps)")
        for p in out[kind]:
            hr, ro = p["human-robot"], p["robot-only"]
            con.print(f"  {key} {p[key]:<5}  human-robot {hr['mean_steps']:7.0f} ({hr['success_within_2000']:.0%})   "
                      f"robot-only {ro['mean_steps']:7.0f} ({ro['success_within_2000']:.0%})   "
                      f"HR {100 * (1 - hr['mean_steps'] / ro['mean_steps']):5.1f}% below RO, p = {p['p_hr_vs_ro']:.1g}")
    Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, kind, key, xlabel in ((axes[0], "epsilon", "epsilon", "human reliability parameter ε"),
                                  (axes[1], "detector", "rate", "detector TPR = TNR")):
        xs = [p[key] for p in out[kind]]
        for m in MODES:
            ax.plot(xs, [p[m]["mean_steps"] for p in out[kind]], marker="o", label=m)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("mean steps to find the target")
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_xscale("log")
    fig.suptitle(f"{args.scenarios} scenarios, simulated operator and world")
    fig.tight_layout()
    fig.savefig(args.png, dpi=120)
    con.print(f"JSON: {args.json}; figure: {args.png}; {out['wall_s'] / 60:.1f} min")


if __name__ == "__main__":
    main()
