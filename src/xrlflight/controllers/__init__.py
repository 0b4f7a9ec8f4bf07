"""Controllers without learned values (the PID baseline), flown through the agents' rollout.

A controller is a pytree record (its settings are the data: a batch of them flies as one
program) with

    check(env) -> controller     the controller ready to fly env (ValueError if it cannot)
    policy(env) -> rollout.Policy  acting on observations with a memory of its own
    engage(env, obs [N, ...]) -> memory  its memory when it takes over
    name                         how outputs name it

It reads the aircraft through the environment's `sensed` readout of the observation, as the
agent sees it. `xrlflight.flights.flight.fly_controller` records its flight in the same
`Flight` record as an agent's (without Q-values).
"""

from __future__ import annotations

from typing import Any, Protocol

from xrlflight.agents import rollout
from xrlflight.envs.core import FunctionalEnv


class Controller(Protocol):
    name: str

    def check(self, env: FunctionalEnv) -> Controller: ...

    def policy(self, env: FunctionalEnv) -> rollout.Policy: ...

    def engage(self, env: FunctionalEnv, obs) -> Any: ...
