"""The standard robustness suite: largest disturbance survived per family, and rough-ground success.

Families (docs/scenarios.md): a single step up or down at ``at_x``, a slope up or down starting at
``at_x``, a forward or backward push on the trunk at ``at_t``. For each: the largest magnitude up
to which the walker survives (walks the whole ``duration``) every magnitude tried, from a scan of
``grid_points`` magnitudes refined by bisection inside the cell of the first fall, and the largest
magnitude survived anywhere on the grid (survival is not monotone: a larger step can land better).
Both depend on where in the stride the disturbance comes, so the phase test walks a few fixed
magnitudes per family (``Family.phase_magnitudes``) with the disturbance met at ``phases`` points
spread over one stride, and counts the walks survived. Rough ground is scored as the success rate over ``seeds`` generated profiles at each amplitude. The
scan of each family and every refinement round are one parallel batch each in the Rust core, and every scenario
is seeded, so the suite is deterministic.
"""

from __future__ import annotations

import csv
import io
import math
import numbers
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from reflexgait import ConfigError, _controller_arg, _controller_of, _core, _existing_file, _is_path, _model_dir_arg, _threads_arg
from reflexgait.io import atomic_write_bytes, atomic_write_text, is_real, make_dir, short_repr


@dataclass(frozen=True)
class Family:
    """A disturbance family: the scenario it makes for a magnitude, and the search range."""

    name: str
    unit: str
    max_magnitude: float
    # the scenario for a magnitude, met `shift` later than the suite's place (m) or time (s)
    make: Callable[[float, "Suite", float], str]
    # magnitudes of the phase test: each walked with the disturbance met at `Suite.phases` points
    # of the stride
    phase_magnitudes: tuple[float, ...] = ()
    # the span of those points: about one stride, in metres of ground or seconds of walking
    phase_span: float = 0.0
    # met at a time (a push, from Suite.at_t) rather than at a place (terrain, from Suite.at_x)
    by_time: bool = False
    # ground that goes on past where it begins (a slope), so falls on it come late
    goes_on: bool = False


def _reals(**values: Any) -> list[float]:
    # the scenario text would carry a NaN or an infinity as TOML's nan and inf, which only the walk
    # refuses; the argument's name is told here instead. Python floats, since numpy 2's repr
    # (np.float64(0.05)) is no TOML
    for name, v in values.items():
        try:
            finite = is_real(v) and math.isfinite(float(v))
        except OverflowError:  # an int too large for a float
            finite = False
        if not finite:
            raise ValueError(f"{name} must be a finite number, got {short_repr(v)}")
    return [float(v) for v in values.values()]


def step_scenario(height: float, x: float) -> str:
    """A single step of ``height`` metres (negative: down) at ``x``."""
    height, x = _reals(height=height, x=x)
    return f'format = 1\nname = "step {height:+.4f} m"\n[[terrain.step]]\nx = {x!r}\nheight = {height!r}\n'


def slope_scenario(grade: float, x: float) -> str:
    """A slope of ``grade`` (rise over run; negative: downhill) starting at ``x``."""
    grade, x = _reals(grade=grade, x=x)
    return f'format = 1\nname = "slope {grade:+.4f}"\n[[terrain.slope]]\nx = {x!r}\ngrade = {grade!r}\n'


def push_scenario(force: float, direction_deg: float, t: float, duration: float) -> str:
    """A push of ``force`` newtons on the trunk for ``duration`` seconds from ``t``."""
    force, direction_deg, t, duration = _reals(force=force, direction_deg=direction_deg, t=t, duration=duration)
    return (
        f'format = 1\nname = "push {force:.1f} N at {direction_deg:g} deg"\n[[push]]\ntime = {t!r}\nduration = {duration!r}\n'
        f"force = {force!r}\ndirection_deg = {direction_deg!r}\n"
    )


def rough_scenario(amplitude: float, seed: int, x0: float, x1: float, segment: float) -> str:
    """Rough ground of +-``amplitude`` metres in segments of ``segment`` metres between x0 and x1."""
    amplitude, x0, x1, segment = _reals(amplitude=amplitude, x0=x0, x1=x1, segment=segment)
    if not isinstance(seed, numbers.Integral) or isinstance(seed, bool):
        raise ValueError(f"seed must be an integer, got {short_repr(seed)}")
    return (
        f'format = 1\nname = "rough {amplitude:.3f} m seed {seed}"\n[[terrain.rough]]\nx_start = {x0!r}\nx_end = {x1!r}\n'
        f"amplitude = {amplitude!r}\nsegment = {segment!r}\nseed = {int(seed)}\n"
    )


@dataclass
class Suite:
    """Settings of the standard suite."""

    duration: float = 20.0
    at_x: float = 5.0
    at_t: float = 5.0
    push_duration: float = 0.2
    grid_points: int = 40
    refine_steps: int = 4
    rough_levels: Sequence[float] = (0.01, 0.02, 0.03, 0.04)
    rough_segment: float = 0.5
    seeds: int = 10
    # the phase test: each of a family's `phase_magnitudes` met at this many points of the stride
    phases: int = 12
    # None: the six standard families; an empty list: none (rough ground and the nominal walk only)
    families: list[Family] | None = None

    def __post_init__(self) -> None:
        for key in ("duration", "at_x", "at_t", "push_duration", "rough_segment"):
            v = getattr(self, key)
            if not (is_real(v) and math.isfinite(v) and (v > 0 or (v == 0 and key in ("at_x", "at_t")))):
                raise ConfigError(f"<suite>: {key}: must be a finite number {'>= 0' if key in ('at_x', 'at_t') else '> 0'}, got {v!r}")
        if self.duration > 1e5:
            raise ConfigError(f"<suite>: duration: must be at most 1e5 s, as a walk's, got {self.duration!r}")
        # the command line's bounds (seeds, phases) and ones as wide for the grid, so that a slip
        # is told so rather than queued as a billion walks
        for key, least, most in (("grid_points", 1, 10_000), ("refine_steps", 0, 60), ("seeds", 1, 1000), ("phases", 1, 100)):
            v = getattr(self, key)
            if not (is_real(v) and isinstance(v, numbers.Integral) and least <= v <= most):
                raise ConfigError(f"<suite>: {key}: must be an integer in [{least}, {most}], got {v!r}")
        if isinstance(self.rough_levels, (str, bytes)) or not isinstance(self.rough_levels, Sequence):
            raise ConfigError(f"<suite>: rough_levels: must be a sequence of amplitudes in (0, 0.5] m, got {self.rough_levels!r}")
        if not all(is_real(a) and math.isfinite(a) and 0 < a <= 0.5 for a in self.rough_levels):
            # 0.5 m: a scenario's rough amplitude bound
            raise ConfigError(f"<suite>: rough_levels: must be amplitudes in (0, 0.5] m, got {list(self.rough_levels)!r}")
        if self.families is not None and (isinstance(self.families, (str, bytes)) or not isinstance(self.families, Sequence)
                                          or not all(isinstance(f, Family) for f in self.families)):
            raise ConfigError(f"<suite>: families: must be a list of robustness.Family, or None for the six standard ones, got {short_repr(self.families)}")
        if self.families is None:
            # a stride is about 1.3 m and 1.05 s at 1.2 m/s and 115 steps/min (Bovi's natural adults)
            x, t = 1.3, 1.05
            self.families = [
                Family("step up", "m", 0.20, lambda m, s, d: step_scenario(m, s.at_x + d), (0.03, 0.05), x),
                Family("step down", "m", 0.20, lambda m, s, d: step_scenario(-m, s.at_x + d), (0.03, 0.05), x),
                Family("uphill", "grade", 0.30, lambda m, s, d: slope_scenario(m, s.at_x + d), (0.02, 0.04), x, goes_on=True),
                Family("downhill", "grade", 0.30, lambda m, s, d: slope_scenario(-m, s.at_x + d), (0.03, 0.05), x, goes_on=True),
                Family("forward push", "N", 800.0, lambda m, s, d: push_scenario(m, 0.0, s.at_t + d, s.push_duration), (100.0,), t, by_time=True),
                Family("backward push", "N", 800.0, lambda m, s, d: push_scenario(m, 180.0, s.at_t + d, s.push_duration), (100.0,), t, by_time=True),
            ]


def _walks(controller: str, params: str | None, scenarios: list[tuple[str, str]], suite: Suite, model: str | None, threads: int | None) -> list[dict[str, Any]]:
    rows = _core.evaluate_scenarios(model, controller, params, [], [[]], scenarios, suite.duration, False, threads)
    return list(rows[0])


#: Walking the suite needs after its last disturbance, so that a fall it causes is seen [s]
#: (most falls after a step or push come within two strides).
AFTER_S = 2.0
#: Walking on a slope or rough ground the suite needs beyond where it begins [s]: such ground
#: goes on, and falls on it come late. Of 153 falls on slopes of -25 to +8 % met at five
#: onsets (four shipped sets, 30 s walks), half came within 2.9 s of reaching the slope, 76 %
#: within 5 s, 90 % within 10 s and the last after 20.8 s; the standard 20 s walk gives about
#: 15 s on it, and the report says how long its walks were.
GROUND_AFTER_S = 5.0


def _ground(model: str | None, controller: str, params: str | None) -> dict[str, Any] | None:
    """The model folder's own ground, which every walk of the suite takes with its disturbances
    added: lowest and highest point and the number of points; None for the built-in model."""
    if model is None:
        return None
    _, _, config = _core.simulate(model, controller, params, None, 1e-3, False, None)
    lowest, highest, points = _core.model_ground(config)
    return {"lowest": lowest, "highest": highest, "points": points}


def _params_label(result: dict[str, Any]) -> str:
    """The set a result was walked with: given, or the controller's default by name."""
    if result["params"]:
        return str(result["params"])
    from reflexgait import ConfigError, default_params

    try:
        return f"{default_params(result['controller'])} (default)"
    except ConfigError:  # a controller file walks with its own [params] values
        return "the controller file's own values"


def _pushes(s: Suite) -> list[Family]:
    return [f for f in s.families if f.by_time]


def _grounds(s: Suite) -> list[Family]:
    return [f for f in s.families if not f.by_time]


def phase_test_walks(s: Suite, f: Family, magnitude: float) -> list[tuple[str, str]]:
    """The phase test's walks of one family and magnitude: met at ``s.phases`` points of a stride."""
    return [(f.name, f.make(magnitude, s, f.phase_span * i / s.phases)) for i in range(s.phases)]


def rough_ground_walks(s: Suite, amplitude: float) -> list[tuple[str, str]]:
    """The suite's rough-ground walks of one amplitude, seeds 1 to ``s.seeds``."""
    x1 = s.at_x + 2.0 * s.duration  # beyond where the walker can get
    return [(f"rough {amplitude} {seed}", rough_scenario(amplitude, seed, s.at_x, x1, s.rough_segment)) for seed in range(1, s.seeds + 1)]


def _last_onset(f: Family, s: Suite) -> float:
    """How far after the suite's onset the phase test meets family ``f`` last (the scan meets it
    at the onset): the last of ``s.phases`` points spread evenly over its span; 0 for a family
    with no phase test."""
    return f.phase_span * (s.phases - 1) / s.phases if f.phase_magnitudes else 0.0


def _push_shortfall(s: Suite) -> tuple[str, float] | None:
    """Why a suite's walks end before its pushes do (the CLI's --duration), and the least duration
    that holds them; None when they fit."""
    if not _pushes(s):
        return None
    last = s.at_t + max(_last_onset(f, s) for f in _pushes(s))
    need = last + s.push_duration + AFTER_S
    if s.duration >= need:
        return None
    # with one phase every push starts at at_t: "5-5 s" read as a garble
    start = f"{s.at_t:g} s" if last == s.at_t else f"{s.at_t:g}-{last:g} s"
    return (f"the suite's pushes of {s.push_duration:g} s start at {start}, "
            f"and the walk needs {AFTER_S:g} s after the last ends", need)


def _reach_shortfall(s: Suite, nominal: dict[str, Any]) -> tuple[str, float | None] | None:
    """Why a suite's undisturbed walk does not get past its terrain (steps, slopes, rough), and
    about how long it would have to walk at its speed; None when it does."""
    if not _grounds(s) and not s.rough_levels:
        return None
    v = float(nominal["mean_speed"])
    # a step is crossed and left behind; slopes and rough ground go on
    needs = [(s.at_x + _last_onset(f, s), GROUND_AFTER_S if f.goes_on else AFTER_S) for f in _grounds(s)]
    needs += [(s.at_x, GROUND_AFTER_S)] if s.rough_levels else []
    end, after = max(needs, key=lambda e: e[0] + e[1] * v)
    need = end + after * v
    covered = float(nominal["distance"])
    if covered >= need:
        return None
    # the walk goes on at its mean speed: the rest of the way takes (need - covered) / v more
    more = math.ceil(s.duration + (need - covered) / v) if v > 0 else None
    return (f"the undisturbed walk covers {covered:.1f} m, short of the suite's terrain at "
            f"{s.at_x:g}{f'-{end:.2f}' if end > s.at_x else ''} m and {after:g} s of walking on it ({need:.1f} m)", more)


def _check_duration(s: Suite, nominal: dict[str, Any]) -> None:
    """Refuse a suite whose walks end before its pushes or whose undisturbed walk does not get past
    its terrain, in one message with the least duration that meets both (the second is known only
    once the undisturbed walk has run, at its speed)."""
    push = _push_shortfall(s)
    reach = _reach_shortfall(s, nominal) if nominal["walked"] else None
    short = [r for r in (push, reach) if r is not None]
    if not short:
        return
    known = [need for _, need in short if need is not None]
    least = max(known) if known else None
    about = " (about, at its speed)" if reach is not None and least is not None and reach[1] == least else ""
    give = f"give at least {least:g} s{about}" if least is not None else "give a longer duration"
    raise ValueError(f"<suite>: duration: {s.duration:g} s: " + "; ".join(why for why, _ in short) + f"; {give} (default {Suite.duration:g})")


def run_suite(
    controller: str | None = None,
    params: str | None = None,
    suite: Suite | None = None,
    model: str | None = None,
    threads: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> dict[str, Any]:
    """Run the standard suite. ``progress`` is called with the fraction of its walks done (0..1).
    ``controller`` None: as :func:`reflexgait.simulate`, the shipped controller a params file
    names, else gh2010.

    Returns:
        ``{"controller", "params", "model" (as walked), "ground" (a model folder's own ground:
        ``{"lowest", "highest", "points"}``; None for the built-in model), "nominal_walks" (bool: without it the
        rest counts as fallen),
        "families": [{"family", "unit", "max_survived" (every magnitude up to it survived),
        "first_fall", "largest_survived" (anywhere on the grid), "searched_up_to", "grid_step",
        "resolution"}],
        "phased": [{"family", "unit", "magnitude", "successes", "phases", "success_rate"}],
        "rough": [{"amplitude", "success_rate", "successes", "seeds"}], "settings": {...}}``.

    Raises:
        ConfigError: For an unknown controller, a ``params`` that is not a set name or file, a
            ``threads`` not in [1, 1024], a ``suite`` that is not a :class:`Suite`, or a
            ``model`` that is not a folder path.
        FileNotFoundError: For a controller, params file or model folder that is not there.
        ValueError: For a suite whose walks end before its disturbances or whose undisturbed
            walk does not reach its terrain.
    """
    if params is not None and not isinstance(params, (str, os.PathLike)):
        raise ConfigError(f"<arguments>: params: must be a set name or a params file path, got {short_repr(params)}")
    # the names and files checked as simulate checks them, before the first walk
    controller = _controller_arg(_controller_of(controller, params), params, stacklevel=2)  # user -> run_suite -> here
    if params is not None and _is_path(params):
        _existing_file("params file", params)
    threads = _threads_arg(threads)
    model = _model_dir_arg(model)
    if suite is not None and not isinstance(suite, Suite):
        raise ConfigError(f"<arguments>: suite: must be a robustness.Suite, got {short_repr(suite)}")
    s = suite or Suite()
    n = s.grid_points
    # walks at most: the nominal one, the grid, one per family and refinement round, the phase
    # test, rough ground
    phase_walks = s.phases * sum(len(f.phase_magnitudes) for f in s.families)
    total = 1 + n * len(s.families) + s.refine_steps * len(s.families) + phase_walks + len(s.rough_levels) * s.seeds
    walked = 0

    def walks(scenarios: list[tuple[str, str]]) -> list[dict[str, Any]]:
        nonlocal walked
        res = _walks(controller, params, scenarios, s, model, threads)
        walked += len(scenarios)
        if progress is not None:
            progress(walked / total)
        return res

    # the undisturbed walk first, unreported: a suite too short for its disturbances is refused
    # before any progress is shown
    nominal = _walks(controller, params, [("nominal", "format = 1\n")], s, model, threads)[0]
    _check_duration(s, nominal)
    ground = _ground(model, controller, params)
    walked += 1
    if progress is not None:
        progress(walked / total)

    # Survival is not monotone in the magnitude: a walker can fall at 10 cm and survive 12 cm (its
    # step timing lands differently on the edge). So every family is first scanned on a grid, all
    # families in one batch; the tolerance is the largest magnitude below which every grid point
    # survives, refined by bisection inside the grid cell of the first fall.
    if nominal["walked"]:
        # a batch per family, so that progress moves as the scan goes (each walk is independent)
        grid = [r for f in s.families for r in walks([(f.name, f.make(f.max_magnitude * (i + 1) / n, s, 0.0)) for i in range(n)])]
    else:
        grid = [{"walked": False}] * (n * len(s.families))
    lo: dict[str, float] = {}
    hi: dict[str, float | None] = {}
    largest: dict[str, float] = {}
    for j, f in enumerate(s.families):
        ok = [bool(r["walked"]) for r in grid[j * n : (j + 1) * n]]
        step = f.max_magnitude / n
        first = next((i for i, w in enumerate(ok) if not w), None)
        lo[f.name] = step * first if first is not None else f.max_magnitude
        hi[f.name] = step * (first + 1) if first is not None else None
        largest[f.name] = max((step * (i + 1) for i, w in enumerate(ok) if w), default=0.0)
    for k in range(s.refine_steps):
        active = [f for f in s.families if hi[f.name] is not None and nominal["walked"]]
        if not active:
            break
        mids = {f.name: 0.5 * (lo[f.name] + hi[f.name]) for f in active}  # type: ignore[operator]
        res = walks([(f.name, f.make(mids[f.name], s, 0.0)) for f in active])
        for f, r in zip(active, res):
            if r["walked"]:
                lo[f.name] = mids[f.name]
            else:
                hi[f.name] = mids[f.name]
    families = []
    for f in s.families:
        v = lo[f.name] if nominal["walked"] else math.nan
        families.append(
            {
                "family": f.name,
                "unit": f.unit,
                "max_survived": v,
                "first_fall": hi[f.name] if nominal["walked"] else math.nan,
                "largest_survived": max(largest[f.name], v) if nominal["walked"] else math.nan,
                "searched_up_to": f.max_magnitude,
                "grid_step": f.max_magnitude / n,
                "resolution": f.max_magnitude / n / 2**s.refine_steps,
            }
        )

    # the phase test: one threshold depends on where in the stride the disturbance comes (a set's
    # near neighbours can differ by a factor of four), so each magnitude is also walked at
    # `phases` onsets spread over one stride, and the count survived reported
    cases = [(f, mag) for f in s.families for mag in f.phase_magnitudes]
    scen = [w for f, mag in cases for w in phase_test_walks(s, f, mag)]
    res = walks(scen) if nominal["walked"] else [{"walked": False}] * len(scen)
    phased = []
    for k, (f, mag) in enumerate(cases):
        ok = sum(1 for r in res[k * s.phases : (k + 1) * s.phases] if r["walked"])
        phased.append({"family": f.name, "unit": f.unit, "magnitude": mag, "successes": ok, "phases": s.phases, "success_rate": ok / s.phases})

    # rough ground: every level x seed in one batch
    scen = [w for a in s.rough_levels for w in rough_ground_walks(s, a)]
    res = walks(scen) if nominal["walked"] else [{"walked": False}] * len(scen)
    rough = []
    for i, a in enumerate(s.rough_levels):
        part = res[i * s.seeds : (i + 1) * s.seeds]
        n_ok = sum(1 for r in part if r["walked"])
        rough.append({"amplitude": a, "successes": n_ok, "seeds": s.seeds, "success_rate": n_ok / s.seeds})
    if progress is not None:
        progress(1.0)
    return {
        "controller": controller,
        "params": params,
        "model": model,
        "ground": ground,
        "nominal_walks": bool(nominal["walked"]),
        "families": families,
        "phased": phased,
        "rough": rough,
        "settings": {
            "duration": s.duration,
            "at_x": s.at_x,
            "at_t": s.at_t,
            "push_duration": s.push_duration,
            "grid_points": s.grid_points,
            "refine_steps": s.refine_steps,
            "rough_segment": s.rough_segment,
            "seeds": s.seeds,
            "phases": s.phases,
        },
    }


def to_markdown(result: dict[str, Any]) -> str:
    """The suite's tables as markdown."""
    st = result.get("settings", {})
    model = f", model `{result['model']}`" if result.get("model") else ""
    g = result.get("ground")
    if g and g["lowest"] != g["highest"]:
        # the disturbances are met on the model's ground, not on level ground
        model += (f" (its own ground is not level: {g['points']} points from {g['lowest']:g} to {g['highest']:g} m high; "
                  "every walk below takes it, the disturbances added to it)")
    plural = lambda n, word: f"{n} {word}" + ("" if n == 1 else "s")  # noqa: E731
    lines = [
        f"Controller `{result['controller']}`, parameters `{_params_label(result)}`{model}; nominal walk: {'yes' if result['nominal_walks'] else 'NO'}.",
        "",
        f"Walks of {st.get('duration', float('nan')):g} s: terrain from {st.get('at_x', float('nan')):g} m, pushes of "
        f"{st.get('push_duration', float('nan')):g} s from {st.get('at_t', float('nan')):g} s; {plural(st.get('phases', '?'), 'point')} of the stride; "
        f"{plural(st.get('seeds', '?'), 'seed')} of rough ground. Survival is over the walk: on a slope, a longer walk can fall later.",
        "",
        "| family | survives every magnitude up to | largest survived | searched up to | resolution |",
        "|---|---|---|---|---|",
    ]
    for f in result["families"]:
        v = f["max_survived"]
        nan = isinstance(v, float) and math.isnan(v)
        shown = "-" if nan else _fmt(v, f["unit"])
        more = " (or more)" if v == f["searched_up_to"] else ""
        big = "-" if nan else _fmt(f["largest_survived"], f["unit"])
        island = " (after a fall)" if not nan and f["largest_survived"] > v else ""
        lines.append(f"| {f['family']} | {shown}{more} | {big}{island} | {_fmt(f['searched_up_to'], f['unit'])} | {_fmt(f['resolution'], f['unit'], 2)} |")
    if result.get("phased"):
        n = result["phased"][0]["phases"]
        lines += ["", f"| met at {n} point{'s' if n != 1 else ''} of the stride | survived |", "|---|---|"]
        for r in result["phased"]:
            lines.append(f"| {r['family']} {_fmt(r['magnitude'], r['unit'], 0)} | {r['successes']}/{r['phases']} |")
    lines += ["", "| rough ground amplitude | success rate |", "|---|---|"]
    for r in result["rough"]:
        lines.append(f"| +-{r['amplitude'] * 100:.0f} cm | {r['successes']}/{r['seeds']} ({100 * r['success_rate']:.0f} %) |")
    return "\n".join(lines) + "\n"


def _fmt(v: float, unit: str, digits: int = 1) -> str:
    if unit == "m":
        return f"{v * 100:.{digits}f} cm"
    if unit == "grade":
        return f"{v * 100:.{digits}f} %"
    return f"{v:.{max(0, digits - 1)}f} N"


def to_csv(result: dict[str, Any]) -> str:
    """One row per family, per phase-test magnitude and per rough level (``walks``: the walks a
    success rate is of, points of the stride or seeds), then ``walked`` rows with the walks'
    duration, whether the undisturbed walk walked, and the controller, parameters and model
    (their ``value`` a name, not a number)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["kind", "name", "value", "unit", "searched_up_to", "successes", "walks", "largest_survived"])
    for f in result["families"]:
        w.writerow(["family", f["family"], f"{f['max_survived']:.6g}", f["unit"], f["searched_up_to"], "", "", f"{f['largest_survived']:.6g}"])
    for r in result.get("phased", []):
        w.writerow(["phased", f"{r['family']} {r['magnitude']:g} {r['unit']}", f"{r['success_rate']:.6g}", "success_rate", "", r["successes"], r["phases"], ""])
    for r in result["rough"]:
        w.writerow(["rough", f"amplitude {r['amplitude']:g} m", f"{r['success_rate']:.6g}", "success_rate", "", r["successes"], r["seeds"], ""])
    # what was walked, so that the table read alone says which body and set it is of
    st = result.get("settings", {})
    w.writerow(["walked", "duration", f"{st['duration']:g}" if "duration" in st else "", "s", "", "", "", ""])
    w.writerow(["walked", "nominal_walks", "yes" if result["nominal_walks"] else "no", "", "", "", "", ""])
    w.writerow(["walked", "controller", result["controller"], "", "", "", "", ""])
    w.writerow(["walked", "params", _params_label(result), "", "", "", "", ""])
    w.writerow(["walked", "model", result.get("model") or "built-in gh2010", "", "", "", "", ""])
    g = result.get("ground")
    if g:
        # the model folder's own ground, lowest to highest point
        w.writerow(["walked", "ground", f"{g['lowest']:g} to {g['highest']:g}", "m", "", "", "", ""])
    return buf.getvalue()


def plot(result: dict[str, Any], png: Path) -> None:
    """Bars of the tolerated magnitude (as a fraction of the searched range) with the largest survived
    marked; the phase test's walks survived per disturbance (where in the stride a disturbance
    comes decides as much as its size, so sets are compared by it); the rough-ground curve."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, c, b) = plt.subplots(1, 3, figsize=(14, 4.2), dpi=100, gridspec_kw={"width_ratios": [1.2, 1.2, 0.8]})
    fam = result["families"]
    vals = [0.0 if math.isnan(f["max_survived"]) else f["max_survived"] / f["searched_up_to"] for f in fam]
    a.barh([f["family"] for f in fam], vals, color="tab:blue", label="survives every magnitude up to")
    big = [0.0 if math.isnan(f["largest_survived"]) else f["largest_survived"] / f["searched_up_to"] for f in fam]
    a.plot(big, range(len(fam)), "k|", markersize=14, label="largest survived")
    # above the bars, where no bar or marker is
    a.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=2, fontsize=7, frameon=False)
    for i, f in enumerate(fam):
        # right of both the bar and the marker, which a label at the bar's end would run through;
        # the largest survived said beside, where it is not the bar's own end
        up_to = _fmt(f["max_survived"], f["unit"]) if not math.isnan(f["max_survived"]) else "-"
        largest = f["largest_survived"]
        text = up_to if math.isnan(largest) or big[i] <= vals[i] else f"{up_to} (largest {_fmt(largest, f['unit'])})"
        a.text(max(vals[i], big[i]) + 0.02, i, text, va="center", fontsize=8)
    a.set_xlim(0, 1.6)
    a.set_xlabel("magnitude / searched range")
    a.invert_yaxis()
    ph = result.get("phased", [])
    # one bar per row at its own place (bars by label would merge two magnitudes that print alike)
    c.barh(range(len(ph)), [100 * p["success_rate"] for p in ph], color="tab:green")
    c.set_yticks(range(len(ph)), [f"{p['family']} {_fmt(p['magnitude'], p['unit'], 0)}" for p in ph])
    for i, p in enumerate(ph):
        c.text(100 * p["success_rate"] + 2, i, f"{p['successes']}/{p['phases']}", va="center", fontsize=7)
    total = sum(p["successes"] for p in ph), sum(p["phases"] for p in ph)
    c.set_title(f"phase test: {total[0]} of {total[1]} walks survived" if ph else "no phase test", fontsize=9)
    c.set_xlim(0, 125)
    c.set_xlabel("walks survived [%] (onsets over one stride)")
    c.tick_params(axis="y", labelsize=7)
    c.invert_yaxis()
    r = result["rough"]
    b.plot([x["amplitude"] * 100 for x in r], [100 * x["success_rate"] for x in r], "o-")
    b.set_xlabel("rough ground amplitude [cm]")
    b.set_ylabel("success rate [%]")
    b.set_ylim(-5, 105)
    fig.suptitle(f"{result['controller']} / {_params_label(result)}, {result.get('settings', {}).get('duration', float('nan')):g} s walks")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(png, buf.getvalue())


def write(result: dict[str, Any], out: str | os.PathLike[str]) -> Path:
    """robustness.csv, robustness.md and robustness.png into ``out``."""
    d = Path(out)
    make_dir(d)
    atomic_write_text(d / "robustness.csv", to_csv(result))
    atomic_write_text(d / "robustness.md", to_markdown(result))
    plot(result, d / "robustness.png")
    return d
