"""The environment registry: an environment's name -> its configuration class and factories.

`TrainConfig` stores an environment's name and that environment's own configuration; the
registry turns the pair into a `FunctionalEnv` (`make_env`) or just its `EnvSpec` (`env_spec`,
which needs no reference file and runs no simulation). Adding an environment is one module
that defines an `EnvEntry` plus one line in `_BUILTIN` (or a `register` call from user code).
"""

from __future__ import annotations

import dataclasses

from xrlflight.envs import (
    bridge,
    c172p,
    citation,
    cliffworld,
    jsbsim_linear,
    jsbsim_pitch,
    lunar_lander,
)
from xrlflight.envs.core import EnvEntry, FunctionalEnv
from xrlflight.envs.spec import EnvSpec

_REGISTRY: dict[str, EnvEntry] = {}


def register(entry: EnvEntry, *, replace: bool = False) -> None:
    if entry.name in _REGISTRY and not replace:
        raise ValueError(f"an environment named {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry


def names() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def entry(name: str) -> EnvEntry:
    """The entry of `name`: a registered one, or a foreign Gymnasium environment named
    `gymnasium:ID`, `mo-gymnasium:ID` or `package.module:Class` (`envs/bridge.py`)."""
    if name not in _REGISTRY and bridge.is_bridge_name(name):
        register(bridge.entry_for(name))
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown environment {name!r}; known: {', '.join(_REGISTRY)}, or "
            "gymnasium:ID, mo-gymnasium:ID, package.module:Class"
        ) from None


def default_config(name: str):
    return entry(name).config_cls()


def _checked(name: str, config):
    e = entry(name)
    if config is None:
        return e.config_cls()
    if not isinstance(config, e.config_cls):
        raise ValueError(
            f"environment {name!r} takes a {e.config_cls.__name__}, got {type(config).__name__}"
        )
    return config


def make_env(name: str, config=None) -> FunctionalEnv:
    """The environment `name` built from its configuration (default: its defaults)."""
    return entry(name).make(_checked(name, config))


def env_spec(name: str, config=None) -> EnvSpec:
    """The spec of environment `name` under `config`, without building the environment."""
    return entry(name).spec(_checked(name, config))


def make_training_env(name: str, config=None) -> FunctionalEnv:
    """The environment the training loop of `name` flies: its entry's `training_config` of
    `config` (e.g. in drawn turbulence), else the environment `make_env` builds."""
    e = entry(name)
    config = _checked(name, config)
    return e.make(config if e.training_config is None else e.training_config(config))


def with_reference(name: str, config, reference):
    """`config` flying `reference` instead (an error for environments without references)."""
    e = entry(name)
    config = _checked(name, config)
    if e.reference_field is None:
        raise ValueError(f"the {name} environment flies no reference profiles")
    return dataclasses.replace(config, **{e.reference_field: reference})


_BUILTIN = (citation.ENTRY, cliffworld.ENTRY, jsbsim_pitch.ENTRY, jsbsim_linear.ENTRY,
            *c172p.ENTRIES, lunar_lander.ENTRY)
for _entry in _BUILTIN:
    register(_entry)
