"""The ``eptest-drake`` command line.

    eptest-drake [--config FILE.yaml] [--out DIR] [--json] COMMAND [args]

Commands: ``config`` (print the effective configuration), ``gravity`` (Figures 4/5 and the ordered gravity
tables), ``similarity`` (Table 1, Figure 6, derived proof-mass requirements), ``modes`` (Figure 9, precession,
commensurability), ``bench gravity|modes`` (timings with ratios against baselines measured in the same run).
Every command writes the effective configuration (``config.yaml``) beside its outputs in ``--out``
(default ``out/``) and with ``--json`` prints its result as JSON on stdout; progress goes to stderr.
Bad input ends with a one-line ``error: …`` naming the field and exit status 2.
"""

import argparse
import json
import sys
from pathlib import Path

from .config import ConfigError, dump_config, load_config

__all__ = ["main"]


def _progress(msg: str) -> None:
    print(f"[eptest-drake] {msg}", file=sys.stderr, flush=True)


def _cmd_config(cfg, out, args):
    text = dump_config(cfg)
    if not args.json:
        sys.stdout.write(text)
        return None
    import yaml

    return yaml.safe_load(text)


def _cmd_gravity(cfg, out, args):
    from .gravity_command import run

    return run(cfg, out, progress=_progress)


def _cmd_similarity(cfg, out, args):
    from .similarity_command import run

    return run(cfg, out, progress=_progress)


def _cmd_modes(cfg, out, args):
    from .analysis.modes_command import run

    return run(cfg, out)


def _cmd_bench(cfg, out, args):
    if args.what == "gravity":
        from .bench import bench_gravity

        return bench_gravity(cfg, progress=_progress)
    from .analysis.modes_command import bench

    return bench(cfg)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="eptest-drake", description=__doc__.split("\n\n")[0])
    p.add_argument("--config", metavar="FILE.yaml", help="partial YAML overriding the embedded default")
    p.add_argument("--out", metavar="DIR", default="out", help="output directory (default: out)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    sub.add_parser("config", help="print the effective configuration (YAML, or JSON with --json)")
    sub.add_parser("gravity", help="capsule gravity per order at the worst location (Figures 4, 5)")
    sub.add_parser("similarity", help="similarity laws (Table 1, Figure 6) and proof-mass requirements")
    sub.add_parser("modes", help="linearised modes, precession, commensurability (Figure 9)")
    b = sub.add_parser("bench", help="benchmarks with ratios against a baseline measured in the same run")
    b.add_argument("what", choices=["gravity", "modes"])
    return p


_COMMANDS = {"config": _cmd_config, "gravity": _cmd_gravity, "similarity": _cmd_similarity,
             "modes": _cmd_modes, "bench": _cmd_bench}


def main(argv=None) -> int:
    """Run the CLI; returns the exit status (0 ok, 2 bad input)."""
    args = _parser().parse_args(argv)
    try:
        cfg = load_config(args.config) if args.config else load_config()
        out = Path(args.out)
        if args.command != "config":
            out.mkdir(parents=True, exist_ok=True)
            (out / "config.yaml").write_text(dump_config(cfg), encoding="utf-8")
        result = _COMMANDS[args.command](cfg, out, args)
    except (ConfigError, ValueError) as e:
        msg = " ".join(str(e).split())
        print(f"error: {msg}", file=sys.stderr)
        return 2
    if args.json and result is not None:
        print(json.dumps(result, indent=2, default=float))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
