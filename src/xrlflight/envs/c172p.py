"""The Cessna 172 (JSBSim's `c172p`) as an aircraft of the pitch task: nonlinear and linearised.

The third aircraft, in one module: its trim condition, where it is flown, and the task's
settings that are absolute values about a trim (the observation bounds, the rewards'
altitude thresholds), about this trim. Everything else is the pitch task's (`pitch_task`)
and JSBSim's (`jsbsim_pitch`, `jsbsim_linear`).

Trim (ours): straight and level at 1500 m (about 4900 ft) and 50 m/s true airspeed (97 kt;
about 90 kt indicated), flaps up: a cruise of the 172's own envelope, between its flaps-up
stall (about 50 kt) and its maximum structural cruising speed (about 125 kt), with the
throttle at about 0.69 (JSBSim's trim; the Citation's 90 m/s is beyond a 172). Where a
flight ends: the angle of attack outside its lift table's usable range, -0.09 .. 0.28 rad
(-5.2 .. 16.0 deg: the table's first point and its lift peak, aero/coefficient/CLwbh), or the
load factor outside the normal category's limit loads (+3.8 / -1.52 g, 14 CFR 23.337).
"""

from __future__ import annotations

from dataclasses import dataclass

from xrlflight.envs import jsbsim_linear, jsbsim_pitch
from xrlflight.envs import jsbsim_sim as sim
from xrlflight.envs.citation_rewards import RewardConfig
from xrlflight.envs.pitch_task import ObservationBounds

NAME = "c172p"
SIM = sim.SimConfig(aircraft="c172p", h_m=1500.0, V_m_s=50.0, stall_alpha_deg=16.0,
                    alpha_min_deg=-5.2)
# The Citation's bounds and thresholds (pitch_task.ObservationBounds, RewardConfig) moved to
# this trim: the altitude floor 100 m and the break 85 m below it, speed 50 m/s +- 20 m/s.
OBS_BOUNDS = ObservationBounds(V_m_s=(30.0, 70.0), h_m=(1300.0, 1700.0))
REWARD = RewardConfig(h_limit_m=1400.0, h_break_m=1415.0)


@dataclass(frozen=True)
class C172PConfig(jsbsim_pitch.JSBSimPitchConfig):
    """The pitch task on the nonlinear JSBSim Cessna 172 (`jsbsim_pitch.JSBSimPitchConfig`
    with this aircraft's defaults)."""

    sim: sim.SimConfig = SIM
    load_limits_g: tuple[float, float] = (-1.52, 3.8)
    obs_bounds: ObservationBounds = OBS_BOUNDS
    reward: RewardConfig = REWARD


@dataclass(frozen=True)
class C172PLinearConfig(jsbsim_linear.JSBSimLinearConfig):
    """The pitch task on the Cessna 172 linearised at its trim."""

    sim: sim.SimConfig = SIM
    obs_bounds: ObservationBounds = OBS_BOUNDS
    reward: RewardConfig = REWARD


# (frozen records as field defaults: immutable, so shared safely)
ENTRIES = (jsbsim_pitch.make_entry(NAME, C172PConfig),
           jsbsim_linear.make_entry(f"{NAME}-linear", C172PLinearConfig))
