"""Why the paper's gains fall, and the one-parameter change that makes them walk.

Runs the gh2010 controller from the A.5 initial state with the paper's gains (Table I), then
with single changes: each reading of an ambiguity in the reference (section F) that can be set from
the controller file, and a scan of G_SOL. Prints a markdown table (used in docs/paper-gains.md).

Usage: python examples/scan_paper_gains.py [--duration 60]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from reflexgait import _core


def run(label: str, params: str | None, overrides: dict[str, float], duration: float) -> dict:
    s, _, _ = _core.simulate(None, "gh2010", params, overrides, duration, False, None, None)
    print(f"| {label} | {'yes' if s['walked'] else 'no'} | {s['sim_time']:.2f} | {s['fall_reason'] or '-'} | {s['mean_speed']:.2f} |", flush=True)
    return s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    d = ap.parse_args().duration
    print("| variant | walks | time walked [s] | fall | mean speed [m/s] |")
    print("|---|---|---|---|---|")
    run("paper (Table I)", "paper", {}, d)
    run("Simulink 2006 gains (F1)", "simulink2006", {}, d)
    for kbw in (1.3, 1.5):
        run(f"k_bw = {kbw} (F4)", "paper", {"k_bw": kbw}, d)
    run("no take-off lean term (F10 taken to the limit)", "paper", {"k_lean": 0.0}, d)
    for g in (1.5, 1.8, 2.0, 2.5, 3.0):
        run(f"G_SOL = {g}", "paper", {"G_SOL": g}, d)
    # F8: stance from a 0.1 BW load threshold instead of any contact force
    repo = Path(__file__).resolve().parents[1]
    text = (repo / "controllers" / "gh2010.toml").read_text().replace("contact_threshold = 0.0", "contact_threshold = 78.48")
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(text)
    s, _, _ = _core.simulate(None, f.name, str(repo / "controllers/params/gh2010/paper.toml"), None, d, False, None, None)
    print(f"| stance at load > 0.1 BW (F8) | {'yes' if s['walked'] else 'no'} | {s['sim_time']:.2f} | {s['fall_reason'] or '-'} | {s['mean_speed']:.2f} |")
    Path(f.name).unlink()
    # what goes wrong: the stance ankle in the first 0.3 s
    for label, ov in (("paper", {}), ("G_SOL = 2.0", {"G_SOL": 2.0})):
        _, tr, _ = _core.simulate(None, "gh2010", "paper", ov, 0.3, True, None, None)
        a = np.degrees(tr["phi_ankle_l"]).min()
        f = tr["force_sol_l"].max()
        print(f"{label}: stance (left) ankle reaches {a:.0f} deg (soft limit 70 deg); peak SOL force {f:.0f} N in 0.3 s")


if __name__ == "__main__":
    main()
