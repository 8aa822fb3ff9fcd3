"""Strict TOML -> dataclass loading shared by every airtwin configuration file.

Every file (aircraft, scenario, estimator settings) is read into frozen dataclasses by `build`. Unknown
keys, wrong types and missing required fields raise `ConfigError`, whose message names the file and the
dotted field, e.g. ``paper.toml: plan[2].heading_deg: expected a number, got 'east'``.

Angles are radians inside. A field declared with ``angle()`` may be written in a file either in radians
under its own name or in degrees under ``<name>_deg``; the loader converts at this edge.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

from airtwin.errors import ConfigError, FieldValueError


def require(ok: bool, field: str, value: Any, what: str) -> None:
    """A dataclass's range check: FieldValueError "field: must be <what>, got <value>" unless ok."""
    if not ok:
        raise FieldValueError(field, f"must be {what}, got {value!r}")


def angle(default: Any = dataclasses.MISSING, **kw) -> Any:
    """A dataclass field in rad that files may also give in degrees as `<name>_deg`."""
    md = dict(kw.pop("metadata", {}), angle=True)
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=md, **kw)
    return dataclasses.field(default=default, metadata=md, **kw)


def load_toml(path: str | Path) -> dict:
    """Parse a TOML file; a missing file or a syntax error becomes a ConfigError naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(path, "", "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(path, "", f"not valid TOML ({exc})") from None
    except OSError as exc:
        raise ConfigError(path, "", f"cannot read ({exc.strerror})") from None


def resolve_file(name_or_path: str | Path, data_dir: Path, kind: str) -> Path:
    """A shipped file by name (`data_dir/<name>.toml`) or any .toml path; ConfigError lists the shipped ones."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        return path
    path = data_dir / f"{name_or_path}.toml"
    if not path.exists():
        shipped = ", ".join(sorted(p.stem for p in data_dir.glob("*.toml")))
        raise ConfigError(str(name_or_path), "", f"unknown {kind} (shipped: {shipped}; "
                          "or give a path to a .toml file)")
    return path


def _typename(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


def _convert(tp: Any, value: Any, source: str, where: str) -> Any:
    origin = get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(tp) if a is not type(None)]
        if value is None and len(args) < len(get_args(tp)):
            return None
        errors = []
        for arg in args:
            try:
                return _convert(arg, value, source, where)
            except ConfigError as exc:
                errors.append(exc)
        if len(errors) == 1:
            raise errors[0]
        kinds = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}
        names = [kinds.get(a, "a list" if get_origin(a) in (tuple, list) else _typename(a)) for a in args]
        raise ConfigError(source, where, f"expected {' or '.join(names)}, got {value!r}")
    if origin is typing.Literal:
        if value not in get_args(tp):
            allowed = ", ".join(repr(a) for a in get_args(tp))
            raise ConfigError(source, where, f"{value!r} is not one of {allowed}")
        return value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(source, where, f"expected a table, got {value!r}")
        return build(tp, value, source, where)
    if origin in (tuple, list):
        args = get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(source, where, f"expected a list, got {value!r}")
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            items = [_convert(args[0], v, source, f"{where}[{i}]") for i, v in enumerate(value)]
        elif origin is tuple and args:
            if len(value) != len(args):
                raise ConfigError(source, where, f"expected {len(args)} values, got {len(value)}")
            items = [_convert(a, v, source, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value))]
        else:
            elem = args[0] if args else Any
            items = [_convert(elem, v, source, f"{where}[{i}]") for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        ktp, vtp = get_args(tp)
        if not isinstance(value, dict):
            raise ConfigError(source, where, f"expected a table, got {value!r}")
        return {str(k): _convert(vtp, v, source, f"{where}.{k}") for k, v in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(source, where, f"expected a number, got {value!r}")
        if math.isnan(value):
            raise ConfigError(source, where, "expected a number, got nan")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(source, where, f"expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(source, where, f"expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(source, where, f"expected a string, got {value!r}")
        return value
    if tp is Any:
        return value
    raise TypeError(f"config type {_typename(tp)} not supported")  # programming error, not input


def build(cls: type, data: dict, source: str | Path = "<config>", prefix: str = "") -> Any:
    """Build dataclass `cls` from a TOML table, rejecting unknown keys and wrong types.

    Raises ConfigError(source, dotted field, what is wrong). The dataclass's __post_init__ may raise
    FieldValueError (see require), re-raised as a ConfigError at its field, or ValueError, re-raised as a
    ConfigError located at `prefix`.
    """
    source = str(source)
    hints = get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        where = f"{prefix}.{key}" if prefix else key
        name, scale = key, 1.0
        if key not in fields and key.endswith("_deg") and key[:-4] in fields \
                and fields[key[:-4]].metadata.get("angle"):
            name, scale = key[:-4], math.pi / 180.0
        if name not in fields:
            known = sorted(k + ("_deg" if f.metadata.get("angle") else "") for k, f in fields.items()
                           if not f.metadata.get("internal"))
            raise ConfigError(source, where, f"unknown key (expected one of: {', '.join(known)})")
        if name in kwargs:
            raise ConfigError(source, where, f"given twice (as {name} and {name}_deg)")
        val = _convert(hints[name], value, source, where)
        if not fields[name].metadata.get("allow_inf") and any(
                isinstance(v, float) and math.isinf(v) for v in (val if isinstance(val, tuple) else (val,))):
            raise ConfigError(source, where, f"expected a finite number, got {value!r}")
        if scale != 1.0:
            val = tuple(v * scale for v in val) if isinstance(val, tuple) else val * scale
        kwargs[name] = val
    for name, f in fields.items():
        if name not in kwargs and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            where = f"{prefix}.{name}" if prefix else name
            raise ConfigError(source, where, "required field missing")
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except FieldValueError as exc:
        raise ConfigError(source, f"{prefix}.{exc.field}" if prefix else exc.field, exc.message) from None
    except ValueError as exc:
        raise ConfigError(source, prefix or cls.__name__, str(exc)) from None
