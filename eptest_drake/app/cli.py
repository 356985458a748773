"""The ``eptest-drake`` command line.

    eptest-drake COMMAND [--config FILE|NAME] [--out DIR] [--json] [-q] [--format png|svg|pdf] [args]

Commands: ``config`` (print the effective configuration), ``gravity`` (Figures 4/5 and the ordered gravity
tables), ``similarity`` (Table 1, Figure 6, derived proof-mass requirements), ``modes`` (Figure 9, precession,
commensurability), ``simulate`` (Figures 10-12, the EP estimate), ``noise`` (the noise model at f_s and the Q
as it acts), ``campaign`` (N noisy falls: the η a
campaign reaches at 95 % and the falls the goal needs), ``tolerances`` (the release and construction
tolerances jointly: sensitivities, interactions, Sobol' indices, joint limits), ``sweep`` (release tolerances on Dask; with
``--param PATH=START:STOP:N`` a scan of any numeric config field), ``design`` (the spin rate and package
inertia that maximise the commensurability margin), ``report`` (the main job: everything, one HTML/Markdown
page), ``golden`` (headline numbers vs the golden file), ``bench gravity|modes|simulate|sweep|map|campaign|startup``
(timings with ratios against baselines measured in the same run).
Every command writes the effective configuration (``config.yaml``) beside its outputs in ``--out``
(default ``out/``) and with ``--json`` prints its result as JSON on stdout; progress goes to stderr (one bar
with an ETA per running task on a terminal, plain lines every tenth otherwise, nothing with ``-q``).
Options are accepted before or after the command.  Bad input ends with a one-line ``error: …`` naming the field
or option and exit status 2; a failed check (``golden``) exits 1; Ctrl-C exits 130.
"""

import argparse
import dataclasses
import importlib
import math
import os
import re
import sys
from pathlib import Path

import yaml

from .formats import FORMATS
from .versions import versions

__all__ = ["main"]


#: the progress sink of the running command (one bar per task on a terminal, plain lines otherwise; -q: none);
#: set by :func:`main`
_progress = None


def _load(name: str):
    """The module ``name`` (absolute, or relative to this package), imported when the parsed command needs it."""
    # Deferred: the CLI parses its arguments before it imports anything heavy, then only what the chosen
    # command needs (its module, the configuration machinery, the writers): --version and --help start at
    # once, and `config` does not pay for Drake's systems, Dask, matplotlib or numba.
    return importlib.import_module(name, __package__)


def _cmd_config(cfg, out, args):
    config = _load("eptest_drake.config")
    try:                                  # a sweep grid that sweep and report would refuse: a warning here
        config.validate_sweep_grid(cfg)
    except config.ConfigError as e:       # on stderr even with -q: it qualifies the configuration
        print(f"warning: {' '.join(str(e).split())} (sweep and report refuse this grid)", file=sys.stderr, flush=True)
    text = _load("eptest_drake.config").dump_config(cfg)
    if not args.json:
        sys.stdout.write(text)
        return None
    return yaml.safe_load(text)


def _cmd_gravity(cfg, out, args):
    return _load(".commands.gravity").run(cfg, out, progress=_progress)


def _cmd_similarity(cfg, out, args):
    return _load(".commands.similarity").run(cfg, out, progress=_progress)


def _cmd_modes(cfg, out, args):
    return _load(".commands.modes").run(cfg, out)


def _cmd_simulate(cfg, out, args):
    return _load(".commands.simulate").run(cfg, out, progress=_progress)


def _cmd_budget(cfg, out, args):
    return _load(".commands.budget").run(cfg, out, progress=_progress)


def _cmd_noise(cfg, out, args):
    return _load(".commands.noise").run(cfg, out, progress=_progress)


def _cmd_sweep(cfg, out, args):
    if args.param:
        return _load(".commands.scan").run(cfg, out, args.param, log=args.log, measures=args.measure or "modes", workers=args.workers,
                        scheduler=args.scheduler, progress=_progress)
    return _load(".commands.sweep").run(cfg, out, workers=args.workers, scheduler=args.scheduler, progress=_progress)


def _cmd_campaign(cfg, out, args):
    return _load(".commands.campaign").run(cfg, out, noise=not args.no_noise, workers=args.workers, scheduler=args.scheduler,
                        progress=_progress)


def _cmd_tolerances(cfg, out, args):
    return _load(".commands.tolerances").run(cfg, out, workers=args.workers, scheduler=args.scheduler,
                                              progress=_progress)


def _cmd_design(cfg, out, args):
    return _load(".commands.design").run(cfg, out, confirm=not args.no_confirm, progress=_progress)


def _cmd_report(cfg, out, args):
    return _load(".report").run(cfg, out, workers=args.workers, scheduler=args.scheduler, progress=_progress,
                      noise=not args.no_noise)


def _cmd_golden(cfg, out, args):
    golden = _load(".golden")
    if args.write is not None:
        rows = golden.write_golden(args.write, cfg)
        _progress(f"wrote {len(rows)} headline numbers to {args.write}")
        return rows
    msgs = golden.compare_to_golden(golden.headline_numbers(cfg), golden.load_golden())
    for m in msgs:
        print(f"drift: {m}", file=sys.stderr)
    return {"ok": not msgs, "messages": msgs}


def _cmd_bench(cfg, out, args):
    if args.what == "startup":
        return _load(".bench_startup").bench_startup(cfg, progress=_progress)
    bench = _load(".bench")
    if args.what == "gravity":
        return bench.bench_gravity(cfg, progress=_progress)
    if args.what == "modes":
        return bench.bench_modes(cfg)
    if args.what == "simulate":
        return bench.bench_simulate(cfg, progress=_progress)
    if args.what == "map":
        return bench.bench_map(cfg, progress=_progress)
    if args.what == "campaign":
        return bench.bench_campaign(cfg, progress=_progress)
    return bench.bench_sweep(cfg, progress=_progress)


def _error_line(message: str) -> str:
    """An argparse message as the tool's one error style, ``error: <option>: <reason>``."""
    message = " ".join(message.split())
    m = re.match(r"argument ([^:]+): (.*)", message)
    if m:
        return f"error: {m.group(1).split('/')[-1]}: {m.group(2)}"
    m = re.match(r"unrecognized arguments: (.*)", message)
    if m:
        return f"error: {m.group(1)}: unrecognized argument"
    m = re.match(r"the following arguments are required: (.*)", message)
    if m:
        return f"error: {m.group(1)}: required"
    return f"error: arguments: {message}"


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one ``error: <option>: <reason>`` line (usage on ``--help``) and exit status
    2."""

    def error(self, message):
        self.exit(2, _error_line(message) + "\n")


#: command → (one-line help, what it writes in --out)
_COMMAND_HELP = {
    "config": ("print the effective configuration (YAML, or JSON with --json); --list names the shipped ones",
               "nothing (stdout only)"),
    "gravity": ("capsule gravity per order at the worst location, spin harmonics, the A-B differential "
                "(Figures 4, 5), the capsule's map and the detector's path", "fig4_forces.png, fig5_torques.png, "
                "gravity.json, gravity_orders.csv, capsule_convergence.csv, fig_map.png, fig_map_orders.png, "
                "map.npz, fig_path.png, fig_compensation.png"),
    "similarity": ("similarity laws (Table 1, Figure 6) and the proof-mass requirements",
                   "table1.csv, fig6_similarity.png, requirements.json, similarity.json"),
    "modes": ("linearised modes, precession and commensurability (Figure 9)",
              "fig9_modes.png, modes.json, modes.csv, lines.csv"),
    "simulate": ("free fall of the full Diagram, its spectrum and the EP estimate (Figures 10-12)",
                 "fig10_dy_time.png, fig11_spectrum.png, fig12_zoom.png, fig13_fit_residual.png, fall.npz, fall.csv, "
                 "peaks.json"),
    "budget": ("error budget at the signal frequency, each term in g and as eta",
               "budget.json, budget.csv, fig_budget.png, fig_tilt_requirement.png"),
    "noise": ("the instrument's noise model at f_s (readout, Brownian force of each proof mass) and the Q as it "
              "acts: each elastic mode's and the one that sets the Brownian level, beside the configured one",
              "noise.json, fig_noise_asd.png"),
    "sweep": ("release-tolerance sweeps on Dask (grid and Monte Carlo), resumable; with --param a scan of any "
              "numeric config fields measured by the named analyses (its files: scan.*)",
              "sweeps.json, sweeps.csv, sweep_rate_error.png, sweep_cm_offset.png, sweep_inertia_ratio.png, "
              "sweep_monte_carlo.png, scan.png, scan.json, scan.csv, sweep_store/"),
    "campaign": ("N falls, each with its own release draws and noise realisation, on Dask (resumable): each "
                 "fall's eta estimate, the combined estimate, systematic vs statistical parts, the eta reached at "
                 "95 % against N and the falls the goal needs",
                 "campaign.json, campaign.csv, fig_campaign_eta.png, fig_campaign_sensitivity.png, fig_noise_asd.png, "
                 "campaign_store/"),
    "tolerances": ("the release and construction tolerances jointly: each sensitivity of eta from full falls, "
                   "the interactions, Sobol' indices (SALib), joint limits against the allocation beside the "
                   "one-at-a-time limits (resumable, on Dask)", "tolerances.json, tolerances.csv, tolerances_store/"),
    "design": ("choose the spin rate and C's principal moments that maximise the commensurability margin, map "
               "the design space, confirm with a full fall and its budget",
               "fig_design_space.png, fig_design_cuts.png, design.json, design.csv, design_space.csv, "
               "design_config.yaml"),
    "report": ("the main job: every analysis on the configuration, one HTML/Markdown page",
               "report.html, report.md, report.json, one sub-directory per analysis, animation.html, docs/"),
    "golden": ("check the headline numbers against the shipped golden file (exit 1 on any drift)",
               "nothing, unless --write PATH"),
    "bench": ("benchmarks with ratios against a baseline measured in the same run",
              "nothing (timings on stdout, JSON with --json)"),
}


def _common(sub: bool) -> argparse.ArgumentParser:
    """The options every command takes, before or after its name (on a sub-command they default to 'not
    given', so the value given before the command stands)."""
    c = argparse.ArgumentParser(add_help=False)
    d = (lambda v: argparse.SUPPRESS) if sub else (lambda v: v)
    c.add_argument("--config", metavar="FILE|NAME", default=d(None),
                   help="a partial YAML file over the embedded default, or a shipped configuration by name "
                        "(see `config --list`)")
    c.add_argument("--out", metavar="DIR", default=d("out"), help="output directory (default: out)")
    c.add_argument("--json", action="store_true", default=d(False), help="print the result as JSON on stdout")
    c.add_argument("-q", "--quiet", action="store_true", default=d(False),
                   help="no progress on stderr (otherwise a bar with an ETA on a terminal, plain lines in a log)")
    c.add_argument("--format", choices=FORMATS, default=d("png"),
                   help="figure format (default png; pdf also writes a png beside each figure)")
    return c


class _Version(argparse.Action):
    """``--version``: one unwrapped line on stdout, exit 0."""

    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        print(_versions_line())
        parser.exit(0)


def _versions_line() -> str:
    v = versions()                           # the installed distributions' metadata: nothing imported
    return (f"eptest-drake {v['eptest-drake']} (Drake {v['drake']}, numpy {v['numpy']}, scipy {v['scipy']}, "
            f"matplotlib {v['matplotlib']}, dask {v['dask']})")


#: the top-level --help's description (plain text: argparse shows no reST)
_DESCRIPTION = ("The eptest-drake command line: a Drake model of a free-fall Equivalence Principle test and the "
                "analyses that turn it into requirements.  'eptest-drake COMMAND --help' says what a command "
                "writes in --out.")


def _help(text: str) -> str:
    """``text`` for argparse, which reads '%' as a format: every '%' doubled."""
    return text.replace("%", "%%")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="eptest-drake", description=_DESCRIPTION, parents=[_common(False)])
    p.add_argument("--version", action=_Version, help="print the package's and its libraries' versions and exit")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    common = _common(True)
    sp = {}
    for name, (helptext, writes) in _COMMAND_HELP.items():
        where = ("Writes in --out (beside the effective config.yaml): " if not writes.startswith("nothing")
                 else "Writes: ")
        sp[name] = sub.add_parser(name, help=_help(helptext),
                                  description=_help(helptext[0].upper() + helptext[1:] + "."),
                                  epilog=_help(where + writes
                                               + (" (figures in --format: png, svg or pdf)." if ".png" in writes
                                                  else ".")),
                                  parents=[common])
    sp["config"].add_argument("--list", action="store_true", help="list the shipped configurations by name")
    sp["simulate"].add_argument("--duration", type=float, metavar="S", help="fall duration [s] (default 28)")
    sp["simulate"].add_argument("--eta", type=float, metavar="X", help="injected EP violation eta (default 0)")
    sp["campaign"].add_argument("--falls", type=int, metavar="N", help="falls in the campaign (default: "
                                "campaign.falls, 8)")
    sp["campaign"].add_argument("--eta", type=float, metavar="X", help="eta injected in every fall (default: "
                                "campaign.eta, 0)")
    for name in ("campaign", "report"):
        sp[name].add_argument("--no-noise", action="store_true",
                              help="campaign falls without the instrument's noise (noise section off)")
    for name in ("sweep", "report", "campaign", "tolerances"):
        sp[name].add_argument("--workers", type=int, metavar="N", help="local Dask workers (default: cores)")
        sp[name].add_argument("--scheduler", metavar="ADDRESS", help="use an existing Dask scheduler instead")
    sp["sweep"].add_argument("--param", action="append", metavar="PATH=START:STOP:N",
                             help="scan a numeric config field (dotted path, a list element by index: "
                                  "detector.C.inertia_kg_m2[0]) over N values; repeat for a grid")
    sp["sweep"].add_argument("--log", action="store_true", help="geometric grids for --param")
    sp["sweep"].add_argument("--measure", metavar="LIST",
                             help="analyses per --param case: modes, simulate, budget (comma-separated; "
                                  "default modes)")
    sp["design"].add_argument("--no-confirm", action="store_true",
                              help="skip the confirming fall and budget (confirmed: null)")
    sp["golden"].add_argument("--write", metavar="PATH", help="recompute and write the golden file to PATH")
    bsub = sp["bench"].add_subparsers(dest="what", required=True, metavar="WHAT", parser_class=_Parser)
    for what, text in (("gravity", "tensor method vs per-element vs brute-force quadrature"),
                       ("modes", "linearisation + eigen-analysis, 1 and 10 detectors"),
                       ("simulate", "the full Diagram's fall against the bare plant's"),
                       ("sweep", "the same small sweep on 1 worker and on N"),
                       ("map", "the interior map's kernel on 1e4 points vs the per-point engine and brute force"),
                       ("campaign", "falls per minute with every source on, 1 worker and N"),
                       ("startup", "CPU time of --version and of config against python -c 'import numpy'")):
        bsub.add_parser(what, help=text, description=f"bench {what}: {text}; ratios against a baseline measured "
                        "in the same run.", epilog="Writes nothing; prints its timings (JSON with --json).",
                        parents=[common])
    return p


_COMMANDS = {"config": _cmd_config, "gravity": _cmd_gravity, "similarity": _cmd_similarity,
             "modes": _cmd_modes, "simulate": _cmd_simulate, "budget": _cmd_budget, "sweep": _cmd_sweep,
             "report": _cmd_report, "golden": _cmd_golden, "bench": _cmd_bench, "design": _cmd_design,
             "campaign": _cmd_campaign, "noise": _cmd_noise, "tolerances": _cmd_tolerances}
#: commands that write files in --out (the others print only)
_WRITES = ("gravity", "similarity", "modes", "simulate", "budget", "sweep", "report", "design", "campaign", "noise",
           "tolerances")


def _apply_options(cfg, args):
    """Command-line options that override configuration fields (validated again afterwards)."""
    ConfigError = _load("eptest_drake.config").ConfigError
    for opt in ("duration", "eta"):
        v = getattr(args, opt, None)
        if v is not None and not math.isfinite(v):
            raise ConfigError(f"--{opt}: must be a finite number, got {v}")
    if getattr(args, "duration", None) is not None:
        cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, duration_s=args.duration))
    if args.command == "campaign":                    # --falls and --eta are the campaign's
        if args.falls is not None and args.falls < 1:
            raise ConfigError(f"--falls: must be >= 1, got {args.falls}")
        cfg = _load(".commands.campaign").with_options(cfg, args.falls, args.eta)
    elif getattr(args, "eta", None) is not None:
        cfg = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, eta=args.eta))
    for opt in ("measure", "log"):
        if getattr(args, opt, None) and not getattr(args, "param", None):
            raise ConfigError(f"--{opt}: only with --param (a scan); without it sweep runs the default sweeps")
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {args.workers}")
    if getattr(args, "scheduler", None) is not None:
        _load("eptest_drake.analysis.sweeps").check_scheduler(args.scheduler)   # refused before any work
    _load("eptest_drake.config").validate(cfg)
    if args.command != "config":          # the command's own pre-flight (config runs nothing)
        _load(".preflight").check(args.command, cfg, scan=bool(getattr(args, "param", None)))
    return cfg


def _check_out(out_arg: str) -> Path:
    """``--out`` must name a directory that is (or can be) created and written to; checked before any work."""
    ConfigError = _load("eptest_drake.config").ConfigError
    if not out_arg or not out_arg.strip():
        raise ConfigError("--out: must name a directory, got an empty path")
    out = Path(out_arg)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {out} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ConfigError(f"--out: cannot create {out} ({e.strerror})") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError(f"--out: {out} is not writable")
    _load(".outputs").probe_writable(out)
    return out


def _write_config(out: Path, text: str) -> None:
    """Write ``config.yaml`` in ``out`` through a temporary file and a rename, never through a symlink."""
    write_text = _load(".outputs").write_text           # the one writer
    write_text(out / "config.yaml", text)


def _interrupted(e: KeyboardInterrupt) -> str:
    kept = getattr(e, "cases_kept", None)
    steps, where = getattr(e, "steps_kept", (None, None))
    if steps:
        cases = f" and {kept} cases in the store" if kept is not None else ""
        return f"interrupted: report steps {', '.join(steps)} kept in {where}{cases}; rerun to resume"
    if kept is not None:
        return f"interrupted: {kept} cases kept in the store; rerun to resume"
    return "interrupted: --out is as it was before this run"


def _first_sentence(text: str) -> str:
    """The first sentence of a shipped configuration's leading comment (whole, over its lines)."""
    lines = []
    for ln in text.splitlines():
        if not ln.startswith("#"):
            break
        lines.append(ln.lstrip("#").strip())
    words = " ".join(lines)
    if not words:
        return "the embedded default (the paper's numerical case)"
    m = re.search(r"(.*?[.:;])(\s|$)", words)
    return (m.group(1) if m else words).rstrip(":;.") + "."


def main(argv=None) -> int:
    """Run the CLI; returns the exit status (0 ok, 1 a failed check, 2 bad input, 130 interrupted)."""
    args = _parser().parse_args(argv)
    config, outputs_mod, formats = _load("eptest_drake.config"), _load(".outputs"), _load(".formats")
    os.environ.setdefault("MPLBACKEND", "Agg")   # the command line writes figures to files only
    global _progress
    _progress = _load(".progress").Progress(quiet=args.quiet)
    previous_format = formats.figure_format()
    formats.set_format(args.format)        # for this command only (main may be called again in-process)
    try:
        if args.command == "config" and args.list:
            for name, text in config.shipped_configs().items():
                print(f"{name}: {_first_sentence(text)}")
            return 0
        text = config.config_text(args.config) if args.config is not None else ""
        cfg = _apply_options(config.load_config(text=text), args)
        out = Path(args.out)
        fresh = not (out.exists() or out.is_symlink())
        if args.command in _WRITES:
            out = _check_out(args.out)
        if getattr(args, "write", None) is not None:
            _load(".golden").check_writable(args.write)
        effective = config.dump_config(cfg)
        if args.command in _WRITES:      # the run's outputs and its config.yaml replace the previous ones together
            with outputs_mod.ReplaceTogether(out, outputs_mod.outputs_of(args.command), fresh=fresh) as outputs:
                result = _COMMANDS[args.command](cfg, out, args)
                outputs.commit(effective)
        else:
            result = _COMMANDS[args.command](cfg, out, args)
    except config.ConfigError as e:  # bad input only: an internal error stays a traceback
        option = "--" if getattr(e, "names_option", False) else ""   # "scheduler: ..." is the option's
        print(f"error: {option}{' '.join(str(e).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(_interrupted(e), file=sys.stderr)
        return 130
    finally:
        _progress.close()
        formats.set_format(previous_format)
    if args.json and result is not None:
        jsonio = _load(".jsonio")
        if isinstance(result, dict):
            result = {**result, "provenance": jsonio.provenance(effective)}
        print(jsonio.dumps(result))
    elif (line := _load(".result_lines").result_line(args.command, result)) is not None:
        print(line)
    if args.command == "golden" and isinstance(result, dict) and not result.get("ok", True):
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
