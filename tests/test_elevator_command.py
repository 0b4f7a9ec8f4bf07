"""The pitch task's continuous elevator-rate command and the elevator-activity reward type
(envs/elevator_command.py): the rate within its limit and the deflection limits, the discrete
increments unchanged, the activity penalty's sign, unit and step, the spec and Gymnasium."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.envs import gym as xgym
from xrlflight.envs.citation import CitationConfig, RewardConfig, make_citation_env
from xrlflight.envs.elevator_command import ACTIVITY_NAME

RATE = CitationConfig(elevator_command="rate")


def _start(env):
    return env.reset(jax.random.PRNGKey(0), env.params)


def _elevator_deg(state, env):
    return float(np.rad2deg(state.delta_e_rad + env.params.delta_e_trim_rad))


def test_the_default_task_is_discrete_with_three_types_and_refuses_a_float_action():
    env = make_citation_env(reference="scenario-1")
    assert env.spec.continuous_action is None and env.spec.num_rewards == 3
    state, _ = _start(env)
    with pytest.raises(TypeError, match='elevator_command = "rate"'):
        env.step(None, state, jnp.array([1.0]), env.params)


def test_a_rate_command_moves_the_elevator_by_rate_times_dt_within_the_rate_limit():
    env = make_citation_env(RATE, reference="scenario-1")
    c = env.spec.continuous_action
    assert (c.names, c.low, c.high, c.unit) == (("elevator rate",), (-2.0,), (2.0,), "deg/s")
    state, _ = _start(env)
    trim = _elevator_deg(state, env)
    s1 = env.step(None, state, jnp.array([1.5], jnp.float32), env.params)[0]
    assert _elevator_deg(s1, env) - trim == pytest.approx(1.5 * 0.05, abs=1e-5)
    s2 = env.step(None, s1, jnp.array([-9.0], jnp.float32), env.params)[0]  # clipped to -2 deg/s
    assert _elevator_deg(s2, env) - _elevator_deg(s1, env) == pytest.approx(-0.1, abs=1e-5)


def test_a_rate_command_saturates_at_the_deflection_limits():
    cfg = dataclasses.replace(RATE, elevator_command="rate", elevator_rate_limit_deg_s=100.0,
                              elevator_limits_deg=(-15.0, 1.0))
    env = make_citation_env(cfg, reference="scenario-1")
    state, _ = _start(env)
    for _ in range(5):
        state = env.step(None, state, jnp.array([100.0], jnp.float32), env.params)[0]
    assert _elevator_deg(state, env) == pytest.approx(1.0, abs=1e-5)


def test_integer_increments_fly_a_rate_task_exactly_as_the_discrete_task():
    a_env = make_citation_env(reference="scenario-1")
    b_env = make_citation_env(RATE, reference="scenario-1")
    actions = np.random.default_rng(0).integers(0, 3, 60)
    sa, _ = _start(a_env)
    sb, _ = _start(b_env)
    for a in actions:
        sa, oa, ra, *_ = a_env.step(None, sa, jnp.int32(a), a_env.params)
        sb, ob, rb, *_ = b_env.step(None, sb, jnp.int32(a), b_env.params)
        np.testing.assert_array_equal(np.asarray(oa), np.asarray(ob))
        np.testing.assert_array_equal(np.asarray(ra), np.asarray(rb))


def test_the_activity_type_is_minus_w_per_deg_s_on_the_step_that_moved_the_elevator():
    w = 0.01
    trim_deg = _elevator_deg(_start(make_citation_env(reference="scenario-1"))[0],
                             make_citation_env(reference="scenario-1"))
    # 0.2 deg of travel above trim: after the first moves, one full-rate step, half of one,
    # then the stop
    cfg = dataclasses.replace(RATE, reward=RewardConfig(activity_per_deg_s=w),
                              elevator_limits_deg=(-15.0, trim_deg + 0.2))
    env = make_citation_env(cfg, reference="scenario-1")
    spec = env.spec
    assert spec.reward_names[-1] == ACTIVITY_NAME and spec.num_rewards == 4
    assert spec.reward_type(ACTIVITY_NAME).never_positive
    assert spec.reward_ranges[-1] == pytest.approx((-w * 2.0, 0.0))  # the 2 deg/s limit
    state, _ = _start(env)

    def act(state, a):
        state, _, r, *_ = env.step(None, state, a, env.params)
        return state, float(r[-1])

    state, r = act(state, jnp.array([-1.0], jnp.float32))
    assert r == pytest.approx(-w * 1.0, rel=1e-3)  # 1 deg/s for one step
    state, r = act(state, jnp.array([0.0], jnp.float32))
    assert r == 0.0  # a hold costs nothing
    state, r = act(state, jnp.int32(2))  # the +0.1 deg increment: 2 deg/s
    assert r == pytest.approx(-w * 2.0, rel=1e-3)
    state, r = act(state, jnp.array([2.0], jnp.float32))  # from +0.05 to +0.15 deg
    assert r == pytest.approx(-w * 2.0, rel=1e-3)
    state, r = act(state, jnp.array([2.0], jnp.float32))  # 0.05 deg left: the actuator's work
    assert r == pytest.approx(-w * 1.0, rel=1e-2)
    state, r = act(state, jnp.array([2.0], jnp.float32))  # at the stop: no work, no cost
    assert r == pytest.approx(0.0, abs=1e-6) and r <= 0.0
    assert _elevator_deg(state, env) == pytest.approx(trim_deg + 0.2, abs=1e-5)


def test_the_activity_type_is_off_by_default_and_leaves_the_other_types_alone():
    plain = make_citation_env(RATE, reference="scenario-1")
    active = make_citation_env(dataclasses.replace(RATE, reward=RewardConfig(
        activity_per_deg_s=0.5)), reference="scenario-1")
    assert plain.spec.num_rewards == 3
    sp, _ = _start(plain)
    sa, _ = _start(active)
    for u in (1.0, -0.5, 0.25):
        sp, _, rp, *_ = plain.step(None, sp, jnp.array([u], jnp.float32), plain.params)
        sa, _, ra, *_ = active.step(None, sa, jnp.array([u], jnp.float32), active.params)
        np.testing.assert_array_equal(np.asarray(ra[:3]), np.asarray(rp))


def test_the_gymnasium_face_of_a_rate_task_is_a_box_of_the_rate():
    env = xgym.make("citation", config=RATE, reference="scenario-1")
    assert env.action_space.shape == (1,) and float(env.action_space.high[0]) == 2.0
    env.reset(seed=0)
    obs, r, *_ = env.step(np.array([0.5], np.float32))
    assert obs.shape == env.observation_space.shape and r.shape == (3,)
    with pytest.raises(ValueError, match="invalid action"):
        env.step(np.array([3.0], np.float32))


@pytest.mark.parametrize(("changes", "message"), [
    (dict(elevator_command="position"), "elevator_command must be one of increments, rate"),
    (dict(elevator_rate_limit_deg_s=0.0), "elevator_rate_limit_deg_s must be"),
    (dict(reward=RewardConfig(activity_per_deg_s=-1.0)), "reward.activity_per_deg_s must be"),
])
def test_a_bad_command_setting_is_named(changes, message):
    with pytest.raises(ValueError, match=message):
        make_citation_env(dataclasses.replace(RATE, **changes), reference="scenario-1")
