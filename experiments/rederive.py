"""Re-derive a shipped parameter set from the paper's gains: CMA-ES on human-likeness and robustness.

Each candidate walks `--duration` seconds at the model's default step (recorded, analysed like
`reflexgait analyze`) and on a few disturbed grounds (survival only). Walkers are scored on:

- human-likeness against the normative data (Bovi et al. 2011, natural speed): 1 - R of hip, knee
  and ankle angles and of the vertical GRF; and, each band a little inside its target of
  docs/validation.md so that the best set meets the target: cadence outside 103-117 steps/min
  (--cadence; target 101-119); stance outside 60-65 % of the cycle (--stance; 59-66 %); a first
  vertical GRF peak outside 1.05-1.3 BW (1.0-1.35); a heel-strike transient above 1.55 BW
  low-passed at 50 Hz (1.6) or above 2.9 BW raw (3); knee extension past 179 deg; the
  onsets and offsets of SOL, GAS, TA, VAS and GLU more than 8 % of the cycle from the EMG on/off
  table (warped to the model's foot-off); each R below its target (hip and knee 0.97, ankle 0.92,
  vertical GRF 0.95) costs extra, so that no one curve is traded away for the others; each
  stance or swing phase shorter than 20 ms (a bouncing heel: it lowers the measured transient)
  and each landing not on the heel or lift-off not from the ball costs extra; with --step-check,
  so does any difference between the walk at the model's step and at an eighth of it; with
  --moment-weight, 1 - R of the hip, knee and ankle moments; with --also-reference, 1 - R of the
  four curves against a second data set too (no targets there);
- the target speed (with a band);
- robustness: each disturbed walk that falls adds a fixed penalty.

These are bounds and shapes of human walking, not one subject's curve: the R terms reward the
shape only, and every scalar term is zero inside its physiological band.
A candidate that falls ranks below every walker, earlier falls lower.

Usage (from the repository root, in the project's environment):
    python experiments/rederive.py --start paper --speed 1.3 --out runs/rederive13 [--robust]
The best set so far is written to OUT/best_params.toml whenever it improves (so a run stopped
before its end keeps it); the checkpoint to OUT/, from which the same command resumes.
Needs the human data folder ($REFLEXGAIT_HUMANDATA or ../shared/humandata).
"""

from __future__ import annotations

import argparse
import json
import math
import pickle
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cma
import numpy as np

import reflexgait
from reflexgait import _core
from reflexgait import humandata as hd
from reflexgait.analysis import AnalysisOptions, analyze
from reflexgait.io import atomic_write_text
from reflexgait.optimize import controller_name, step_of
from reflexgait.robustness import rough_scenario, slope_scenario, step_scenario

ROOT = Path(__file__).resolve().parents[1]


def _files(*paths: str) -> list[tuple[str, str]]:
    return [(p, (ROOT / p).read_text()) for p in paths]


# each set of disturbed walks as (name, scenario TOML) pairs
SCENARIOS: dict[str, list[tuple[str, str]]] = {
    "normal": [],
    # the robust set's own walks: rough-ground seeds 201-209, none of the suite's 1-10
    "robust-set": _files(
        *[f"scenarios/robust/rough_2cm_s{seed}.toml" for seed in range(201, 210)],
        "scenarios/robust/step_up_5cm.toml",
        "scenarios/robust/step_down_5cm.toml",
        "scenarios/robust/step_up_8cm.toml",
        "scenarios/robust/step_down_8cm.toml",
        "scenarios/robust/uphill_5pct.toml",
        "scenarios/robust/downhill_5pct.toml",
        "scenarios/robust/uphill_8pct.toml",
        "scenarios/robust/downhill_8pct.toml",
    ),
    "robust": _files(
        "scenarios/robust/rough_2cm_s201.toml",
        "scenarios/robust/rough_2cm_s202.toml",
        "scenarios/robust/step_up_5cm.toml",
        "scenarios/robust/step_down_5cm.toml",
        "scenarios/robust/uphill_5pct.toml",
        "scenarios/robust/downhill_5pct.toml",
    ),
}


def _phased() -> list[tuple[str, str]]:
    # steps of 4 cm and slopes of 3 % up and 4 % down, each met at three points of the stride (1.3 m
    # apart in all), and two rough grounds: a set scored on one onset per disturbance can be
    # fitted to that onset (the phase test of docs/robustness.md). The onsets lie before the
    # suite's (5-6.3 m), so the suite does not test what was scored.
    out = _files("scenarios/robust/rough_2cm_s201.toml", "scenarios/robust/rough_2cm_s202.toml")
    for x in (3.0, 3.43, 3.87):
        out += [(f"<step up 4 cm at {x} m>", step_scenario(0.04, x)), (f"<step down 4 cm at {x} m>", step_scenario(-0.04, x)),
                (f"<uphill 3 % at {x} m>", slope_scenario(0.03, x)), (f"<downhill 4 % at {x} m>", slope_scenario(-0.04, x))]
    return out


SCENARIOS["phased"] = _phased()
# the robust set's walks, and a 5 cm step up met at three more points of the stride: a swing toe
# that meets a step's face is stopped by it (docs/scenarios.md), so where the step meets the
# stride decides whether the walker trips; onsets before the suite's, as in "phased"
SCENARIOS["robust-set-phased"] = SCENARIOS["robust-set"] + [(f"<step up 5 cm at {x} m>", step_scenario(0.05, x)) for x in (3.0, 3.43, 3.87)]
# "phased" and rough ground of +-1 cm (seeds 301-304) and +-2 cm (210, 211), seeds none of the
# suite's (1-10) or of the other sets (201-209): a set scored on two rough grounds of +-2 cm can
# trade the gentle ones away
SCENARIOS["phased-rough"] = SCENARIOS["phased"] + [
    (f"<rough {a * 100:g} cm seed {seed}>", rough_scenario(a, seed, 3.0, 60.0, 0.5))
    for a, seeds in ((0.01, (301, 302, 303, 304)), (0.02, (210, 211))) for seed in seeds
]
# "phased-rough" and gentle uneven ground of other grains: +-1 cm with heights every 0.25 m and
# every 1 m, and +-1.5 cm every 0.5 m (seeds 311-316, none of another set's): a sidewalk's
# undulation, which a set scored on one grain of rough ground can still fall on
SCENARIOS["phased-gentle"] = SCENARIOS["phased-rough"] + [
    (f"<rough {a * 100:g} cm every {seg:g} m seed {seed}>", rough_scenario(a, seed, 3.0, 60.0, seg))
    for a, seg, seeds in ((0.01, 0.25, (311, 312)), (0.01, 1.0, (313, 314)), (0.015, 0.5, (315, 316))) for seed in seeds
]
FALL = 1e4
R_KEYS = {"r_hip": "hip_flexion", "r_knee": "knee_flexion", "r_ankle": "ankle_dorsiflexion", "r_grf": "grf_vertical"}
R_TARGETS = {k: hd.FIDELITY_TARGETS[v] for k, v in R_KEYS.items()}
EMG_MUSCLES = ("SOL", "GAS", "TA", "VAS", "GLU")


def band(x: float, lo: float, hi: float) -> float:
    if not math.isfinite(x):
        return 10.0
    return max(0.0, lo - x, x - hi)


#: the reference curves the cost scores by R, and the joint moments with --moment-weight
SCORED_CURVES = ("hip_flexion", "knee_flexion", "ankle_dorsiflexion", "grf_vertical")
SCORED_MOMENTS = ("hip_moment", "knee_moment", "ankle_moment")


def scored_reference(folder: Path, name: str, variables: list[str]) -> hd.NormativeData:
    """The reference table `name`: a path as given where it exists (or is absolute), else a file of
    the human data folder. Refused, naming the file, when it lacks a curve the cost scores: a cost
    with no R to score would rank every set alike and still exit as if it had optimized."""
    p = Path(name)
    path = p if p.is_absolute() or p.exists() else folder / p
    ref = hd.load_normative(path)
    missing = [v for v in variables if ref.pick(hd.COMPARED_VARIABLES[v]) is None]
    if missing:
        wanted = "; ".join(f"{v}: one of {', '.join(hd.COMPARED_VARIABLES[v])}" for v in missing)
        raise ValueError(f"{path}: no column for a curve the cost scores ({wanted})")
    return ref


class Scorer:
    def __init__(self, controller: str, start: str, names: list[str], speed: float, duration: float,
                 scenarios: list[tuple[str, str]], cadence: tuple[float, float] = (103.0, 117.0),
                 stance: tuple[float, float] = (0.60, 0.65), fall_weight: float = 5.0, transient: float = 4.0,
                 reference: str | None = None, emg_weight: float = 0.3, speed_weight: float = 50.0,
                 step_check: bool = False, transient_weight: float = 20.0, knee_weight: float = 0.5,
                 moment_weight: float = 0.0, hip_weight: float = 10.0, also_reference: str | None = None,
                 also_weight: float = 10.0) -> None:
        self.speed_weight = speed_weight
        self.hip_weight = hip_weight
        self.moment_weight = moment_weight
        self.knee_weight = knee_weight
        self.transient_weight = transient_weight
        self.step_check = step_check
        self.dt = step_of(None, controller, start)
        self.cadence, self.stance, self.fall_weight = cadence, stance, fall_weight
        self.controller, self.start, self.names = controller, start, names
        self.speed, self.duration, self.transient = speed, duration, transient
        self.scen = scenarios
        ref_path = hd.default_reference_file()
        if ref_path is None:
            raise SystemExit("no human data folder (set REFLEXGAIT_HUMANDATA)")
        scored = list(SCORED_CURVES) + (list(SCORED_MOMENTS) if moment_weight > 0 else [])
        self.ref = scored_reference(ref_path.parent, reference, scored) if reference is not None else scored_reference(ref_path.parent, ref_path.name, scored)
        # a second data set scored beside the first: a set fitted to one data set's conventions
        # (Bovi's hip against the pelvis of a marker protocol) can lose another's
        self.ref2 = scored_reference(ref_path.parent, also_reference, list(SCORED_CURVES)) if also_reference else None
        self.also_weight = also_weight
        onoff = hd.default_onoff_file()
        self.onoff = hd.load_onoff(onoff) if onoff is not None else None
        self.emg_weight = emg_weight

    def walk(self, x: np.ndarray) -> dict:
        ov = dict(zip(self.names, map(float, x)))
        r = reflexgait.simulate(self.controller, params=self.start, duration=self.duration, overrides=ov)
        out = {"walked": bool(r.summary["walked"]), "sim_time": r.summary["sim_time"], "speed": r.summary["mean_speed"]}
        if not out["walked"]:
            return out
        if self.step_check:
            # an optimizer also finds gaits that exist only at its step (or flip between two
            # gaits with the rounding): the same walk at an eighth of the step must agree
            q = reflexgait.simulate(self.controller, params=self.start, duration=self.duration, overrides=ov,
                                    record=False, dt=self.dt / 8)
            if not q.summary["walked"]:
                out["step_dev"] = 100.0
            else:
                out["step_dev"] = max(100.0 * abs(q.summary[k] / r.summary[k] - 1.0) for k in ("mean_speed", "cadence", "step_length"))
        try:
            an = analyze(r, AnalysisOptions(transient=self.transient))
        except ValueError:
            out["walked"] = False
            return out
        rr = {row["variable"]: row["r"] for row in hd.compare_kinematics(an, self.ref)}
        m = an.metrics
        knee_max = max(float(np.max(r.trajectory[f"phi_knee_{s}"])) for s in "lr")
        emg = {}
        if self.onoff is not None:
            for row in hd.compare_emg(an, None, self.onoff):
                if row["muscle"].upper() in EMG_MUSCLES and row["onoff_onset"] is not None:
                    errs = [abs(v) if v is not None else 50.0 for v in row["onoff_onset"] + row["onoff_offset"]]
                    emg[row["muscle"].upper()] = max(errs) if errs else 50.0
        out["emg_err"] = emg
        if self.ref2 is not None:
            r2 = {row["variable"]: row["r"] for row in hd.compare_kinematics(an, self.ref2)}
            out.update({f"{k}_also": r2.get(v) for k, v in R_KEYS.items()})
        out["short_phases"] = int(r.summary["short_phases"])
        out["heel_strike"] = r.summary["heel_strike_fraction"]
        out["ball_off"] = r.summary["ball_off_fraction"]
        out.update(
            r_hip=rr.get("hip_flexion"), r_knee=rr.get("knee_flexion"), r_ankle=rr.get("ankle_dorsiflexion"),
            r_grf=rr.get("grf_vertical"), r_hip_moment=rr.get("hip_moment"), r_knee_moment=rr.get("knee_moment"),
            r_ankle_moment=rr.get("ankle_moment"), cadence=m.get("cadence"), stance=m.get("stance_fraction"),
            peak1=m.get("grf_first_peak_bw"), impact_raw=m.get("impact_peak_bw"), impact50=m.get("impact_peak_50hz_bw"),
            knee_max_deg=math.degrees(knee_max),
        )
        return out

    def cost(self, w: dict, fell: int) -> float:
        if not w["walked"]:
            return FALL + 1000.0 * (1.0 - min(w["sim_time"] / self.duration, 1.0))
        f = lambda k: float(w[k]) if w.get(k) is not None and math.isfinite(float(w[k])) else float("nan")
        c = 0.0
        for k, wt in (("r_hip", self.hip_weight), ("r_knee", 10.0), ("r_ankle", 10.0), ("r_grf", 10.0)):
            v = f(k)
            c += wt * (1.0 - v if math.isfinite(v) else 2.0)
            c += 60.0 * max(0.0, R_TARGETS[k] - v) if math.isfinite(v) else 60.0
        # the joint moments against the reference's inverse dynamics (docs/validation.md: the
        # former default's knee moment R was 0.28 though its knee angle's was 0.99); off unless asked for
        for k in ("r_hip_moment", "r_knee_moment", "r_ankle_moment"):
            v = f(k)
            c += self.moment_weight * (1.0 - v if math.isfinite(v) else 2.0)
        if self.ref2 is not None:
            for k in R_KEYS:
                v = f(f"{k}_also")
                c += self.also_weight * (1.0 - v if math.isfinite(v) else 2.0)
        for m in EMG_MUSCLES:
            c += self.emg_weight * max(0.0, w.get("emg_err", {}).get(m, 50.0) - 8.0)
        c += 0.2 * band(f("cadence"), *self.cadence)
        c += 50.0 * band(f("stance"), *self.stance)
        c += 10.0 * band(f("peak1"), 1.05, 1.3)
        c += self.transient_weight * band(f("impact50"), 0.0, 1.55)
        c += 5.0 * band(f("impact_raw"), 0.0, 2.9)
        c += self.knee_weight * band(f("knee_max_deg"), 0.0, 179.0)
        # an optimizer finds contact artifacts: a heel that bounces (stance-flag chatter) lowers
        # the measured transient, a flat-footed landing too
        c += 3.0 * w.get("short_phases", 10)
        c += 20.0 * (1.0 - (w.get("heel_strike") or 0.0)) + 20.0 * (1.0 - (w.get("ball_off") or 0.0))
        c += self.speed_weight * band(f("speed"), self.speed - 0.05, self.speed + 0.05)
        c += 10.0 * band(w.get("step_dev", 0.0), 0.0, 0.3)  # per % of step dependence beyond 0.3 %
        c += self.fall_weight * fell
        return c

    def evaluate(self, X: list[np.ndarray], pool: ThreadPoolExecutor) -> tuple[list[float], list[dict]]:
        walks = list(pool.map(self.walk, X))
        fells = [0] * len(X)
        if self.scen:
            rows = [list(map(float, x)) for x in X]
            res = _core.evaluate_scenarios(None, self.controller, self.start, self.names, rows, self.scen,
                                           self.duration, False, None, None)
            fells = [sum(0 if s["walked"] else 1 for s in group) for group in res]
        costs = [self.cost(w, f) for w, f in zip(walks, fells)]
        for w, f in zip(walks, fells):
            w["disturbed_falls"] = f
        return costs, walks


def params_toml(controller: str, start: str, names: list[str], x: np.ndarray, desc: str, prov: dict) -> str:
    base = {p["name"]: p["value"] for p in _core.controller_params(controller, start)}
    vals = dict(base)
    vals.update(dict(zip(names, map(float, x))))
    free = {p["name"] for p in _core.controller_params(controller, start) if p["free"]}
    # a controller file is recorded by the name inside it, which the core matches, and by path
    name = controller_name(controller)
    if name != controller:
        prov = {**prov, "controller_file": controller}
    return _core.params_file(
        name,
        [(k, vals[k]) for k in sorted(vals) if k in free],
        step_of(None, controller, start),
        desc,
        prov,
        "Re-derived from the paper's gains by experiments/rederive.py (human-likeness and robustness).",
    )


#: the options a checkpoint belongs to, besides what the run searches (the names, start values
#: and bounds) and the disturbed walks it scores: a resume with other values would go on with the
#: old optimizer state under the new options' provenance (or put values under other names)
RUN_OPTIONS = ("speed", "duration", "emg_weight", "popsize", "sigma", "seed", "cadence", "stance", "fall_weight", "speed_weight",
               "step_check", "transient_weight", "knee_weight", "speed_ramp", "moment_weight", "hip_weight", "also_reference",
               "also_weight")
#: Options added after checkpoints began to carry them, with the value such a checkpoint ran with.
LATER_OPTIONS = {"moment_weight": 0.0, "hip_weight": 10.0, "also_reference": None, "also_weight": 10.0}


def _band(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be two numbers LO,HI, got {text!r}") from None
    if not lo < hi:
        raise argparse.ArgumentTypeError(f"must be LO < HI, got {text!r}")
    return lo, hi


def in_one_line(script: str, run: Callable[[], int]) -> int:
    """Run a script's `run`, saying bad input in one line with status 2, as the reflexgait
    command says it."""
    try:
        return run()
    except (reflexgait.ConfigError, ValueError, OSError) as exc:
        print(f"{script}: error: {exc}", file=sys.stderr)
        return 2


def main() -> int:
    return in_one_line("rederive.py", run)


def run() -> int:
    t_main = time.time()
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default="gh2010")
    ap.add_argument("--start", default="paper")
    ap.add_argument("--speed", type=float, default=1.3)
    ap.add_argument("--duration", type=float, default=16.0)
    ap.add_argument("--robust", action="store_true", help="score the six disturbed walks too")
    ap.add_argument("--scenarios", choices=sorted(SCENARIOS), help="disturbed walks to score (overrides --robust)")
    ap.add_argument("--reference", help="normative data file: a path, else a file of the human data folder (default: Bovi natural speed)")
    ap.add_argument("--emg-weight", type=float, default=0.3, help="cost per %% cycle of EMG timing error beyond 8 %%")
    ap.add_argument("--popsize", type=int, default=12)
    ap.add_argument("--sigma", type=float, default=0.08, help="initial step, relative to each value")
    ap.add_argument("--generations", type=int, default=40)
    ap.add_argument("--minutes", type=float, default=None,
                    help="also stop after the generation that ends past this wall time of this process (a resumed run starts its clock again); docs/performance.md times a whole re-derivation with it")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--description", default="")
    ap.add_argument("--cadence", type=_band, default="103,117", help="cadence band [steps/min] (inside Bovi's natural mean +- 1 SD)")
    ap.add_argument("--stance", type=_band, default="0.60,0.65", help="stance band [fraction of the cycle]")
    ap.add_argument("--fall-weight", type=float, default=5.0, help="cost of each disturbed walk that falls")
    ap.add_argument("--speed-weight", type=float, default=50.0, help="cost per m/s outside the target speed +- 0.05")
    ap.add_argument("--step-check", action="store_true", help="walk each candidate at an eighth of the step too (the 1/64 ms reference of crates/reflexgait-core/tests/core/convergence.rs), and cost any difference beyond 0.3 %%")
    ap.add_argument("--transient-weight", type=float, default=20.0, help="cost per BW of heel-strike transient (50 Hz) above 1.55 BW")
    ap.add_argument("--knee-weight", type=float, default=0.5, help="cost per deg of knee extension past 179 deg")
    ap.add_argument("--moment-weight", type=float, default=0.0,
                    help="cost per unit of 1 - R of each joint moment (hip, knee, ankle) against the reference (default 0: not scored)")
    ap.add_argument("--hip-weight", type=float, default=10.0,
                    help="cost per unit of 1 - R of the hip angle (the knee's, ankle's and GRF's is 10); the hip's target R is the one a set most often misses")
    ap.add_argument("--also-reference", help="a second normative data file in the human data folder whose hip, knee, ankle and vertical GRF R are scored too (1 - R each, --also-weight), without targets")
    ap.add_argument("--also-weight", type=float, default=None, help="cost per unit of 1 - R against --also-reference (default 10)")
    ap.add_argument("--speed-ramp", type=int, default=0, help="generations over which the target speed moves from the start's to --speed")
    ap.add_argument("--free", help="search only these free parameters, comma separated (the rest keep the start's values)")
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args()
    for key, low in (("duration", 0.0), ("speed", 0.0), ("sigma", 0.0)):
        if not getattr(a, key) > low:
            ap.error(f"--{key} must be > {low:g}, got {getattr(a, key)}")
    if a.also_weight is not None and not a.also_reference:
        ap.error("--also-weight weights the R against --also-reference: give that too")
    a.also_weight = 10.0 if a.also_weight is None else a.also_weight
    for key in ("emg_weight", "fall_weight", "speed_weight", "transient_weight", "knee_weight", "moment_weight", "hip_weight", "also_weight"):
        if not math.isfinite(getattr(a, key)):
            ap.error(f"--{key.replace('_', '-')} must be a finite number, got {getattr(a, key)}")
    if a.popsize < 2:
        ap.error(f"--popsize must be at least 2, got {a.popsize}")
    if a.out.exists() and not a.out.is_dir():
        ap.error(f"--out {a.out} is a file, not a folder")
    decl = [p for p in _core.controller_params(a.controller, a.start) if p["free"]]
    if a.free:
        want = a.free.split(",")
        unknown = sorted(set(want) - {p["name"] for p in decl})
        if unknown:
            raise SystemExit(f"--free: not free parameters of {a.controller}: {', '.join(unknown)}")
        decl = [p for p in decl if p["name"] in want]
    names = [p["name"] for p in decl]
    x0 = np.array([p["value"] for p in decl])
    lo = np.array([p["min"] for p in decl])
    hi = np.array([p["max"] for p in decl])
    scale = np.maximum(np.abs(x0), 0.05)
    scen = a.scenarios or ("robust" if a.robust else "normal")
    sc = Scorer(a.controller, a.start, names, a.speed, a.duration, SCENARIOS[scen],
                a.cadence, a.stance, a.fall_weight, reference=a.reference, emg_weight=a.emg_weight, speed_weight=a.speed_weight, step_check=a.step_check,
                transient_weight=a.transient_weight, knee_weight=a.knee_weight, moment_weight=a.moment_weight,
                hip_weight=a.hip_weight, also_reference=a.also_reference, also_weight=a.also_weight)
    a.out.mkdir(parents=True, exist_ok=True)  # once the inputs are known to be good
    # what the run uses: the values searched with their start and bounds (whatever file or name
    # gave them), the disturbed walks scored, the reference read, and the scalar options
    options = {k: getattr(a, k) for k in RUN_OPTIONS}
    options.update(controller=controller_name(a.controller), names=names, x0=x0.tolist(), lo=lo.tolist(), hi=hi.tolist(), scenarios=scen,
                   reference=str(sc.ref.path.name) if getattr(sc, "ref", None) is not None else None,
                   also_reference=sc.ref2.path.name if sc.ref2 is not None else None)
    ck = a.out / "checkpoint.pkl"
    if ck.exists():
        try:
            saved = pickle.loads(ck.read_bytes())
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError) as exc:
            raise ValueError(f"{ck}: not a readable checkpoint ({exc}); choose another --out") from None
        if isinstance(saved, tuple) and len(saved) == 3:
            # written before checkpoints carried their options: resumed, unchecked
            print(f"warning: {ck} predates checked resumes; resuming without comparing its options", file=sys.stderr, flush=True)
            saved = (*saved, dict(options))
        if not (isinstance(saved, tuple) and len(saved) == 4 and isinstance(saved[3], dict)):
            raise ValueError(f"{ck} is not a checkpoint of this script's (one of `reflexgait optimize`?); choose another --out")
        es, best, hist, was = saved
        was = {**LATER_OPTIONS, **was}
        changed = sorted(k for k in options if was.get(k) != options[k])
        if changed:
            said = ", ".join(f"{k}: {str(was.get(k))[:60]}, not {str(options[k])[:60]}" for k in changed)
            raise ValueError(f"--out {a.out} holds a run with other options ({said}); resume it with its own, or choose another --out")
        print(f"resuming {a.out} at generation {es.countiter}", flush=True)
    else:
        es = cma.CMAEvolutionStrategy(np.zeros(len(names)), a.sigma,
                                      {"popsize": a.popsize, "seed": a.seed, "verbose": -9,
                                       "bounds": [list((lo - x0) / scale), list((hi - x0) / scale)]})
        best, hist = None, []
        c0, w0 = sc.evaluate([x0], ThreadPoolExecutor(1))
        best = (c0[0], x0, w0[0])
        print(f"start: cost {c0[0]:.3f} {w0[0]}", flush=True)
    v_start = hist[0]["start_speed"] if hist and "start_speed" in hist[0] else None
    if v_start is None:
        v_start = float(sc.walk(x0).get("speed") or a.speed)
        hist.insert(0, {"gen": 0, "start_speed": v_start})
    def write_best() -> None:
        prov = {"script": "experiments/rederive.py", "start_params": a.start, "speed_target": a.speed, "scenarios": scen, "reference": a.reference or "bovi2011_adult_natural.csv",
                **({"also_reference": a.also_reference} if a.also_reference else {}),
                "seed": a.seed, "popsize": a.popsize, "generations": es.countiter, "eval_duration_s": a.duration,
                "best_cost": round(float(best[0]), 6), "speed_ramp_generations": a.speed_ramp,
                "command": "python " + " ".join(sys.argv)}
        atomic_write_text(a.out / "best_params.toml", params_toml(a.controller, a.start, names, best[1], a.description, prov))
        atomic_write_text(a.out / "best.json", json.dumps({k: v for k, v in best[2].items()}, indent=1, default=float))

    if best is not None:
        write_best()  # the start (or the resumed run's best) until a generation beats it
    t0 = time.time()
    with ThreadPoolExecutor(2) as pool:
        while es.countiter < a.generations and (a.minutes is None or time.time() - t_main < 60.0 * a.minutes):
            if a.speed_ramp > 0:
                # the target moves from the start's speed to --speed; the best set is only
                # kept once the target has arrived, since earlier costs are against other targets
                frac = min(1.0, es.countiter / a.speed_ramp)
                sc.speed = v_start + frac * (a.speed - v_start)
                if es.countiter <= a.speed_ramp:
                    best = None
            U = es.ask()
            X = [x0 + scale * np.asarray(u) for u in U]
            costs, walks = sc.evaluate(X, pool)
            es.tell(U, costs)
            i = int(np.argmin(costs))
            improved = best is None or costs[i] < best[0]
            if improved:
                best = (costs[i], X[i], walks[i])
            hist.append({"gen": es.countiter, "target_speed": sc.speed, "best": best[0], "gen_best": costs[i], "walkers": sum(w["walked"] for w in walks)})
            ck_tmp = ck.with_suffix(".tmp")
            ck_tmp.write_bytes(pickle.dumps((es, best, hist, options)))
            ck_tmp.replace(ck)
            if improved:
                # the best so far is on disk at once: a run stopped before its end keeps it
                write_best()
            b = best[2]
            print(f"gen {es.countiter:3d} tgt {sc.speed:.2f} best {best[0]:.3f} gen {costs[i]:.3f} walkers {hist[-1]['walkers']}/{len(X)} "
                  f"| v {b.get('speed', 0):.3f} cad {b.get('cadence', 0) or 0:.1f} R {b.get('r_hip')}/{b.get('r_knee')}/{b.get('r_ankle')}/{b.get('r_grf')} "
                  f"moments {b.get('r_hip_moment')}/{b.get('r_knee_moment')}/{b.get('r_ankle_moment')} "
                  + (f"R also {b.get('r_hip_also')}/{b.get('r_knee_also')}/{b.get('r_ankle_also')}/{b.get('r_grf_also')} " if sc.ref2 is not None else "")
                  + f"imp50 {b.get('impact50')} stepdev {b.get('step_dev')} emg {b.get('emg_err')} falls {b.get('disturbed_falls')} [{time.time() - t0:.0f} s]", flush=True)
    if a.speed_ramp > 0 and es.countiter < a.speed_ramp:
        print(f"warning: stopped during the speed ramp; the best set was scored against {sc.speed:.3f} m/s, not {a.speed}", file=sys.stderr, flush=True)
    write_best()
    print(json.dumps(best[2], default=float), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
