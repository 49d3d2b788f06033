"""The ``reflexgait`` command line: a thin shell over the Python API.

Results go to stdout, progress to stderr. Bad input (unknown names, missing files, values
out of range, malformed TOML) prints one line ``reflexgait: error: <message>`` to stderr
and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import reflexgait
from reflexgait import _core
from reflexgait.io import json_safe

PROG = "reflexgait"

# summary fields shown by `simulate`: (key, label, unit, format)
_SUMMARY_FIELDS: list[tuple[str, str, str, str]] = [
    ("walked", "walked", "", ""),
    ("fall_reason", "fall reason", "", ""),
    ("sim_time", "sim time", "s", ".3f"),
    ("distance", "distance", "m", ".3f"),
    ("mean_speed", "mean speed", "m/s", ".3f"),
    ("steps", "steps", "", "d"),
    ("step_length", "step length", "m", ".3f"),
    ("cadence", "cadence", "steps/min", ".1f"),
    ("stance_fraction", "stance fraction", "", ".3f"),
]


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are a single line and exit with status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{PROG}: error: {_one_line(message)} (see '{self.prog} --help')\n")


# --- argument types


def _positive_seconds(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not math.isfinite(x) or x <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 [s], got {text!r}")
    return x


def _int_at_least(low: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
        if n < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return n

    return parse


# --- parser


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser for all subcommands."""
    fmt = argparse.RawDescriptionHelpFormatter
    try:
        controllers = ", ".join(_core.builtin_controllers())
    except Exception:  # help must work even if the core misbehaves
        controllers = "gh2010"

    parser = _Parser(
        prog=PROG,
        description="Simulate the Geyer & Herr 2010 neuromuscular reflex walking model.",
        epilog="Example:\n  reflexgait simulate --duration 20 --out runs/walk20",
        formatter_class=fmt,
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {reflexgait.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    # simulate
    p = sub.add_parser(
        "simulate",
        help="run one walk and save its summary, trajectory and resolved config",
        description=(
            "Run one walk from the initial state and save summary.json, trajectory.csv,\n"
            "trajectory.npz and config.resolved.toml to the output directory."
        ),
        epilog=(
            "Example:\n"
            "  reflexgait simulate --duration 60 --out runs/demo\n"
            "  reflexgait simulate --controller appendix_d --params my_params.toml --json"
        ),
        formatter_class=fmt,
    )
    p.add_argument("--model", metavar="DIR", help="model directory (default: the built-in gh2010 model)")
    p.add_argument(
        "--controller",
        metavar="NAME|FILE",
        default="gh2010",
        help=f"shipped controller ({controllers}) or a controller TOML file (default: gh2010)",
    )
    p.add_argument(
        "--params",
        metavar="NAME|FILE",
        help="shipped parameter set name or a params TOML file (default: the controller's default set)",
    )
    p.add_argument(
        "--duration",
        metavar="S",
        type=_positive_seconds,
        default=10.0,
        help="simulated time [s] (default: 10)",
    )
    p.add_argument(
        "--dt",
        metavar="S",
        type=_positive_seconds,
        default=None,
        help="integration time step [s] (default: the model's)",
    )
    p.add_argument("--out", metavar="DIR", help="output directory (default: runs/simulate-YYYYmmdd-HHMMSS)")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON line instead of a table")
    p.set_defaults(func=_cmd_simulate)

    # params
    p = sub.add_parser(
        "params",
        help="inspect shipped parameter sets",
        description="Inspect the parameter sets shipped with each controller.",
        epilog="Example:\n  reflexgait params list --controller gh2010",
        formatter_class=fmt,
    )
    psub = p.add_subparsers(dest="params_command", metavar="COMMAND", required=True)
    pl = psub.add_parser(
        "list",
        help="list shipped parameter set names",
        description="Print one shipped parameter set name per line; the default set is marked '(default)'.",
        epilog="Example:\n  reflexgait params list",
        formatter_class=fmt,
    )
    pl.add_argument("--controller", metavar="NAME", default="gh2010", help="shipped controller (default: gh2010)")
    pl.set_defaults(func=_cmd_params_list)

    # bench
    p = sub.add_parser(
        "bench",
        help="measure simulation speed",
        description=(
            "Measure the real-time factor of single walks and the throughput of a\n"
            "parallel batch of walks, and print them with the machine description."
        ),
        epilog="Example:\n  reflexgait bench --duration 10 --batch 64 --json",
        formatter_class=fmt,
    )
    p.add_argument(
        "--duration",
        metavar="S",
        type=_positive_seconds,
        default=10.0,
        help="simulated time per walk [s] (default: 10)",
    )
    p.add_argument(
        "--batch",
        metavar="N",
        type=_int_at_least(0),
        default=32,
        help="walks in the parallel batch; 0 skips the batch (default: 32)",
    )
    p.add_argument(
        "--repeats",
        metavar="R",
        type=_int_at_least(1),
        default=5,
        help="timed single walks (default: 5)",
    )
    p.add_argument(
        "--threads",
        metavar="T",
        type=_int_at_least(1),
        default=None,
        help="worker threads for the batch (default: all available cores)",
    )
    p.add_argument("--json", action="store_true", help="print the results as one JSON line")
    p.set_defaults(func=_cmd_bench)

    # optimize
    p = sub.add_parser(
        "optimize",
        help="tune the controller's free parameters with CMA-ES",
        description=(
            "Run CMA-ES over the free parameters declared in the controller file, as described\n"
            "by an experiment TOML (docs/optimize.md). Every generation is checkpointed; --resume\n"
            "continues a killed run and reaches the same result."
        ),
        epilog="Example:\n  reflexgait optimize experiments/opt_gh2010_1p3.toml --out runs/opt13",
        formatter_class=fmt,
    )
    p.add_argument("config", metavar="CONFIG.toml", help="experiment file")
    p.add_argument("--out", metavar="DIR", help="output directory (default: runs/optimize-<time>)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    p.add_argument("--backend", choices=["local", "ray"], default=None, help="evaluation backend (default: the config's)")
    p.add_argument("--address", metavar="ADDR", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--max-generations", type=_int_at_least(1), default=None, metavar="N", help="override the config's limit")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("--json", action="store_true", help="print one JSON event per line to stdout")
    p.set_defaults(func=_cmd_optimize)

    return parser


# --- commands


def _cmd_simulate(args: argparse.Namespace) -> int:
    out = Path(args.out) if args.out else _default_out_dir("simulate")
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"--out is not a directory: {out}")

    result = reflexgait.simulate(
        controller=args.controller,
        params=args.params,
        duration=args.duration,
        model=args.model,
        dt=args.dt,
    )
    result.save(out)

    if args.json:
        print(json.dumps(json_safe(result.summary), allow_nan=False))
    elif not args.quiet:
        print(_format_summary(result.summary, out))
    return 0


def _cmd_optimize(args: argparse.Namespace) -> int:
    from reflexgait import optimize as opt

    cfg = opt.load_config(args.config)
    if args.resume and not args.out:
        raise ValueError("--resume needs --out DIR (the folder holding the checkpoint)")
    out = Path(args.out) if args.out else _default_out_dir("optimize")
    limit = args.max_generations or cfg.max_generations
    result = opt.optimize(
        cfg,
        out,
        resume=args.resume,
        backend=args.backend,
        address=args.address,
        max_generations=args.max_generations,
        callback=lambda e: opt.print_event(e, limit, args.json, args.quiet),
    )
    if not args.quiet and not args.json:
        s = result.best_summary
        print(f"best cost {result.best_cost:.6g}; walks {bool(s.get('walked'))} at {s.get('mean_speed', 0):.3f} m/s; outputs {out}")
    return 0


def _cmd_params_list(args: argparse.Namespace) -> int:
    names = reflexgait.list_params(args.controller)
    default = reflexgait.default_params(args.controller)
    for name in names:
        print(f"{name} (default)" if name == default else name)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    machine = machine_info()
    progress = not args.json

    if progress:
        print(f"timing {args.repeats} single walks of {args.duration:g} s ...", file=sys.stderr, flush=True)
    single = dict(_core.bench_single(args.duration, args.repeats))

    batch: dict[str, Any] | None = None
    if args.batch > 0:
        if progress:
            print(f"timing a batch of {args.batch} walks of {args.duration:g} s ...", file=sys.stderr, flush=True)
        batch = dict(_core.bench_batch(args.batch, args.duration, args.threads))

    if args.json:
        record = {
            "duration": args.duration,
            "repeats": args.repeats,
            "batch_size": args.batch,
            "single": single,
            "batch": batch,
            "machine": machine,
        }
        print(json.dumps(json_safe(record), allow_nan=False))
        return 0

    print(f"{'version':<10} reflexgait {machine['reflexgait']}, Python {machine['python']}")
    print(f"{'machine':<10} {machine['platform']}")
    print(f"{'cpu':<10} {machine['cpu']} ({machine['nproc']} usable of {machine['cpu_count']} logical CPUs)")
    rtf_all = [float(x) for x in single.get("rtf_all", [])]
    spread = f"; min {min(rtf_all):.1f}x, max {max(rtf_all):.1f}x" if rtf_all else ""
    print(
        f"{'single':<10} {args.repeats} x {args.duration:g} s walk: "
        f"real-time factor {float(single['rtf_median']):.1f}x (median{spread}), "
        f"{float(single['steps_per_s']):.3g} steps/s"
    )
    if batch is not None:
        print(
            f"{'batch':<10} {args.batch} x {args.duration:g} s walks on {int(batch['threads'])} threads: "
            f"{float(batch['walks_per_s']):.3g} walks/s, {float(batch['sim_s_per_wall_s']):.4g} sim-s/wall-s"
        )
    return 0


# --- helpers


def machine_info() -> dict[str, Any]:
    """Describe the machine for benchmark records: platform, CPU model, CPU counts, versions."""
    try:
        nproc = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        nproc = os.cpu_count() or 1
    return {
        "reflexgait": reflexgait.__version__,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": _cpu_model(),
        "nproc": nproc,
        "cpu_count": os.cpu_count() or nproc,
    }


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() in ("model name", "Hardware", "Processor") and value.strip():
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _default_out_dir(command: str) -> Path:
    base = Path("runs") / f"{command}-{time.strftime('%Y%m%d-%H%M%S')}"
    out, n = base, 2
    while out.exists():
        out = base.with_name(f"{base.name}-{n}")
        n += 1
    return out


def _format_summary(summary: dict[str, Any], out: Path) -> str:
    width = max(len(label) for _, label, _, _ in _SUMMARY_FIELDS)
    lines = []
    for key, label, unit, spec in _SUMMARY_FIELDS:
        value = summary.get(key)
        if value is None:
            text = "-"
        elif isinstance(value, bool):
            text = "yes" if value else "no"
        elif isinstance(value, (int, float)) and spec:
            if spec == "d":
                text = f"{int(value)}"
            elif math.isfinite(float(value)):
                text = format(float(value), spec)
            else:
                text = "-"
        else:
            text = str(value)
        if unit and text != "-":
            text = f"{text} {unit}"
        lines.append(f"{label:<{width}}  {text}")
    lines.append(f"{'outputs':<{width}}  {out}")
    return "\n".join(lines)


def _one_line(message: str) -> str:
    """Collapse a possibly multi-line message (e.g. a TOML parse error with a source snippet) to one line."""
    parts = []
    for raw in str(message).splitlines():
        line = raw.strip()
        if not line:
            continue
        # drop source-snippet lines such as "|", "3 | a = = 1" and "|     ^"
        head, bar, _ = line.partition("|")
        if bar and (not head.strip() or head.strip().isdigit()):
            continue
        parts.append(line)
    return ": ".join(parts) if parts else "unknown error"


def _os_message(exc: OSError) -> str:
    if exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    return str(exc)


def _fail(message: str, status: int = 2) -> int:
    print(f"{PROG}: error: {_one_line(message)}", file=sys.stderr)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version and usage errors
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)

    try:
        return int(args.func(args))
    except reflexgait.ConfigError as exc:
        return _fail(str(exc))
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError) as exc:
        return _fail(_os_message(exc))
    except ValueError as exc:
        return _fail(str(exc))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. `| head`); silence the flush at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:
        return _fail(_os_message(exc), status=1)


if __name__ == "__main__":
    sys.exit(main())
