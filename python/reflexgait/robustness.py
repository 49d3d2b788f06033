"""The standard robustness suite: largest disturbance survived per family, and rough-ground success.

Families (docs/scenarios.md): a single step up or down at ``at_x``, a slope up or down starting at
``at_x``, a forward or backward push on the trunk at ``at_t``. For each, the largest magnitude that
the walker survives (walks the whole ``duration``) is found by bisection, assuming survival falls
off monotonically with magnitude. Rough ground is scored as the success rate over ``seeds``
generated profiles at each amplitude. Every round of the search is one parallel batch in the Rust
core, and every scenario is seeded, so the suite is deterministic.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reflexgait import _core
from reflexgait.io import atomic_write_bytes, atomic_write_text


@dataclass(frozen=True)
class Family:
    """A disturbance family: the scenario it makes for a magnitude, and the search range."""

    name: str
    unit: str
    max_magnitude: float
    make: Callable[[float, "Suite"], str]


def step_scenario(height: float, x: float) -> str:
    """A single step of ``height`` metres (negative: down) at ``x``."""
    return f'format = 1\nname = "step {height:+.4f} m"\n[[terrain.step]]\nx = {x}\nheight = {height!r}\n'


def slope_scenario(grade: float, x: float) -> str:
    """A slope of ``grade`` (rise over run; negative: downhill) starting at ``x``."""
    return f'format = 1\nname = "slope {grade:+.4f}"\n[[terrain.slope]]\nx = {x}\ngrade = {grade!r}\n'


def push_scenario(force: float, direction_deg: float, t: float, duration: float) -> str:
    """A push of ``force`` newtons on the trunk for ``duration`` seconds from ``t``."""
    return (
        f'format = 1\nname = "push {force:.1f} N at {direction_deg:g} deg"\n[[push]]\ntime = {t}\nduration = {duration}\n'
        f"force = {force!r}\ndirection_deg = {direction_deg}\n"
    )


def rough_scenario(amplitude: float, seed: int, x0: float, x1: float, segment: float) -> str:
    """Rough ground of +-``amplitude`` metres in segments of ``segment`` metres between x0 and x1."""
    return (
        f'format = 1\nname = "rough {amplitude:.3f} m seed {seed}"\n[[terrain.rough]]\nx_start = {x0}\nx_end = {x1}\n'
        f"amplitude = {amplitude!r}\nsegment = {segment}\nseed = {seed}\n"
    )


@dataclass
class Suite:
    """Settings of the standard suite."""

    duration: float = 20.0
    at_x: float = 5.0
    at_t: float = 5.0
    push_duration: float = 0.2
    bisection_steps: int = 8
    rough_levels: Sequence[float] = (0.01, 0.02, 0.03, 0.04)
    rough_segment: float = 0.5
    seeds: int = 10
    families: list[Family] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.families:
            self.families = [
                Family("step up", "m", 0.20, lambda m, s: step_scenario(m, s.at_x)),
                Family("step down", "m", 0.20, lambda m, s: step_scenario(-m, s.at_x)),
                Family("uphill", "grade", 0.30, lambda m, s: slope_scenario(m, s.at_x)),
                Family("downhill", "grade", 0.30, lambda m, s: slope_scenario(-m, s.at_x)),
                Family("forward push", "N", 800.0, lambda m, s: push_scenario(m, 0.0, s.at_t, s.push_duration)),
                Family("backward push", "N", 800.0, lambda m, s: push_scenario(m, 180.0, s.at_t, s.push_duration)),
            ]


def _walks(controller: str, params: str | None, scenarios: list[tuple[str, str]], suite: Suite, model: str | None, threads: int | None) -> list[dict[str, Any]]:
    rows = _core.evaluate_scenarios(model, controller, params, [], [[]], scenarios, suite.duration, False, threads)
    return list(rows[0])


def run_suite(
    controller: str = "gh2010",
    params: str | None = None,
    suite: Suite | None = None,
    model: str | None = None,
    threads: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the standard suite.

    Returns:
        ``{"families": [{"family", "unit", "max_survived", "searched_up_to", "nominal_walks"}],
        "rough": [{"amplitude", "success_rate", "successes", "seeds"}], "settings": {...}}``.
    """
    s = suite or Suite()
    say = progress or (lambda msg: None)
    nominal = _walks(controller, params, [("nominal", "format = 1\n")], s, model, threads)[0]

    # bisection on all families at once: one batch per round
    lo = {f.name: 0.0 for f in s.families}
    hi = {f.name: f.max_magnitude for f in s.families}
    top = _walks(controller, params, [(f.name, f.make(f.max_magnitude, s)) for f in s.families], s, model, threads)
    done = {f.name: bool(r["walked"]) for f, r in zip(s.families, top)}
    for f, ok in done.items():
        if ok:
            lo[f] = hi[f]
    if not nominal["walked"]:
        done = {f.name: True for f in s.families}
        lo = {f.name: math.nan for f in s.families}
    for k in range(s.bisection_steps):
        active = [f for f in s.families if not done[f.name]]
        if not active:
            break
        mids = {f.name: 0.5 * (lo[f.name] + hi[f.name]) for f in active}
        res = _walks(controller, params, [(f.name, f.make(mids[f.name], s)) for f in active], s, model, threads)
        for f, r in zip(active, res):
            if r["walked"]:
                lo[f.name] = mids[f.name]
            else:
                hi[f.name] = mids[f.name]
        say(f"bisection round {k + 1}/{s.bisection_steps}")
    families = [
        {"family": f.name, "unit": f.unit, "max_survived": lo[f.name], "searched_up_to": f.max_magnitude, "resolution": f.max_magnitude / 2**s.bisection_steps}
        for f in s.families
    ]

    # rough ground: every level x seed in one batch
    x1 = s.at_x + 2.0 * s.duration  # beyond where the walker can get
    scen = [(f"rough {a} {seed}", rough_scenario(a, seed, s.at_x, x1, s.rough_segment)) for a in s.rough_levels for seed in range(1, s.seeds + 1)]
    res = _walks(controller, params, scen, s, model, threads) if nominal["walked"] else [{"walked": False}] * len(scen)
    rough = []
    for i, a in enumerate(s.rough_levels):
        part = res[i * s.seeds : (i + 1) * s.seeds]
        n_ok = sum(1 for r in part if r["walked"])
        rough.append({"amplitude": a, "successes": n_ok, "seeds": s.seeds, "success_rate": n_ok / s.seeds})
    say("rough ground done")
    return {
        "controller": controller,
        "params": params,
        "nominal_walks": bool(nominal["walked"]),
        "families": families,
        "rough": rough,
        "settings": {
            "duration": s.duration,
            "at_x": s.at_x,
            "at_t": s.at_t,
            "push_duration": s.push_duration,
            "bisection_steps": s.bisection_steps,
            "rough_segment": s.rough_segment,
            "seeds": s.seeds,
        },
    }


def to_markdown(result: dict[str, Any]) -> str:
    """The suite's tables as markdown."""
    lines = [
        f"Controller `{result['controller']}`, parameters `{result['params'] or 'default'}`; nominal walk: {'yes' if result['nominal_walks'] else 'NO'}.",
        "",
        "| family | largest survived | searched up to | resolution |",
        "|---|---|---|---|",
    ]
    for f in result["families"]:
        v = f["max_survived"]
        shown = "-" if isinstance(v, float) and math.isnan(v) else _fmt(v, f["unit"])
        more = " (or more)" if v == f["searched_up_to"] else ""
        lines.append(f"| {f['family']} | {shown}{more} | {_fmt(f['searched_up_to'], f['unit'])} | {_fmt(f['resolution'], f['unit'])} |")
    lines += ["", "| rough ground amplitude | success rate |", "|---|---|"]
    for r in result["rough"]:
        lines.append(f"| +-{r['amplitude'] * 100:.0f} cm | {r['successes']}/{r['seeds']} ({100 * r['success_rate']:.0f} %) |")
    return "\n".join(lines) + "\n"


def _fmt(v: float, unit: str) -> str:
    if unit == "m":
        return f"{v * 100:.1f} cm"
    if unit == "grade":
        return f"{v * 100:.1f} %"
    return f"{v:.0f} N"


def to_csv(result: dict[str, Any]) -> str:
    """One row per family and per rough level."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["kind", "name", "value", "unit", "searched_up_to", "successes", "seeds"])
    for f in result["families"]:
        w.writerow(["family", f["family"], f"{f['max_survived']:.6g}", f["unit"], f["searched_up_to"], "", ""])
    for r in result["rough"]:
        w.writerow(["rough", f"amplitude {r['amplitude']}", f"{r['success_rate']:.6g}", "success_rate", "", r["successes"], r["seeds"]])
    return buf.getvalue()


def plot(result: dict[str, Any], png: Path) -> None:
    """Bars of the largest survived magnitude (as a fraction of the searched range) and the rough-ground curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=100)
    fam = result["families"]
    vals = [0.0 if math.isnan(f["max_survived"]) else f["max_survived"] / f["searched_up_to"] for f in fam]
    a.barh([f["family"] for f in fam], vals, color="tab:blue")
    for i, f in enumerate(fam):
        a.text(vals[i] + 0.01, i, _fmt(f["max_survived"], f["unit"]) if not math.isnan(f["max_survived"]) else "-", va="center", fontsize=8)
    a.set_xlim(0, 1.25)
    a.set_xlabel("largest survived / searched range")
    a.invert_yaxis()
    r = result["rough"]
    b.plot([x["amplitude"] * 100 for x in r], [100 * x["success_rate"] for x in r], "o-")
    b.set_xlabel("rough ground amplitude [cm]")
    b.set_ylabel("success rate [%]")
    b.set_ylim(-5, 105)
    fig.suptitle(f"{result['controller']} / {result['params'] or 'default'}")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(png, buf.getvalue())


def write(result: dict[str, Any], out: str | os.PathLike[str]) -> Path:
    """robustness.csv, robustness.md and robustness.png into ``out``."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    atomic_write_text(d / "robustness.csv", to_csv(result))
    atomic_write_text(d / "robustness.md", to_markdown(result))
    plot(result, d / "robustness.png")
    return d
