"""The TOML table files a user names by a shipped name or a path: evaluation suites and
robustness case files. One loader for both, so that both read, refuse and resolve alike:

- a shipped file by its name (package data), else a regular file by its path (UTF-8 TOML);
- unknown top-level keys refused, naming the key and the known ones;
- a path written inside a file is relative to that file's own folder (never the current
  folder), so a file and what it names travel together; a shipped file's paths are its own
  package data's names.

Errors are `error_cls` (a ValueError) and name the file and the key.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from xrlflight.common.files import read_settings_bytes


@dataclass(frozen=True)
class TableFile:
    data: dict
    source: str  # the shipped name or the path as given: how messages name the file
    folder: Path | None  # where a relative path inside the file resolves; None: shipped

    def resolve(self, text: str) -> str:
        """A path written inside the file, relative to the file's folder (a name that is not
        a path, such as a shipped name, is the caller's to try first)."""
        if self.folder is None or Path(text).is_absolute():
            return text
        return str(self.folder / text)


def shipped_names(package: str) -> tuple[str, ...]:
    folder = resources.files(package)
    return tuple(sorted(f.name[:-5] for f in folder.iterdir() if f.name.endswith(".toml")))


def load_table_file(name_or_path: str | Path, *, kind: str, package: str,
                    keys: tuple[str, ...], error_cls: type[ValueError]) -> TableFile:
    """A `kind` ("suite", "case file") by shipped name or path, parsed and its top-level keys
    checked against `keys`."""
    ref = str(name_or_path)
    if ref in shipped_names(package):
        text = resources.files(package).joinpath(f"{ref}.toml").read_text(encoding="utf-8")
        return parse_table_file(text, kind=kind, source=ref, keys=keys, error_cls=error_cls)
    path = Path(ref)
    if path.is_file():
        try:
            text = read_settings_bytes(path, what=f"{kind} {ref}",
                                       error_cls=error_cls).decode("utf-8-sig")
        except UnicodeDecodeError as err:
            raise error_cls(f"{kind} {ref}: not UTF-8 text (byte {err.start}); save it as "
                            "UTF-8") from None
        return parse_table_file(text, kind=kind, source=ref, keys=keys, error_cls=error_cls,
                                folder=path.parent)
    if path.exists():
        raise error_cls(f"{kind} {ref!r} is not a regular file")
    raise error_cls(
        f"unknown {kind} {ref!r}: use one of {', '.join(shipped_names(package))} or the path "
        f"of a {kind} (.toml)"
    )


def parse_table_file(text: str, *, kind: str, source: str, keys: tuple[str, ...],
                     error_cls: type[ValueError], folder: Path | None = None) -> TableFile:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error_cls(f"{kind} {source}: not valid TOML: {err}") from None
    check_keys(data, keys, f"{kind} {source}", error_cls)
    return TableFile(data, source, folder)


def check_keys(table: dict, keys: tuple[str, ...], where: str, error_cls: type[ValueError],
               prefix: str = "") -> None:
    unknown = [k for k in table if k not in keys]
    if unknown:
        raise error_cls(
            f"{where}: unknown key '{prefix}{unknown[0]}' (known: {', '.join(keys)})"
        )
