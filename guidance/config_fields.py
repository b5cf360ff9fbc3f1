"""The checked field of the configuration's sections: ``field_`` declares a key with its
range (or choices), ``Section`` checks every field of a frozen dataclass in ``__post_init__``
and names the key's dotted path in the error, ``schema`` lists a section's fields. The
sections themselves are in ``guidance.config``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import field
from typing import Any, ClassVar

from guidance.yaml_file import ConfigError


def field_(default, *, added: bool = False, lo=None, hi=None, lo_open: bool = False,
           choices=None, why: str = ""):
    """A checked field. ``added``: the key came after configurations were first stored, so it
    is left out of a configuration's identity while at its default (``identity_dict``).
    ``why``: what a bound stands for, said with it in the error (``a day of vehicle time``)."""
    return field(default=default, metadata={"lo": lo, "hi": hi, "lo_open": lo_open,
                                            "choices": choices, "added": added, "why": why})


class Section:
    """Base of the sections: ``__post_init__`` checks each field, then ``_check_rules``."""

    SECTION: ClassVar[str] = ""                  # the dotted path of the section's keys

    def __post_init__(self):
        for name, tp, meta in schema(type(self)):
            path = key_path(self.SECTION, name)
            value = getattr(self, name)
            if dataclasses.is_dataclass(tp):
                if not isinstance(value, tp):
                    raise ConfigError(f"{path}: must be a {tp.__name__}, got {value!r}")
                continue
            checked = check_value(path, value, tp, meta)
            if checked is not value:
                object.__setattr__(self, name, checked)     # an int given for a float key
        self._check_rules()

    def _check_rules(self) -> None:
        """Rules that tie several keys together (none by default)."""


def key_path(section: str, name: str) -> str:
    return f"{section}.{name}" if section else str(name)


@functools.cache
def schema(cls) -> tuple[tuple[str, Any, dict], ...]:
    """(name, type, limits) of each field of a section class."""
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name], dict(f.metadata)) for f in dataclasses.fields(cls))


def check_value(path: str, value: Any, tp, meta: dict) -> Any:
    if type(None) in typing.get_args(tp):                  # ``str | None``: None or a str
        if value is None:
            return None
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
    if tp == float | str:                   # a number, or one of the words in ``choices``
        if isinstance(value, str):
            if value not in meta["choices"]:
                raise ConfigError(f"{path}: must be one of {', '.join(meta['choices'])} "
                                  f"or a number, got {value!r}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: must be one of {', '.join(meta['choices'])} "
                              f"or a number, got {value!r}")
        return check_value(path, value, float, {**meta, "choices": None})
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{path}: must be finite, got {value!r}")
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: must be an integer, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: must be a string, got {value!r}")
    elif tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: must be true or false, got {value!r}")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{path}: must be one of {', '.join(choices)}, got {value!r}")
    lo, hi = meta.get("lo"), meta.get("hi")
    why = f" ({meta['why']})" if meta.get("why") else ""
    if lo is not None:
        if meta.get("lo_open") and not value > lo:
            raise ConfigError(f"{path}: must be > {lo}, got {value}")
        if not meta.get("lo_open") and not value >= lo:
            raise ConfigError(f"{path}: must be >= {lo}{why}, got {value}")
    if hi is not None and not value <= hi:
        raise ConfigError(f"{path}: must be <= {hi}{why}, got {value}")
    return value
