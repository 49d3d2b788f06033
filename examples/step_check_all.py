"""The step check (reflexgait_core::stepcheck) of every shipped walking set at its own step, as the
per-set table of docs/integration.md: speed / cadence / step length over 5-25 s against 1/64 ms.

    python examples/step_check_all.py
"""

import argparse

from reflexgait import _core

argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help, and no stray arguments

# every shipped set but the two kept to reproduce a reading that falls (docs/paper-gains.md)
FALLS = {("gh2010", "paper-literal"), ("appendix_d", "paper")}
SETS = [(c, p) for c in ("gh2010", "appendix_d") for p in _core.builtin_params(c) if (c, p) not in FALLS]

print("| set | deviation |")
print("|---|---|")
for c, p in SETS:
    r = _core.step_check(c, p)
    if r["relative"] is None:
        print(f"| {c}/{p} | a walk fell (at dt: {r['at_dt'] is not None}, reference: {r['reference'] is not None}) |")
    else:
        print(f"| {c}/{p} | " + " / ".join(f"{100 * x:+.2f}" for x in r["relative"]) + (" |" if r["converged"] else " (not converged) |"))
