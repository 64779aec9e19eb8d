"""Options dataclasses: every field has a default, a unit and one line of meaning.

The CLI builds its flags and the config loader its keys from these fields,
so a default is written exactly once. Keys in config files use dashes
(``weld-tolerance``); Python uses underscores (``weld_tolerance``).
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError


def option(
    default: Any, help: str, unit: str = "", choices: tuple[Any, ...] = (), key: str = ""
) -> Any:
    """A dataclass field carrying its documentation.

    ``key``: the config key / CLI spelling when it is not the field's name with dashes
    (``ConcaveOptions.mode`` is ``concave``, as users write it).
    """
    meta = {"help": help, "unit": unit, "choices": tuple(choices), "key": key}
    if isinstance(default, (list, dict, set)):
        return field(default_factory=lambda: type(default)(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class OptionInfo:
    name: str  #: python name
    key: str  #: config / CLI spelling
    type: Any
    default: Any
    help: str
    unit: str
    choices: tuple[Any, ...]


def describe(cls: type) -> Iterator[OptionInfo]:
    """The documented fields of an options dataclass, in declaration order."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if "help" not in f.metadata:
            continue
        if f.default is not dataclasses.MISSING:
            default = f.default
        elif f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        else:
            raise TypeError(f"option {cls.__name__}.{f.name} has no default")
        yield OptionInfo(
            f.name,
            f.metadata.get("key") or f.name.replace("_", "-"),
            hints[f.name],
            default,
            f.metadata["help"],
            f.metadata["unit"],
            f.metadata["choices"],
        )


def option_values(options: Any) -> dict[str, Any]:
    """``dataclasses.asdict(options)`` keyed by each field's config key, written with
    underscores (``weld_tolerance``; ``concave`` for ``ConcaveOptions.mode``)."""
    keys = {
        f.name: (f.metadata.get("key") or f.name).replace("-", "_")
        for f in dataclasses.fields(options)
    }
    return {keys[k]: v for k, v in dataclasses.asdict(options).items()}


def _coerce(info: OptionInfo, value: Any, where: str) -> Any:
    t = info.type
    origin = typing.get_origin(t)
    args = typing.get_args(t)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        t = next(a for a in args if a is not type(None))
    ok = True
    if t is bool:
        ok = isinstance(value, bool)
    elif t is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif t is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        value = float(value) if ok else value
    elif t is str:
        ok = isinstance(value, str)
    if not ok:
        raise ConfigError(
            f"{where}: '{info.key}' must be {getattr(t, '__name__', t)}, got {value!r}"
        )
    if info.choices and value not in info.choices:
        raise ConfigError(
            f"{where}: '{info.key}' must be one of "
            f"{', '.join(map(str, info.choices))}; got {value!r}"
        )
    return value


def from_mapping(cls: type, data: dict[str, Any], where: str, base: Any = None) -> Any:
    """Build ``cls`` from config keys (dashes or underscores); unknown keys are errors.

    ``base`` is an instance whose values are kept for keys not given.
    """
    infos = {i.key: i for i in describe(cls)}
    values = {}
    for key, value in data.items():
        info = infos.get(key.replace("_", "-"))
        if info is None:
            raise ConfigError(f"{where}: unknown key '{key}'; known keys: {', '.join(infos)}")
        values[info.name] = _coerce(info, value, where)
    return dataclasses.replace(base if base is not None else cls(), **values)
