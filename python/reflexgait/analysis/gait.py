"""The analysis of a walk: its steady-state cycles, per-cycle measures, normalized curves and gait
metrics (:func:`analyze`), and the JSON record of it (:func:`save_analysis`)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reflexgait.analysis.compare import grf_peaks, pearson_r, rmse, symmetry_index
from reflexgait.analysis.energetics import EnergyModel, cost_of_transport
from reflexgait.analysis.events import EVENT_DEBOUNCE, EVENT_THRESHOLD, N_POINTS, Events, _covered, _overlap, detect_events, gait_cycles, normalize_cycles
from reflexgait.analysis.run import SIDES, AnalysisError, Run, StrPath, as_run, body_height, body_mass_of, model_facts
from reflexgait.analysis.signal import DERIVED_UNITS, LOWPASS_MIN_HZ, derived_channels, lowpass
from reflexgait.io import is_real, json_safe, short_repr

#: The heel-strike impact window [s]: ``impact_peak_bw`` is the largest raw vertical GRF in
#: it, and the first GRF peak is searched after it.
IMPACT_WINDOW = 0.05
#: The most samples per normalized cycle: a cycle of about 1.1 s holds about 1100 recorded samples
#: at 1 kHz, so more resolve nothing, and each point costs every channel of every cycle (10^7
#: took the whole memory of a 24 GB machine).
N_POINTS_MAX = 1001

#: Low-pass cutoff of ``impact_peak_50hz_bw``, the transient as a force plate reads it [Hz].
IMPACT_LOWPASS_HZ = 50.0


@dataclass(frozen=True)
class AnalysisOptions:
    """Options of :func:`analyze`.

    Attributes:
        transient: Initial time [s] to skip, from the first sample; cycles must start at or after it.
        threshold: Contact threshold on the vertical GRF, as a fraction of body weight.
        debounce: Minimum duration [s] of a contact or flight for it to count.
        n_points: Samples per normalized cycle.
        max_cycle_deviation: Drop cycles whose duration differs from the median by more
            than this fraction (None keeps all).
        grf_lowpass_hz: Low-pass cutoff [Hz] applied to the GRF before normalization
            (:func:`lowpass`); None uses the raw force as recorded (1 kHz by default).
        body_weight: Body weight [N]; None for the body mass times the model's gravity.
        body_mass: Body mass [kg] the joint moments, powers and cost of transport are per; None
            for ``body_weight`` over the model's gravity where a body weight is given (the
            moments and powers; the cost of transport stays per the run's model's mass, whose
            muscles' power it divides), else the run's model's mass (a mapping of arrays carries
            no model: the built-in 80 kg).
        body_height: Body height [m] the speed and stride length per body height are per; None
            for the run's model's (a mapping of arrays: the built-in model's 1.8 m).
    """

    transient: float = 5.0
    threshold: float = EVENT_THRESHOLD
    debounce: float = EVENT_DEBOUNCE
    n_points: int = N_POINTS
    max_cycle_deviation: float | None = 0.5
    grf_lowpass_hz: float | None = None
    body_weight: float | None = None
    body_mass: float | None = None
    body_height: float | None = None

    def validate(self) -> None:
        """Raise :class:`AnalysisError` for values of the wrong type or out of range; the message
        names the option as ``<options>: name: ...`` (the command line says its flag)."""
        _check(self.transient, "transient", "a finite number >= 0 [s]", lambda x: x >= 0.0)
        _check(self.threshold, "threshold", "a number in (0, 1) body weights", lambda x: 0.0 < x < 1.0)
        _check(self.debounce, "debounce", "a number in [0, 1] s", lambda x: 0.0 <= x <= 1.0)
        if not (is_real(self.n_points) and isinstance(self.n_points, (int, np.integer)) and 3 <= self.n_points <= N_POINTS_MAX):
            raise AnalysisError(f"<options>: n_points: must be an integer in [3, {N_POINTS_MAX}], got {self.n_points!r}")
        positive = lambda x: x > 0.0  # noqa: E731
        for value, name, rule, ok in (
            (self.max_cycle_deviation, "max_cycle_deviation", "a fraction > 0 of the median cycle or None", positive),
            (self.grf_lowpass_hz, "grf_lowpass_hz", f"a frequency >= {LOWPASS_MIN_HZ:g} [Hz] or None", lambda x: x >= LOWPASS_MIN_HZ),
            (self.body_weight, "body_weight", "a finite number > 0 [N]", positive),
            (self.body_mass, "body_mass", "a finite number > 0 [kg]", positive),
            (self.body_height, "body_height", "a finite number > 0 [m]", positive),
        ):
            if value is not None:
                _check(value, name, rule, ok)


def _check(value: object, name: str, rule: str, ok: Any) -> None:
    if not is_real(value) or not math.isfinite(value) or not ok(float(value)):
        raise AnalysisError(f"<options>: {name}: must be {rule}, got {value!r}")


@dataclass
class GaitAnalysis:
    """Result of :func:`analyze`.

    Attributes:
        run: The analysed run.
        options: The options used.
        body_weight: Body weight [N] used to scale the GRF.
        events: Side -> :class:`Events` over the whole run.
        cycles: Side -> steady-state cycles ``(n, 2)`` [s].
        curves: ``"l"``, ``"r"`` or ``"both"`` -> channel -> normalized cycles
            ``(n_cycles, n_points)``. ``"l"``/``"r"`` hold the derived side-neutral
            channels of that leg (see :data:`DERIVED_UNITS`) and every raw trajectory
            channel, normalized over that leg's cycles; ``"both"`` pools the derived
            channels of both legs.
        per_cycle: Side -> measure -> value per cycle.
        metrics: Gait metrics (see :func:`analyze`).
    """

    run: Run
    options: AnalysisOptions
    body_weight: float
    events: dict[str, Events]
    cycles: dict[str, np.ndarray]
    curves: dict[str, dict[str, np.ndarray]]
    per_cycle: dict[str, dict[str, np.ndarray]]
    metrics: dict[str, Any]

    @property
    def percent(self) -> np.ndarray:
        """Gait-cycle axis 0..100 %."""
        return np.linspace(0.0, 100.0, self.options.n_points)

    def n_cycles(self, side: str = "both") -> int:
        """Number of normalized cycles of ``side``."""
        if side == "both":
            return sum(len(self.cycles[s]) for s in SIDES)
        if side not in SIDES:
            raise AnalysisError(f"side must be one of {', '.join(SIDES)} or 'both', got {side!r}")
        return len(self.cycles[side])

    def has(self, name: str, side: str = "both") -> bool:
        """Whether channel ``name`` is normalized for ``side``."""
        return name in self.curves.get(side, {})

    def cycles_of(self, name: str, side: str = "both") -> np.ndarray:
        """Normalized cycles of channel ``name`` for ``side``: ``(n_cycles, n_points)``."""
        try:
            return self.curves[side][name]
        except KeyError:
            raise AnalysisError(f"no normalized channel {name!r} for side {side!r}") from None

    def mean(self, name: str, side: str = "both") -> np.ndarray:
        """Mean over cycles of channel ``name``."""
        return self.cycles_of(name, side).mean(axis=0)

    def sd(self, name: str, side: str = "both") -> np.ndarray:
        """Between-cycle standard deviation (``ddof=1``; zeros for a single cycle)."""
        c = self.cycles_of(name, side)
        return c.std(axis=0, ddof=1) if len(c) > 1 else np.zeros(c.shape[1])

    def to_dict(self, curves: bool = True) -> dict[str, Any]:
        """JSON-ready summary: options, metrics, events, cycles and (optionally) the
        mean and SD curves of the derived channels, pooled over both legs."""
        out: dict[str, Any] = {
            "run": str(self.run.path) if self.run.path is not None else None,
            "options": {
                "transient": self.options.transient,
                "threshold_bw": self.options.threshold,
                "debounce_s": self.options.debounce,
                "n_points": self.options.n_points,
                "max_cycle_deviation": self.options.max_cycle_deviation,
                "grf_lowpass_hz": self.options.grf_lowpass_hz,
                "body_weight_n": self.body_weight,
                "body_mass_kg": self.options.body_mass,
                "body_height_m": self.options.body_height,
            },
            "metrics": self.metrics,
            "events": {
                s: {"heel_strikes": self.events[s].heel_strikes, "toe_offs": self.events[s].toe_offs} for s in SIDES
            },
            "cycles": {s: self.cycles[s] for s in SIDES},
        }
        if curves:
            out["curves"] = {
                name: {"unit": DERIVED_UNITS.get(name, ""), "mean": self.mean(name), "sd": self.sd(name)}
                for name in self.curves["both"]
            }
        return json_safe(out)


def analyze(
    source: Run | StrPath | Mapping[str, Any] | Any,
    options: AnalysisOptions | None = None,
    *,
    energy_model: EnergyModel | None = None,
    **kwargs: Any,
) -> GaitAnalysis:
    """Analyse a walk: gait events, steady-state cycles, normalized curves and metrics.

    Args:
        source: A run folder, :class:`Run`, :class:`~reflexgait.SimResult` or mapping of
            channel arrays (needs ``time``, ``grf_y_l``, ``grf_y_r`` and ``q_x_hip`` or
            ``x_com``; uses the others when present; it carries no model, so give
            ``body_mass`` for another body than the built-in 80 kg).
        options: :class:`AnalysisOptions`; keyword arguments override its fields, e.g.
            ``analyze(run, transient=3.0)``.
        energy_model: Optional function trajectory -> metabolic power [W] per sample for
            the cost of transport; without it the ``metabolic_power`` channel is used if
            present.

    Returns:
        The :class:`GaitAnalysis`. ``metrics`` holds (means over the steady cycles, both
        legs pooled unless noted): ``speed`` [m/s], ``stride_time`` [s],
        ``stride_length`` and ``step_length`` [m], ``cadence`` [steps/min], the model's
        ``body_height`` [m] with ``speed_per_height`` [1/s] and ``stride_length_per_height``,
        ``stance_fraction``, ``double_support_fraction`` (both periods),
        ``first_double_support_fraction``, event timings in % cycle, vertical GRF peaks
        and fore-aft peaks [BW], ``impact_peak_bw``, the cost of transport, per-side
        values under ``per_side`` and left/right ``symmetry``.

    Raises:
        AnalysisError: If required channels are missing, an option is out of range or no
            complete steady-state cycle is found.
    """
    if options is not None and not isinstance(options, AnalysisOptions):
        raise AnalysisError(f"<arguments>: options: must be AnalysisOptions or None (or give the options as keywords), got {short_repr(options)}")
    if energy_model is not None and not callable(energy_model):
        raise AnalysisError(f"<arguments>: energy_model: must be a function of the trajectory or None, got {short_repr(energy_model)}")
    opts = options or AnalysisOptions()
    if kwargs:
        unknown = set(kwargs) - set(AnalysisOptions.__dataclass_fields__)
        if unknown:
            raise TypeError(f"unknown analysis option(s): {', '.join(sorted(unknown))}")
        opts = AnalysisOptions(**{**opts.__dict__, **kwargs})
    opts.validate()
    run = as_run(source)
    t = run.time
    # one body throughout: a mass given, or the one a given weight implies, scales the moments and
    # the cost of transport as the weight scales the ground forces
    g = model_facts(run)["gravity"]
    if opts.body_mass is not None:
        mass = float(opts.body_mass)
    elif opts.body_weight is not None:
        mass = float(opts.body_weight) / g
    else:
        mass = body_mass_of(run)
    bw = float(opts.body_weight) if opts.body_weight is not None else mass * g

    events = {s: detect_events(t, run.channel(f"grf_y_{s}"), opts.threshold * bw, opts.debounce, side=s) for s in SIDES}
    cycles = {
        # the transient counts from the recording's first sample: a walk recorded from t = 0, as
        # every simulated one is, or a recording whose clock started elsewhere
        s: gait_cycles(events[s].heel_strikes, float(t[0]) + opts.transient, float(t[-1]), events[s].toe_offs, opts.max_cycle_deviation)
        for s in SIDES
    }
    if sum(len(c) for c in cycles.values()) == 0:
        n_hs = sum(len(e.heel_strikes) for e in events.values())
        sm = run.summary if isinstance(run.summary, Mapping) else {}
        fell = f"; the walk fell at {float(sm['sim_time']):g} s ({sm.get('fall_reason')})" if sm.get("walked") is False and "sim_time" in sm else ""
        # a debounce longer than the default drops contacts and flights shorter than it: a
        # stance or swing phase lasts a few tenths of a second
        tries = [w for w, on in (("a shorter transient", opts.transient > 0), (f"a shorter debounce ({opts.debounce:g} s drops every contact or flight shorter than that)", opts.debounce > EVENT_DEBOUNCE)) if on]
        raise AnalysisError(
            f"no complete gait cycle after the {opts.transient:g} s transient "
            f"(run of {float(t[-1] - t[0]):g} s with {n_hs} heel strikes{fell}); "
            + ("try " + " or ".join(tries) if tries else "a cycle needs two heel strikes of one foot and the toe-off between them: walk longer")
        )

    # the rate as recorded, to 9 digits: the sample times' rounding puts 1/dt a hair above 1 kHz,
    # and half of it above 500 Hz
    fs = float(f"{1.0 / float(np.median(np.diff(t))):.9g}")
    if opts.grf_lowpass_hz is not None and opts.grf_lowpass_hz >= fs / 2.0:
        raise AnalysisError(f"<options>: grf_lowpass_hz: must be below half the run's recorded {fs:g} Hz, got {opts.grf_lowpass_hz!r}")
    curves: dict[str, dict[str, np.ndarray]] = {}
    derived: dict[str, dict[str, np.ndarray]] = {}
    for s in SIDES:
        derived[s] = derived_channels(run, s, bw, opts.grf_lowpass_hz, mass)
        c: dict[str, np.ndarray] = {}
        for name, arr in {**derived[s], **run.trajectory}.items():
            c[name] = normalize_cycles(t, arr, cycles[s], opts.n_points)
        curves[s] = c
    common = [n for n in derived["l"] if n in derived["r"]]
    curves["both"] = {n: np.concatenate([curves[s][n] for s in SIDES], axis=0) for n in common}

    per_cycle = {s: _per_cycle_measures(run, events, cycles, s, bw) for s in SIDES}
    an = GaitAnalysis(run, opts, bw, events, cycles, curves, per_cycle, {})
    # the muscles' power is the run's model's: the cost of transport is per its mass, unless one
    # is given for the whole analysis (a weight alone rescales the forces and the moments)
    an.metrics = _metrics(an, mass, energy_model, float(opts.body_mass) if opts.body_mass is not None else body_mass_of(run))
    return an


def _x_progress(run: Run) -> np.ndarray:
    for name in ("q_x_hip", "x_com"):
        if run.has(name):
            return run.trajectory[name]
    raise AnalysisError("trajectory has neither q_x_hip nor x_com; cannot measure progression")


def _per_cycle_measures(
    run: Run, events: dict[str, Events], cycles: dict[str, np.ndarray], side: str, bw: float
) -> dict[str, np.ndarray]:
    other = "r" if side == "l" else "l"
    t = run.time
    x = _x_progress(run)
    ipsi, contra = events[side], events[other]
    ci, cc = ipsi.contact_intervals(), contra.contact_intervals()
    rows: dict[str, list[float]] = {k: [] for k in (
        "start", "stride_time", "stride_length", "step_length", "stance_fraction", "foot_off_pct",
        "contra_foot_off_pct", "contra_foot_strike_pct", "double_support_fraction",
        "first_double_support_fraction", "impact_peak_bw", "impact_peak_50hz_bw",
    )}
    g = run.trajectory.get(f"grf_y_{side}")
    # the transient as a force plate reads it: plates and their usual processing pass about
    # 50 Hz, and the raw 1 kHz peak of a stiff contact model has no measured counterpart
    fs = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    g50 = lowpass(g, fs, IMPACT_LOWPASS_HZ) if g is not None and fs > 2 * IMPACT_LOWPASS_HZ else None
    for a, b in cycles[side]:
        T = b - a
        pct = lambda te: 100.0 * (te - a) / T  # noqa: E731
        to = ipsi.toe_offs[(ipsi.toe_offs > a) & (ipsi.toe_offs < b)]
        cto = contra.toe_offs[(contra.toe_offs > a) & (contra.toe_offs < b)]
        chs = contra.heel_strikes[(contra.heel_strikes > a) & (contra.heel_strikes < b)]
        prev_chs = contra.heel_strikes[(contra.heel_strikes < a) & (contra.heel_strikes > a - T)]
        xa, xb = np.interp([a, b], t, x)
        rows["start"].append(a)
        rows["stride_time"].append(T)
        rows["stride_length"].append(xb - xa)
        rows["step_length"].append(xa - float(np.interp(prev_chs[-1], t, x)) if len(prev_chs) else math.nan)
        rows["stance_fraction"].append(_covered(ci, a, b) / T)
        rows["foot_off_pct"].append(pct(to[0]) if len(to) else math.nan)
        rows["contra_foot_off_pct"].append(pct(cto[0]) if len(cto) else math.nan)
        rows["contra_foot_strike_pct"].append(pct(chs[0]) if len(chs) else math.nan)
        rows["double_support_fraction"].append(_overlap(ci, cc, a, b) / T)
        first_end = chs[0] if len(chs) else b
        rows["first_double_support_fraction"].append(_overlap(ci, cc, a, first_end) / T)
        if g is not None:
            sel = (t >= a) & (t <= a + IMPACT_WINDOW)
            rows["impact_peak_bw"].append(float(g[sel].max()) / bw if sel.any() else math.nan)
            rows["impact_peak_50hz_bw"].append(float(g50[sel].max()) / bw if sel.any() and g50 is not None else math.nan)
        else:
            rows["impact_peak_bw"].append(math.nan)
            rows["impact_peak_50hz_bw"].append(math.nan)
    return {k: np.asarray(v, dtype=np.float64) for k, v in rows.items()}


def _nanmean(v: np.ndarray) -> float:
    v = np.asarray(v, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else math.nan


def _nansd(v: np.ndarray) -> float:
    v = np.asarray(v, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.std(ddof=1)) if len(v) > 1 else (0.0 if len(v) == 1 else math.nan)



#: Per-cycle measures summarized as mean and SD.
CYCLE_MEASURES = (
    "stride_time", "stride_length", "step_length", "stance_fraction", "double_support_fraction",
    "first_double_support_fraction", "foot_off_pct", "contra_foot_off_pct", "contra_foot_strike_pct",
    "impact_peak_bw", "impact_peak_50hz_bw",
)


def _add_cycle_means(m: dict[str, Any], per_cycle: dict[str, Any]) -> None:
    """Mean and SD of every per-cycle measure, and the cadence from the mean stride time."""
    for key in CYCLE_MEASURES:
        m[key] = _nanmean(per_cycle[key])
        m[key + "_sd"] = _nansd(per_cycle[key])
    m["cadence"] = 120.0 / m["stride_time"]


def _side_metrics(an: GaitAnalysis, side: str) -> dict[str, Any]:
    pc = an.per_cycle[side]
    m: dict[str, Any] = {"cycles": len(an.cycles[side])}
    if not len(an.cycles[side]):
        return m
    _add_cycle_means(m, pc)
    if an.has("grf_vertical", side):
        fa = an.mean("grf_foreaft", side) if an.has("grf_foreaft", side) else None
        skip = 100.0 * IMPACT_WINDOW / m["stride_time"]
        peaks = grf_peaks(an.mean("grf_vertical", side), fa, m["foot_off_pct"], skip)
        m.update({f"grf_{k}": v for k, v in peaks.items()})
    return m


def _metrics(an: GaitAnalysis, mass: float, energy_model: EnergyModel | None, energy_mass: float | None = None) -> dict[str, Any]:
    run = an.run
    t = run.time
    all_cycles = np.concatenate([an.cycles[s] for s in SIDES if len(an.cycles[s])], axis=0)
    w0, w1 = float(all_cycles[:, 0].min()), float(all_cycles[:, 1].max())
    x = _x_progress(run)
    speed = float((np.interp(w1, t, x) - np.interp(w0, t, x)) / (w1 - w0))

    pooled = {k: np.concatenate([an.per_cycle[s][k] for s in SIDES]) for k in an.per_cycle["l"]}
    per_side = {s: _side_metrics(an, s) for s in SIDES}
    m: dict[str, Any] = {
        "walked": run.summary.get("walked"),
        "sim_time": float(t[-1]),
        "window_start": w0,
        "window_end": w1,
        "cycles": an.n_cycles("both"),
        "speed": speed,
    }
    _add_cycle_means(m, pooled)
    # the people's speed and stride per body height, as Bovi's table gives them: a model of
    # another size than theirs is compared at its own scale
    h = float(an.options.body_height) if an.options.body_height is not None else body_height(model_facts(run))
    m["body_height"] = h
    m["speed_per_height"] = speed / h
    m["stride_length_per_height"] = m["stride_length"] / h
    if an.has("grf_vertical"):
        fa = an.mean("grf_foreaft") if an.has("grf_foreaft") else None
        skip = 100.0 * IMPACT_WINDOW / m["stride_time"]
        peaks = grf_peaks(an.mean("grf_vertical"), fa, m["foot_off_pct"], skip)
        m.update({f"grf_{k}": v for k, v in peaks.items()})

    cot = cost_of_transport(run, (w0, w1), speed, mass if energy_mass is None else energy_mass, energy_model)
    m["cost_of_transport"] = cot["cot"]
    m["cost_of_transport_j_per_kg_m"] = cot["cot_j_per_kg_m"]
    m["cost_of_transport_muscles"] = cot["cot_muscles"]
    m["metabolic_power_w"] = cot["mean_power_w"]
    m["basal_power_w"] = cot["basal_power_w"]
    m["cost_of_transport_note"] = cot["note"]
    m["body_mass_kg"] = mass

    sym: dict[str, Any] = {}
    if per_side["l"].get("cycles") and per_side["r"].get("cycles"):
        for key in ("stride_time", "step_length", "stance_fraction", "grf_first_peak_bw", "grf_second_peak_bw"):
            if key in per_side["l"] and key in per_side["r"]:
                sym[f"{key}_si_pct"] = symmetry_index(per_side["l"][key], per_side["r"][key])
        for name in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion", "grf_vertical"):
            if an.has(name, "l") and an.has(name, "r"):
                sym[f"{name}_r"] = pearson_r(an.mean(name, "l"), an.mean(name, "r"))
                sym[f"{name}_rmse"] = rmse(an.mean(name, "l"), an.mean(name, "r"))
    m["symmetry"] = sym
    m["per_side"] = per_side
    return m


def save_analysis(an: GaitAnalysis, path: StrPath) -> Path:
    """Write :meth:`GaitAnalysis.to_dict` as JSON to ``path`` (atomically)."""
    from reflexgait.io import atomic_write_text

    out = Path(path)
    atomic_write_text(out, json.dumps(an.to_dict(), allow_nan=False) + "\n")
    return out
