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


def save_npz(path: str | Path, tree, meta: dict, extra_trees: dict | None = None) -> Path:
    """Write `tree` (keys: its paths) and `extra_trees` (name -> tree, keys: the name then
    the path, e.g. "manoeuvre[0][0]") with `meta`, atomically."""
    path = Path(path)
    arrays = _flatten(tree)
    for name, extra in (extra_trees or {}).items():
        arrays |= {name + k: v for k, v in _flatten(extra).items()}
    arrays[_META] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **arrays)
    return path


def save_arrays(path: str | Path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write flat arrays (as read_npz returns them) with `meta`, atomically."""
    path = Path(path)
    arrays = dict(arrays)
    arrays[_META] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, **arrays)
    return path


def _kind(expected_format: str) -> str:
    return "agent" if expected_format == AGENT_FORMAT else "checkpoint"


def _reason(err: BaseException) -> str:
    """What went wrong reading an archive, in our words (numpy's pickle advice is never
    repeated: xrlflight files hold plain arrays only)."""
    text = str(err)
    if "pickle" in text.lower() or "object arrays" in text.lower():
        return "it holds pickled Python objects, which no xrlflight file contains"
    if isinstance(err, zipfile.BadZipFile):
        return f"a damaged .npz archive ({text})"
    if isinstance(err, EOFError):
        return "it ends early"
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _open_npz(path: Path, expected_format: str) -> dict[str, np.ndarray]:
    """All entries of an .npz archive as arrays; CheckpointError for anything else."""
    if not path.is_file():
        raise CheckpointError(f"no such file: {path}")

    def bad(reason: str) -> CheckpointError:
        return CheckpointError(
            f"{path}: not a readable xrlflight file (truncated or corrupted?): {reason}; "
            f"this is not an xrlflight {_kind(expected_format)} file"
        )

    with open(path, "rb") as f:
        head = f.read(4)
    if not head:
        raise bad("the file is empty")
    if head != b"PK\x03\x04":  # every .npz archive is a zip file
        raise bad("not an .npz archive")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as err:  # zip, zlib, numpy format and OS errors alike
        raise bad(_reason(err)) from None
    for k, v in arrays.items():
        if not isinstance(v, np.ndarray) or v.dtype.hasobject:
            raise bad(f"entry {k!r} is not a plain array")
    return arrays


def _meta_of(path: Path, arrays: dict[str, np.ndarray], expected_format: str) -> dict:
    if _META not in arrays:
        raise CheckpointError(f"{path}: not an xrlflight file (no metadata entry)")
    try:
        meta = json.loads(arrays[_META].tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(f"{path}: corrupted metadata: {err}") from None
    if not isinstance(meta, dict) or meta.get("format") != expected_format:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise CheckpointError(f"{path}: expected a {expected_format!r} file, found {found!r}")
    return meta


def read_npz(path: str | Path, expected_format: str) -> tuple[dict[str, np.ndarray], dict]:
    """Read all arrays and the metadata, checking the file is whole and of the right kind."""
    path = Path(path)
    arrays = _open_npz(path, expected_format)
    meta = _meta_of(path, arrays, expected_format)
    del arrays[_META]
    return arrays, meta


def read_npz_meta(path: str | Path, expected_format: str) -> dict:
    """Only the metadata of an xrlflight file (its arrays are not read), checked like
    read_npz's."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            entry = {_META: data[_META]} if _META in data.files else {}
    except Exception:  # the full reader says what is wrong
        _open_npz(path, expected_format)
        raise
    return _meta_of(path, entry, expected_format)


def split_prefix(arrays: dict[str, np.ndarray], name: str) -> dict[str, np.ndarray]:
    """Remove and return the entries of extra tree `name` (see save_npz), keyed as a tree."""
    keys = [k for k in arrays if k.startswith(name + "[")]
    return {k[len(name):]: arrays.pop(k) for k in keys}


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
