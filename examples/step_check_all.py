"""The step check (reflexgait_core::stepcheck) of every shipped walking set at its own step, as the
per-set table of docs/integration.md: speed / cadence / step length over 5-25 s against 1/64 ms.

    python examples/step_check_all.py
"""

import argparse

from reflexgait import _core

argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help, and no stray arguments

SETS = [("gh2010", "paper"), ("gh2010", "opt-1.3"), ("gh2010", "opt-0.9"), ("gh2010", "opt-1.4"), ("gh2010", "opt-1.7"), ("gh2010", "robust"),
        ("gh2010", "simulink2006"), ("appendix_d", "opt-1.0")]

print("| set | deviation |")
print("|---|---|")
for c, p in SETS:
    r = _core.step_check(c, p)
    if r["relative"] is None:
        print(f"| {c}/{p} | a walk fell (at dt: {r['at_dt'] is not None}, reference: {r['reference'] is not None}) |")
    else:
        print(f"| {c}/{p} | " + " / ".join(f"{100 * x:+.2f}" for x in r["relative"]) + (" |" if r["converged"] else " (not converged) |"))
