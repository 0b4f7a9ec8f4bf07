"""Adding an environment is one module plus its registration (docs/architecture.md).

This file is that module for a toy task (keep a cart at x = 0 by pushing left or right, two
reward types), registered here; then every command's library path trains, flies, verifies,
explains and reports it, reading only its spec.
"""

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from xrlflight.envs import registry
from xrlflight.envs.core import EnvEntry, FunctionalEnv
from xrlflight.envs.spec import EnvSpec, Limit, RewardType, Series

DT_S = 0.1


@dataclass(frozen=True)
class CartConfig:
    steps: int = 40
    push_m_s2: float = 1.0


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CartState:
    x_m: jax.Array
    v_m_s: jax.Array
    t: jax.Array = field(default_factory=lambda: jnp.int32(0))


def _obs(s):
    return jnp.stack([s.x_m, s.v_m_s]).astype(jnp.float32)


def _reset(key, params):
    s = CartState(x_m=jax.random.uniform(key, (), minval=-1.0, maxval=1.0), v_m_s=jnp.zeros(()),
                  t=jnp.int32(0))
    return s, _obs(s)


def _step(key, s, action, params):
    push, steps = params
    a = jnp.where(action == 0, -push, push)
    v = s.v_m_s + a * DT_S
    new = CartState(x_m=s.x_m + v * DT_S, v_m_s=v, t=s.t + 1)
    reward = jnp.stack([-jnp.minimum(jnp.abs(new.x_m), 1.0), -0.1 * (jnp.abs(v) > 0.5)])
    return new, _obs(new), reward.astype(jnp.float32), jnp.zeros((), bool), new.t >= steps


def _physical(s, params):
    return {"t_s": s.t * DT_S, "x_m": s.x_m, "v_m_s": s.v_m_s}


def make_spec(config: CartConfig) -> EnvSpec:
    return EnvSpec(
        name="toy-cart", title="keep a cart at x = 0", action_names=("left", "right"),
        obs_names=("x", "v"),
        reward_types=(RewardType("position", "#0072B2", -1.0, 0.0),
                      RewardType("speed", "#E69F00", -0.1, 0.0)),
        max_steps=config.steps, fixed_length=True, dt_s=DT_S,
        series=(Series("x_m", "position x", "m", "position"), Series("v_m_s", "speed v", "m/s")),
        limits=(Limit("v_max_m_s", "v_m_s", 0.5, "speed limit", "speed"),),
        state_keys=("x_m", "v_m_s"),
        obs_range=(-100.0, 100.0),  # position (m) and speed (m/s), not normalised
    )


def make_env(config: CartConfig) -> FunctionalEnv:
    params = (jnp.float32(config.push_m_s2), config.steps)
    return FunctionalEnv(make_spec(config), _reset, _step, _physical, params, config)


ENTRY = EnvEntry(name="toy-cart", config_cls=CartConfig, make=make_env, spec=make_spec)
registry.register(ENTRY, replace=True)


@pytest.fixture(scope="module")
def cart_agent(tmp_path_factory):
    from tiny_configs import tiny_agent

    from xrlflight.runs.agent_file import load_agent
    from xrlflight.runs.config import TrainConfig
    from xrlflight.runs.training import train_run

    cfg = TrainConfig(env="toy-cart", episodes=6, chunk_episodes=2, checkpoint_every_episodes=2,
                      agent=tiny_agent(learning_starts=50, buffer_size=500,
                                       epsilon_decay_episodes=4))
    out = tmp_path_factory.mktemp("cart") / "run"
    train_run(cfg, out, progress=False, log=lambda s: None)
    return load_agent(out)


def test_trains_and_loads_through_the_registry(cart_agent):
    assert cart_agent.spec.name == "toy-cart"
    assert cart_agent.reward_names == ("position", "speed")
    assert cart_agent.action_names == ("left", "right")


def test_flies_verifies_and_explains(cart_agent, tmp_path):
    from xrlflight.flights.evaluate import envelope_summary
    from xrlflight.flights.flight import fly
    from xrlflight.flights.verify import verify_flight
    from xrlflight.flights.verify_report import summarise, write_figures
    from xrlflight.reports import explain_figures, explain_report

    flight = fly(cart_agent)
    assert flight.n_steps == 40 and flight.reference == "toy-cart"
    v = verify_flight(cart_agent, flight)
    assert v.realised.shape == (40, 2, 2)
    s = summarise(v)
    assert set(s["per_type"]) == {"position", "speed"}
    assert envelope_summary(flight)["outside_envelope"] is None  # it declares no envelope
    write_figures(v, flight, tmp_path)
    report = explain_report.explain_flight(cart_agent, flight, (0.5, 2.0), segments=((0, 2),),
                                           verification=v)
    assert report["limits"] == {"v_max_m_s": 0.5}
    assert set(report["instants"][0]["state"]) == {"x_m", "v_m_s"}
    paths = explain_figures.write_figures(flight, report, tmp_path / "figs")
    assert all(p.is_file() for p in paths)


def test_the_viewer_page_reads_the_spec(cart_agent, tmp_path):
    from xrlflight.viewer import write_report

    res = write_report(cart_agent, None, tmp_path / "cart.html", instants_s=(1.0,), segments=())
    assert res.path.is_file() and res.data["reward_names"] == ["position", "speed"]
    assert [m["key"] for m in res.data["series_meta"]] == ["x_m", "v_m_s"]
    assert np.isfinite(res.data["n_comparisons"])


def test_the_commands_fly_it_without_a_reference(cart_agent, capsys):
    import json

    from xrlflight.cli import main

    path = str(cart_agent.path)
    assert main(["verify", "--agent", path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reference"] == "toy-cart" and "by_altitude" not in out
    assert main(["explain", "--agent", path, "--at", "1.0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["instants"][0]["t_s"] == 1.0
    assert main(["evaluate", "--agent", path, "--json"]) == 2  # its metrics are pitch tracking's
    assert "pitch-tracking readout" in capsys.readouterr().err
    assert main(["explain", "--agent", path, "--reference", "scenario-1"]) == 2
    assert "flies no reference profiles" in capsys.readouterr().err


def test_the_gymnasium_wrapper_serves_it_from_its_entry():
    """No Gymnasium class of its own: the one wrapper reads its spec, and a reset option comes
    from its registry entry (`EnvEntry.gym`)."""
    import dataclasses

    import gymnasium
    from gymnasium.utils.env_checker import check_env

    from xrlflight.envs import gym as xg
    from xrlflight.envs.gym_face import GymFace, ResetOption

    env = xg.make("toy-cart", config={"steps": 5}, render_mode="ansi", reward="sum")
    check_env(env, skip_render_check=True)
    assert env.action_space == gymnasium.spaces.Discrete(2)
    np.testing.assert_array_equal(env.reward_space.low, np.float32([-1.0, -0.1]))
    _, info = env.reset(seed=0)
    assert env.render().startswith("x_m=") and set(info) >= {"t_s", "x_m", "v_m_s"}
    *_, info = env.step(1)
    assert list(info["reward_components"]) == ["position", "speed"]

    def start_at(params, x_m, draw_key):
        s = CartState(x_m=jnp.float32(x_m), v_m_s=jnp.zeros(()), t=jnp.int32(0))
        return s, _obs(s)

    face = GymFace(reset_options=(ResetOption("x_m", start_at),))
    registry.register(dataclasses.replace(ENTRY, name="toy-cart-at", gym=face))
    env = xg.make("toy-cart-at")
    _, info = env.reset(options={"x_m": 0.25})
    assert info["x_m"] == 0.25
    with pytest.raises(ValueError, match="unknown option 'profile'"):
        env.reset(options={"profile": 0})
