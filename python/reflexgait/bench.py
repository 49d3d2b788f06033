"""`reflexgait bench`: how fast the walks run that users run, and the machine they ran on.

The headline is the user path: :func:`reflexgait.simulate` as it ships, with the metabolic model
and the recording on, timed from the Python call to the returned arrays. Beside it the bare path
(energy and recording off, inside the core) shows what the step itself costs. Both at the
default step, which the step check (reflexgait_core::stepcheck) tests for convergence.
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from typing import Any

import reflexgait
from reflexgait import _core

__all__ = ["machine_info", "time_user_path", "time_recording", "run_bench", "time_to_walk", "format_bench"]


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
        "build_target": _core.build_target(),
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


def _timed_walk(duration: float, record: bool) -> tuple[float, float]:
    """One ``reflexgait.simulate(duration=duration, record=record)``: (real-time factor, wall time [s])."""
    t0 = time.perf_counter()
    r = reflexgait.simulate(duration=duration, record=record)
    wall = time.perf_counter() - t0
    return r.summary["sim_time"] / wall, wall


def _rtf_record(rtf: list[float], record: bool) -> dict[str, Any]:
    return {"rtf_median": statistics.median(rtf), "rtf_all": rtf, "record": record, "energy": True}


def time_recording(duration: float, repeats: int) -> tuple[dict[str, Any], dict[str, Any], float]:
    """The user path with recording on and off, timed in interleaved pairs (the order alternating
    from pair to pair): ``(recorded, unrecorded, cost)``, the cost of recording the median of the
    pairs' wall-time ratios less one. A machine whose speed drifts between two blocks of walks
    would move the ratio of their medians by more than the recording costs; a pair shares its
    state."""
    rtf: dict[bool, list[float]] = {True: [], False: []}
    ratios = []
    for i in range(max(1, repeats)):
        wall = {}
        for record in ((True, False) if i % 2 == 0 else (False, True)):
            factor, wall[record] = _timed_walk(duration, record)
            rtf[record].append(factor)
        ratios.append(wall[True] / wall[False])
    return _rtf_record(rtf[True], True), _rtf_record(rtf[False], False), statistics.median(ratios) - 1.0


def time_user_path(duration: float, repeats: int, record: bool = True) -> dict[str, Any]:
    """Real-time factors of ``reflexgait.simulate(duration=duration, record=record)``."""
    return _rtf_record([_timed_walk(duration, record)[0] for _ in range(max(1, repeats))], record)


def run_bench(duration: float, repeats: int, batch: int, threads: int | None, check_step: bool = True, progress: bool = False) -> dict[str, Any]:
    """Every measure of ``reflexgait bench``, as one record."""
    threads = reflexgait._threads_arg(threads)
    # a line before each measurement, not a tqdm bar: a bar redraws (and tqdm's monitor thread
    # wakes) while the walks are being timed
    def say(msg: str) -> None:
        if progress:
            print(msg, file=sys.stderr, flush=True)

    say(f"timing {repeats} pairs of {duration:g} s walks as simulate() runs them (energy on), recording on and off in turn ...")
    user, no_record, recording_cost = time_recording(duration, repeats)
    say(f"timing {repeats} bare walks (energy and recording off, in the core) ...")
    bare = dict(_core.bench_single(duration, repeats))
    out: dict[str, Any] = {
        "duration": duration,
        "repeats": repeats,
        "user": user,
        "no_record": no_record,
        "single": bare,
        # extra wall time of a recorded walk over an unrecorded one, pair by pair
        "recording_cost": recording_cost,
        "step_check": None,
        "batch": None,
        "batch_size": batch,
    }
    if check_step:
        say("checking the step: 5-25 s of walking against 1/64 ms ...")
        out["step_check"] = dict(_core.step_check())
    if batch > 0:
        say(f"timing a batch of {batch} walks of {duration:g} s ...")
        out["batch"] = dict(_core.bench_batch(batch, duration, threads))
    return out


def time_to_walk(seed: int = 1) -> dict[str, Any]:
    """Run experiments/bench_time_to_walk.toml (shipped with the package) and report its cost."""
    from reflexgait import optimize as opt

    text = _core.builtin_file("experiments/bench_time_to_walk.toml")
    raw = opt.tomllib.loads(text)
    raw["optimizer"]["seed"] = seed
    cfg = opt.config_from_dict(raw, file="bench_time_to_walk.toml", text=text)
    r = opt.optimize(cfg, None)
    s = r.best_summary
    return {
        "reached": r.stopped == "target reached",
        "generations": r.generations,
        "evaluations": r.evaluations,
        "seconds": r.wall_time,
        "evals_per_s": r.evaluations / r.wall_time if r.wall_time > 0 else float("nan"),
        "best_speed": s.get("mean_speed", float("nan")),
        "best_sim_time": s.get("sim_time", 0.0),
        "seed": seed,
    }


def _spread(xs: list[float]) -> str:
    return f"min {min(xs):.1f}x, max {max(xs):.1f}x" if xs else ""


def format_bench(r: dict[str, Any], machine: dict[str, Any]) -> str:
    """The record as the table ``reflexgait bench`` prints."""
    d, n = r["duration"], r["repeats"]
    lines = [
        f"{'version':<10} reflexgait {machine['reflexgait']}, Python {machine['python']}",
        f"{'machine':<10} {machine['platform']}",
        f"{'cpu':<10} {machine['cpu']} ({machine['nproc']} usable of {machine['cpu_count']} logical CPUs)",
        f"{'build':<10} compiled for {machine.get('build_target', 'unknown')}",
    ]
    dt_ms = 1e3 * float(r["single"]["dt"])
    sc = r.get("step_check")
    if sc is not None:
        rel = sc["relative"]
        verdict = (
            "converged" if sc["converged"] else "NOT converged"
        ) + (
            f" (speed {100 * rel[0]:+.2f} %, cadence {100 * rel[1]:+.2f} %, step length {100 * rel[2]:+.2f} % against "
            f"{1e3 * sc['reference_dt']:.4g} ms over {sc['window'][0]:g}-{sc['window'][1]:g} s; tolerance {100 * sc['tolerance']:g} %)"
            if rel is not None else " (a walk fell)"
        )
        lines.append(f"{'step':<10} {dt_ms:g} ms: {verdict}")
    else:
        lines.append(f"{'step':<10} {dt_ms:g} ms (not checked)")
    u, nr, b = r["user"], r["no_record"], r["single"]
    lines.append(f"{'simulate':<10} {n} x {d:g} s, energy and recording on (the user path): {u['rtf_median']:.1f}x real time (median; {_spread(u['rtf_all'])})")
    # a cost below zero, or from fewer than five pairs, is this machine's noise more than the
    # recording's price (docs/performance.md counts instructions for it)
    noisy = "; within the noise of so few pairs" if n < 5 else ("; below zero: the noise of this machine, not a gain" if r["recording_cost"] < 0 else "")
    lines.append(f"{'no record':<10} {n} x {d:g} s, energy on, record=False: {nr['rtf_median']:.1f}x ({_spread(nr['rtf_all'])}); recording costs {100 * r['recording_cost']:.0f} % (median of {n} interleaved pairs{noisy})")
    lines.append(
        f"{'bare':<10} {n} x {d:g} s, energy and recording off, in the core: {float(b['rtf_median']):.1f}x "
        f"({_spread([float(x) for x in b['rtf_all']])}), {float(b['steps_per_s']):.3g} steps/s"
    )
    if r.get("batch") is not None:
        bt = r["batch"]
        lines.append(
            f"{'batch':<10} {r['batch_size']} x {d:g} s bare walks on {int(bt['threads'])} threads: "
            f"{float(bt['walks_per_s']):.3g} walks/s, {float(bt['sim_s_per_wall_s']):.4g} sim-s/wall-s"
        )
    ttw = r.get("time_to_walk")
    if ttw is not None:
        lines.append(
            f"{'to walk':<10} {'reached' if ttw['reached'] else 'NOT reached'} after {ttw['generations']} generations, "
            f"{ttw['evaluations']} evaluations, {ttw['seconds']:.1f} s ({ttw['evals_per_s']:.1f} evaluations/s); "
            f"best walks {ttw['best_sim_time']:.1f} s at {ttw['best_speed']:.3f} m/s"
        )
    return "\n".join(lines)
