"""A simulated walk as the analysis reads it: the run folder, its trajectory and the body's constants.

:func:`load_run` reads a folder written by ``reflexgait simulate --out DIR``; :func:`as_run`
also takes a :class:`~reflexgait.SimResult` or a mapping of channel arrays. Both check the
trajectory (every channel as long as ``time``, time increasing strictly). The body's constants
come from the core (:func:`model_facts`), not from copies.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reflexgait import _core
from reflexgait._toml import tomllib
from reflexgait.io import is_real, short_repr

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
#: The seven muscles of each leg, in the trajectory's order (the core's).
MUSCLES: tuple[str, ...] = tuple(_core.muscle_names())
#: Leg suffixes of the trajectory channels (the core's).
SIDES: tuple[str, ...] = tuple(_core.side_names())

#: File names inside a run folder.
SUMMARY_FILE = "summary.json"
TRAJECTORY_NPZ = "trajectory.npz"
TRAJECTORY_CSV = "trajectory.csv"
CONFIG_FILE = "config.resolved.toml"
ANALYSIS_FILE = "analysis.json"
#: How every analysis record begins as `reflexgait analyze` writes it (compact JSON, ``run`` its
#: first key: GaitAnalysis.to_dict)
ANALYSIS_HEAD = '{"run": '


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
        AnalysisError: If a file cannot be parsed, or ``path`` is no path.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise AnalysisError(f"<arguments>: path: must be a run folder path, got {short_repr(path)}")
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
        except OSError as exc:  # the file system's answer is the useful one (permissions, I/O)
            raise AnalysisError(f"cannot read {npz}: {exc.strerror or exc}") from None
        except Exception as exc:  # zipfile.BadZipFile, ValueError, ...
            # numpy's own advice (allow_pickle, usecols) does not apply to a file reflexgait wrote
            raise AnalysisError(f"cannot read {npz}: not a trajectory archive reflexgait wrote, or a truncated one ({type(exc).__name__}); simulate the run again") from None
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
    _check_summary(run_dir / SUMMARY_FILE, summary)
    run = Run(traj, summary, config, run_dir, text)
    _check_trajectory(run)
    _check_length(run, npz if npz.is_file() else csv)
    return run


def _check_summary(path: Path, summary: Any) -> None:
    # a report prints the summary's values and the analysis reads its walk's length: a file that
    # is JSON but no summary (a list, or "walked": "banana") is named, not shown as the run's
    if not isinstance(summary, dict):
        raise AnalysisError(f"cannot read {path}: not a run summary reflexgait wrote (a JSON object of its keys), got a JSON {type(summary).__name__}; simulate the run again")
    if "walked" in summary and not isinstance(summary["walked"], bool):
        raise AnalysisError(f"{path}: walked: must be true or false, got {short_repr(summary['walked'])}")
    for key in ("sim_time", "distance", "mean_speed"):
        v = summary.get(key)
        if key in summary and not (is_real(v) and math.isfinite(v)):
            raise AnalysisError(f"{path}: {key}: must be a finite number, got {short_repr(v)}")
    if "sim_time" in summary and summary["sim_time"] < 0:
        raise AnalysisError(f"{path}: sim_time: must be at least 0, got {summary['sim_time']}")
    if "fall_reason" in summary and not (summary["fall_reason"] is None or isinstance(summary["fall_reason"], str)):
        raise AnalysisError(f"{path}: fall_reason: must be null or a reason, got {short_repr(summary['fall_reason'])}")


def _check_length(run: Run, file: Path) -> None:
    # a trajectory cut at a row's end still parses: it would be analysed, exported and drawn as
    # a shorter walk. A walk records its last sample within one interval of its end
    end = run.summary.get("sim_time")
    if end is None:
        return
    t = run.time
    interval = float(np.median(np.diff(t)))
    if t[-1] < end - 1.5 * interval - 1e-9:
        raise AnalysisError(f"{file}: ends at t = {t[-1]:.6g} s, but {run.path / SUMMARY_FILE if run.path else SUMMARY_FILE} says the walk "
                            f"lasted {end:.6g} s: the file is cut short; simulate the run again")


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
            except tomllib.TOMLDecodeError as exc:
                raise AnalysisError(f"the result's configuration is not valid TOML: {exc}") from None
        run = Run(dict(source.trajectory), dict(source.summary), config, None, text)
    elif isinstance(source, Mapping):
        run = Run({str(k): np.asarray(v, dtype=np.float64).reshape(-1) for k, v in source.items()})
    else:
        raise TypeError(f"cannot analyse a {type(source).__name__}; pass a run folder, SimResult or mapping")
    _check_trajectory(run)
    return run


def _read_trajectory_csv(path: Path) -> dict[str, np.ndarray]:
    try:
        # utf-8-sig: a table saved again by a spreadsheet starts with a byte-order mark, which
        # would otherwise become part of the first column's name ("time")
        with open(path, encoding="utf-8-sig") as f:
            header = f.readline().strip().split(",")
            with warnings.catch_warnings():
                # an empty table is said below, not as numpy's "input contained no data"
                warnings.simplefilter("ignore", UserWarning)
                table = np.loadtxt(f, delimiter=",", ndmin=2)
    except OSError as exc:
        raise AnalysisError(f"cannot read {path}: {exc.strerror or exc}") from None
    except (ValueError, UnicodeDecodeError) as exc:
        what = "not UTF-8 text" if isinstance(exc, UnicodeDecodeError) else _first_bad_line(path)
        raise AnalysisError(f"cannot read {path}: not a trajectory table reflexgait wrote, or a truncated one ({what}); simulate the run again") from None
    if header == [""]:
        raise AnalysisError(f"cannot read {path}: the file is empty, not a trajectory table reflexgait wrote; simulate the run again")
    if table.shape[1] != len(header):
        raise AnalysisError(f"cannot read {path}: {len(header)} header names but {table.shape[1]} columns")
    return {name: np.ascontiguousarray(table[:, j]) for j, name in enumerate(header)}


def _first_bad_line(path: Path) -> str:
    """Where a trajectory table that numpy refused goes wrong, by the file's own line numbers."""
    with open(path, encoding="utf-8-sig") as f:  # line by line: a long walk's table is large
        header = f.readline().rstrip("\r\n").split(",")
        for i, line in enumerate(f, start=2):
            cells = line.rstrip("\r\n").split(",")
            if len(cells) != len(header):
                return f"line {i} has {len(cells)} cells where the header names {len(header)}"
            for j, c in enumerate(cells):
                try:
                    float(c)
                except ValueError:
                    return f"line {i}, column {j + 1} ({header[j]}): {c.strip()[:20]!r} is not a number"
    return "a row of the wrong length or a cell that is not a number"


def _check_trajectory(run: Run) -> None:
    t = run.time
    where = f"{run.path}: " if run.path is not None else ""
    if t.ndim != 1 or len(t) < 2:
        n = t.size if t.ndim == 1 else "no row of"
        raise AnalysisError(f"{where}trajectory must hold at least two samples, got {n}; record a longer walk")
    for name, arr in run.trajectory.items():
        if arr.shape != t.shape:
            raise AnalysisError(f"{where}channel {name!r} has {arr.size} samples, time has {t.size}")
    # a walk writes finite values only (one that diverges ends before its state is not), so a
    # NaN or an infinity was put there by hand or by another tool: every mean, event and R the
    # analysis gives would carry it silently
    for name, arr in run.trajectory.items():
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            i = int(bad[0])
            at = f", t = {t[i]:.6g} s" if np.isfinite(t[i]) else ""
            raise AnalysisError(f"{where}channel {name!r} holds {bad.size} value(s) that are not finite, the first {arr[i]} at sample {i}{at}; "
                                "a walk writes finite values only")
    if not np.all(np.diff(t) > 0):
        raise AnalysisError(f"{where}trajectory time must increase strictly")


def ground_height(points: np.ndarray | Sequence[Sequence[float]], x: np.ndarray | float) -> np.ndarray:
    """Height of the ground profile at ``x``: piecewise linear through ``points``
    (``[[x, y], ...]``, x increasing), constant beyond the first and last point."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return np.interp(np.asarray(x, dtype=np.float64), pts[:, 0], pts[:, 1])


def model_config(run: Run | None) -> str | None:
    """The configuration text whose model the core should use for ``run``: the run's own, or None
    (the built-in model) for channel arrays in memory, which carry none.

    Raises:
        AnalysisError: If ``run`` is a run folder without ``config.resolved.toml``: its model is
            unknown, and the built-in one may not be it.
    """
    if run is None:
        return None
    if run.path is not None and not run.config_text:
        what = "empty" if (run.path / CONFIG_FILE).is_file() else "not found"
        raise AnalysisError(f"{run.path / CONFIG_FILE}: {what}; the run's model is unknown (simulate the run again)")
    return run.config_text or None


def model_facts(run: Run | None = None) -> dict[str, float]:
    """The body's constants (``gravity``, ``total_mass``, ``body_weight``, ``basal_rate``,
    ``hat_length``, ``thigh_length``, ``shank_length``, ``foot_length``, ``ankle_from_ball``,
    ``dt``), as the core has them: of the model the run's ``config.resolved.toml`` embeds, or,
    for channel arrays in memory (which carry no configuration), of the built-in model.

    Raises:
        AnalysisError: If a run folder has no ``config.resolved.toml``, or its configuration does
            not embed its model (written before configurations held every value), or is damaged.
    """
    if model_config(run) is None:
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


def body_height(facts: dict[str, float]) -> float:
    """Standing height of the model [m]: shank, thigh and HAT, whose top end is the top of the
    head; the ankle lies on the line of the sole, so it adds nothing (1.8 m for gh2010's body)."""
    return facts["shank_length"] + facts["thigh_length"] + facts["hat_length"]


def body_mass_of(run: Run) -> float:
    """Total body mass [kg] of the run's model (:func:`model_facts`)."""
    return model_facts(run)["total_mass"]
