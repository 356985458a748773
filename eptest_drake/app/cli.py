"""The ``eptest-drake`` command line.

    eptest-drake [--config FILE.yaml] [--out DIR] [--json] COMMAND [args]

Commands: ``config`` (print the effective configuration), ``gravity`` (Figures 4/5 and the ordered gravity
tables), ``similarity`` (Table 1, Figure 6, derived proof-mass requirements), ``modes`` (Figure 9, precession,
commensurability), ``simulate`` (Figures 10-12, the EP estimate), ``sweep`` (release tolerances on Dask),
``report`` (the main job: everything, one HTML/Markdown page), ``golden`` (headline numbers vs the golden
file), ``bench gravity|modes|simulate|sweep`` (timings with ratios against baselines measured in the same run).
Every command writes the effective configuration (``config.yaml``) beside its outputs in ``--out``
(default ``out/``) and with ``--json`` prints its result as JSON on stdout; progress goes to stderr.
Bad input ends with a one-line ``error: …`` naming the field and exit status 2.
"""

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import yaml

from eptest_drake.config import ConfigError, dump_config, load_config, validate

from . import bench, golden, report
from .commands import budget, gravity, modes, similarity, simulate, sweep

__all__ = ["main"]


def _progress(msg: str) -> None:
    print(f"[eptest-drake] {msg}", file=sys.stderr, flush=True)


def _cmd_config(cfg, out, args):
    text = dump_config(cfg)
    if not args.json:
        sys.stdout.write(text)
        return None
    return yaml.safe_load(text)


def _cmd_gravity(cfg, out, args):
    return gravity.run(cfg, out, progress=_progress)


def _cmd_similarity(cfg, out, args):
    return similarity.run(cfg, out, progress=_progress)


def _cmd_modes(cfg, out, args):
    return modes.run(cfg, out)


def _cmd_simulate(cfg, out, args):
    return simulate.run(cfg, out, progress=_progress)


def _cmd_budget(cfg, out, args):
    return budget.run(cfg, out, progress=_progress)


def _cmd_sweep(cfg, out, args):
    return sweep.run(cfg, out, workers=args.workers, scheduler=args.scheduler, progress=_progress)


def _cmd_report(cfg, out, args):
    return report.run(cfg, out, workers=args.workers, scheduler=args.scheduler, progress=_progress)


def _cmd_golden(cfg, out, args):
    if args.write:
        rows = golden.write_golden(args.write, cfg)
        _progress(f"wrote {len(rows)} headline numbers to {args.write}")
        return rows
    msgs = golden.compare_to_golden(golden.headline_numbers(cfg), golden.load_golden())
    for m in msgs:
        print(f"drift: {m}", file=sys.stderr)
    return {"ok": not msgs, "messages": msgs}


def _cmd_bench(cfg, out, args):
    if args.what == "gravity":
        return bench.bench_gravity(cfg, progress=_progress)
    if args.what == "modes":
        return bench.bench_modes(cfg)
    if args.what == "simulate":
        return bench.bench_simulate(cfg, progress=_progress)
    return bench.bench_sweep(cfg, progress=_progress)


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
    sim = sub.add_parser("simulate", help="free fall of the full Diagram, spectra, EP estimate (Figures 10-12)")
    sim.add_argument("--duration", type=float, metavar="S", help="fall duration [s] (default 28)")
    sim.add_argument("--eta", type=float, metavar="X", help="injected EP violation η (default 0)")
    sub.add_parser("budget", help="error budget at the signal frequency (each term in g and as η)")
    for name, helptext in (("sweep", "release-tolerance sweeps on Dask (grid and Monte Carlo)"),
                           ("report", "the main job: every analysis on the configuration, one HTML/Markdown report")):
        sp = sub.add_parser(name, help=helptext)
        sp.add_argument("--workers", type=int, metavar="N", help="local Dask workers (default: cores)")
        sp.add_argument("--scheduler", metavar="ADDRESS", help="use an existing Dask scheduler instead")
    gd = sub.add_parser("golden", help="check the headline numbers against the golden file (or --write it)")
    gd.add_argument("--write", metavar="PATH", help="recompute and write the golden file to PATH")
    b = sub.add_parser("bench", help="benchmarks with ratios against a baseline measured in the same run")
    b.add_argument("what", choices=["gravity", "modes", "simulate", "sweep"])
    return p


_COMMANDS = {"config": _cmd_config, "gravity": _cmd_gravity, "similarity": _cmd_similarity,
             "modes": _cmd_modes, "simulate": _cmd_simulate, "budget": _cmd_budget, "sweep": _cmd_sweep, "report": _cmd_report,
             "golden": _cmd_golden, "bench": _cmd_bench}


def _apply_options(cfg, args):
    """Command-line options that override configuration fields (validated again afterwards)."""


    if getattr(args, "duration", None) is not None:
        cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=args.duration))
    if getattr(args, "eta", None) is not None:
        cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, eta=args.eta))
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {args.workers}")
    validate(cfg)
    return cfg


def main(argv=None) -> int:
    """Run the CLI; returns the exit status (0 ok, 2 bad input)."""
    args = _parser().parse_args(argv)
    try:
        cfg = load_config(args.config) if args.config else load_config()
        cfg = _apply_options(cfg, args)
        out = Path(args.out)
        if args.command != "config":
            out.mkdir(parents=True, exist_ok=True)
            (out / "config.yaml").write_text(dump_config(cfg), encoding="utf-8")
        result = _COMMANDS[args.command](cfg, out, args)
    except ConfigError as e:         # bad input only: an internal error stays a traceback
        msg = " ".join(str(e).split())
        print(f"error: {msg}", file=sys.stderr)
        return 2
    if args.json and result is not None:
        print(json.dumps(result, indent=2, default=float))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
