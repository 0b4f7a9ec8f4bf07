"""The spec's continuous action description (EnvSpec.continuous_action) beside the discrete
actions: bounds and units, checked."""

import json

import pytest

from xrlflight.envs.spec import ContinuousAction, EnvSpec, RewardType


def _spec(**kw):
    base = dict(name="t", title="t", action_names=("-1", "0", "+1"), obs_names=("x",),
                reward_types=(RewardType("r", "#000000", -1.0, 0.0),), max_steps=10,
                fixed_length=True)
    return EnvSpec(**(base | kw))


def test_a_continuous_action_has_bounds_and_units_beside_the_discrete_ones():
    rate = ContinuousAction(names=("elevator rate",), low=(-10.0,), high=(10.0,), unit="deg/s")
    spec = _spec(continuous_action=rate)
    assert spec.discrete and spec.num_actions == 3 and spec.continuous_action.dim == 1
    assert json.loads(json.dumps(spec.to_dict()))["continuous_action"]["unit"] == "deg/s"
    only = _spec(action_names=(), continuous_action=rate)
    assert not only.discrete and only.num_actions == 0
    assert _spec().continuous_action is None and _spec().discrete


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(names=(), low=(), high=()), "at least one dimension"),
        (dict(names=("a",), low=(0.0, 1.0), high=(1.0,)), "one low and one high per name"),
        (dict(names=("a",), low=(1.0,), high=(1.0,)), "'a': need finite low < high"),
        (dict(names=("a",), low=(0.0,), high=(float("inf"),)), "need finite low < high"),
    ],
)
def test_a_bad_continuous_action_is_named(kw, message):
    with pytest.raises(ValueError, match=message):
        ContinuousAction(**kw)


def test_a_spec_without_actions_of_either_kind_is_refused():
    with pytest.raises(ValueError, match="need at least two actions"):
        _spec(action_names=())
    with pytest.raises(ValueError, match="need at least two actions"):
        _spec(action_names=("only",),
              continuous_action=ContinuousAction(("a",), (0.0,), (1.0,)))
