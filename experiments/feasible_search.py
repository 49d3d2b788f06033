"""Search near a set for sets that meet every fidelity target, then rank them by robustness.

CMA-ES (experiments/rederive.py) weighs the targets against each other in one cost, so a set it
returns can trade one target for another. This search treats the targets as constraints instead:
each round draws candidates around the best sets found so far (each value times 1 + N(0,
--sigma), within its bounds; a quarter of the draws around the start), walks each `--duration`
seconds, and keeps those that meet every target of docs/validation.md with a small margin (R
against Bovi natural, cadence, stance, first GRF peak, the transient at 50 Hz and raw, no stance
phase under 20 ms). The kept sets then walk the disturbed grounds of rederive.py's
`phased-gentle` (steps and slopes met at three points of the stride, rough and undulating
ground; seeds none of the robustness suite's) and rank by their falls there, then by their R
against Winter's subject (a data set none of the targets is set on; docs/validation.md says why
the hip's R against one data set alone misleads), then GLU's EMG timing.

With `--targets start` the floors are the start's own where it misses a target (less `--slack`),
so that a kept set is as human-like as the start; `--fragility N` then walks each kept set N times
with every value moved at random (the same moves for every set) and ranks first by how many of
those fall: a search for a set that tolerates its values moved together (`opt-1.3-tolerant`'s
provenance has the command).

Usage (from the repository root, in the project's environment):
    python experiments/feasible_search.py --start opt-1.3 --out runs/feasible.pkl --minutes 25
Every round is written to OUT (a pickle: the names, the kept sets with their walks and falls, and
the number of draws that walked per round), from which the same command continues. The kept sets
are starts for a closer look (the step check, the robustness suite), not results.
Needs the human data folder ($REFLEXGAIT_HUMANDATA or ../shared/humandata).
"""

from __future__ import annotations

import argparse
import os
import pickle
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rederive import R_TARGETS, SCENARIOS, Scorer, in_one_line  # noqa: E402

import reflexgait  # noqa: E402
from reflexgait import _core  # noqa: E402

# each R a little above its target of docs/validation.md (hip and knee 0.97, ankle 0.92, vertical
# GRF 0.95), so that a set kept over a 30 s walk still meets it over 60 s (a walk's R moves by a
# few thousandths between the two)
R_MIN = {"r_hip": 0.972, "r_knee": 0.972, "r_ankle": 0.925, "r_grf": 0.952}
BANDS = {"cadence": (102.0, 118.0), "stance": (0.595, 0.655), "peak1": (1.02, 1.33), "impact50": (0.0, 1.57), "impact_raw": (0.0, 2.9)}


def meets_targets(w: dict, r_min: dict[str, float] = R_MIN) -> bool:
    """Whether a walk (rederive's Scorer.walk) meets every target with the margins above, and every
    further floor in `r_min` (the `_also` keys: R against the second data set)."""
    if not w["walked"] or w.get("short_phases", 1) != 0:
        return False
    if any(w.get(k) is None or not w[k] >= v for k, v in r_min.items()):
        return False
    return all(w.get(k) is not None and lo <= w[k] <= hi for k, (lo, hi) in BANDS.items())


def winter_sum(w: dict) -> float:
    return sum(w[f"{k}_also"] for k in R_TARGETS)


def rank(e: dict) -> tuple[int, int, float]:
    glu_ok = e["w"].get("emg_err", {}).get("GLU", 50.0) <= 10.0
    return e.get("fragile", 0), e["falls"], -winter_sum(e["w"]) - (0.01 if glu_ok else 0.0)


MOMENTS = ("r_hip_moment", "r_knee_moment", "r_ankle_moment")


def start_targets(w: dict, slack: float, also_slack: float | None = None, moment_slack: float | None = None) -> dict[str, float]:
    """The `--targets start` R floors: each target of docs/validation.md that the start meets, and
    the start's own R less `slack` where it misses one (so a kept set is no further from the targets
    than the start, within the slack). With `also_slack`, also the start's R against the second data
    set less that slack, curve by curve (so that a kept set is not fitted to the first alone); with
    `moment_slack`, the start's joint-moment R against the first less that one."""
    if not w["walked"] or any(w.get(k) is None for k in R_TARGETS):
        raise SystemExit("the start does not walk the search's walk, so it sets no targets")
    floors = {k: R_MIN[k] if w[k] >= R_MIN[k] else w[k] - slack for k in R_TARGETS}
    if also_slack is not None:
        floors.update({f"{k}_also": w[f"{k}_also"] - also_slack for k in R_TARGETS})
    if moment_slack is not None:
        floors.update({k: w[k] - moment_slack for k in MOMENTS})
    return floors


def perturbations(n: int, size: int, sigma: float, seed: int) -> np.ndarray:
    """The relative moves of the fragility test, the same for every candidate (common random numbers,
    so that two candidates' counts differ by the sets and not by the draws)."""
    return np.random.default_rng(seed).standard_normal((n, size)) * sigma


#: The options that define a search: continuing one in OUT with others is refused.
SEARCH_KEYS = ("controller", "start", "speed", "duration", "sigma", "per_round", "elite", "seed", "scenarios", "targets", "slack",
               "also_slack", "moment_slack", "max_falls", "fragility", "fragility_sigma")

#: The shortest walk a search takes: the analysis skips its first 5 s, and R needs whole cycles after.
DURATION_MIN = 10.0


class _Help(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    pass


def main() -> int:
    return in_one_line("feasible_search.py", run)


def run() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=_Help)
    ap.add_argument("--controller", default="gh2010", help="the controller whose free values are searched")
    ap.add_argument("--start", default="opt-1.3", help="the set the search starts from and draws around (a name or a params file)")
    ap.add_argument("--speed", type=float, default=1.2, help="the speed the Scorer's walk is told (not a constraint here)")
    ap.add_argument("--duration", type=float, default=30.0, help=f"each candidate's walk [s], at least {DURATION_MIN:g}")
    ap.add_argument("--sigma", type=float, default=0.015, help="relative step of each draw: each value times 1 + N(0, sigma)")
    ap.add_argument("--per-round", type=int, default=200, help="candidates drawn and walked per round")
    ap.add_argument("--rounds", type=int, default=100, help="rounds in all, those in OUT counted")
    ap.add_argument("--elite", type=int, default=6, help="best kept sets drawn around")
    ap.add_argument("--minutes", type=float, default=None, help="also stop after the round that ends past this wall time")
    ap.add_argument("--seed", type=int, default=7, help="seed of the draws (the fragility test's moves take seed + 1)")
    ap.add_argument("--scenarios", choices=sorted(SCENARIOS), default="phased-gentle", help="the disturbed walks a kept set is counted on")
    ap.add_argument("--targets", choices=("validation", "start"), default="validation",
                    help="R floors: those of docs/validation.md with a margin, or, where the start misses one, the "
                         "start's own R less --slack (a search for a set as human-like as the start that is more robust)")
    ap.add_argument("--slack", type=float, default=0.004, help="with --targets start: how far below the start's R a kept set may be")
    ap.add_argument("--also-slack", type=float, default=None,
                    help="with --targets start: keep only sets whose R against Winter's subject is at most this far below the start's, on every curve")
    ap.add_argument("--moment-slack", type=float, default=None,
                    help="with --targets start: keep only sets whose joint-moment R is at most this far below the start's")
    ap.add_argument("--max-falls", type=int, default=None, help="keep only sets that fall on at most this many disturbed walks")
    ap.add_argument("--fragility", type=int, default=0, metavar="N",
                    help="also walk each kept set N times with every free value moved by 1 + N(0, --fragility-sigma) "
                         "and rank first by how many of those fall (0: off)")
    ap.add_argument("--fragility-sigma", type=float, default=0.02, help="the relative size of the fragility test's moves")
    ap.add_argument("--out", type=Path, required=True, help="the search's pickle: written after every round, continued from when it exists")
    a = ap.parse_args()
    for key in ("duration", "sigma", "fragility_sigma"):
        if not getattr(a, key) > 0:
            ap.error(f"--{key.replace('_', '-')} must be > 0, got {getattr(a, key)}")
    if a.duration < DURATION_MIN:
        ap.error(f"--duration must be at least {DURATION_MIN:g} s (the analysis skips the first 5 s and needs whole cycles after), got {a.duration:g}")
    if not a.out.parent.is_dir():
        ap.error(f"--out {a.out}: no folder {a.out.parent} to write it in")
    if a.per_round < 1 or a.rounds < 1 or a.elite < 1:
        ap.error("--per-round, --rounds and --elite must be at least 1")
    if a.fragility < 0 or not a.slack >= 0 or (a.max_falls is not None and a.max_falls < 0) or any(v is not None and not v >= 0 for v in (a.also_slack, a.moment_slack)):
        ap.error("--fragility, --slack, --also-slack, --moment-slack and --max-falls must not be negative")
    decl = [p for p in _core.controller_params(a.controller, a.start) if p["free"]]
    names = [p["name"] for p in decl]
    x0 = np.array([p["value"] for p in decl])
    lo, hi = np.array([p["min"] for p in decl]), np.array([p["max"] for p in decl])
    sc = Scorer(a.controller, a.start, names, a.speed, a.duration, [], also_reference="winter2009_appendixA_subject.csv")
    scen = SCENARIOS[a.scenarios]
    given = {k: getattr(a, k) for k in SEARCH_KEYS}
    state = pickle.loads(a.out.read_bytes()) if a.out.is_file() else {"names": names, "feasible": [], "walked": [], "rng": None, "args": given}
    if state["names"] != names:
        ap.error(f"--out {a.out} holds a search over other parameters")
    # a search continues as it began: its kept sets were judged by its own targets and walks
    if "args" not in state:
        ap.error(f"--out {a.out} holds a search of an earlier version of this script, which kept no options; give another --out")
    for k, v in state["args"].items():
        if given.get(k) != v:
            ap.error(f"--out {a.out} holds a search with --{k.replace('_', '-')} {v}; continue it with that, or give another --out")
    rng = np.random.default_rng(a.seed)
    if state["rng"] is not None:
        rng.bit_generator.state = state["rng"]

    def falls(X: list[np.ndarray]) -> list[int]:
        res = _core.evaluate_scenarios(None, a.controller, a.start, names, [list(map(float, x)) for x in X], scen, a.duration, False, None, None)
        return [sum(0 if s["walked"] else 1 for s in g) for g in res]

    dX = perturbations(a.fragility, len(x0), a.fragility_sigma, a.seed + 1)

    def fragile(X: list[np.ndarray]) -> list[int]:
        if not a.fragility:
            return [0] * len(X)
        rows = [dict(zip(names, map(float, np.clip(x * (1 + d), lo, hi)))) for x in X for d in dX]
        t = reflexgait.simulate_batch(rows, controller=a.controller, params=a.start, duration=a.duration, progress=False)
        return [int((~t["walked"][i * a.fragility:(i + 1) * a.fragility]).sum()) for i in range(len(X))]

    f0 = falls([x0])[0]
    r_min = R_MIN
    if a.targets == "start":
        r_min = start_targets(sc.walk(x0), a.slack, a.also_slack, a.moment_slack)
        print("R floors (each target the start meets, else the start's R less the slack; _also: Winter's subject): " + ", ".join(f"{k} {v:.3f}" for k, v in r_min.items()), flush=True)
    print(f"the start falls on {f0} of the {len(scen)} disturbed walks"
          + (f" and on {fragile([x0])[0]} of {a.fragility} moved by {a.fragility_sigma:g}" if a.fragility else ""), flush=True)
    t0 = time.time()
    with ThreadPoolExecutor(2) as pool:
        for r in range(len(state["walked"]), a.rounds):
            elite = sorted(state["feasible"], key=rank)[: a.elite]
            X = []
            for _ in range(a.per_round):
                c = x0 if not elite or rng.random() < 0.25 else elite[rng.integers(len(elite))]["x"]
                X.append(np.clip(c * (1 + a.sigma * rng.standard_normal(len(x0))), lo, hi))
            W = list(pool.map(sc.walk, X))
            kept = [(x, w) for x, w in zip(X, W) if meets_targets(w, r_min)]
            if kept:
                kept = [(x, w, f) for (x, w), f in zip(kept, falls([x for x, _ in kept])) if a.max_falls is None or f <= a.max_falls]
            if kept:
                for (x, w, f), g in zip(kept, fragile([x for x, _, _ in kept])):
                    state["feasible"].append({"x": x, "w": w, "falls": f, "fragile": g})
            state["walked"].append(sum(w["walked"] for w in W))
            state["rng"] = rng.bit_generator.state
            tmp = a.out.with_name(a.out.name + ".tmp")
            tmp.write_bytes(pickle.dumps(state))
            os.replace(tmp, a.out)
            best = [(e.get("fragile", 0), e["falls"], round(winter_sum(e["w"]), 3), round(e["w"]["r_hip"], 3)) for e in sorted(state["feasible"], key=rank)[:3]]
            print(f"round {r}: {state['walked'][-1]}/{a.per_round} walked, {len(kept)} meet the targets ({len(state['feasible'])} in all); "
                  f"best (moved falls, disturbed falls, R sum against Winter, R hip): {best}", flush=True)
            if a.minutes is not None and time.time() - t0 > 60 * a.minutes:
                break
    return 0


if __name__ == "__main__":
    sys.exit(main())
