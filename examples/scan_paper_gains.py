"""The paper's gains under the readings of k_bw and the stance flag: which walk, how fast.

Runs the gh2010 controller from the A.5 initial state with Table I (`paper`, k_bw read per HAT
weight, and `paper-literal`, k_bw = 1.2 per body weight), a scan of k_bw, the Simulink 2006 gains,
and the stance flag without its touchdown threshold (F8). Prints the markdown table of
docs/paper-gains.md.

Usage: python examples/scan_paper_gains.py [--duration 60] [--dt S]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from reflexgait import _core

REPO = Path(__file__).resolve().parents[1]


def row(label: str, controller: str, params: str, overrides: dict[str, float], duration: float, dt: float | None) -> None:
    s, _, _ = _core.simulate(None, controller, params, overrides, duration, False, dt)
    cad = f"{s['cadence']:.0f}" if s["walked"] else "-"
    print(f"| {label} | {'yes' if s['walked'] else 'no'} | {s['sim_time']:.2f} | {s['fall_reason'] or '-'} | "
          f"{s['mean_speed']:.2f} | {cad} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--dt", type=float, default=None, help="time step [s] (default: the model's)")
    a = ap.parse_args()
    d, dt = a.duration, a.dt
    print("| variant | walks | time walked [s] | fall | mean speed [m/s] | cadence [steps/min] |")
    print("|---|---|---|---|---|---|")
    row("`paper`: Table I, k_bw = 1.2 per HAT weight (1.794 per BW)", "gh2010", "paper", {}, d, dt)
    row("`paper-literal`: Table I, k_bw = 1.2 per BW", "gh2010", "paper-literal", {}, d, dt)
    for kbw in (1.3, 1.4, 1.5, 2.5, 5.0):
        row(f"Table I, k_bw = {kbw} per BW", "gh2010", "paper", {"k_bw": kbw}, d, dt)
    # the thigh sheet's quasi-static share: it carries the 68.45 kg above its split (80 kg less the
    # foot's 1.25, the shank's 3.5 and the lower thigh's 6.8; reference A.1), in HAT weights
    row("Table I, k_bw = 1.2 per HAT weight of the sheet's static load (1.2 * 68.45 / 53.5 = 1.535 per BW)",
        "gh2010", "paper", {"k_bw": 1.2 * 68.45 / 53.5}, d, dt)
    row("Simulink 2006 gains (F1)", "gh2010", "simulink2006", {}, d, dt)
    # F8: the stance flag on any contact force, no touchdown threshold
    text = (REPO / "controllers" / "gh2010.toml").read_text().replace("stance_on_load = 0.1", "stance_on_load = 0.0")
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(text)
    row("`paper`, stance flag on any contact force (F8)", f.name, str(REPO / "controllers/params/gh2010/paper.toml"), {}, d, dt)
    Path(f.name).unlink()


if __name__ == "__main__":
    main()
