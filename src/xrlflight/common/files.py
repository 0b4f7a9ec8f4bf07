"""Atomic file writes: a reader sees the old file or the new one, never half of one.

Every file the project writes for a user (configurations, checkpoints, agents, logs, reports,
figures) goes through :func:`atomic_path`: the content is written to a temporary file with a
unique name in the same folder (so two writers never share one), flushed to disk, and renamed
over the target. If writing fails, the temporary file is removed and the target is untouched;
an OS error of the write names the target (not the temporary file).

Every folder a command writes into (a run folder, a study's run folder, the folders of
`report`, `verify`, `cliffworld` and `demo`) is held with :func:`folder_lock` while it is
written: a second process that wants to write the same folder is refused at once.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path

LOCK_FILE = ".xrlflight.lock"


class FolderInUseError(RuntimeError):
    """Another process holds the lock of a folder this process wants to write."""


class NotWritableError(ValueError):
    """A file a command would write cannot be written there (checked before the work)."""


# What any file a command writes needs at least: a disk with less free is full for it.
MIN_FREE_BYTES = 1 << 20


def _named(err: OSError, path: Path) -> OSError:
    """The same OS error, naming `path` (the file meant) instead of a temporary file."""
    if err.errno is None:
        return err
    new = OSError(err.errno, err.strerror, str(path))
    new.__cause__ = err
    return new


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on a clean exit it replaces `path` atomically."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder; give a file name to write")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise _named(err, path) from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:  # the data is on disk before the rename makes it visible
            os.fsync(f.fileno())
        tmp.replace(path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        if err.filename in (None, str(tmp)):
            raise _named(err, path) from None
        raise
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | Path, data: bytes) -> int:
    """Write `data` to `path` atomically; returns the number of bytes written."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return len(data)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write UTF-8 `text` to `path` atomically; returns the path."""
    write_bytes_atomic(path, text.encode("utf-8"))
    return Path(path)


def check_new_file(path: str | Path, *, option: str, suffixes: tuple[str, ...] = (),
                   overwrite: bool = False, what: str = "file",
                   need_bytes: int = MIN_FREE_BYTES) -> Path:
    """`path` as a file a command may write, checked before any work: not a folder, not below a
    file, one of `suffixes` (lower case, e.g. (".npz",)), not an existing file (a dangling
    link included) unless `overwrite`, and writable with `need_bytes` free (check_writable).
    Errors name `option` and say what to do."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"{option} {path} is a folder; give the {what} to write")
    if suffixes and path.suffix.lower() not in suffixes:
        raise ValueError(f"{option} {path}: a {what} ends in {' or '.join(suffixes)}, got "
                         f"{path.suffix or '(no suffix)'!r}")
    for parent in path.parents:
        if parent.exists() or parent.is_symlink():
            if not parent.is_dir():
                raise NotADirectoryError(f"{option} {path}: {parent} is a file, not a folder")
            break
    if (path.exists() or path.is_symlink()) and not overwrite:
        raise FileExistsError(f"{option} {path} exists; give --overwrite to replace it, or "
                              "choose another file")
    check_writable(path, option=option, need_bytes=need_bytes, what=what)
    return path


def check_writable(path: str | Path, *, option: str, need_bytes: int = MIN_FREE_BYTES,
                   what: str = "file") -> None:
    """NotWritableError naming `option` unless `path` can be written now (so that a command
    that works for minutes does not learn it at the end): a file can be made in its folder, or
    in the nearest folder that exists (where the rest would be made), and that disk has
    `need_bytes` free (the caller's estimate of the file). The probe file is removed at once."""
    path = Path(path)
    folder = next(p for p in path.absolute().parents if p.exists())
    try:
        fd, probe = tempfile.mkstemp(prefix=".xrlflight-probe.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise NotWritableError(f"{option} {path}: cannot write in {folder} ({err.strerror}); "
                               "choose another place, or fix the folder's permissions") from None
    os.close(fd)
    os.unlink(probe)
    stat = os.statvfs(folder)
    free = stat.f_bavail * stat.f_frsize
    if free < max(need_bytes, MIN_FREE_BYTES):
        raise NotWritableError(f"{option} {path}: the disk is full ({_size(free)} free in "
                               f"{folder}; the {what} needs about {_size(need_bytes)}); free "
                               "space or choose another place")


def _size(n: int) -> str:
    return f"{n / 2**20:,.1f} MiB" if n >= 2**20 else f"{n:,} bytes"


# --------------------------------------------------------------------------------------------
# Folder locks

_held: dict[str, list] = {}  # lock file -> [open file, depth]: the locks this process holds
_held_guard = threading.Lock()


@contextlib.contextmanager
def folder_lock(folder: str | Path) -> Iterator[Path]:
    """Hold an exclusive lock on `folder` while it is written; yields the folder.

    The lock is an OS lock (``flock``, exclusive, non-blocking) on the file `LOCK_FILE` inside
    the folder, so it is released when the process ends, a crash included. A second process
    asking for it gets FolderInUseError at once, naming the folder and the process that holds
    it. Within one process the lock is re-entrant (a study's worker holds its run folder while
    the training driver takes it again). The folder is created if missing; on release the lock
    file is removed, and so is the folder if this call created it and it stayed empty. Where
    the OS has no ``flock`` (not POSIX) nothing is locked.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{folder} is a file, not a folder: give a folder to write into")
    if folder.is_symlink() and not folder.exists():
        raise NotADirectoryError(f"{folder} is a link to {os.readlink(folder)}, which does not "
                                 "exist: create that folder, or give another one")
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    lock_path = folder / LOCK_FILE
    key = str(lock_path.resolve())
    with _held_guard:
        entry = _held.get(key)
        if entry is None:
            try:
                entry = [_acquire(folder, lock_path), 0]
            except BaseException:
                if created:
                    with contextlib.suppress(OSError):
                        folder.rmdir()
                raise
            _held[key] = entry
        entry[1] += 1
    try:
        yield folder
    finally:
        with _held_guard:
            entry[1] -= 1
            last = entry[1] == 0
            if last:
                del _held[key]
        if last:
            _release(entry[0], lock_path, folder if created else None)


def _acquire(folder: Path, lock_path: Path):
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        return None
    for _ in range(10):
        folder.mkdir(parents=True, exist_ok=True)
        try:
            f = open(lock_path, "a+")
        except FileNotFoundError as err:  # the folder was removed by the holder that just left
            if folder.is_dir():  # no: files cannot be made there (/proc, say)
                raise _named(err, lock_path) from None
            continue
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            holder = f.read().strip()
            f.close()
            who = f"another process (pid {holder})" if holder.isdigit() else "another process"
            raise FolderInUseError(
                f"{folder} is in use: {who} is writing it; wait until it is done, or choose "
                "another folder"
            ) from None
        # A holder that was leaving may have removed the file we opened: lock the file that
        # is there now.
        try:
            same = os.stat(lock_path).st_ino == os.fstat(f.fileno()).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            f.close()
            continue
        try:
            f.truncate(0)
            f.write(f"{os.getpid()}\n")
            f.flush()
        except OSError as err:  # a full disk: no lock file is left behind, and the path named
            f.close()
            lock_path.unlink(missing_ok=True)
            raise _named(err, lock_path) from None
        return f
    raise FolderInUseError(f"{folder} is in use: could not take its lock ({lock_path})")


def _release(f, lock_path: Path, created_folder: Path | None) -> None:
    if f is not None:
        lock_path.unlink(missing_ok=True)  # while still held: see _acquire
        f.close()
    if created_folder is not None:
        with contextlib.suppress(OSError):
            created_folder.rmdir()  # only when empty


# A settings file written by hand (a configuration, a suite, a case file) is a few kB: one
# larger than this is not one (a log or an archive given by mistake), and is refused before
# it is read into memory.
MAX_SETTINGS_BYTES = 1_000_000


def read_settings_bytes(path: str | Path, *, what: str,
                        error_cls: type[ValueError] = ValueError) -> bytes:
    """The bytes of the settings file `path` (`what` names it in the message), at most
    MAX_SETTINGS_BYTES of them (`error_cls` otherwise, before anything is read)."""
    size = Path(path).stat().st_size
    if size > MAX_SETTINGS_BYTES:
        raise error_cls(f"{what}: {size:,} bytes, more than the {MAX_SETTINGS_BYTES:,} a "
                        "settings file may hold; is it the right file?")
    return Path(path).read_bytes()


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's contents, read in 1 MiB blocks (what caches and pinned agent
    files are keyed by)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
