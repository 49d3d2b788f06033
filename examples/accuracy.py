"""Discretization error of every shipped set against a fine reference, a finer look than the step
check of docs/integration.md (which compares with 1/64 ms over 5-25 s).

The convergence test compares the default step with a quarter of it. This script measures how far
each step size is from a reference run at 1/32 ms, which is converged to about 0.2 % (for the
default set its measures move by +0.21 % in speed, +0.22 % in step length and -0.03 % in cadence
between 1/16 and 1/32 ms). 20 s walks from the A.5 state; errors in per cent of the reference.

Usage: python examples/accuracy.py [--duration 20]
"""

from __future__ import annotations

import argparse

from reflexgait import _core

STEPS = (0.001, 0.000625, 0.0005, 0.00025, 0.000125)
REFERENCE = 0.00003125
KEYS = ("mean_speed", "step_length", "stride_time")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=20.0, help="simulated time of each walk [s], in (0, 1e5]")
    duration = ap.parse_args().duration
    if not 0.0 < duration <= 1e5:
        ap.error(f"--duration must be in (0, 1e5] s, got {duration:g}")
    head = " | ".join(f"{dt * 1000:g} ms" for dt in STEPS)
    print(f"| set | {head} |")
    print("|---|" + "---|" * len(STEPS))
    for c in _core.builtin_controllers():
        for p in _core.builtin_params(c):
            ref, _, _ = _core.simulate(None, c, p, None, duration, False, REFERENCE, None)
            cells = []
            for dt in STEPS:
                s, _, _ = _core.simulate(None, c, p, None, duration, False, dt, None)
                if not ref["walked"]:
                    cells.append("(reference falls)")
                elif not s["walked"]:
                    cells.append(f"falls at {s['sim_time']:.1f} s")
                else:
                    err = [100.0 * (s[k] - ref[k]) / ref[k] for k in KEYS]
                    cells.append(" / ".join(f"{e:+.1f}" for e in err))
            print(f"| {c}/{p} | " + " | ".join(cells) + " |", flush=True)
    print()
    print("Each cell: error of mean speed / step length / stride time [%] against the 1/32 ms run.")


if __name__ == "__main__":
    main()
