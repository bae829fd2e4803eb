"""Simulation speed: steps per second of one episode per mode on the default region (the
simulated operator uses the rule parser and the expert grounder). Prints figures only.

    .venv/bin/python benchmarks/bench_sim.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from chatsearch.ground.expert import ExpertGrounder
from chatsearch.parse.rules import RuleParser
from chatsearch.sim.episode import MODES, World, run_episode
from chatsearch.sim.operator import SimulatedOperator, Speaker
from chatsearch.sim.scenario import random_scenario
from chatsearch.world.regions import DEFAULT_MAP


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    args = ap.parse_args()
    world = World(random_scenario(DEFAULT_MAP, 2))
    for mi, mode in enumerate(MODES):
        speaker = Speaker(SimulatedOperator.sample(2), RuleParser(), ExpertGrounder.load()) if "human" in mode else None
        t = time.perf_counter()
        res = run_episode(world, mode, np.random.default_rng([2, mi]), speak=speaker, step_limit=args.steps)
        dt = time.perf_counter() - t
        said = f", {len(speaker.transcript)} sentences" if speaker else ""
        print(f"{mode:12s} {res.steps:5d} steps ({'found' if res.found else 'not found'}{said}) in {dt:5.2f} s: "
              f"{res.steps / dt:6.0f} steps/s")


if __name__ == "__main__":
    main()
