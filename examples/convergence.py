"""Gait measures of the default walk at steps from 1 ms down to the default 0.125 ms, in absolute
values (docs/integration.md judges the step on the paper's gains, as deviations from 1/64 ms).

    python examples/convergence.py
"""

import argparse

from reflexgait import _core

argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help, and no stray arguments

print("| dt | mean speed [m/s] | step length [m] | stride time [s] |")
print("|---|---|---|---|")
for dt in (0.001, 0.000625, 0.0005, 0.00025, 0.00015625, 0.000125):
    s, _, _ = _core.simulate(None, "gh2010", None, None, 20.0, False, dt, None)
    if s["walked"]:
        print(f"| {dt * 1000:g} ms | {s['mean_speed']:.4f} | {s['step_length']:.4f} | {s['stride_time']:.4f} |")
    else:
        print(f"| {dt * 1000:g} ms | falls at {s['sim_time']:.2f} s ({s['fall_reason']}) | | |")
