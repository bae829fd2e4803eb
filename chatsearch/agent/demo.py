"""The demo: a search where the simulated operator types what the cameras show (SIMULATED
operator and world), as a stream of events for a front end to draw."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

from chatsearch.agent.session import SayResult, SearchSession


@dataclass(frozen=True)
class DemoEvent:
    step: int
    text: str | None = None  # what the simulated operator typed at this step, if anything
    result: SayResult | None = None


def run_demo(session: SearchSession, operator, max_steps: int) -> Iterator[DemoEvent]:
    """Step the robot until it finds the target or ``max_steps``; the simulated ``operator``
    (``chatsearch.sim.operator.SimulatedOperator``) speaks when its reporting interval comes."""
    from chatsearch.sim.operator import render

    while not session.found and session.step < max_steps:
        obs = operator.observe(session.world, session.step)
        if obs is not None:
            text = render(obs, operator.rng)
            yield DemoEvent(session.step, text, session.say(text))
        for _ in session.steps(1):
            pass
        yield DemoEvent(session.step)
