"""Gait analysis of a simulated walk: events, cycles, normalized curves and gait metrics.

The input is a run folder written by ``reflexgait simulate --out DIR`` (or a
:class:`~reflexgait.SimResult`, or a plain mapping of channel arrays). The analysis

1. detects ground contact per leg from the vertical ground reaction force
   (``grf_y > threshold``, default 1 % body weight), debounced so that a contact or a
   flight shorter than ``debounce`` (default 20 ms) is ignored; heel strike and toe off
   are the threshold crossings, interpolated linearly between samples;
2. keeps the steady-state gait cycles, heel strike to heel strike of the same leg,
   starting after an initial transient (default 5 s);
3. normalizes every channel to 0-100 % of the gait cycle (101 points) and takes the mean
   and SD over cycles;
4. computes speed, step and stride length, cadence, stance and double-support fractions,
   vertical GRF peaks, cost of transport (when a metabolic power is available) and
   left/right symmetry.

Angle convention (see :func:`clinical_angles`): the model records interior joint angles;
the analysis reports clinical angles, hip and knee flexion positive and ankle
dorsiflexion positive, in degrees::

    hip_flexion        = 180 deg - phi_hip
    knee_flexion       = 180 deg - phi_knee
    ankle_dorsiflexion =  90 deg - phi_ankle

Example:
    >>> import reflexgait
    >>> from reflexgait.analysis import analyze
    >>> a = analyze(reflexgait.simulate(duration=8.0), transient=3.0)
    >>> a.mean("knee_flexion").shape
    (101,)
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reflexgait import _core
from reflexgait.io import json_safe

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "AnalysisError",
    "AnalysisOptions",
    "Events",
    "GaitAnalysis",
    "Run",
    "analyze",
    "basal_rate_of",
    "body_mass_of",
    "model_facts",
    "clinical_angles",
    "cost_of_transport",
    "debounce",
    "derived_channels",
    "detect_events",
    "gait_cycles",
    "ground_height",
    "interior_angles",
    "load_run",
    "lowpass",
    "normalize_cycles",
    "pearson_r",
    "rmse",
    "fraction_within",
    "grf_peaks",
    "save_analysis",
    "symmetry_index",
    "GRAVITY",
    "BASAL_RATE",
    "BODY_MASS",
    "MUSCLES",
    "SIDES",
    "N_POINTS",
]

StrPath = str | os.PathLike[str]

_BUILTIN: dict[str, float] = dict(_core.model_facts(None))
#: Gravitational acceleration of the built-in model [m/s^2], from the core (a run's own model:
#: :func:`model_facts`).
GRAVITY = _BUILTIN["gravity"]
#: Total body mass of the built-in model [kg], from the core.
BODY_MASS = _BUILTIN["total_mass"]
#: Whole-body basal metabolic rate of the built-in model [W/kg], from the core; added to the
#: muscles' metabolic power in the cost of transport.
BASAL_RATE = _BUILTIN["basal_rate"]
#: The seven muscles of each leg, in the trajectory's order.
MUSCLES: tuple[str, ...] = ("sol", "ta", "gas", "vas", "ham", "glu", "hfl")
#: Leg suffixes of the trajectory channels.
SIDES: tuple[str, ...] = ("l", "r")
#: Samples per normalized gait cycle (0, 1, ..., 100 %).
N_POINTS = 101

#: The heel-strike impact window [s]: ``impact_peak_bw`` is the largest raw vertical GRF in
#: it, and the first GRF peak is searched after it.
IMPACT_WINDOW = 0.05
#: Low-pass cutoff of ``impact_peak_50hz_bw``, the transient as a force plate reads it [Hz].
IMPACT_LOWPASS_HZ = 50.0

#: Side-neutral channels derived for each leg (see :func:`derived_channels`): name -> unit.
DERIVED_UNITS: dict[str, str] = {
    "hip_flexion": "deg",
    "knee_flexion": "deg",
    "ankle_dorsiflexion": "deg",
    "grf_vertical": "BW",
    "grf_foreaft": "BW",
    "trunk_pitch": "deg",
    "tau_hip": "N m",
    "tau_knee": "N m",
    "tau_ankle": "N m",
    **{f"stim_{m}": "" for m in MUSCLES},
    **{f"act_{m}": "" for m in MUSCLES},
    **{f"force_{m}": "N" for m in MUSCLES},
    **{f"lce_{m}": "m" for m in MUSCLES},
}

#: File names inside a run folder.
SUMMARY_FILE = "summary.json"
TRAJECTORY_NPZ = "trajectory.npz"
TRAJECTORY_CSV = "trajectory.csv"
CONFIG_FILE = "config.resolved.toml"
ANALYSIS_FILE = "analysis.json"


class AnalysisError(ValueError):
    """The run cannot be analysed (missing channels, no steady gait cycles, bad options)."""


# --- run folders


@dataclass
class Run:
    """A simulated walk as stored in a run folder.

    Attributes:
        trajectory: Channel name -> 1-D float64 array (``time`` first).
        summary: The ``summary.json`` content (empty if absent).
        config: The parsed ``config.resolved.toml`` (empty if absent).
        path: The run folder, or None for an in-memory run.
    """

    trajectory: dict[str, np.ndarray]
    summary: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    #: the text of ``config.resolved.toml`` ("" if absent), which the core reads the model from
    config_text: str = ""

    @property
    def time(self) -> np.ndarray:
        """Sample times [s]."""
        return self.channel("time")

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        t = self.time
        return float(t[-1]) if len(t) else 0.0

    def channel(self, name: str) -> np.ndarray:
        """The channel ``name``; raises :class:`AnalysisError` if the trajectory lacks it."""
        try:
            return self.trajectory[name]
        except KeyError:
            where = f" in {self.path}" if self.path is not None else ""
            raise AnalysisError(f"trajectory{where} has no channel {name!r}") from None

    def has(self, name: str) -> bool:
        """Whether the trajectory holds channel ``name``."""
        return name in self.trajectory

    @property
    def terrain_points(self) -> np.ndarray:
        """Ground profile ``[[x, y], ...]`` [m] from ``[terrain] points``; flat y = 0 if absent."""
        terrain = self.config.get("terrain", {})
        pts = terrain.get("points") if isinstance(terrain, Mapping) else None
        if not pts:
            return np.zeros((1, 2))
        try:
            arr = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        except (TypeError, ValueError):
            raise AnalysisError(f"{CONFIG_FILE}: [terrain] points must be a list of [x, y] pairs") from None
        if not np.all(np.isfinite(arr)) or np.any(np.diff(arr[:, 0]) <= 0):
            raise AnalysisError(f"{CONFIG_FILE}: [terrain] points must be finite with x increasing strictly")
        return arr


def load_run(path: StrPath) -> Run:
    """Read a run folder written by ``reflexgait simulate --out DIR``.

    Reads ``trajectory.npz`` (or, if absent, ``trajectory.csv``), and ``summary.json``
    and ``config.resolved.toml`` when present.

    Raises:
        FileNotFoundError: If the folder or its trajectory does not exist.
        NotADirectoryError: If ``path`` is not a directory.
        AnalysisError: If a file cannot be parsed.
    """
    run_dir = Path(path)
    if not run_dir.exists():
        raise FileNotFoundError(f"run folder not found: {run_dir}")
    if not run_dir.is_dir():
        raise NotADirectoryError(f"run folder is not a directory: {run_dir}")

    npz, csv = run_dir / TRAJECTORY_NPZ, run_dir / TRAJECTORY_CSV
    if npz.is_file():
        try:
            with np.load(npz, allow_pickle=False) as data:
                traj = {k: np.ascontiguousarray(data[k], dtype=np.float64).reshape(-1) for k in data.files}
        except Exception as exc:  # zipfile.BadZipFile, OSError, ValueError, ...
            raise AnalysisError(f"cannot read {npz}: {exc}") from None
    elif csv.is_file():
        traj = _read_trajectory_csv(csv)
    else:
        raise FileNotFoundError(f"not a run folder (no {TRAJECTORY_NPZ} or {TRAJECTORY_CSV}): {run_dir}")

    summary: dict[str, Any] = {}
    if (run_dir / SUMMARY_FILE).is_file():
        try:
            summary = json.loads((run_dir / SUMMARY_FILE).read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise AnalysisError(f"cannot read {run_dir / SUMMARY_FILE}: {exc}") from None
    config: dict[str, Any] = {}
    text = ""
    if (run_dir / CONFIG_FILE).is_file():
        try:
            text = (run_dir / CONFIG_FILE).read_text(encoding="utf-8")
            config = tomllib.loads(text)
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise AnalysisError(f"cannot read {run_dir / CONFIG_FILE}: {exc}") from None
    run = Run(traj, summary if isinstance(summary, dict) else {}, config, run_dir, text)
    _check_trajectory(run)
    return run


def as_run(source: Run | StrPath | Mapping[str, Any] | Any) -> Run:
    """Coerce a :class:`Run`, a run folder path, a :class:`~reflexgait.SimResult` or a
    mapping of channel arrays into a :class:`Run`."""
    if isinstance(source, Run):
        return source
    if isinstance(source, (str, os.PathLike)):
        return load_run(source)
    if hasattr(source, "trajectory") and hasattr(source, "summary"):  # SimResult
        if source.trajectory is None:
            raise AnalysisError("the result has no trajectory (simulated with record=False)")
        config: dict[str, Any] = {}
        text = getattr(source, "config", "") or ""
        if text:
            try:
                config = tomllib.loads(text)
            except tomllib.TOMLDecodeError:
                config = {}
        run = Run(dict(source.trajectory), dict(source.summary), config, None, text if config else "")
    elif isinstance(source, Mapping):
        run = Run({str(k): np.asarray(v, dtype=np.float64).reshape(-1) for k, v in source.items()})
    else:
        raise TypeError(f"cannot analyse a {type(source).__name__}; pass a run folder, SimResult or mapping")
    _check_trajectory(run)
    return run


def _read_trajectory_csv(path: Path) -> dict[str, np.ndarray]:
    try:
        with open(path, encoding="utf-8") as f:
            header = f.readline().strip().split(",")
            table = np.loadtxt(f, delimiter=",", ndmin=2)
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        raise AnalysisError(f"cannot read {path}: {exc}") from None
    if table.shape[1] != len(header):
        raise AnalysisError(f"cannot read {path}: {len(header)} header names but {table.shape[1]} columns")
    return {name: np.ascontiguousarray(table[:, j]) for j, name in enumerate(header)}


def _check_trajectory(run: Run) -> None:
    t = run.time
    if t.ndim != 1 or len(t) < 2:
        raise AnalysisError("trajectory must hold at least two samples")
    for name, arr in run.trajectory.items():
        if arr.shape != t.shape:
            raise AnalysisError(f"channel {name!r} has {arr.size} samples, time has {t.size}")
    if not np.all(np.diff(t) > 0):
        raise AnalysisError("trajectory time must increase strictly")


def ground_height(points: np.ndarray | Sequence[Sequence[float]], x: np.ndarray | float) -> np.ndarray:
    """Height of the ground profile at ``x``: piecewise linear through ``points``
    (``[[x, y], ...]``, x increasing), constant beyond the first and last point."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return np.interp(np.asarray(x, dtype=np.float64), pts[:, 0], pts[:, 1])


def model_facts(run: Run | None = None) -> dict[str, float]:
    """The body's constants (``gravity``, ``total_mass``, ``body_weight``, ``basal_rate``,
    ``hat_length``, ``thigh_length``, ``shank_length``, ``foot_length``, ``ankle_from_ball``,
    ``dt``), as the core has them: of the model the run's ``config.resolved.toml`` embeds, or of
    the built-in model for a run that has no configuration (channel arrays in memory).

    Raises:
        AnalysisError: If the run's configuration does not embed its model (a run folder written
            before configurations held every value), or is damaged.
    """
    if run is None or not run.config_text:
        return dict(_BUILTIN)
    cached = getattr(run, "_facts", None)
    if cached is not None:
        return dict(cached)
    where = f"{run.path / CONFIG_FILE}" if run.path is not None else CONFIG_FILE
    if "model" not in run.config:
        raise AnalysisError(f"{where}: has no [model] tables (written by an older reflexgait); simulate the run again")
    try:
        facts = dict(_core.model_facts(run.config_text))
    except _core.ConfigError as exc:
        raise AnalysisError(f"{where}: {exc}") from None
    object.__setattr__(run, "_facts", facts)
    return dict(facts)


def body_mass_of(run: Run) -> float:
    """Total body mass [kg] of the run's model (:func:`model_facts`)."""
    return model_facts(run)["total_mass"]


# --- angles


def interior_angles(
    psi_hat: np.ndarray | float,
    psi_thigh: np.ndarray | float,
    psi_shank: np.ndarray | float,
    psi_foot: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interior joint angles ``(phi_ankle, phi_knee, phi_hip)`` [rad] of one leg from the
    absolute counter-clockwise segment angles (``q_psi_*``, zero when standing upright
    with the foot flat).

    ``phi_hip = pi - (psi_thigh - psi_hat)``, ``phi_knee = pi - (psi_thigh - psi_shank)``,
    ``phi_ankle = pi/2 - (psi_foot - psi_shank)``: these reproduce the ``phi_*`` channels
    of the core.
    """
    h, th, sh, ft = (np.asarray(v, dtype=np.float64) for v in (psi_hat, psi_thigh, psi_shank, psi_foot))
    return (np.pi / 2 - (ft - sh), np.pi - (th - sh), np.pi - (th - h))


#: Clinical angle = offset [deg] - model interior angle [deg], per clinical name: the one table
#: behind :func:`clinical_angles` and the web viewer's plots (served as humandata.json).
CLINICAL_OFFSETS_DEG: dict[str, tuple[str, float]] = {
    "ankle_dorsiflexion": ("phi_ankle", 90.0),
    "knee_flexion": ("phi_knee", 180.0),
    "hip_flexion": ("phi_hip", 180.0),
}


def clinical_angles(
    phi_ankle: np.ndarray | float,
    phi_knee: np.ndarray | float,
    phi_hip: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clinical angles ``(ankle_dorsiflexion, knee_flexion, hip_flexion)`` [deg] from the
    model's interior joint angles [rad].

    Model (interior, increasing = extension/plantarflexion): ankle 90 deg = shank
    perpendicular to the foot, knee 180 deg = straight, hip 180 deg = thigh in line with
    the trunk. Clinical (flexion/dorsiflexion positive, 0 in upright standing)::

        ankle_dorsiflexion = 90 - phi_ankle     knee_flexion = 180 - phi_knee
        hip_flexion        = 180 - phi_hip      (all in degrees)

    The model's trunk (HAT) plays the pelvis, so hip flexion is the thigh's angle
    relative to the trunk.
    """
    off = CLINICAL_OFFSETS_DEG
    return tuple(  # type: ignore[return-value]
        off[name][1] - np.degrees(np.asarray(v, dtype=np.float64))
        for name, v in (("ankle_dorsiflexion", phi_ankle), ("knee_flexion", phi_knee), ("hip_flexion", phi_hip))
    )


def derived_channels(run: Run, side: str, body_weight: float, grf_lowpass_hz: float | None = None) -> dict[str, np.ndarray]:
    """Side-neutral channels of leg ``side`` (``"l"`` or ``"r"``), see :data:`DERIVED_UNITS`.

    Joint angles in clinical degrees (:func:`clinical_angles`), ground reaction force of
    that foot in body weights (fore-aft positive forward, i.e. braking negative), trunk
    pitch [deg, forward lean positive], joint torques, and each muscle's stimulation,
    activation, force and fiber length. Channels the trajectory lacks are skipped.
    """
    if side not in SIDES:
        raise AnalysisError(f"side must be one of {', '.join(SIDES)}, got {side!r}")
    tr = run.trajectory
    out: dict[str, np.ndarray] = {}
    if all(f"phi_{j}_{side}" in tr for j in ("ankle", "knee", "hip")):
        a, k, h = clinical_angles(tr[f"phi_ankle_{side}"], tr[f"phi_knee_{side}"], tr[f"phi_hip_{side}"])
        out["hip_flexion"], out["knee_flexion"], out["ankle_dorsiflexion"] = h, k, a
    fs = 1.0 / float(np.median(np.diff(run.time)))
    for axis, name in (("y", "grf_vertical"), ("x", "grf_foreaft")):
        key = f"grf_{axis}_{side}"
        if key in tr:
            g = tr[key] / body_weight
            if grf_lowpass_hz is not None:
                g = lowpass(g, fs, grf_lowpass_hz)
            out[name] = g
    if "theta_trunk" in tr:
        out["trunk_pitch"] = np.degrees(tr["theta_trunk"])
    for j in ("hip", "knee", "ankle"):
        if f"tau_{j}_{side}" in tr:
            out[f"tau_{j}"] = tr[f"tau_{j}_{side}"]
    for kind in ("stim", "act", "force", "lce"):
        for m in MUSCLES:
            key = f"{kind}_{m}_{side}"
            if key in tr:
                out[f"{kind}_{m}"] = tr[key]
    return out


# --- signal helpers


def lowpass(x: np.ndarray, fs: float, cutoff: float) -> np.ndarray:
    """Zero-lag low-pass filter: a 2nd-order Butterworth run forward and backward
    (4th order overall, -3 dB at ``cutoff`` Hz at sampling rate ``fs`` Hz), the usual
    filtering of force-plate and marker data (scipy.signal ``butter`` and ``sosfiltfilt``).
    The ends are padded by odd reflection over 3 cutoff periods."""
    from scipy import signal

    x = np.asarray(x, dtype=np.float64)
    if not (math.isfinite(cutoff) and 0.0 < cutoff < fs / 2):
        raise AnalysisError(f"low-pass cutoff must lie in (0, {fs / 2:g}) Hz, got {cutoff!r}")
    if len(x) < 3:
        return x.copy()
    # Winter's correction: a forward-backward pair attenuates twice, so each pass of order n = 2
    # gets the cutoff at which the pair, not the single filter, is -3 dB at `cutoff`:
    # (2^(1/2) - 1)^(1/(2n)). (Until this used the n = 1 factor, and the pair was -1.4 dB there.)
    c = (math.sqrt(2.0) - 1.0) ** 0.25
    wn = fs / math.pi * math.atan(math.tan(math.pi * cutoff / fs) / c)
    sos = signal.butter(2, wn, btype="low", output="sos", fs=fs)
    pad = min(len(x) - 1, max(3, int(3 * fs / cutoff)))
    return signal.sosfiltfilt(sos, x, padtype="odd", padlen=pad)


def debounce(mask: np.ndarray, min_samples: int) -> np.ndarray:
    """Debounce a boolean signal: a change of state is accepted only if the new state
    lasts at least ``min_samples`` samples; shorter runs take the preceding state.
    The first run is always kept. A short run at the very end is not accepted either.
    """
    mask = np.asarray(mask, dtype=bool)
    out = mask.copy()
    if len(mask) == 0 or min_samples <= 1:
        return out
    edges = np.flatnonzero(mask[1:] != mask[:-1]) + 1
    starts = np.concatenate(([0], edges))
    ends = np.concatenate((edges, [len(mask)]))
    state = bool(mask[0])
    for s, e in zip(starts[1:].tolist(), ends[1:].tolist()):
        value = bool(mask[s])
        if value == state:
            continue
        if e - s >= min_samples:
            state = value
        else:
            out[s:e] = state
    return out


@dataclass(frozen=True)
class Events:
    """Gait events of one leg.

    Attributes:
        side: ``"l"`` or ``"r"``.
        heel_strikes: Times [s] at which the debounced contact begins (initial contact).
        toe_offs: Times [s] at which it ends (foot off).
        contact: The debounced contact flag per sample.
        t_start: Time of the first sample [s].
        t_end: Time of the last sample [s].
    """

    side: str
    heel_strikes: np.ndarray
    toe_offs: np.ndarray
    contact: np.ndarray
    t_start: float
    t_end: float

    def contact_intervals(self) -> list[tuple[float, float]]:
        """Contact periods ``(begin, end)`` [s]; one open at either end of the record is cut there."""
        events = sorted([(t, 1) for t in self.heel_strikes.tolist()] + [(t, 0) for t in self.toe_offs.tolist()])
        out: list[tuple[float, float]] = []
        begin = self.t_start if (len(self.contact) and self.contact[0]) else None
        for t, is_strike in events:
            if is_strike:
                begin = t
            elif begin is not None:
                out.append((begin, t))
                begin = None
        if begin is not None:
            out.append((begin, self.t_end))
        return out


def detect_events(
    time: np.ndarray,
    grf_y: np.ndarray,
    threshold: float,
    debounce_s: float = 0.02,
    side: str = "l",
) -> Events:
    """Heel strikes and toe offs from the vertical GRF of one foot.

    Contact is ``grf_y > threshold`` [N], debounced (:func:`debounce`) over ``debounce_s``
    seconds. An event's time is the threshold crossing, interpolated linearly between the
    two samples around it. Contact at the first sample is not an event.
    """
    t = np.asarray(time, dtype=np.float64)
    g = np.asarray(grf_y, dtype=np.float64)
    if t.shape != g.shape or t.ndim != 1:
        raise AnalysisError("time and grf_y must be 1-D arrays of the same length")
    if not math.isfinite(threshold):
        raise AnalysisError(f"contact threshold must be finite, got {threshold!r}")
    if not (math.isfinite(debounce_s) and debounce_s >= 0.0):
        raise AnalysisError(f"debounce must be a finite number >= 0 [s], got {debounce_s!r}")
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    contact = debounce(g > threshold, int(round(debounce_s / dt)))
    i_on = np.flatnonzero(~contact[:-1] & contact[1:]) + 1
    i_off = np.flatnonzero(contact[:-1] & ~contact[1:]) + 1
    return Events(
        side=side,
        heel_strikes=_crossing_times(t, g, i_on, threshold),
        toe_offs=_crossing_times(t, g, i_off, threshold),
        contact=contact,
        t_start=float(t[0]),
        t_end=float(t[-1]),
    )


def _crossing_times(t: np.ndarray, g: np.ndarray, idx: np.ndarray, threshold: float) -> np.ndarray:
    """Times where ``g`` crosses ``threshold`` between samples ``idx - 1`` and ``idx``."""
    if len(idx) == 0:
        return np.zeros(0)
    g0, g1 = g[idx - 1], g[idx]
    t0, t1 = t[idx - 1], t[idx]
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(g1 != g0, (threshold - g0) / (g1 - g0), 1.0)
    # a debounced transition may sit where the raw signal does not cross: use the sample
    frac = np.where((frac >= 0.0) & (frac <= 1.0), frac, 1.0)
    return t0 + frac * (t1 - t0)


def gait_cycles(
    heel_strikes: np.ndarray,
    start: float = 0.0,
    end: float = math.inf,
    toe_offs: np.ndarray | None = None,
    max_deviation: float | None = 0.5,
) -> np.ndarray:
    """Gait cycles ``(n, 2)`` as ``[heel strike, next heel strike]`` times of one leg.

    Keeps cycles that begin at or after ``start`` and end at or before ``end``; with
    ``toe_offs``, only cycles holding a toe off; with ``max_deviation``, only cycles whose
    duration lies within ``(1 +- max_deviation)`` times the median duration.
    """
    hs = np.asarray(heel_strikes, dtype=np.float64)
    cyc = np.column_stack([hs[:-1], hs[1:]]) if len(hs) >= 2 else np.zeros((0, 2))
    cyc = cyc[(cyc[:, 0] >= start) & (cyc[:, 1] <= end)]
    if toe_offs is not None and len(cyc):
        to = np.asarray(toe_offs, dtype=np.float64)
        has = np.array([np.any((to > a) & (to < b)) for a, b in cyc], dtype=bool)
        cyc = cyc[has]
    if max_deviation is not None and len(cyc):
        d = cyc[:, 1] - cyc[:, 0]
        med = float(np.median(d))
        cyc = cyc[np.abs(d - med) <= max_deviation * med]
    return cyc


def normalize_cycles(time: np.ndarray, signal: np.ndarray, cycles: np.ndarray, n_points: int = N_POINTS) -> np.ndarray:
    """Resample ``signal`` onto each cycle: ``(n_cycles, n_points)``.

    Point ``k`` of cycle ``[a, b]`` is the signal at ``a + k / (n_points - 1) * (b - a)``,
    linearly interpolated between samples, so point 0 is the heel strike and the last
    point the next heel strike.
    """
    cycles = np.asarray(cycles, dtype=np.float64).reshape(-1, 2)
    frac = np.linspace(0.0, 1.0, n_points)
    query = cycles[:, :1] + frac[None, :] * (cycles[:, 1:2] - cycles[:, :1])
    return np.interp(query.ravel(), time, signal).reshape(len(cycles), n_points)


def pearson_r(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation coefficient of two curves; NaN if either is constant."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    da, db = a - a.mean(), b - b.mean()
    den = math.sqrt(float(np.dot(da, da)) * float(np.dot(db, db)))
    return float(np.dot(da, db) / den) if den > 0.0 else math.nan


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    """Root mean square difference of two curves."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return float(np.sqrt(np.mean(d * d)))


def fraction_within(curve: np.ndarray, mean: np.ndarray, sd: np.ndarray) -> float:
    """Fraction of points where ``curve`` lies inside ``mean +- sd`` (inclusive)."""
    c, m, s = (np.asarray(v, dtype=np.float64) for v in (curve, mean, sd))
    return float(np.mean(np.abs(c - m) <= np.abs(s)))


def symmetry_index(left: float, right: float) -> float:
    """Symmetry index [%]: ``100 * |L - R| / (0.5 * |L + R|)``; 0 is perfect symmetry."""
    den = 0.5 * abs(left + right)
    if not (math.isfinite(left) and math.isfinite(right)) or den == 0.0:
        return math.nan
    return 100.0 * abs(left - right) / den


def _overlap(
    intervals_a: Iterable[tuple[float, float]], intervals_b: Iterable[tuple[float, float]], lo: float, hi: float
) -> float:
    """Total time inside [lo, hi] covered by both interval lists."""
    a = [(max(s, lo), min(e, hi)) for s, e in intervals_a if e > lo and s < hi]
    b = [(max(s, lo), min(e, hi)) for s, e in intervals_b if e > lo and s < hi]
    return sum(max(0.0, min(e1, e2) - max(s1, s2)) for s1, e1 in a for s2, e2 in b)


def _covered(intervals: Iterable[tuple[float, float]], lo: float, hi: float) -> float:
    return sum(max(0.0, min(e, hi) - max(s, lo)) for s, e in intervals)


# --- cost of transport

_trapezoid = getattr(np, "trapezoid", None) or getattr(np, "trapz")

#: An energy model: trajectory channels -> metabolic power [W] per sample.
EnergyModel = Callable[[Mapping[str, np.ndarray]], np.ndarray]


def basal_rate_of(run: Run) -> float:
    """Whole-body basal metabolic rate [W/kg] of the run's model (:func:`model_facts`)."""
    return model_facts(run)["basal_rate"]


def cost_of_transport(
    run: Run,
    window: tuple[float, float],
    speed: float,
    mass: float,
    energy_model: EnergyModel | None = None,
    channel: str = "metabolic_power",
    basal_rate: float | None = None,
) -> dict[str, Any]:
    """Metabolic cost of transport over ``window`` (the steady cycles).

    The muscles' metabolic power [W] comes from ``energy_model(trajectory)`` if given,
    else from the trajectory channel ``channel`` (written by the core's energy model).
    Without either, every value is None and ``note`` says why. As in the core's summary,
    the cost includes the basal rate ``basal_rate`` [W/kg] (default: the model's)::

        cot = (mean muscle power + basal_rate * mass) / (mass * g * speed)

    Returns:
        ``cot`` (dimensionless), ``cot_j_per_kg_m`` (= cot * g), ``cot_muscles`` (muscle
        power only, dimensionless), ``mean_power_w`` (muscles), ``basal_power_w``,
        ``source`` and ``note``.
    """
    t = run.time
    none = {"cot": None, "cot_j_per_kg_m": None, "cot_muscles": None, "mean_power_w": None, "basal_power_w": None}
    if energy_model is not None:
        power = np.asarray(energy_model(run.trajectory), dtype=np.float64).reshape(-1)
        source = getattr(energy_model, "__name__", "energy model")
        if power.shape != t.shape:
            raise AnalysisError(f"energy model returned {power.size} samples, trajectory has {t.size}")
    elif run.has(channel):
        power, source = run.trajectory[channel], f"channel {channel}"
    else:
        return {**none, "source": None,
                "note": f"no {channel!r} channel in the trajectory (run simulated without the energy model)"}
    sel = (t >= window[0]) & (t <= window[1])
    if sel.sum() < 2 or not (speed > 0.0):
        return {**none, "source": source, "note": "no forward progression in the analysis window"}
    rate = basal_rate_of(run) if basal_rate is None else float(basal_rate)
    mean_power = float(_trapezoid(power[sel], t[sel]) / (t[sel][-1] - t[sel][0]))
    basal = rate * mass
    g = model_facts(run)["gravity"]
    cot = (mean_power + basal) / (mass * g * speed)
    return {
        "cot": cot,
        "cot_j_per_kg_m": cot * g,
        "cot_muscles": mean_power / (mass * g * speed),
        "mean_power_w": mean_power,
        "basal_power_w": basal,
        "source": source,
        "note": None,
    }


# --- the analysis


@dataclass(frozen=True)
class AnalysisOptions:
    """Options of :func:`analyze`.

    Attributes:
        transient: Initial time [s] to skip; cycles must start at or after it.
        threshold: Contact threshold on the vertical GRF, as a fraction of body weight.
        debounce: Minimum duration [s] of a contact or flight for it to count.
        n_points: Samples per normalized cycle.
        max_cycle_deviation: Drop cycles whose duration differs from the median by more
            than this fraction (None keeps all).
        grf_lowpass_hz: Low-pass cutoff [Hz] applied to the GRF before normalization
            (:func:`lowpass`); None uses the raw force as recorded (1 kHz by default).
        body_weight: Body weight [N]; None for the model's mass times gravity.
    """

    transient: float = 5.0
    threshold: float = 0.01
    debounce: float = 0.02
    n_points: int = N_POINTS
    max_cycle_deviation: float | None = 0.5
    grf_lowpass_hz: float | None = None
    body_weight: float | None = None

    def validate(self) -> None:
        """Raise :class:`AnalysisError` for out-of-range values."""
        if not (math.isfinite(self.transient) and self.transient >= 0.0):
            raise AnalysisError(f"transient must be a finite number >= 0 [s], got {self.transient!r}")
        if not (math.isfinite(self.threshold) and 0.0 < self.threshold < 1.0):
            raise AnalysisError(f"contact threshold must lie in (0, 1) body weights, got {self.threshold!r}")
        if not (math.isfinite(self.debounce) and 0.0 <= self.debounce <= 1.0):
            raise AnalysisError(f"debounce must lie in [0, 1] s, got {self.debounce!r}")
        if int(self.n_points) < 3:
            raise AnalysisError(f"n_points must be >= 3, got {self.n_points!r}")
        if self.body_weight is not None and not (math.isfinite(self.body_weight) and self.body_weight > 0):
            raise AnalysisError(f"body weight must be a finite number > 0 [N], got {self.body_weight!r}")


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
            channel arrays (needs ``time``, ``grf_y_l``, ``grf_y_r``; uses the others
            when present).
        options: :class:`AnalysisOptions`; keyword arguments override its fields, e.g.
            ``analyze(run, transient=3.0)``.
        energy_model: Optional function trajectory -> metabolic power [W] per sample for
            the cost of transport; without it the ``metabolic_power`` channel is used if
            present.

    Returns:
        The :class:`GaitAnalysis`. ``metrics`` holds (means over the steady cycles, both
        legs pooled unless noted): ``speed`` [m/s], ``stride_time`` [s],
        ``stride_length`` and ``step_length`` [m], ``cadence`` [steps/min],
        ``stance_fraction``, ``double_support_fraction`` (both periods),
        ``first_double_support_fraction``, event timings in % cycle, vertical GRF peaks
        and fore-aft peaks [BW], ``impact_peak_bw``, the cost of transport, per-side
        values under ``per_side`` and left/right ``symmetry``.

    Raises:
        AnalysisError: If required channels are missing, an option is out of range or no
            complete steady-state cycle is found.
    """
    opts = options or AnalysisOptions()
    if kwargs:
        unknown = set(kwargs) - set(AnalysisOptions.__dataclass_fields__)
        if unknown:
            raise TypeError(f"unknown analysis option(s): {', '.join(sorted(unknown))}")
        opts = AnalysisOptions(**{**opts.__dict__, **kwargs})
    opts.validate()
    run = as_run(source)
    t = run.time
    mass = body_mass_of(run)
    bw = float(opts.body_weight) if opts.body_weight is not None else mass * model_facts(run)["gravity"]

    events = {s: detect_events(t, run.channel(f"grf_y_{s}"), opts.threshold * bw, opts.debounce, side=s) for s in SIDES}
    cycles = {
        s: gait_cycles(events[s].heel_strikes, opts.transient, float(t[-1]), events[s].toe_offs, opts.max_cycle_deviation)
        for s in SIDES
    }
    if sum(len(c) for c in cycles.values()) == 0:
        n_hs = sum(len(e.heel_strikes) for e in events.values())
        raise AnalysisError(
            f"no complete gait cycle after the {opts.transient:g} s transient "
            f"(run of {float(t[-1]):g} s with {n_hs} heel strikes); try a shorter transient"
        )

    curves: dict[str, dict[str, np.ndarray]] = {}
    derived: dict[str, dict[str, np.ndarray]] = {}
    for s in SIDES:
        derived[s] = derived_channels(run, s, bw, opts.grf_lowpass_hz)
        c: dict[str, np.ndarray] = {}
        for name, arr in {**derived[s], **run.trajectory}.items():
            c[name] = normalize_cycles(t, arr, cycles[s], opts.n_points)
        curves[s] = c
    common = [n for n in derived["l"] if n in derived["r"]]
    curves["both"] = {n: np.concatenate([curves[s][n] for s in SIDES], axis=0) for n in common}

    per_cycle = {s: _per_cycle_measures(run, events, cycles, s, bw) for s in SIDES}
    an = GaitAnalysis(run, opts, bw, events, cycles, curves, per_cycle, {})
    an.metrics = _metrics(an, mass, energy_model)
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


def grf_peaks(
    vertical: np.ndarray, foreaft: np.ndarray | None, foot_off_pct: float, skip_pct: float = 0.0
) -> dict[str, float]:
    """Peaks of a normalized GRF curve (``n`` points over 0..100 %).

    First peak: the maximum of the vertical force in the first half of stance, searched
    from ``skip_pct`` on (to step over the heel-strike impact); second peak: the maximum
    in the second half; mid-stance minimum: the minimum between them. Braking and
    propulsion: the minimum and maximum of the fore-aft force in stance.
    """
    n = len(vertical)
    if not math.isfinite(foot_off_pct):
        foot_off_pct = 100.0
    k_off = max(2, min(n - 1, int(round(foot_off_pct / 100.0 * (n - 1)))))
    k_mid = max(1, k_off // 2)
    k0 = min(k_mid, max(0, int(math.ceil(skip_pct / 100.0 * (n - 1)))))
    i1 = k0 + int(np.argmax(vertical[k0 : k_mid + 1]))
    i2 = k_mid + int(np.argmax(vertical[k_mid : k_off + 1]))
    out = {
        "first_peak_bw": float(vertical[i1]),
        "first_peak_pct": 100.0 * i1 / (n - 1),
        "second_peak_bw": float(vertical[i2]),
        "second_peak_pct": 100.0 * i2 / (n - 1),
        "midstance_min_bw": float(vertical[i1 : i2 + 1].min()),
    }
    if foreaft is not None:
        out["braking_peak_bw"] = float(foreaft[: k_off + 1].min())
        out["propulsion_peak_bw"] = float(foreaft[: k_off + 1].max())
    return out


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


def _metrics(an: GaitAnalysis, mass: float, energy_model: EnergyModel | None) -> dict[str, Any]:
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
    if an.has("grf_vertical"):
        fa = an.mean("grf_foreaft") if an.has("grf_foreaft") else None
        skip = 100.0 * IMPACT_WINDOW / m["stride_time"]
        peaks = grf_peaks(an.mean("grf_vertical"), fa, m["foot_off_pct"], skip)
        m.update({f"grf_{k}": v for k, v in peaks.items()})

    cot = cost_of_transport(run, (w0, w1), speed, mass, energy_model)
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
