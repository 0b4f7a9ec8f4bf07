"""CliffWorld (thesis 3.2, SPEC section 6): a 4 x 5 grid world with six reward types.

Cells are (row, col), row 0 at the top; the flat cell index is ``row * 5 + col``. The grey
cells end the episode and pay their contents; every step that ends in a white cell (a bump into
the wall, where the agent stays put, included) pays time -2. The last step, into a grey cell,
pays no time penalty::

        col 0   col 1   col 2   col 3   col 4
    0   .       .       .       .       coin +4
    1   .       .       .       .       monster -20
    2   .       cliff   cliff   cliff   treasure +15
                -10     -10     -10
                        gold +10
    3   .       .       .       .       .

Two faces over one core: the pure functions `reset` / `step` (Gymnax style, jit/vmap-able,
no auto-reset, bundled by `make_cliffworld`) and the Gymnasium id `xrlflight/CliffWorld-v0`
(the generic wrapper of `xrlflight.envs.gym` over the same functions; `GYM_FACE` adds the
cell to `info` and the text picture).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from xrlflight.common.plotting import PALETTE
from xrlflight.envs.core import EnvEntry, FunctionalEnv
from xrlflight.envs.gym_face import GymFace
from xrlflight.envs.spec import EnvSpec, RewardType

NUM_ROWS = 4
NUM_COLS = 5
NUM_CELLS = NUM_ROWS * NUM_COLS
MAX_STEPS = 50
TIME_PENALTY = -2.0

REWARD_NAMES = ("cliff", "coin", "gold", "monster", "time", "treasure")
ACTION_NAMES = ("Up", "Down", "Left", "Right")
# (d_row, d_col) per action, in ACTION_NAMES order.
ACTION_DELTAS = ((-1, 0), (1, 0), (0, -1), (0, 1))

# Grey (terminal) cells and what a step into them pays; any type not named pays 0.
GREY_CELLS: dict[tuple[int, int], dict[str, float]] = {
    (0, 4): {"coin": 4.0},
    (1, 4): {"monster": -20.0},
    (2, 1): {"cliff": -10.0},
    (2, 2): {"cliff": -10.0, "gold": 10.0},
    (2, 3): {"cliff": -10.0},
    (2, 4): {"treasure": 15.0},
}
WHITE_CELLS: tuple[tuple[int, int], ...] = tuple(
    (r, c) for r in range(NUM_ROWS) for c in range(NUM_COLS) if (r, c) not in GREY_CELLS
)


def cell_to_index(row: int, col: int) -> int:
    """Row-major flat index of cell (row, col): ``row * 5 + col``."""
    if not (0 <= row < NUM_ROWS and 0 <= col < NUM_COLS):
        raise ValueError(f"cell ({row}, {col}) is outside the {NUM_ROWS} x {NUM_COLS} grid")
    return row * NUM_COLS + col


def index_to_cell(index: int) -> tuple[int, int]:
    """Cell (row, col) of a row-major flat index in [0, 20)."""
    if not 0 <= index < NUM_CELLS:
        raise ValueError(f"cell index {index} is outside [0, {NUM_CELLS})")
    return divmod(int(index), NUM_COLS)


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CliffWorldParams:
    """The grid layout as data. Built by `make_params`.

    Attributes:
        cell_rewards: [rows, cols, 6] float32, the reward vector of a step that ends in a cell
            (time -2 for white cells, the cell's contents for grey ones).
        terminal: [rows, cols] bool, True for grey cells.
        action_deltas: [4, 2] int32, (d_row, d_col) per action.
        max_steps: episode time limit in steps (static).
    """

    cell_rewards: jax.Array
    terminal: jax.Array
    action_deltas: jax.Array
    max_steps: int = field(default=MAX_STEPS, metadata=dict(static=True))


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class CliffWorldState:
    """Where the agent is and how long the episode has run (int32 scalars)."""

    row: jax.Array
    col: jax.Array
    t: jax.Array  # steps taken since reset


def layout_arrays() -> tuple[np.ndarray, np.ndarray]:
    """The layout as numpy: cell_rewards [4, 5, 6] float32 and terminal [4, 5] bool."""
    rewards = np.zeros((NUM_ROWS, NUM_COLS, len(REWARD_NAMES)), np.float32)
    terminal = np.zeros((NUM_ROWS, NUM_COLS), bool)
    rewards[..., REWARD_NAMES.index("time")] = TIME_PENALTY
    for (r, c), contents in GREY_CELLS.items():
        terminal[r, c] = True
        rewards[r, c] = 0.0
        for name, value in contents.items():
            rewards[r, c, REWARD_NAMES.index(name)] = value
    return rewards, terminal


def make_params(max_steps: int = MAX_STEPS) -> CliffWorldParams:
    """The thesis layout with a time limit of `max_steps` steps."""
    if max_steps < 1:
        raise ValueError(f"max_steps must be at least 1, got {max_steps}")
    rewards, terminal = layout_arrays()
    return CliffWorldParams(
        cell_rewards=jnp.asarray(rewards),
        terminal=jnp.asarray(terminal),
        action_deltas=jnp.asarray(ACTION_DELTAS, jnp.int32),
        max_steps=int(max_steps),
    )


def observe(state: CliffWorldState, params: CliffWorldParams) -> jax.Array:
    """One-hot float32 [rows * cols] of the current cell (row-major)."""
    rows, cols = params.terminal.shape
    return jax.nn.one_hot(state.row * cols + state.col, rows * cols, dtype=jnp.float32)


def reset(key: jax.Array, params: CliffWorldParams) -> tuple[CliffWorldState, jax.Array]:
    """Start in a white cell drawn uniformly at random; returns (state, obs[20])."""
    rows, cols = params.terminal.shape
    logits = jnp.where(params.terminal.reshape(-1), -jnp.inf, 0.0)
    index = jax.random.categorical(key, logits).astype(jnp.int32)
    state = CliffWorldState(row=index // cols, col=index % cols, t=jnp.int32(0))
    return state, observe(state, params)


def step(
    key: jax.Array, state: CliffWorldState, action: jax.Array, params: CliffWorldParams
) -> tuple[CliffWorldState, jax.Array, jax.Array, jax.Array, jax.Array]:
    """Move one cell (walls block); returns (state, obs[20], reward[6], terminated, truncated).

    Deterministic (`key` is unused). `action` must be in [0, 4); out-of-range values are
    clipped. Stepping from a grey cell (after termination) is the caller's mistake.
    """
    del key
    rows, cols = params.terminal.shape
    delta = params.action_deltas[jnp.clip(action, 0, params.action_deltas.shape[0] - 1)]
    row = jnp.clip(state.row + delta[0], 0, rows - 1).astype(jnp.int32)
    col = jnp.clip(state.col + delta[1], 0, cols - 1).astype(jnp.int32)
    t = (state.t + 1).astype(jnp.int32)
    reward = params.cell_rewards[row, col].astype(jnp.float32)
    terminated = params.terminal[row, col]
    truncated = jnp.logical_and(t >= params.max_steps, jnp.logical_not(terminated))
    new_state = CliffWorldState(row=row, col=col, t=t)
    return new_state, observe(new_state, params), reward, terminated, truncated


# One colour per reward type.
REWARD_COLOURS = PALETTE[:6]
_REWARD_DESCRIPTIONS = {
    "cliff": "-10 for falling off the cliff",
    "coin": "+4 for the coin",
    "gold": "+10 for the gold (on a cliff cell)",
    "monster": "-20 for the monster",
    "time": "-2 for every step into a white cell",
    "treasure": "+15 for the treasure",
}


@dataclass(frozen=True)
class CliffWorldConfig:
    """The CliffWorld task: the thesis layout with an episode time limit (steps)."""

    max_steps: int = MAX_STEPS

    def __post_init__(self):
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {self.max_steps}")


def physical(state: CliffWorldState, params: CliffWorldParams) -> dict[str, jax.Array]:
    """The readout: the agent's cell and the steps taken."""
    del params
    return {"row": state.row, "col": state.col, "t_steps": state.t}


def make_spec(config: CliffWorldConfig | None = None) -> EnvSpec:
    config = config or CliffWorldConfig()
    rewards, _ = layout_arrays()
    flat = rewards.reshape(-1, len(REWARD_NAMES))
    low, high = np.minimum(flat.min(axis=0), 0.0), np.maximum(flat.max(axis=0), 0.0)
    return EnvSpec(
        name="cliffworld",
        title="CliffWorld (thesis 3.2): a 4 x 5 grid with six reward types",
        action_names=ACTION_NAMES,
        obs_names=tuple(f"cell_{r}_{c}" for r in range(NUM_ROWS) for c in range(NUM_COLS)),
        reward_types=tuple(
            RewardType(n, REWARD_COLOURS[i], float(low[i]), float(high[i]),
                       _REWARD_DESCRIPTIONS[n])
            for i, n in enumerate(REWARD_NAMES)
        ),
        max_steps=config.max_steps,
        fixed_length=False,
        state_keys=("row", "col", "t_steps"),
        obs_range=(0.0, 1.0),  # one-hot
    )


def make_cliffworld(config: CliffWorldConfig | int | None = None) -> FunctionalEnv:
    """CliffWorld as a FunctionalEnv bundle (obs_dim 20, 4 actions, 6 reward types)."""
    if config is None or isinstance(config, int):
        config = CliffWorldConfig() if config is None else CliffWorldConfig(max_steps=config)
    return FunctionalEnv(
        spec=make_spec(config),
        reset=reset,
        step=step,
        physical=physical,
        params=make_params(config.max_steps),
        config=config,
    )


batched_reset = jax.vmap(reset, in_axes=(0, None))
batched_step = jax.vmap(step, in_axes=(0, 0, 0, None))

_CELL_GLYPHS = {(0, 4): "c", (1, 4): "M", (2, 1): "X", (2, 2): "G", (2, 3): "X", (2, 4): "T"}


def render_ansi(row: int, col: int) -> str:
    """A text picture: A agent, . white, c coin, M monster, X cliff, G cliff + gold, T treasure."""
    lines = ["   " + " ".join(str(c) for c in range(NUM_COLS))]
    for r in range(NUM_ROWS):
        glyphs = [
            "A" if (r, c) == (row, col) else _CELL_GLYPHS.get((r, c), ".")
            for c in range(NUM_COLS)
        ]
        lines.append(f"{r}  " + " ".join(glyphs))
    return "\n".join(lines) + "\n"


def _render(readout: dict | None) -> str:
    return render_ansi(-1, -1) if readout is None else render_ansi(readout["row"], readout["col"])


# The Gymnasium face's extras: the agent's cell in `info`, the text picture; 4 frames a second.
GYM_FACE = GymFace(
    extra_info=lambda state, readout: {"cell": (readout["row"], readout["col"])},
    render_ansi=_render,
    render_fps=4,
)

ENTRY = EnvEntry(name="cliffworld", config_cls=CliffWorldConfig, make=make_cliffworld,
                 spec=make_spec, gym=GYM_FACE)
