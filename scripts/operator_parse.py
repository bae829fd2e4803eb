"""How often the parser reads the SIMULATED operator's sentences back exactly, per kind of landmark:
on each of the 14 crowd-test regions, PER random (landmark, applicable relation, polarity) reports
per kind, rendered as the experiment renders them (``sim.operator.render``, typos at P_TYPO), parsed
with PARSER against the map's names. Prints figures and the misses; changes nothing.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/operator_parse.py llm 8 0.325
"""
import collections
import sys
import time
import numpy as np
from chatsearch.agent.parts import make_parser
from chatsearch.ground.semantics import relations_for
from chatsearch.lab.data import crowd_split
from chatsearch.parse.base import ParseContext
from chatsearch.sim.operator import SAY_RELATIONS, render
from chatsearch.vocab import Observation
from chatsearch.world.regions import load_map

parser, note = make_parser(sys.argv[1])
per, p_typo = int(sys.argv[2]), float(sys.argv[3])
assert note is None, note
rng = np.random.default_rng(0)
ok, n, bad = collections.Counter(), collections.Counter(), collections.defaultdict(list)
t0 = time.time()
for reg in crowd_split(0)[1]:
    m = load_map(reg)
    ctx = ParseContext.from_map(m, ("bag",))
    for kind in ("street", "intersection", "place", "building"):
        lms = m.landmarks(kind)
        if not lms:
            continue
        for _ in range(per):
            lm = lms[int(rng.integers(len(lms)))]
            rels = [r for r in SAY_RELATIONS if r in relations_for(m, lm)]
            obs = Observation("bag", rels[int(rng.integers(len(rels)))], lm.id, bool(rng.random() < 0.5))
            text = render(obs, rng, p_typo=p_typo, landmark=lm)
            try:
                got = ctx.canonical_observations(parser.parse(text, ctx))
            except Exception as e:  # noqa: BLE001
                got = type(e).__name__
            n[kind] += 1
            if got == [obs]:
                ok[kind] += 1
            else:
                bad[kind].append((text, obs, got))
other = sum(n[k] for k in ("street", "intersection", "place"))
print(f"parser {sys.argv[1]}, p_typo {p_typo}, {time.time() - t0:.0f}s")
for k in n:
    print(f"  {k}: {ok[k]}/{n[k]} = {ok[k] / n[k]:.1%}")
print(f"  street+intersection+place: {sum(ok[k] for k in ('street', 'intersection', 'place'))}/{other} = "
      f"{sum(ok[k] for k in ('street', 'intersection', 'place')) / other:.1%}")
for k, v in bad.items():
    for text, obs, got in v[:12]:
        print(f"  MISS {k}: {text!r} -> {got}   (truth {obs.relation}, {obs.landmark}, neg={obs.negated})")
