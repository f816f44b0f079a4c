"""Command line: argument parsing, exit codes and printing — nothing else.

Exit codes (README, *Commands*): 0 success, 2 bad config or arguments (the message names the
key, the bad value and what is allowed), 1 runtime failure.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from wedgemc.contract.version import __version__
from wedgemc.errors import ConfigError, WedgemcError
from wedgemc.simulation.engines import ENGINES

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits with 2 and a one-line message on bad arguments."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"wedgemc: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def _add_set_option(command: argparse.ArgumentParser) -> None:
    command.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="set",
                         help="override one config key (repeatable), e.g. --set model.Omega=2.0 "
                              "--set study.instances=500; values are TOML values")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="wedgemc",
        description="Where in parameter space a friction-wedge freight-car suspension gets stuck.",
    )
    parser.add_argument("--version", action="version", version=f"wedgemc {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    orbit = commands.add_parser("orbit", help="one instance in full: structure, events, figures")
    orbit.add_argument("config", type=Path, help="TOML config ([model], [initial], [integrate], [classify])")
    orbit.add_argument("--periods", type=int, default=None,
                       help="forcing periods at the end of the window to sample and plot "
                            "(default: two attractor periods, at least 2)")
    orbit.add_argument("--engine", choices=tuple(ENGINES), default=None,
                       help="integrator (default: taichi when available, else reference)")
    orbit.add_argument("--output", type=Path, default=None, help="output folder (default runs/orbit-<name>)")
    orbit.add_argument("--force", action="store_true", help="replace a previous orbit output in the output folder")
    orbit.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    orbit.add_argument("--refine", action="store_true",
                       help="Newton refinement and stability of a periodic attractor")
    orbit.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    orbit.add_argument("--quiet", action="store_true", help="no progress output")
    _add_set_option(orbit)

    study = commands.add_parser("study", help="sample, integrate and classify a study; write shards and atlas")
    study.add_argument("config", type=Path, help="TOML study config")
    study.add_argument("--output", type=Path, default=None, help="output folder (default: study.output, "
                       "runs/<name>)")
    again = study.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue an interrupted study in the output folder")
    again.add_argument("--force", action="store_true", help="replace the study in the output folder")
    study.add_argument("--arch", choices=("cpu", "cuda"), default=None, help="Taichi architecture "
                       "(default: execution.arch)")
    study.add_argument("--backend", choices=("local", "dask"), default=None,
                       help="run shards here or as Dask tasks (default: execution.backend)")
    study.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="Dask scheduler address (implies --backend dask; none: a local cluster)")
    study.add_argument("--instances", type=int, default=None, metavar="N", help="override study.instances")
    study.add_argument("--engine", choices=tuple(ENGINES), default=None,
                       help="integrator (default: taichi when available, else reference)")
    study.add_argument("--quiet", action="store_true", help="no progress bar")
    study.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    _add_set_option(study)

    follow = commands.add_parser("continue", help="follow a refined periodic orbit along a [vary] grid axis")
    follow.add_argument("config", type=Path, help="TOML config with a [vary.NAME] grid axis (n = ...)")
    follow.add_argument("--parameter", default=None, help="which [vary] axis (default: the only one)")
    follow.add_argument("--output", type=Path, default=None, help="output folder (default runs/continue-<name>)")
    follow.add_argument("--check", action="store_true",
                        help="also check every multiplier by finite differences of the exact flow")
    follow.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    follow.add_argument("--quiet", action="store_true", help="no progress output")
    _add_set_option(follow)

    bench = commands.add_parser("bench", help="measure the engine: instance-periods per second, ratios, memory")
    bench.add_argument("--arch", choices=("cpu", "cuda"), default="cpu", help="Taichi architecture (default cpu)")
    bench.add_argument("--json", action="store_true", help="print only the JSON line of all figures")
    bench.add_argument("--quick", action="store_true", help="small sizes and subsets, no 1e6 run (a smoke test)")
    bench.add_argument("--sizes", default=None, metavar="N,N,...", help="engine sizes (default 1000,10000,100000)")
    bench.add_argument("--periods", default=None, metavar="T,R",
                       help="transient and record periods per instance (default 50,16)")
    bench.add_argument("--million", type=int, default=None, metavar="N",
                       help="instances of the batched workload-(a) run (default 1000000; 0 skips it)")

    report = commands.add_parser("report", help="(re)build the figures and report/index.html of a study folder")
    report.add_argument("output_dir", type=Path, metavar="OUTPUT_DIR", help="a study folder (with manifest.json)")
    report.add_argument("--quiet", action="store_true", help="print nothing but errors")
    report.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")

    validate = commands.add_parser("validate", help="check a config and print the resolved study")
    validate.add_argument("config", type=Path)
    validate.add_argument("--json", action="store_true", help="print the resolved config as JSON")
    _add_set_option(validate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``wedgemc`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    handlers = {"bench": _bench, "orbit": _orbit, "study": _study, "continue": _continue, "report": _report,
                "validate": _validate}
    try:
        code = handlers[args.command](args)
        sys.stdout.flush()  # here, so that a closed pipe is caught below and not at exit
        return code
    except BrokenPipeError:
        # The reader went away (`wedgemc validate X | head`): stop quietly, like any Unix tool.
        _discard_stdout()
        return EXIT_FAILURE
    except ConfigError as error:
        print(f"wedgemc: config error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except WedgemcError as error:
        print(f"wedgemc: error: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("wedgemc: interrupted", file=sys.stderr)
        return EXIT_FAILURE
    except Exception:  # a runtime failure: say so with the traceback, exit 1
        traceback.print_exc()
        return EXIT_FAILURE


def _set_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """``--set KEY=VALUE`` options as load_config overrides (a later one wins)."""
    from wedgemc.study.config import parse_set_option

    return dict(parse_set_option(text) for text in args.set)


def _discard_stdout() -> None:
    """Point stdout at /dev/null, so that flushing it at exit raises no second BrokenPipeError."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):
        pass


# --------------------------------------------------------------------- orbit
def _orbit(args: argparse.Namespace) -> int:
    from wedgemc.commands.orbit import run_orbit_command

    if args.periods is not None and args.periods < 1:
        raise ConfigError("--periods", args.periods, "an integer >= 1")
    result, folder, files = run_orbit_command(
        args.config, periods=args.periods, engine=args.engine, output=args.output,
        figures=not args.no_figures, refine=args.refine, force=args.force, overrides=_set_overrides(args),
    )
    if args.json:
        payload = result.to_json_dict()
        payload["output"] = str(folder)
        payload["files"] = [str(f) for f in files]
        print(json.dumps(payload, indent=None))
        return EXIT_OK
    _print_orbit_summary(result, folder)
    return EXIT_OK


def _print_orbit_summary(result: Any, folder: Path) -> None:
    s = result.summary
    print(f"structure        {s['structure']}   (family {s['structure_family']})")
    print(f"status           {s['status']}, period {s['period']}   [engine: {result.engine}]")
    print(f"                 {s['status_reason']}")
    print(f"impacts/period   {s['n_impacts']:.6g}")
    print(f"stuck fraction   {s['stuck_fraction']:.6f}    stick fraction {s['stick_fraction']:.6f}"
          f"    stuck-prone {s['stuck_prone']}    self-locking {s['self_locking']}")
    print(f"friction work    up {s['friction_work_up']:.6g}   down {s['friction_work_down']:.6g}"
          "   (per wedge, per forcing period)")
    print(f"bolster x1       [{s['x1_min']:.6g}, {s['x1_max']:.6g}]    "
          f"accel1 [{s['accel1_min']:.6g}, {s['accel1_max']:.6g}]")
    if "refined" in result.extra:
        from wedgemc.commands.continuation import format_refinement

        for line in format_refinement(result.extra):
            print(line)
    events = result.last_period_events()
    print(f"\nswitching events of the last period ({len(events)}):")
    if len(events):
        table = events[["t", "phase", "event", "label", "x1", "y1", "x2", "y2", "N"]]
        print(table.to_string(index=False, float_format=lambda v: f"{v:.10g}"))
    print(f"\nwritten to {folder}")


# --------------------------------------------------------------------- study
def _study(args: argparse.Namespace) -> int:
    from wedgemc.study.config import load_config
    from wedgemc.commands.study import run_study
    from wedgemc.study.runner import StudyError, format_summary

    backend = args.backend or ("dask" if args.scheduler else None)
    # --backend local runs here: a scheduler address in the file does not apply then.
    scheduler = "" if backend == "local" and args.scheduler is None else args.scheduler
    # The flags win over --set; both are validated with the file, like the file.
    config = load_config(args.config, overrides={**_set_overrides(args), "instances": args.instances,
                                                 "arch": args.arch, "backend": backend, "scheduler": scheduler})
    try:
        with _StdoutToStderr(args.json):
            summary = run_study(config, output=args.output, resume=args.resume, force=args.force,
                                engine=args.engine, quiet=args.quiet)
    except StudyError as error:
        if error.summary is not None:
            _print_study_summary(error.summary, args.json, format_summary)
        print(f"wedgemc: error: {error}", file=sys.stderr)
        return EXIT_FAILURE
    _print_study_summary(summary, args.json, format_summary)
    return EXIT_OK if summary.complete else EXIT_FAILURE


def _print_study_summary(summary: Any, as_json: bool, formatter: Any) -> None:
    if as_json:
        print(json.dumps(summary.to_dict(), default=str))
    else:
        print(formatter(summary))


class _StdoutToStderr:
    """With --json, stdout carries only the JSON object: anything else written to it while
    the study runs (Taichi's banner and C++ log lines, worker output) goes to stderr."""

    def __init__(self, active: bool) -> None:
        self.active = active
        self.saved: int | None = None

    def __enter__(self) -> None:
        if not self.active:
            return
        sys.stdout.flush()
        self.python = sys.stdout
        sys.stdout = sys.stderr
        try:
            self.saved = os.dup(1)
            os.dup2(2, 1)
        except OSError:
            self.saved = None

    def __exit__(self, *exc: object) -> None:
        if not self.active:
            return
        sys.stderr.flush()
        if self.saved is not None:
            os.dup2(self.saved, 1)
            os.close(self.saved)
        sys.stdout = self.python


# ------------------------------------------------------------------ continue
def _continue(args: argparse.Namespace) -> int:
    from wedgemc.commands.continuation import continuation_json, format_continuation, run_continue_command

    def progress(done: int, total: int) -> None:
        if not args.quiet and not args.json and sys.stderr.isatty():
            print(f"\rcontinuation: {done}/{total} parameter values", end="", file=sys.stderr, flush=True)

    frame, folder, files = run_continue_command(args.config, parameter=args.parameter, output=args.output,
                                                check=args.check, progress=progress,
                                                overrides=_set_overrides(args))
    if args.json:
        print(continuation_json(frame, folder, files))
    else:
        for line in format_continuation(frame, folder):
            print(line)
    return EXIT_OK


# ------------------------------------------------------------------ report
def _report(args: argparse.Namespace) -> int:
    from wedgemc.report.build import build_report

    result = build_report(args.output_dir)
    if args.json:
        print(json.dumps(result.to_dict()))
    elif not args.quiet:
        print(f"report      {result.index}")
        print(f"figures     {len(result.figures)}: " + ", ".join(p.name for p in result.figures))
        for note in result.notes:
            print(f"note        {note}")
    return EXIT_OK


# ------------------------------------------------------------------ validate
def _validate(args: argparse.Namespace) -> int:
    from wedgemc.study.config import load_config

    config = load_config(args.config, overrides=_set_overrides(args))
    if args.json:
        print(json.dumps(config.resolved(), indent=2, default=str))
        return EXIT_OK
    # TOML comments, then the resolved config as TOML: the output is itself a valid config.
    changed = "".join(f"\n# --set {text}" for text in args.set)
    print(f"# {args.config}: valid{changed}\n# sha256 {config.sha256()} (what determines the results)\n")
    print(config.to_toml(), end="")
    return EXIT_OK


# --------------------------------------------------------------------- bench
def _bench(args: argparse.Namespace) -> int:
    from wedgemc.bench.suite import DEFAULT_PERIODS, DEFAULT_SIZES, parse_periods, parse_sizes, run_benchmark
    from wedgemc.bench.report import format_report, json_line

    sizes = parse_sizes(args.sizes) if args.sizes else DEFAULT_SIZES
    periods = parse_periods(args.periods) if args.periods else DEFAULT_PERIODS
    if args.million is not None and args.million < 0:
        raise ConfigError("--million", args.million, "an integer >= 0")
    result = run_benchmark(arch=args.arch, sizes=sizes, periods=periods, quick=args.quick, million=args.million,
                           progress=lambda line: print(line, file=sys.stderr, flush=True))
    if not args.json:
        print(format_report(result))
    print(json_line(result), flush=True)
    return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
