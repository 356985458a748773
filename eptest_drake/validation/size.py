"""The size of a configuration, capped before any YAML loader runs: the bytes read (:func:`max_config_bytes`,
default 4 MB, ``EPTEST_DRAKE_MAX_CONFIG_MB``) and the keys and values it holds (:data:`MAX_CONFIG_VALUES`,
counted by libyaml's event parser with aliases expanded), and the length of a sweep grid
(:data:`MAX_GRID_VALUES`).  Each refusal is one line (:class:`~eptest_drake.schema.sections.ConfigError`).

Tested in: tests/test_preflight.py::test_a_config_of_600000_values_is_refused_before_any_yaml_loader
"""

import math
import os

import yaml

from eptest_drake.schema.sections import ConfigError

__all__ = ["DEFAULT_MAX_CONFIG_MB", "MAX_CONFIG_VALUES", "MAX_GRID_VALUES", "max_config_bytes", "read_capped",
           "check_config_size"]

#: The default cap on a configuration's size [MB] (``EPTEST_DRAKE_MAX_CONFIG_MB`` sets another): a configuration
#: is a few kB; reading stops one byte past the cap (``--config /dev/zero`` is refused at once).
DEFAULT_MAX_CONFIG_MB = 4.0
#: The most keys and values (YAML scalars, aliases expanded) a configuration may hold, counted by libyaml's event
#: parser before the (pure-Python, about 0.3 ms a value) loaders run: the whole default has about 530.
MAX_CONFIG_VALUES = 20_000
#: The most values one sweep grid may hold (each value is one full fall or more, times the other grids).
MAX_GRID_VALUES = 1_000


def max_config_bytes() -> int:
    """The cap on a configuration's size in bytes: ``EPTEST_DRAKE_MAX_CONFIG_MB`` (a positive number of
    megabytes) or :data:`DEFAULT_MAX_CONFIG_MB`."""
    v = os.environ.get("EPTEST_DRAKE_MAX_CONFIG_MB", "")
    try:
        mb = float(v) if v.strip() else DEFAULT_MAX_CONFIG_MB
    except ValueError:
        mb = DEFAULT_MAX_CONFIG_MB
    if not (math.isfinite(mb) and mb > 0):
        mb = DEFAULT_MAX_CONFIG_MB
    return int(mb * 1e6)


def read_capped(path, option: str) -> bytes:
    """At most :func:`max_config_bytes` of the file at ``path``; a larger one is a one-line refusal."""
    cap = max_config_bytes()
    try:
        with open(path, "rb") as f:
            data = f.read(cap + 1)
    except OSError as e:
        raise ConfigError(f"{option}: {path}: {e.strerror or e}") from None
    if len(data) > cap:
        raise ConfigError(f"{option}: {path} is larger than {cap / 1e6:g} MB, the cap on a configuration "
                          f"(EPTEST_DRAKE_MAX_CONFIG_MB sets another; a configuration is a few kB)")
    return data


def check_config_size(text: str, where: str = "config") -> None:
    """Refuse, before any YAML loader runs, a configuration over :func:`max_config_bytes` or holding more than
    :data:`MAX_CONFIG_VALUES` keys and values (scalars, every alias counted as what it stands for), naming
    the list being filled when the count ran over.  libyaml's event parser does the count (a few ms per 10⁴
    values), stopping at the cap."""
    cap = max_config_bytes()
    if len(text) > cap:
        raise ConfigError(f"{where}: {len(text)} characters is larger than {cap / 1e6:g} MB, the cap on a "
                          f"configuration (EPTEST_DRAKE_MAX_CONFIG_MB sets another)")
    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    anchors = {}
    stack = []          # per open collection: [is_mapping, key_expected, key, values_inside, anchor]
    total = 0

    def path():
        keys = []
        for frame in stack:
            if frame[0] and frame[2] is not None:
                keys.append(str(frame[2]))
        return ".".join(keys) or where

    def add(n, key=None):
        nonlocal total
        total += n
        for frame in stack:
            frame[3] += n
        if stack and stack[-1][0]:
            frame = stack[-1]
            if frame[1]:
                frame[2] = key
            frame[1] = not frame[1]
        if total > MAX_CONFIG_VALUES:
            raise ConfigError(f"{path()}: the configuration holds more than {MAX_CONFIG_VALUES} keys and values "
                              f"(the cap on a configuration; the whole default has about 530)")

    try:
        for ev in yaml.parse(text, Loader=loader):
            if isinstance(ev, yaml.ScalarEvent):
                if ev.anchor:
                    anchors[ev.anchor] = 1
                add(1, ev.value)
            elif isinstance(ev, yaml.AliasEvent):
                add(anchors.get(ev.anchor, 1))
            elif isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                if stack and stack[-1][0]:
                    stack[-1][1] = not stack[-1][1]       # a collection is a value (keys are scalars here)
                stack.append([isinstance(ev, yaml.MappingStartEvent), True, None, 0, ev.anchor])
            elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                frame = stack.pop()
                if frame[4]:
                    anchors[frame[4]] = max(frame[3], 1)
    except yaml.YAMLError as e:
        raise ConfigError(f"config: not valid YAML ({' '.join(str(e).split())})") from None
