"""The project's YAML files, read strictly, and the error of a bad one.

``read_yaml(path)`` reads every YAML file of the project (configurations, sweeps, cues, power
tables): UTF-8 text, ``yaml.safe_load``'s types, no key given twice in a mapping, at most
``MAX_YAML_BYTES``. ``ConfigError`` is the one-line error of a configuration or input file;
``guidance.config`` re-exports both.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


MAX_YAML_BYTES = 10_000_000          # a configuration, sweep or cue file is far smaller


class _UniqueKeyLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping (YAML forbids it;
    PyYAML keeps the last one silently, so a second ``scenario:`` block replaced the first)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first_line: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue                   # ``<<: *base``: its keys may be overridden
                key = self.construct_object(key_node, deep=True)
                try:
                    line = first_line.setdefault(key, key_node.start_mark.line + 1)
                except TypeError:              # an unhashable key: the base class says so
                    continue
                if line != key_node.start_mark.line + 1:
                    raise ConfigError(f"line {key_node.start_mark.line + 1}: key {key!r} "
                                      f"given twice (first on line {line})")
        return super().construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _UniqueKeyLoader.construct_mapping)


def read_yaml(path: str | Path) -> Any:
    """The document of a YAML file (``yaml.safe_load``'s types), read as UTF-8, with no key
    given twice in a mapping. An unreadable file, one over ``MAX_YAML_BYTES``, bytes that are
    not UTF-8, bad YAML or a repeated key is a one-line ``ConfigError`` naming the file (and
    the line where there is one)."""
    try:
        size = Path(path).stat().st_size
        if size > MAX_YAML_BYTES:
            raise ConfigError(f"{path}: {size} bytes; a YAML file here must be at most "
                              f"{MAX_YAML_BYTES}")
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} on line "
                          f"{line})") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)      # safe: a SafeLoader
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
