"""The checks on numeric settings, written once: the command line, sessions and the experiment
all call ``check``; a bad value raises ``InvalidInput`` naming the option and its valid range."""

from __future__ import annotations

from chatsearch.errors import InvalidInput

#: option -> (test, what a valid value is)
RULES = {
    "seed": (lambda v: v >= 0, "give a seed of 0 or more"),
    "steps": (lambda v: v >= 0, "give 0 or more robot steps per sentence"),
    "epsilon": (lambda v: 0.0 <= v <= 1.0, "human reliability mixing lies in [0, 1]"),
    "interval": (lambda v: v >= 1, "the operator needs at least 1 step between sentences"),
    "max_steps": (lambda v: v >= 1, "give at least 1 step"),
    "step_limit": (lambda v: v >= 1, "give at least 1 step"),
    "scenarios": (lambda v: v >= 1, "give at least 1 scenario"),
    "cameras": (lambda v: v >= 0, "give 0 or more cameras"),
    "tpr": (lambda v: 0.0 < v < 1.0, "a detector rate lies strictly between 0 and 1"),
    "tnr": (lambda v: 0.0 < v < 1.0, "a detector rate lies strictly between 0 and 1"),
    "threads": (lambda v: v is None or 1 <= v <= 64, "give 1 to 64 threads"),
}


def check(**values) -> None:
    """``check(seed=3, epsilon=0.05)``: raise ``InvalidInput`` for the first value out of range."""
    for name, v in values.items():
        ok, why = RULES[name]
        if not ok(v):
            raise InvalidInput(f"--{name.replace('_', '-')} {v}: {why}")
