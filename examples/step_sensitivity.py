"""Gait measures of every shipped set at the default step and at a quarter of it (docs/optimize.md)."""

from reflexgait import _core

print("| set | dt | walks 20 s | mean speed [m/s] | step length [m] | stride time [s] |")
print("|---|---|---|---|---|---|")
for c in _core.builtin_controllers():
    for p in _core.builtin_params(c):
        for dt in (0.0005, 0.000125):
            s, _, _ = _core.simulate(None, c, p, None, 20.0, False, dt, None)
            print(f"| {c}/{p} | {dt * 1000:g} ms | {'yes' if s['walked'] else 'no'} | {s['mean_speed']:.3f} | {s['step_length']:.3f} | {s['stride_time']:.3f} |")
