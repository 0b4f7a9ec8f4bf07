"""Typed dataclass configurations to and from TOML or JSON files, with errors that name the key.

`from_dict(cls, data)` checks every key and type against the dataclass fields (nested
dataclasses, tuples, optional values) and raises ConfigError naming the dotted key path.
`set_dotted(obj, "agent.learning_rate", "1e-4")` sets one setting from its command-line text:
the text is read as a value, then checked by the same conversion as a configuration file.
"""

from __future__ import annotations

import dataclasses
import json
import re
import tomllib
import types
import typing
from pathlib import Path
from typing import Any

from xrlflight.common.files import read_settings_bytes, write_text_atomic


class ConfigError(ValueError):
    """A configuration that cannot be used; the message names the key."""


# How a file says None where the setting's default is not None (TOML has no null, and a key
# left out means the default): `init_std = "none"`.
NONE_TEXT = "none"


def to_dict(obj) -> dict:
    """A dataclass as plain nested dicts/lists (tuples become lists)."""
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            v = to_dict(v)
        elif isinstance(v, tuple):
            v = list(v)
        out[f.name] = v
    return out


def _convert(tp, value, path: str):
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        if (type(None) in args and str not in args and isinstance(value, str)
                and value.lower() == NONE_TEXT):
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _convert(arg, value, path)
            except ConfigError as err:
                errors.append(str(err))
        raise ConfigError(errors[0] if errors else f"{path}: invalid value {value!r}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a table of settings, got {value!r}")
        return from_dict(tp, value, prefix=path + ".")
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{path}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{path}: expected {len(args)} values, got {len(value)}")
        return tuple(
            _convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{path}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls, data: dict, prefix: str = ""):
    """Build dataclass `cls` from a dict, filling unspecified fields with their defaults."""
    if not isinstance(data, dict):
        raise ConfigError(f"{prefix or 'config'}: expected a table of settings")
    migrate = getattr(cls, "migrate_config_dict", None)  # reads files of earlier versions
    if migrate is not None:
        data = migrate(data)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"unknown setting '{prefix}{unknown[0]}'; known at this level: {', '.join(fields)}"
        )
    kwargs = {k: _convert(hints[k], v, prefix + k) for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (ValueError, TypeError) as err:
        raise ConfigError(_where(prefix.rstrip(".") or cls.__name__, err)) from None


def _where(name: str, err: Exception) -> str:
    """`name: message`, unless the message already begins with the dotted name."""
    text = str(err)
    return text if text.startswith(name + ".") or text.startswith(name + " ") else (
        f"{name}: {text}"
    )


# --------------------------------------------------------------------------------------------
# One setting from the command line: `--param agent.hidden=128x128`


def field_type(obj, name: str):
    """The declared type of the dotted setting `name` of a dataclass (ConfigError if there is
    none). Nested settings are looked up in the type of the value `obj` holds there (so a
    field may hold any configuration dataclass); for a class, in the declared types."""
    node, tp = obj, None
    parts = name.split(".")
    for i, part in enumerate(parts):
        if node is None or not dataclasses.is_dataclass(node):
            raise ConfigError(f"unknown setting {name!r}: {'.'.join(parts[:i])} has no fields")
        cls = node if isinstance(node, type) else type(node)
        names = [f.name for f in dataclasses.fields(cls) if f.init]
        if part not in names:
            where = ".".join(parts[:i]) or "the top level"
            raise ConfigError(f"unknown setting {name!r}; known at {where}: {', '.join(names)}")
        tp = typing.get_type_hints(cls)[part]
        value = None if isinstance(node, type) else getattr(node, part)
        if dataclasses.is_dataclass(value):  # walk on in the type of the value held there
            node = value
        elif value is None and dataclasses.is_dataclass(tp):
            node = tp
        else:
            node = None
    if node is not None:
        raise ConfigError(f"{name!r} is a table of settings; name one of its fields")
    return tp


def _literal(text: str):
    """A scalar as typed: true/false, an integer, a number, or the text itself."""
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    for read in (int, float):
        try:
            return read(t)
        except ValueError:
            pass
    return t


def _read_text(tp, text: str):
    """Command-line text as the plain value a configuration file would hold for type tp."""
    t = text.strip()
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if t.lower() in ("none", "null") and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return _read_text(inner[0], t) if len(inner) == 1 else _literal(t)
    if origin is tuple:
        if t.lower() in ("none", "()", "[]", ""):
            return []
        items = [a for a in args if a is not Ellipsis] or [str]
        sep = r"\s*[,:]\s*|\s+" if items[0] is str else r"\s*[x,:]\s*|\s+"
        parts = re.split(sep, t.strip("[]()").strip())
        if not all(parts):  # "16x", "1,,2": an empty item is a slip, not one value fewer
            raise ConfigError(f"expected values separated by {'x or ' * (items[0] is not str)}"
                              f"commas, with none empty, got {t!r}")
        return [_read_text(items[min(i, len(items) - 1)], p) for i, p in enumerate(parts)]
    if tp is str:
        return t
    return _literal(t)


def parse_value(tp, text: str, path: str = "value"):
    """A command-line value for a setting of type tp, checked like a configuration file's
    (errors name `path`): numbers, true/false, none, and tuples of integers written
    128x128x128 (or 128,128 inside a TOML-like [..]; an empty tuple: none)."""
    try:
        value = _read_text(tp, text)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None
    return _convert(tp, value, path)


def set_dotted(obj, name: str, text: str):
    """obj with the dotted setting `name` set from its command-line text (validated)."""
    value = parse_value(field_type(obj, name), text, name)
    return _replace_dotted(obj, name.split("."), value, "")


def _replace_dotted(obj, parts: list[str], value, prefix: str):
    head, *rest = parts
    if rest:
        value = _replace_dotted(getattr(obj, head), rest, value, f"{prefix}{head}.")
    try:
        return dataclasses.replace(obj, **{head: value})
    except ConfigError:
        raise
    except (ValueError, TypeError) as err:  # named like from_dict's
        raise ConfigError(_where(prefix.rstrip(".") or type(obj).__name__, err)) from None


# --------------------------------------------------------------------------------------------
# TOML


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def to_toml(data: dict, _table: str = "") -> str:
    """Write nested dicts as TOML (None values are left out: they mean the default None)."""
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    out = "\n".join(lines)
    for k, v in tables:
        name = f"{_table}.{k}" if _table else k
        out += f"\n\n[{name}]\n" + to_toml(v, name)
    return out.strip() + "\n"


CONFIG_SUFFIXES = (".toml", ".json")


def read_file(path: str | Path) -> dict:
    """The settings of a .toml or .json file; errors (ConfigError) name the file."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path} is a folder, not a configuration file")
    if not path.is_file():
        raise ConfigError(f"configuration file not found: {path}")
    suffix = path.suffix.lower()
    if suffix not in CONFIG_SUFFIXES:
        raise ConfigError(
            f"{path}: unknown configuration format {path.suffix or '(no suffix)'!r}; "
            "give a .toml or .json file"
        )
    try:
        text = read_settings_bytes(path, what=str(path), error_cls=ConfigError).decode(
            "utf-8-sig")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {err.start} is {err.object[err.start]:#04x}); "
            "save the configuration as UTF-8"
        ) from None
    try:
        data = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as err:
        raise ConfigError(f"{path}: not valid {suffix.lstrip('.').upper()}: {err}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a table of settings, got {type(data).__name__}")
    return data


def load(cls, path: str | Path):
    """Read dataclass `cls` from a .toml or .json file (ConfigError names the file once)."""
    data = read_file(path)  # its errors name the file
    try:
        return from_dict(cls, data)
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None


def file_dict(obj, d: dict | None = None) -> dict:
    """to_dict(obj) as a file holds it: NONE_TEXT for each None setting whose default is not
    None, so that the file reads back as None rather than as the default."""
    d = to_dict(obj) if d is None else d
    out = dict(d)
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = file_dict(v, d[f.name])
        elif v is None and _default(f) is not None:
            out[f.name] = NONE_TEXT
    return out


def _default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def save(obj, path: str | Path) -> Path:
    d = file_dict(obj)
    text = json.dumps(d, indent=2) + "\n" if str(path).endswith(".json") else to_toml(d)
    return write_text_atomic(path, text)
