"""Dataclass configs that a YAML file or command-line flags override.

Every trainer has a frozen dataclass config. ``add_config_flags`` turns its fields into ``--field-name``
flags (help from the field's ``metadata["help"]``); ``config_from_args`` builds the config from defaults,
then an optional ``--config FILE.yaml``, then explicit flags. Unknown YAML keys and wrong types fail before
any work starts, with :class:`ConfigError`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from anima.atomic import atomic_write_text
from anima.errors import ConfigError

C = TypeVar("C")


def option(default: Any, help: str, **kw: Any) -> Any:
    """A config field with its ``--flag`` help text (``kw`` goes to ``dataclasses.field``)."""
    return dataclasses.field(default=default, metadata={"help": help}, **kw)


def field_help(cls: type, name: str) -> str:
    for f in dataclasses.fields(cls):
        if f.name == name:
            return str(f.metadata.get("help", ""))
    return ""


def _scalar_type(tp: Any) -> Any:
    """The parser type for an annotation: unwraps ``X | None`` and keeps bool/int/float/str."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _scalar_type(args[0]) if len(args) == 1 else str
    if origin in (tuple, list):
        return tp
    return tp


def _coerce(cls: type, name: str, tp: Any, value: Any) -> Any:
    scalar = _scalar_type(tp)
    if value is None:
        return None
    origin = typing.get_origin(scalar)
    try:
        if origin in (tuple, list):
            (inner, *_) = typing.get_args(scalar) or (float,)
            items = value.split(",") if isinstance(value, str) else list(value)
            seq = [inner(v) for v in items]
            return tuple(seq) if origin is tuple else seq
        if scalar is bool:
            if isinstance(value, str):
                if value.lower() in ("1", "true", "yes", "on"):
                    return True
                if value.lower() in ("0", "false", "no", "off"):
                    return False
                raise ValueError(value)
            return bool(value)
        if scalar in (int, float, str):
            if scalar is int and isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return scalar(value)
        return value
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{cls.__name__}.{name}: cannot read {value!r} as {scalar}") from exc


def _nested(cls: type, name: str) -> type | None:
    """The dataclass type of field ``name`` when it is a nested config (e.g. ``reward``), else None."""
    tp = typing.get_type_hints(cls)[name]
    return tp if dataclasses.is_dataclass(tp) else None


def add_config_flags(parser: argparse.ArgumentParser, cls: type, skip: tuple[str, ...] = (),
                     prefix: str = "") -> None:
    """Add ``--config`` and one ``--field-name`` flag per dataclass field (default: unset). A nested config
    field ``reward`` gets one ``--reward.field-name`` flag per field of its own, and a YAML mapping."""
    if not any(a.dest == "config" for a in parser._actions):
        parser.add_argument("--config", type=Path, default=None, help="YAML file overriding the defaults")
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        if _nested(cls, f.name):
            add_config_flags(parser, _nested(cls, f.name), prefix=f"{prefix}{f.name}.")
            continue
        flag = "--" + prefix + f.name.replace("_", "-")
        default = f.default if f.default is not dataclasses.MISSING else "(derived)"
        help_text = f"{f.metadata.get('help', '')} [default: {default}]"
        if _scalar_type(hints[f.name]) is bool:
            parser.add_argument(flag, dest=prefix + f.name, default=None, action=argparse.BooleanOptionalAction,
                                help=help_text)
        else:
            parser.add_argument(flag, dest=prefix + f.name, default=None, help=help_text)


def config_from_dict(cls: type[C], values: dict[str, Any], base: C | None = None) -> C:
    """Apply ``values`` over ``base`` (or the defaults); unknown keys raise ConfigError."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ConfigError(f"{cls.__name__}: unknown option(s) {unknown}; valid: {sorted(known)}")
    coerced = {}
    for k, v in values.items():
        sub = _nested(cls, k)
        if sub is not None:
            if not isinstance(v, dict | sub):
                raise ConfigError(f"{cls.__name__}.{k}: expected a mapping of option: value, not {v!r}")
            inner = getattr(base, k) if base is not None else sub()
            coerced[k] = v if isinstance(v, sub) else config_from_dict(sub, v, inner)
        else:
            coerced[k] = _coerce(cls, k, hints[k], v)
    try:
        return dataclasses.replace(base, **coerced) if base is not None else cls(**coerced)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{cls.__name__}: {exc}") from exc


def load_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read config: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a config file must hold a mapping of option: value")
    return data


def saved_config(path: Path) -> dict[str, Any]:
    """A run's saved settings (``load_yaml``), or ``{}`` when the run has none yet."""
    return load_yaml(path) if Path(path).is_file() else {}


def save_config(path: Path, cfg: Any) -> None:
    """Write ``cfg`` as YAML atomically (a run's own settings, which ``--resume`` reads back)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, yaml.safe_dump(config_to_dict(cfg), sort_keys=False))


def config_from_args(cls: type[C], args: argparse.Namespace, extra: dict[str, Any] | None = None) -> C:
    """Defaults, then ``--config`` YAML, then ``extra`` (values the command fixes), then explicit flags."""
    values: dict[str, Any] = {}
    if getattr(args, "config", None):
        values.update(load_yaml(args.config))
    values.update(extra or {})
    for k, v in _flag_values(cls, args).items():  # a nested flag overrides one key of a YAML mapping
        values[k] = {**values[k], **v} if isinstance(v, dict) and isinstance(values.get(k), dict) else v
    return config_from_dict(cls, values)


def run_config_from_args(cls: type[C], args: argparse.Namespace, saved: str | Path) -> C:
    """:func:`config_from_args` for a training command: with ``--resume`` and a ``saved`` JSON config (the
    run's own settings), those settings come before the explicit flags, so a resumed run keeps them."""
    saved = Path(saved)
    extra = json.loads(saved.read_text()) if getattr(args, "resume", False) and saved.is_file() else {}
    return config_from_args(cls, args, extra=extra)


def _flag_values(cls: type, args: argparse.Namespace, prefix: str = "") -> dict[str, Any]:
    """The flags given on the command line, nested configs as dicts (merged over YAML values later)."""
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        sub = _nested(cls, f.name)
        if sub is not None:
            inner = _flag_values(sub, args, f"{prefix}{f.name}.")
            if inner:
                values[f.name] = inner
            continue
        v = getattr(args, prefix + f.name, None)
        if v is not None:
            values[f.name] = v
    return values


def config_to_dict(cfg: Any) -> dict[str, Any]:
    """A YAML/JSON-friendly dict of a dataclass config (tuples become lists, paths strings)."""
    out = {}
    for k, v in dataclasses.asdict(cfg).items():
        out[k] = list(v) if isinstance(v, tuple) else str(v) if isinstance(v, Path) else v
    return out
