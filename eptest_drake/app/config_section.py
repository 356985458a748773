"""The report's configuration section: the effective configuration with what differs from the default marked.

The settings that differ are found by comparing the effective configuration's YAML with the default's, both as
parsed data (every leaf by its dotted path; a list is one leaf); a table lists them (this run, the default) and
the lines of the YAML that hold them (a list's items with its key) are highlighted.
"""

import re

import yaml

from eptest_drake.config import default_config, dump_config

from .page import Page

__all__ = ["config_differences", "line_keys", "config_section"]


def _leaves(node, prefix="") -> dict:
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: node}


def config_differences(text: str, default_text: str | None = None) -> list:
    """[(dotted key, value in ``text``, value in ``default_text``)] of every setting that differs, in the order
    of ``text`` (a setting absent from one side has the value ``None`` there).  ``default_text``: the default
    configuration's YAML (default: dumped from :func:`eptest_drake.config.default_config`)."""
    if default_text is None:
        default_text = dump_config(default_config())
    mine, base = _leaves(yaml.safe_load(text) or {}), _leaves(yaml.safe_load(default_text) or {})
    keys = list(mine) + [k for k in base if k not in mine]
    return [(k, mine.get(k), base.get(k)) for k in keys if mine.get(k) != base.get(k)]


def line_keys(text: str) -> list:
    """The dotted key each line of the YAML ``text`` belongs to (block style, as the configuration is dumped):
    a ``key:`` line its own path, a list item (``- …``) or a blank line that of the key above it."""
    stack, out = [], []
    for line in text.splitlines():
        m = re.match(r"^(\s*)([A-Za-z_]\w*):", line)
        if m:
            indent = len(m.group(1))
            while stack and stack[-1][0] >= indent:
                stack.pop()
            stack.append((indent, m.group(2)))
        out.append(".".join(k for _, k in stack))
    return out


def config_section(page: Page, text: str) -> list:
    """Add the effective configuration ``text`` (YAML) to ``page``: the settings that differ from the default
    as a table, then the whole text with those lines marked.  Returns :func:`config_differences`."""
    default_text = dump_config(default_config())
    diffs = config_differences(text, default_text)
    page.h(1, "Effective configuration")
    if diffs:
        page.p(f"{len(diffs)} setting(s) differ from the default configuration; they are highlighted in the "
               "full text below (config.yaml beside this page).")
        page.table(["setting", "this run", "default"],
                   [[f"`{k}`", f"`{v!r}`" if v is not None else "—", f"`{d!r}`" if d is not None else "—"]
                    for k, v, d in diffs])
    else:
        page.p("This run uses the default configuration unchanged (config.yaml beside this page).")
    keys = {k for k, _, _ in diffs}
    page.pre(text, marked=[i for i, k in enumerate(line_keys(text)) if k in keys])
    return diffs
