"""The protocol of the CliffWorld study (thesis 3.2.2-3.2.3): StudyConfig, the names, states
and comparisons of the thesis's figures, and Figure 3.9 (the final policy).

Protocol (thesis 3.2.2-3.2.3, SPEC section 6): for each method and each run r the preset
``cliffworld-<method>`` trains for 2000 episodes from seed ``seed + r`` (the same seeds for
both methods); after every 25 training episodes the greedy agent (epsilon = 0) plays 50
evaluation episodes whose start cells come from one fixed key (the same 50 starts for every
evaluation, run and method). The Q-networks of every run are also kept at an early point
(episode 250 by default: the "under-trained" agent of figures 3.29 and 3.30).
docs/cliffworld-study.md is the manual.
"""

from __future__ import annotations

from dataclasses import dataclass

from xrlflight.envs import cliffworld as cw
from xrlflight.runs.config import SEED_LIMIT

SCHEMA = "xrlflight-cliffworld-study/1"
METHODS = ("drdqn", "drdsarsa")
METHOD_LABELS = {"drdqn": "drDQN", "drdsarsa": "drDSARSA"}
METHOD_COLOURS = {"drdqn": "#000000", "drdsarsa": "#882255"}
UP, DOWN, LEFT, RIGHT = range(4)
ACTIONS = cw.ACTION_NAMES
TYPES = cw.REWARD_NAMES
STATES: tuple[tuple[int, int], ...] = ((0, 0), (1, 1), (1, 2), (0, 2))

# Figure 3.9: the final policy of both methods in the thesis (grey cells: None).
FIGURE_3_9: tuple[tuple[str | None, ...], ...] = (
    ("Down", "Right", "Right", "Right", None),
    ("Down", "Left", "Down", "Up", None),
    ("Down", None, None, None, None),
    ("Right", "Right", "Right", "Right", "Up"),
)
# In (1,2) Up, Down and Right are all worth 0 undiscounted; any of them is accepted.
FIGURE_3_9_ALTERNATIVES = {(1, 2): ("Up", "Down", "Right")}

# The comparisons (a1 over a2) of the thesis's figures at each state.
COMPARISONS: dict[tuple[int, int], tuple[tuple[int, int], ...]] = {
    (0, 0): ((DOWN, RIGHT),),  # figures 3.19, 3.20
    (1, 1): ((LEFT, RIGHT),),  # figures 3.22, 3.23
    (1, 2): ((DOWN, LEFT), (DOWN, RIGHT), (DOWN, UP)),  # 3.25-3.28; 3.13, 3.14
    (0, 2): ((RIGHT, DOWN),),  # figures 3.15-3.17
}
# The under-trained agent's extra comparison (figure 3.30: Right vs Up in (0,0)).
UNDERTRAINED_EXTRA: dict[tuple[int, int], tuple[tuple[int, int], ...]] = {
    (0, 0): ((RIGHT, UP),),
}


@dataclass(frozen=True)
class StudyConfig:
    """The study protocol (defaults: the thesis's)."""

    runs: int = 5
    episodes: int = 2000
    seed: int = 0  # run r trains from seed + r, for every method
    eval_every: int = 25  # also the episodes per compiled training call
    eval_episodes: int = 50
    eval_seed: int = 2024  # the fixed key of the evaluation start cells
    undertrained_episode: int = 250
    moving_average: int = 150
    convergence_tol: float = 0.1
    q_tol: float = 0.5  # the claim: learned Q_c at the four states within this of exact
    methods: tuple[str, ...] = METHODS
    vectorise: bool = False  # jax.vmap the runs (measured slower on CPU; see the docs)

    def __post_init__(self):
        if self.runs < 1:
            raise ValueError(f"runs must be at least 1, got {self.runs}")
        if not 0 <= self.seed or self.seed + self.runs - 1 >= SEED_LIMIT:
            raise ValueError(
                f"seed must be >= 0 with seed + runs - 1 < 2**31 ({SEED_LIMIT}): the runs "
                f"train from seeds seed..seed + runs - 1, got seed {self.seed} and "
                f"{self.runs} runs"
            )
        if self.eval_every < 1 or self.eval_episodes < 1 or self.moving_average < 1:
            raise ValueError("eval_every, eval_episodes and moving_average must be >= 1")
        if self.episodes < self.eval_every or self.episodes % self.eval_every:
            raise ValueError(
                f"episodes ({self.episodes}) must be a positive multiple of eval_every "
                f"({self.eval_every})"
            )
        u = self.undertrained_episode
        if not (0 < u <= self.episodes) or u % self.eval_every:
            raise ValueError(
                f"undertrained_episode ({u}) must be a multiple of eval_every "
                f"({self.eval_every}) in (0, episodes]"
            )
        if not self.methods or any(m not in METHODS for m in self.methods):
            raise ValueError(f"methods must be among {', '.join(METHODS)}, got {self.methods}")
        if self.convergence_tol < 0 or self.q_tol < 0:
            raise ValueError("convergence_tol and q_tol must be >= 0")

    @property
    def seeds(self) -> list[int]:
        return [self.seed + r for r in range(self.runs)]


def state_key(s) -> str:
    """The JSON key of a state: "(row,col)"."""
    return f"({s[0]},{s[1]})"
