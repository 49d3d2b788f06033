"""Gait measures of every shipped set at the default step and at a quarter of it: the check
docs/optimize.md asks of a set before it ships.

    python examples/step_sensitivity.py
"""

import argparse
import sys

from reflexgait import _core

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help, and no stray arguments

DT = tomllib.loads(_core.builtin_file("models/gh2010/simulation.toml"))["dt"]

print("| set | dt | walks 20 s | mean speed [m/s] | step length [m] | stride time [s] |")
print("|---|---|---|---|---|---|")
for c in _core.builtin_controllers():
    for p in _core.builtin_params(c):
        for dt in (DT, DT / 4):
            s, _, _ = _core.simulate(None, c, p, None, 20.0, False, dt, None)
            print(f"| {c}/{p} | {dt * 1000:g} ms | {'yes' if s['walked'] else 'no'} | {s['mean_speed']:.3f} | {s['step_length']:.3f} | {s['stride_time']:.3f} |")
