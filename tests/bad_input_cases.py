"""The generated bad-input cases: every field of the default configuration mutated in turn (non-finite, negative,
zero, huge, tiny, wrong type), with magnitudes drawn from a seeded generator.  Used by tests/test_bad_input.py,
which runs each through validation only (``eptest-drake config --config FILE``) and checks the counts stated in
docs/robustness.md.

Run as a script to print the sentence the document must hold: ``python tests/bad_input_cases.py``.
"""

import contextlib
import dataclasses
import io
import math
import os
import tempfile

import numpy as np
import yaml

from eptest_drake.app.cli import main
from eptest_drake.config import default_config

SEED = 20240917


@dataclasses.dataclass(frozen=True)
class Mutation:
    """One bad input: the dotted ``field`` (list elements as ``[i]``), its ``kind``, and the YAML ``tree`` (a
    partial configuration holding the mutated value)."""
    field: str
    kind: str
    tree: dict

    @property
    def base_field(self) -> str:
        """The field as a configuration key path, without list indices."""
        return self.field.split("[")[0]


def _fields(obj):
    if dataclasses.is_dataclass(obj):
        return [(f.name, getattr(obj, f.name)) for f in dataclasses.fields(obj)]
    if hasattr(obj, "__fields__"):            # Drake's SimulatorConfig
        return [(f.name, getattr(obj, f.name)) for f in obj.__fields__]
    return None


def _scalar_values(v, rng):
    """(kind, value) mutations of one scalar of the type of ``v``."""
    if isinstance(v, bool):
        return [("wrong type: text", "maybe"), ("wrong type: number", 3)]
    if isinstance(v, int):
        return [("negative", -int(rng.integers(1, 1000))), ("zero", 0),
                ("huge within int64", int(10 ** rng.uniform(15, 18))),
                ("beyond int64", 2 ** 63 + int(rng.integers(1, 10 ** 6))),
                ("wrong type: fraction", float(rng.uniform(0.1, 0.9)) + 1), ("wrong type: text", "many")]
    if isinstance(v, float):
        mag = abs(v) if v != 0 else 1.0
        return [("nan", math.nan), ("+inf", math.inf), ("-inf", -math.inf),
                ("negative", -mag * float(rng.uniform(1.5, 10))), ("zero", 0.0),
                ("huge", float(10 ** rng.uniform(30, 300))), ("tiny", float(10 ** -rng.uniform(30, 300))),
                ("wrong type: text", "abc"), ("wrong type: list", [1.0, 2.0])]
    if isinstance(v, str):
        return [("unknown name", "no-such-value"), ("wrong type: number", 7)]
    return []


def _nest(path, value):
    tree = value
    for key in reversed(path):
        tree = {key: tree}
    return tree


def mutations(seed: int = SEED):
    """Every mutation of every field of the default configuration, in a fixed order (the generator's draws
    depend only on ``seed``)."""
    rng = np.random.default_rng(seed)
    out = []

    def walk(obj, path):
        for name, v in _fields(obj):
            p = path + [name]
            dotted = ".".join(p)
            sub = _fields(v)
            if sub is not None:
                out.append(Mutation(dotted, "wrong type: section given a number", _nest(p, 5)))
                walk(v, p)
            elif isinstance(v, list):
                out.append(Mutation(dotted, "wrong type: list given a number", _nest(p, 1.5)))
                if v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
                    out.append(Mutation(dotted, "list one element short", _nest(p, list(v[:-1]))))
                    for i, x in enumerate(v):
                        for kind, val in _scalar_values(x, rng):
                            new = list(v)
                            new[i] = val
                            out.append(Mutation(f"{dotted}[{i}]", kind, _nest(p, new)))
                elif v and all(isinstance(x, list) for x in v):
                    for i, row in enumerate(v):
                        for j, x in enumerate(row):
                            for kind, val in _scalar_values(x, rng):
                                new = [list(r) for r in v]
                                new[i][j] = val
                                out.append(Mutation(f"{dotted}[{i}][{j}]", kind, _nest(p, new)))
            else:
                for kind, val in _scalar_values(v, rng):
                    out.append(Mutation(dotted, kind, _nest(p, val)))

    walk(default_config(), [])
    return out


def field_count(ms) -> int:
    return len({m.base_field for m in ms})


def names(message: str, m: Mutation) -> str:
    """How a refusal names the mutated field: ``"field"`` (its dotted name), ``"body"`` (the body or section it
    belongs to, two components or more: a condition across that body's fields, e.g. a shape too large for the
    capsule), or ``""``."""
    if m.base_field in message:
        return "field"
    parent = m.base_field.rsplit(".", 1)[0]
    return "body" if parent.count(".") >= 1 and parent in message else ""


def run_mutation(m: Mutation, workdir: str):
    """Run ``eptest-drake config --config <m>`` in ``workdir``; returns (exit status, stderr lines, files in
    ``workdir`` other than the configuration).  Any exception other than a clean exit propagates."""
    path = os.path.join(workdir, "mutated.yaml")
    with open(path, "w", encoding="utf-8") as f:
        f.write(yaml.safe_dump(m.tree))
    err, out = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    os.chdir(workdir)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = main(["config", "--config", path])
    finally:
        os.chdir(cwd)
    written = sorted(set(os.listdir(workdir)) - {"mutated.yaml"})
    return rc, err.getvalue().strip().splitlines(), written


def classify(ms, workdir: str) -> dict:
    """Run every mutation; counts by outcome and the list of those that broke the promise."""
    counts = {"refused_field": 0, "refused_body": 0, "accepted": 0}
    broken = []
    for m in ms:
        rc, err, written = run_mutation(m, workdir)
        how = names(err[0], m) if len(err) == 1 and err[0].startswith("error: ") else ""
        if rc == 0 and all(ln.startswith("warning: ") for ln in err) and not written:
            counts["accepted"] += 1          # (a warning: a sweep grid only sweep and report refuse)
        elif rc == 2 and how and not written:
            counts[f"refused_{how}"] += 1
        else:
            broken.append((m.field, m.kind, rc, err[:3], written))
    return {"counts": counts, "broken": broken}


def sentence(ms, counts) -> str:
    """The sentence docs/robustness.md holds (the test recomputes it)."""
    refused = counts["refused_field"] + counts["refused_body"]
    return (f"{len(ms)} mutations of {field_count(ms)} fields (seed {SEED}): {refused} refused with exit status 2 "
            f"and one line ({counts['refused_field']} naming the field itself, {counts['refused_body']} the body or "
            f"section it belongs to, for a condition across its fields), {counts['accepted']} accepted as valid "
            f"values; no traceback, nothing written.")


if __name__ == "__main__":  # pragma: no cover
    ms = mutations()
    with tempfile.TemporaryDirectory() as d:
        res = classify(ms, d)
    for b in res["broken"]:
        print("BROKEN", *b)
    print(sentence(ms, res["counts"]))
