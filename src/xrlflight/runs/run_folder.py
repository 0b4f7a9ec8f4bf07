"""One training run's folder on disk: its files, its metrics log, its checkpoint and export.

Layout of a run folder:
    config.toml        the TrainConfig (the run's single source of settings)
    metrics.csv        one row per episode (plain CSV: pandas.read_csv works)
    checkpoint.npz     the full training state at the last checkpoint (resume from here)
    agent.npz          the exported agent (parameters + configuration + metadata)
    learning_curve.png total reward per episode and its moving average
    run.json           version, seed, episodes, steps, wall time, steps per second
    .xrlflight.lock    present while a process writes the folder (common.files.folder_lock)

A run's own files are those above and the temporary files of their atomic writes
(`.<name>.*.tmp`, left only by a killed process). `--overwrite` removes a run's own files and
never any other file (classify_contents tells them apart).
"""

from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from xrlflight import __version__
from xrlflight.agents import types
from xrlflight.common import config_io
from xrlflight.common.files import LOCK_FILE, write_text_atomic
from xrlflight.runs import checkpoint
from xrlflight.runs.agent_file import save_agent
from xrlflight.runs.config import TrainConfig

CONFIG_FILE = "config.toml"
METRICS_FILE = "metrics.csv"
CHECKPOINT_FILE = "checkpoint.npz"
AGENT_FILE = "agent.npz"
RUN_FILE = "run.json"
CURVE_FILE = "learning_curve.png"
RUN_FILES = (CONFIG_FILE, METRICS_FILE, CHECKPOINT_FILE, AGENT_FILE, RUN_FILE, CURVE_FILE)
# The lock of the shared helper, and the one earlier study versions left in run folders.
LOCK_FILES = (LOCK_FILE, ".study.lock")


class MetricsLogError(ValueError):
    """A metrics log that does not hold the rows of its run up to the checkpoint."""


def is_temporary(name: str) -> bool:
    """A temporary file of an atomic write of one of the run's files (common.files)."""
    return name.endswith(".tmp") and any(name.startswith(f".{n}.") for n in RUN_FILES)


def classify_contents(folder: Path) -> tuple[list[str], list[str]]:
    """(the run's own files, the other entries) in a folder, each sorted by name; a lock
    file counts as neither."""
    own, other = [], []
    if not folder.is_dir():
        return own, other
    for entry in sorted(folder.iterdir()):
        name = entry.name
        if name in LOCK_FILES:
            continue
        if entry.is_file() and (name in RUN_FILES or is_temporary(name)):
            own.append(name)
        else:
            other.append(name)
    return own, other


def is_run_file(path: Path) -> bool:
    """Whether `path` is one of a run folder's own files (a folder holding a run's config)."""
    path = Path(path)
    return path.name in RUN_FILES and (path.parent / CONFIG_FILE).is_file()


def slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")


def q_names(cfg: TrainConfig) -> tuple[str, ...]:
    """The Q components of a run: its reward types, or ("total",) for DQN."""
    return cfg.spec.reward_names if cfg.agent.decomposed else ("total",)


def metric_columns(cfg: TrainConfig) -> list[str]:
    cols = ["episode", "env_steps"]
    cols += [f"return_{slug(n)}" for n in cfg.spec.reward_names]
    cols += ["return_total", "return_total_ma"]
    cols += [f"loss_{slug(n)}" for n in q_names(cfg)]
    cols += [f"{what}_{h:g}s" for what in ("manoeuvre_loss", "manoeuvre_valid")
             for h in cfg.agent.manoeuvres.horizons_s]
    cols += list(types.agent_type(cfg.agent.method).extra_metrics(cfg.agent))
    cols += ["epsilon", "updates", "wall_time_s"]
    return cols


def load_checkpoint(path: Path, template):
    """(training state shaped like `template`, metadata) from a checkpoint file."""
    arrays, meta = checkpoint.read_npz(path, checkpoint.CHECKPOINT_FORMAT)
    return checkpoint.restore_tree(arrays, template, path), meta


@dataclass
class RunFolder:
    """One seed's run folder while it trains (see the module doc for the files).

    With `out=None` the run lives in memory only (its rows and final state, no files): how
    the CliffWorld study trains its runs through the same driver.
    """

    out: Path | None
    cfg: TrainConfig
    carry: object = None  # the loaded checkpoint state, or None to start from the seed's key
    wall_before_s: float = 0.0  # wall time of the earlier sessions of this run
    rows: list = field(default_factory=list)
    checkpoint_episode: int | None = None  # the episode of the checkpoint on disk, if any

    @property
    def episode(self) -> int:
        return 0 if self.carry is None else int(self.carry.episode)

    def start_new(self) -> None:
        """Clear the run's own files (no other file) and write its configuration and an
        empty log."""
        self.rows = []
        self.checkpoint_episode = None
        if self.out is None:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        self.remove_own_files()
        config_io.save(self.cfg, self.out / CONFIG_FILE)
        self.rows = []
        self._write_metrics()

    def remove_own_files(self) -> None:
        """Remove the run's own files (see the module doc); other files stay."""
        for name in classify_contents(self.out)[0]:
            (self.out / name).unlink(missing_ok=True)

    def remove_temporary_files(self) -> None:
        """Remove the temporary files of the run's atomic writes (left by a killed process)."""
        for name in classify_contents(self.out)[0]:
            if is_temporary(name):
                (self.out / name).unlink(missing_ok=True)

    def load(self, template) -> None:
        """Continue from the checkpoint (if any), keeping the log rows up to it.

        A half-written last row (a process killed while appending) is dropped, as are rows
        past the checkpoint: they are redone. A log that does not hold every row up to the
        checkpoint (missing, cut short, foreign columns) is refused with MetricsLogError:
        the run's moving averages and curves would be wrong. Temporary files a killed
        writer left (`.agent.npz.*.tmp`, ...) are removed: no process writes them now (the
        caller holds the folder lock)."""
        self.remove_temporary_files()
        path = self.out / CHECKPOINT_FILE
        if path.is_file():
            self.carry, meta = load_checkpoint(path, template)
            self.wall_before_s = float(meta["wall_time_s"])
            self.rows = self._read_metrics(self.episode)
            self.checkpoint_episode = self.episode
        else:
            self.carry, self.rows = None, []
            self.checkpoint_episode = None
        self._write_metrics()

    def totals(self) -> list[float]:
        i = metric_columns(self.cfg).index("return_total")
        return [r[i] for r in self.rows]

    def append(self, rows: list[list]) -> None:
        self.rows.extend(rows)
        if self.out is None:
            return
        path = self.out / METRICS_FILE
        try:
            with open(path, "a", newline="") as f:
                csv.writer(f).writerows(rows)
        except OSError as err:  # name the log (a failed write of an open file names nothing)
            if err.filename is not None or err.errno is None:
                raise
            raise OSError(err.errno, err.strerror, str(path)) from err

    def save_checkpoint(self, carry, wall_time_s: float) -> Path | None:
        if self.out is None:
            return None
        meta = {
            "format": checkpoint.CHECKPOINT_FORMAT,
            "version": __version__,
            "config": config_io.to_dict(self.cfg),
            "episode": int(carry.episode),
            "global_step": int(carry.global_step),
            "wall_time_s": wall_time_s,
        }
        path = checkpoint.save_npz(self.out / CHECKPOINT_FILE, carry, meta)
        self.checkpoint_episode = int(carry.episode)
        return path

    def finish(self, carry, wall_time_s: float, extra: dict | None = None, log=None) -> dict:
        """Export the agent, write run.json and the learning curve; returns run.json's data."""
        steps = int(carry.global_step)
        meta = {
            "version": __version__,
            "seed": self.cfg.seed,
            "episodes": int(carry.episode),
            "env_steps": steps,
            "training_time_s": round(wall_time_s, 2),
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "method": self.cfg.agent.method,
            **(extra or {}),
        }
        totals = self.totals()
        info = meta | {
            "steps_per_s": round(steps / max(wall_time_s, 1e-9), 1),
            "final_moving_average": float(np.mean(totals[-self.cfg.moving_average_episodes :])),
        }
        if self.out is None:
            return info
        save_agent(self.out / AGENT_FILE, carry.params, self.cfg, meta,
                   manoeuvre_params=carry.manoeuvre_params)
        write_text_atomic(self.out / RUN_FILE, json.dumps(info, indent=2) + "\n")
        try:
            from xrlflight.runs.figures import learning_curve

            learning_curve(
                self.out / METRICS_FILE,
                self.out / CURVE_FILE,
                title=f"{self.cfg.agent.method}, seed {self.cfg.seed}",
            )
        except Exception as err:  # a figure must never lose a finished run
            if log is not None:
                log(f"warning: could not draw the learning curve: {err}")
        return info

    def _write_metrics(self) -> None:
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(metric_columns(self.cfg))
        w.writerows(self.rows)
        write_text_atomic(self.out / METRICS_FILE, buf.getvalue())

    def _read_metrics(self, episodes: int) -> list[list]:
        """The rows of episodes 1..`episodes` (the checkpoint's); later rows are redone."""
        path = self.out / METRICS_FILE
        redo = (
            f"the checkpoint ({CHECKPOINT_FILE}) is at episode {episodes}, so the run cannot "
            "go on with a correct log: restore the file, or start the run anew with --overwrite"
        )
        if not path.is_file():
            raise MetricsLogError(f"{path} is missing; {redo}")
        try:
            text = path.read_bytes().decode("utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise MetricsLogError(f"{path} is unreadable ({err}); {redo}") from None
        lines = text.splitlines(keepends=True)
        if lines and not lines[-1].endswith(("\n", "\r")):
            lines.pop()  # a half-written last row: redone
        columns = metric_columns(self.cfg)
        reader = csv.reader(lines)
        header = next(reader, None)
        if header != columns:
            raise MetricsLogError(f"{path}: unexpected columns {header}; {redo}")
        rows = []
        for line_no, r in enumerate(reader, start=2):
            if not r:
                continue
            try:
                episode = int(r[0])
            except ValueError:
                episode = None
            if episode is not None and episode > episodes:
                continue  # past the checkpoint: redone
            try:
                if len(r) != len(columns):
                    raise ValueError(f"{len(r)} values for {len(columns)} columns")
                rows.append(
                    [
                        int(r[0]),
                        int(r[1]),
                        *map(float, r[2:-3]),
                        float(r[-3]),
                        int(r[-2]),
                        float(r[-1]),
                    ]
                )
            except ValueError as err:
                raise MetricsLogError(
                    f"{path}, line {line_no}: not a metrics row ({err}); {redo}"
                ) from None
        found = [r[0] for r in rows]
        if found != list(range(1, episodes + 1)):
            have = f"episodes {found[0]}..{found[-1]} ({len(found)} rows)" if found else "no rows"
            raise MetricsLogError(
                f"{path} holds {have}, not one row for each of episodes 1..{episodes}; {redo}"
            )
        return rows
