"""MO-Gymnasium environments through the reward-vector bridge (the vector reward, its bounds)."""

import jax
import numpy as np
import pytest

mo_gym = pytest.importorskip(
    "mo_gymnasium", reason="MO-Gymnasium is an optional extra: pip install -e '.[test]'")

from xrlflight.agents.drdqn import AgentConfig  # noqa: E402
from xrlflight.envs import registry  # noqa: E402
from xrlflight.runs.config import TrainConfig  # noqa: E402
from xrlflight.runs.training import train_run  # noqa: E402


def test_mo_lunar_lander_has_its_four_types_with_the_bounds_of_its_reward_space():
    pytest.importorskip("Box2D", reason="mo-lunar-lander needs gymnasium[box2d]")
    env = registry.make_env("mo-gymnasium:mo-lunar-lander-v3")
    spec = env.spec
    assert spec.reward_names == ("landing", "shaping", "main engine fuel", "side engine fuel")
    assert spec.reward_ranges[0] == (-100.0, 100.0) and spec.reward_types[2].never_positive
    state, _ = env.reset(jax.random.PRNGKey(0), env.params)
    state, _, r, _, _ = jax.jit(env.step)(jax.random.PRNGKey(0), state, 2, env.params)
    assert np.asarray(r).shape == (4,) and np.asarray(r)[2] < 0  # the main engine burnt fuel


def test_deep_sea_treasure_has_treasure_and_time_from_its_reward_space():
    env = registry.make_env("mo-gymnasium:deep-sea-treasure-v0")
    assert env.spec.reward_names == ("treasure", "time") and env.spec.max_steps == 100
    assert env.spec.reward_ranges == ((0.0, pytest.approx(23.7)), (-1.0, -1.0))
    state, obs = env.reset(jax.random.PRNGKey(0), env.params)
    step = jax.jit(env.step)
    state, obs, r, term, _ = step(jax.random.PRNGKey(0), state, 1, env.params)  # down: 0.7
    assert np.asarray(r).tolist() == [pytest.approx(0.7), -1.0] and bool(term)


@pytest.mark.slow  # a compiled trainer of its own (about half a minute)
def test_deep_sea_treasure_trains_through_the_one_driver(tmp_path):
    cfg = TrainConfig(
        env="mo-gymnasium:deep-sea-treasure-v0", episodes=10, chunk_episodes=10,
        agent=AgentConfig(hidden=(16,), init_std=None, buffer_size=2000, batch_size=16,
                          learning_starts=32, epsilon_start=1.0, epsilon_decay_episodes=20),
    )
    assert cfg.spec.reward_names == ("treasure", "time") and cfg.spec.max_steps == 100
    assert cfg.spec.reward_ranges[1] == (-1.0, -1.0)  # time: -1 every step
    result = train_run(cfg, tmp_path / "dst", progress=False)
    rows = np.genfromtxt(tmp_path / "dst" / "metrics.csv", delimiter=",", skip_header=1)
    assert result.episodes == 10 and rows.shape[0] == 10
    lengths = np.diff(np.concatenate([[0], rows[:, 1]]))
    assert np.allclose(rows[:, 3], -lengths)  # the time type pays -1 per step
