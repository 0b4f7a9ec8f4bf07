"""`import xrlflight` registers the Gymnasium ids (Gymnasium 1.x loads no plugin entry points).

A fresh interpreter, started outside the checkout so that nothing is imported from the working
directory, imports only gymnasium and xrlflight, then makes, resets and steps both
environments.
"""

import json
import subprocess
import sys

SCRIPT = """
import json, sys
import gymnasium, xrlflight

out = {"jax_loaded_by_import": "jax" in sys.modules}
for name, kwargs in (
    ("xrlflight/CitationPitch-v0", {"reference": "scenario-1"}),
    ("xrlflight/CliffWorld-v0", {}),
):
    env = gymnasium.make(name, **kwargs)
    obs, info = env.reset(seed=0)
    obs2, reward, terminated, truncated, info2 = env.step(0)
    out[name] = {
        "class": type(env.unwrapped).__name__,
        "env": env.unwrapped.env_spec.name,
        "obs": [float(x) for x in obs],
        "obs2": [float(x) for x in obs2],
        "reward": [float(x) for x in reward],
        "reward_sum": info2["reward_sum"],
        "terminated": bool(terminated),
        "truncated": bool(truncated),
    }
    env.close()
print(json.dumps(out))
"""


def test_import_xrlflight_registers_both_ids(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    # Registering is cheap: the environments (and JAX) load only when one is made.
    assert out["jax_loaded_by_import"] is False

    citation = out["xrlflight/CitationPitch-v0"]
    assert citation["class"] == "FunctionalGymEnv" and citation["env"] == "citation"
    assert len(citation["obs"]) == 8 and len(citation["obs2"]) == 8
    assert all(-1.0 <= x <= 1.0 for x in citation["obs"] + citation["obs2"])
    assert len(citation["reward"]) == 3  # theta tracking, load factor, altitude
    assert abs(citation["reward_sum"] - sum(citation["reward"])) < 1e-5
    assert not citation["terminated"] and not citation["truncated"]

    cliff = out["xrlflight/CliffWorld-v0"]
    assert cliff["class"] == "FunctionalGymEnv" and cliff["env"] == "cliffworld"
    assert len(cliff["obs"]) == 20 and sum(cliff["obs"]) == 1.0  # one-hot cell
    assert len(cliff["reward"]) == 6
    assert abs(cliff["reward_sum"] - sum(cliff["reward"])) < 1e-5
