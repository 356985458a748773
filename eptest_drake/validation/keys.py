"""The first pass over a YAML configuration, before Drake's typed loader: every key known to the schema, every
scalar of the right type, no key given twice; each failure one line naming the dotted path
(:class:`~eptest_drake.schema.sections.ConfigError`)."""

import dataclasses
import typing
from typing import List

import yaml

from eptest_drake.schema.sections import Config, ConfigError

__all__ = ["check_keys"]


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing a key given twice in one mapping (YAML leaves it undefined; PyYAML and
    Drake would silently keep the last)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def check_keys(text: str) -> None:
    """Walk the YAML mapping against the schema and name the first unknown key by its dotted path."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as e:
        raise ConfigError(f"config: not valid YAML ({' '.join(str(e).split())})") from None
    if data is None:
        return
    if not isinstance(data, dict):
        raise ConfigError("config: the top level must be a mapping of section names")

    def walk(schema, node, path):
        if not isinstance(node, dict):
            raise ConfigError(f"{path}: must be a mapping of fields")
        hints = _hints(schema)
        for key, value in node.items():
            where = f"{path}.{key}" if path else str(key)
            if key not in hints:
                known = ", ".join(hints)
                raise ConfigError(f"{where}: unknown key (known here: {known})")
            sub = hints[key]
            _check_scalar(where, sub, value)
            if dataclasses.is_dataclass(sub) or hasattr(sub, "__fields__"):
                walk(sub, value, where)
            elif typing.get_origin(sub) in (list, List) and isinstance(value, list):
                (item,) = typing.get_args(sub)
                if dataclasses.is_dataclass(item):
                    for i, v in enumerate(value):
                        walk(item, v, f"{where}[{i}]")

    walk(Config, data, "")


def _hints(schema) -> dict:
    """Field name → type of a schema dataclass, or of Drake's SimulatorConfig (its ``__fields__``)."""
    if dataclasses.is_dataclass(schema):
        return typing.get_type_hints(schema)
    return {f.name: f.type for f in schema.__fields__}


def _is_number_text(v) -> bool:
    """YAML 1.1 reads ``1e-6`` (no dot) as a string; Drake's loader converts it, so it counts as a number."""
    if not isinstance(v, str):
        return False
    try:
        float(v)
    except ValueError:
        return False
    return True


def _check_scalar(where: str, hint, value) -> None:
    """A one-line error naming the field when a scalar (or a list of scalars) has the wrong type."""
    names = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}
    if hint in names:
        ok = {float: lambda v: (isinstance(v, (int, float)) and not isinstance(v, bool)) or _is_number_text(v),
              int: lambda v: isinstance(v, int) and not isinstance(v, bool),
              bool: lambda v: isinstance(v, bool), str: lambda v: isinstance(v, str)}[hint]
        if not ok(value):
            raise ConfigError(f"{where}: must be {names[hint]}, got {value!r}")
    elif typing.get_origin(hint) is list:
        if not isinstance(value, list):
            raise ConfigError(f"{where}: must be a list, got {value!r}")
        (item,) = typing.get_args(hint)
        for i, v in enumerate(value):
            _check_scalar(f"{where}[{i}]", item, v)
