"""Checkpoints and exported agents as .npz archives that load without running code.

Each file holds named numpy arrays (a flattened pytree, keyed by its path) plus one JSON
metadata entry. `np.load(..., allow_pickle=False)` never executes anything from the file.
Writes are atomic (a temporary file renamed into place).
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import jax
import numpy as np

from xrlflight.common.files import atomic_path

CHECKPOINT_FORMAT = "xrlflight-checkpoint/1"
AGENT_FORMAT = "xrlflight-agent/1"
_META = "__meta__"


class CheckpointError(ValueError):
    """A checkpoint or agent file that is missing, truncated, corrupted or of another kind."""


def _flatten(tree) -> dict[str, np.ndarray]:
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {jax.tree_util.keystr(path): np.asarray(leaf) for path, leaf in leaves}


def save_npz(path: str | Path, tree, meta: dict) -> Path:
    path = Path(path)
    arrays = _flatten(tree)
    arrays[_META] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **arrays)
    return path


def read_npz(path: str | Path, expected_format: str) -> tuple[dict[str, np.ndarray], dict]:
    """Read all arrays and the metadata, checking the file is whole and of the right kind."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
        raise CheckpointError(
            f"{path}: not a readable xrlflight file (truncated or corrupted?): {err}"
        ) from None
    if _META not in arrays:
        raise CheckpointError(f"{path}: not an xrlflight file (no metadata entry)")
    try:
        meta = json.loads(arrays.pop(_META).tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{path}: corrupted metadata: {err}") from None
    if meta.get("format") != expected_format:
        raise CheckpointError(
            f"{path}: expected a {expected_format!r} file, found {meta.get('format')!r}"
        )
    return arrays, meta


def restore_tree(arrays: dict[str, np.ndarray], template, path: str | Path = "") -> Any:
    """Rebuild a pytree shaped like `template` from flattened arrays, checking every leaf."""
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    out = []
    for key_path, leaf in leaves:
        key = jax.tree_util.keystr(key_path)
        if key not in arrays:
            raise CheckpointError(
                f"{path}: missing entry {key} (a file from another configuration?)"
            )
        arr = arrays[key]
        want_shape, want_dtype = tuple(np.shape(leaf)), np.dtype(leaf.dtype)
        if arr.shape != want_shape or arr.dtype != want_dtype:
            raise CheckpointError(
                f"{path}: entry {key} has shape {arr.shape} {arr.dtype}, expected "
                f"{want_shape} {want_dtype} (a file from another configuration?)"
            )
        out.append(arr)
    extra = set(arrays) - {jax.tree_util.keystr(p) for p, _ in leaves}
    if extra:
        raise CheckpointError(f"{path}: unexpected entries {sorted(extra)[:3]}")
    return jax.tree_util.tree_unflatten(treedef, [jax.numpy.asarray(a) for a in out])
