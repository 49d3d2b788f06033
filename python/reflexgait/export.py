"""Export of a run as OpenSim Storage (``.sto``) files, readable by OpenSim and SCONE.

Three files, named after the coordinates and muscles of OpenSim's planar gait model
(gait10dof18musc, also SCONE's H0918):

- ``coordinates.sto`` (``inDegrees=yes``): ``pelvis_tilt`` (the trunk's counter-clockwise
  angle, i.e. backward lean positive), ``pelvis_tx`` and ``pelvis_ty`` (the hip position
  [m]), and per leg ``hip_flexion_*`` (flexion positive), ``knee_angle_*`` (OpenSim's
  sign: **flexion negative**, ``= -knee flexion``) and ``ankle_angle_*`` (dorsiflexion
  positive).
- ``muscle_states.sto`` (``inDegrees=no``): ``/forceset/<muscle>/activation`` and
  ``/forceset/<muscle>/fiber_length`` [m], OpenSim 4 state names.
- ``controls.sto`` (``inDegrees=no``): ``/forceset/<muscle>``, the muscle excitation
  (the controller's stimulation).

Muscle names: sol -> soleus, ta -> tib_ant, gas -> gastroc, vas -> vasti,
ham -> hamstrings, glu -> glut_max, hfl -> iliopsoas, with ``_l``/``_r``.

A file is::

    coordinates
    version=1
    source=reflexgait export
    nRows=<rows>
    nColumns=<columns including time>
    inDegrees=yes
    endheader
    time<TAB>pelvis_tilt<TAB>...
    0.000000<TAB>...
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from reflexgait.analysis import MUSCLES, AnalysisError, Run, as_run, clinical_angles
from reflexgait.io import atomic_open, check_own_file, is_real, make_dir

__all__ = ["OSIM_MUSCLES", "write_sto", "read_sto", "coordinates_table", "muscle_tables", "export_run"]

StrPath = str | os.PathLike[str]

#: Model muscle -> OpenSim muscle name (without the side suffix).
OSIM_MUSCLES: dict[str, str] = {
    "sol": "soleus",
    "ta": "tib_ant",
    "gas": "gastroc",
    "vas": "vasti",
    "ham": "hamstrings",
    "glu": "glut_max",
    "hfl": "iliopsoas",
}
OSIM_SIDES = {"l": "l", "r": "r"}


#: The header line every file of an export carries after ``version=1``.
SOURCE_LINE = "source=reflexgait export"


def _table(columns: Mapping[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    labels = list(columns)
    return labels, np.column_stack([np.asarray(columns[k], dtype=np.float64).reshape(-1) for k in labels])


def _check_finite(path: StrPath, labels: list[str], data: np.ndarray) -> None:
    """Refuse a table with a value that is not finite: OpenSim's Storage reader cannot read one,
    and would misread every value after it."""
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{path}: column {labels[j]}: a .sto holds finite numbers only, got {data[i, j]} at time {data[i, 0]:g} s (row {i + 1})")


def write_sto(path: StrPath, name: str, columns: Mapping[str, np.ndarray], in_degrees: bool) -> Path:
    """Write an OpenSim Storage file (atomically).

    Args:
        path: Output file.
        name: The first header line (the table's name).
        columns: Column label -> 1-D array; the first column must be ``time``.
        in_degrees: Written as ``inDegrees=yes``/``no``: whether angles are in degrees.

    Raises:
        ValueError: If the first column is not ``time``, a label contains a tab or newline,
            the columns differ in length, or a value is not finite (OpenSim's Storage reader
            cannot read one, and would misread every value after it).
    """
    labels = list(columns)
    if not labels or labels[0] != "time":
        raise ValueError("the first .sto column must be 'time'")
    for lab in labels:
        if not lab or any(c in lab for c in "\t\r\n"):
            raise ValueError(f"bad .sto column label {lab!r}")
    data = _table(columns)[1]
    if data.shape[0] != len(np.asarray(columns["time"]).reshape(-1)):
        raise ValueError("all .sto columns must have the same length")
    _check_finite(path, labels, data)
    out = Path(path)
    with atomic_open(out, "w") as f:
        # a key=value line OpenSim keeps as metadata; by it a later export knows the file its own
        f.write(f"{name}\nversion=1\n{SOURCE_LINE}\nnRows={data.shape[0]}\nnColumns={data.shape[1]}\n")
        f.write(f"inDegrees={'yes' if in_degrees else 'no'}\nendheader\n")
        f.write("\t".join(labels) + "\n")
        np.savetxt(f, data, fmt="%.8g", delimiter="\t")
    return out


def read_sto(path: StrPath) -> tuple[dict[str, str], list[str], np.ndarray]:
    """Read a Storage file: ``(header, labels, data)``.

    ``header`` holds the ``key=value`` lines (and ``name``, the first line), ``labels`` the
    column labels and ``data`` the ``(nRows, nColumns)`` values.

    Raises:
        ValueError: If there is no ``endheader`` line or the table does not match the
            ``nRows``/``nColumns`` header.
    """
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    header: dict[str, str] = {}
    try:
        end = next(i for i, ln in enumerate(lines) if ln.strip() == "endheader")
    except StopIteration:
        raise ValueError(f"{path}: no endheader line") from None
    for i, ln in enumerate(lines[:end]):
        if "=" in ln:
            k, _, v = ln.partition("=")
            header[k.strip()] = v.strip()
        elif i == 0:
            header["name"] = ln.strip()
    labels = lines[end + 1].split("\t")
    rows = [ln.split("\t") for ln in lines[end + 2 :] if ln.strip()]
    data = np.array(rows, dtype=np.float64).reshape(len(rows), len(labels))
    if "nRows" in header and int(header["nRows"]) != data.shape[0]:
        raise ValueError(f"{path}: nRows={header['nRows']} but {data.shape[0]} rows")
    if "nColumns" in header and int(header["nColumns"]) != len(labels):
        raise ValueError(f"{path}: nColumns={header['nColumns']} but {len(labels)} labels")
    return header, labels, data


def _rows(run: Run, rate: float | None) -> np.ndarray:
    t = run.time
    if rate is None:
        return np.arange(len(t))
    if not (is_real(rate) and np.isfinite(rate) and rate > 0.0):
        raise AnalysisError(f"<options>: rate: must be a finite number > 0 [Hz], got {rate!r}")
    fs = 1.0 / float(np.median(np.diff(t)))
    if rate > fs * (1.0 + 1e-6):
        # decimation only: a higher rate would need samples the run never recorded
        raise AnalysisError(f"<options>: rate: must be at most the run's recorded {fs:.6g} Hz, got {rate:g}")
    # the least rate as the message prints it (10 digits) is taken, as the check below does
    if fs / rate > (len(t) - 1) * (1.0 + 1e-9):
        raise AnalysisError(f"<options>: rate: must give at least two samples of the run's {float(t[-1] - t[0]):g} s (at least {fs / (len(t) - 1):.10g} Hz), got {rate:g}")
    step = max(1, int(round(fs / rate)))
    # a rate between two decimations would be another rate than asked for, said nowhere; the
    # tolerance takes the nearest rates as the message prints them (10 digits)
    if abs(fs / step - rate) > 1e-9 * rate:
        lo, hi = fs / (int(fs / rate) + 1), fs / max(1, int(fs / rate))
        raise AnalysisError(f"<options>: rate: must be the run's recorded {fs:.10g} Hz divided by a whole number, got {rate:g}; the nearest are {hi:.10g} and {lo:.10g} Hz")
    return np.arange(0, len(t), step)


def coordinates_table(run: Run, rate: float | None = None) -> dict[str, np.ndarray]:
    """The ``coordinates.sto`` columns [deg, m] (see the module docstring)."""
    rows = _rows(run, rate)
    cols: dict[str, np.ndarray] = {"time": run.time[rows]}
    cols["pelvis_tilt"] = np.degrees(run.channel("q_psi_hat")[rows])
    cols["pelvis_tx"] = run.channel("q_x_hip")[rows]
    cols["pelvis_ty"] = run.channel("q_y_hip")[rows]
    for s in ("r", "l"):
        ankle, knee, hip = clinical_angles(
            run.channel(f"phi_ankle_{s}")[rows], run.channel(f"phi_knee_{s}")[rows], run.channel(f"phi_hip_{s}")[rows]
        )
        cols[f"hip_flexion_{s}"] = hip
        cols[f"knee_angle_{s}"] = -knee
        cols[f"ankle_angle_{s}"] = ankle
    return cols


def muscle_tables(run: Run, rate: float | None = None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The ``muscle_states.sto`` and ``controls.sto`` columns."""
    rows = _rows(run, rate)
    states: dict[str, np.ndarray] = {"time": run.time[rows]}
    controls: dict[str, np.ndarray] = {"time": run.time[rows]}
    for s in ("r", "l"):
        for m in MUSCLES:
            name = f"{OSIM_MUSCLES[m]}_{OSIM_SIDES[s]}"
            states[f"/forceset/{name}/activation"] = run.channel(f"act_{m}_{s}")[rows]
            states[f"/forceset/{name}/fiber_length"] = run.channel(f"lce_{m}_{s}")[rows]
            controls[f"/forceset/{name}"] = run.channel(f"stim_{m}_{s}")[rows]
    return states, controls


def export_run(source: Run | StrPath | Any, out_dir: StrPath | None = None, rate: float | None = None) -> list[Path]:
    """Write ``coordinates.sto``, ``muscle_states.sto`` and ``controls.sto``.

    Args:
        source: A run folder, :class:`~reflexgait.analysis.Run` or SimResult.
        out_dir: Output folder (default: the run folder).
        rate: Output sampling rate [Hz]: the recorded rate divided by a whole number (every
            n-th sample; another rate is refused). None keeps every sample (1 kHz by default).

    Returns:
        The written files.
    """
    run = as_run(source)
    if out_dir is not None and not isinstance(out_dir, (str, os.PathLike)):
        raise AnalysisError(f"<arguments>: out_dir: must be a folder path, got {out_dir!r:.80}")
    if out_dir is None:
        if run.path is None:
            raise AnalysisError("give an output folder for a run that is not stored in a folder")
        out = run.path
    else:
        out = Path(out_dir)
    coords = coordinates_table(run, rate)
    states, controls = muscle_tables(run, rate)
    files: list[tuple[str, dict[str, np.ndarray], bool]] = [
        ("coordinates", coords, True),
        ("muscle_states", states, False),
        ("controls", controls, False),
    ]
    # all three checked before the first is written: a refusal leaves no partial export. A file
    # of their names is replaced only if an earlier export wrote it (its first three lines: an
    # OpenSim file of the same name begins with the first two too)
    for name, cols, _ in files:
        _check_finite(out / f"{name}.sto", *_table(cols))
        check_own_file(out / f"{name}.sto", "export", f"{name}\nversion=1\n{SOURCE_LINE}\n", "--out" if out_dir is not None else "",
                       instead="give another folder (--out DIR)")
    make_dir(out)
    return [write_sto(out / f"{name}.sto", name, cols, deg) for name, cols, deg in files]
