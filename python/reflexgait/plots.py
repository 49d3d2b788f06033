"""Gait plots (matplotlib, Agg, PNG): joint angles, GRF and muscle activity over the gait
cycle against human reference bands, trunk pitch, and speed over time.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (no GUI,
no global figure state); :func:`png_bytes` renders one to PNG.
"""

from __future__ import annotations

import io
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from reflexgait.analysis import MUSCLES, GaitAnalysis
from reflexgait.humandata import (
    ANGLE_VARIABLES,
    EMG_COLUMNS,
    GRF_VARIABLES,
    LABELS,
    MOMENT_VARIABLES,
    ONOFF_CODES,
    POWER_VARIABLES,
    NormativeData,
    OnOffTable,
    bursts_mask,
)
from reflexgait.io import atomic_write_bytes

__all__ = [
    "fig_joint_angles",
    "fig_grf",
    "fig_joint_moments",
    "fig_joint_powers",
    "fig_muscles",
    "fig_trunk",
    "fig_speed",
    "png_bytes",
    "all_figures",
    "save_figures",
    "reference_foot_off",
]

StrPath = str | os.PathLike[str]

MODEL_COLOR = "#1f77b4"
REF_COLOR = "0.35"
BAND_COLOR = "0.82"
MUSCLE_NAMES = {
    "sol": "soleus (SOL)",
    "ta": "tibialis anterior (TA)",
    "gas": "gastrocnemius (GAS)",
    "vas": "vasti (VAS)",
    "ham": "hamstrings (HAM)",
    "glu": "gluteus maximus (GLU)",
    "hfl": "hip flexors (HFL)",
}


def _figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


#: The PNG text a report's plots carry as their ``Software``: it tells a report's plot from a
#: user's file of the same name, which the next report must not replace.
PNG_SOFTWARE = "reflexgait report"


def png_bytes(fig: Figure, dpi: int = 100) -> bytes:
    """Render ``fig`` as PNG, marked as a report's (``PNG_SOFTWARE``)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": PNG_SOFTWARE})
    return buf.getvalue()


def is_report_png(path: Path) -> bool:
    """Whether the file at ``path`` is a PNG a report wrote: its ``Software`` text, which
    matplotlib writes before the image data."""
    with open(path, "rb") as f:
        head = f.read(4096)
    return head.startswith(b"\x89PNG") and b"Software\x00" + PNG_SOFTWARE.encode() in head


def reference_foot_off(ref: NormativeData) -> float | None:
    """Foot-off of a reference table [% cycle]: its people's mean foot-off where their gait
    parameters give it (``ref.foot_off_pct``), else where its vertical GRF first falls below
    1 % BW after 10 % (2-3 % later for Bovi's: 65 against 63.2 %, since strides that end later
    hold the mean curve up); None without either."""
    if ref.foot_off_pct is not None:
        return ref.foot_off_pct
    if not ref.has("grf_vertical_bw"):
        return None
    g, pct = ref.mean("grf_vertical_bw"), ref.percent
    idx = np.flatnonzero((pct > 10.0) & (g < 0.01))
    return float(pct[idx[0]]) if len(idx) else None


def _model_band(ax, an: GaitAnalysis, name: str, label: str = "model (mean ± SD)", scale: float = 1.0) -> None:
    p, m, s = an.percent, an.mean(name) * scale, an.sd(name) * scale
    ax.fill_between(p, m - s, m + s, color=MODEL_COLOR, alpha=0.25, linewidth=0)
    ax.plot(p, m, color=MODEL_COLOR, linewidth=2, label=label)


def _ref_band(ax, ref: NormativeData, column: str, label: str) -> None:
    p, m, s = ref.percent, ref.mean(column), ref.sd(column)
    shifted = re.search(r"_offset([0-9.]+)", column)
    if shifted:  # a column with a protocol offset added back says so (Bovi's ankle, +20 deg)
        label = f"{label} (+{shifted.group(1)}° offset)"
    if s is not None:
        ax.fill_between(p, m - s, m + s, color=BAND_COLOR, linewidth=0, label=f"{label} ± SD")
    ax.plot(p, m, color=REF_COLOR, linewidth=1.5, linestyle="--", label=f"{label} mean" if s is not None else label)


def _foot_off_lines(ax, an: GaitAnalysis, ref: NormativeData | None) -> None:
    fo = an.metrics.get("foot_off_pct")
    if fo is not None and math.isfinite(fo):
        ax.axvline(fo, color=MODEL_COLOR, linewidth=0.8, linestyle=":")
    if ref is not None:
        rfo = reference_foot_off(ref)
        if rfo is not None:
            ax.axvline(rfo, color=REF_COLOR, linewidth=0.8, linestyle=":")


def _finish_cycle_axes(ax, ylabel: str) -> None:
    ax.set_xlim(0, 100)
    ax.set_xlabel("gait cycle [%]")
    ax.set_ylabel(ylabel)
    ax.grid(True, linewidth=0.3, alpha=0.6)


def _variables_figure(
    an: GaitAnalysis,
    ref: NormativeData | None,
    variables: Mapping[str, tuple[str, ...]],
    title: str,
    comparison: Mapping[str, Mapping[str, object]] | None,
) -> Figure:
    names = [n for n in variables if an.has(n)]
    fig = _figure(4.0 * max(1, len(names)), 3.4)
    axes = fig.subplots(1, max(1, len(names)), squeeze=False)[0]
    ref_label = ref.name if ref is not None else ""
    for ax, name in zip(axes, names):
        label, unit = LABELS.get(name, (name, ""))
        col = ref.pick(variables[name]) if ref is not None else None
        if ref is not None and col is not None:
            _ref_band(ax, ref, col, ref_label)
        _model_band(ax, an, name)
        _foot_off_lines(ax, an, ref)
        head = label
        row = comparison.get(name) if comparison else None
        if row is not None and row.get("r") is not None:
            head += f"  (R = {float(row['r']):.2f})"  # type: ignore[arg-type]
        ax.set_title(head, fontsize=10)
        _finish_cycle_axes(ax, f"{label} [{unit}]")
    if names:
        axes[0].legend(fontsize=7, loc="best")
        # a panel whose reference is labelled otherwise (an offset added back) shows its own
        first = axes[0].get_legend_handles_labels()[1]
        for ax in axes[1:]:
            if ax.get_legend_handles_labels()[1] != first:
                ax.legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=11)
    return fig


def fig_joint_angles(
    an: GaitAnalysis, ref: NormativeData | None = None, comparison: Mapping[str, Mapping[str, object]] | None = None
) -> Figure:
    """Hip, knee and ankle angle (clinical convention) over the cycle, model mean ± SD
    against the reference mean ± SD; dotted lines mark model and reference foot-off."""
    return _variables_figure(an, ref, ANGLE_VARIABLES, "Joint angles (flexion / dorsiflexion positive)", comparison)


def fig_grf(
    an: GaitAnalysis, ref: NormativeData | None = None, comparison: Mapping[str, Mapping[str, object]] | None = None
) -> Figure:
    """Vertical and fore-aft GRF of the reference foot [BW] over the cycle."""
    return _variables_figure(an, ref, GRF_VARIABLES, "Ground reaction force (fore-aft positive forward)", comparison)


def fig_joint_moments(
    an: GaitAnalysis, ref: NormativeData | None = None, comparison: Mapping[str, Mapping[str, object]] | None = None
) -> Figure:
    """Net internal hip, knee and ankle moments [N m/kg] over the cycle, flexor and
    dorsiflexor positive, against the reference's."""
    return _variables_figure(an, ref, MOMENT_VARIABLES, "Joint moments (internal, flexor / dorsiflexor positive)", comparison)


def fig_joint_powers(
    an: GaitAnalysis, ref: NormativeData | None = None, comparison: Mapping[str, Mapping[str, object]] | None = None
) -> Figure:
    """Hip, knee and ankle power [W/kg] over the cycle, generation positive."""
    return _variables_figure(an, ref, POWER_VARIABLES, "Joint powers (generation positive)", comparison)


def fig_muscles(
    an: GaitAnalysis,
    ref: NormativeData | None = None,
    onoff: OnOffTable | None = None,
    signal: str = "act",
    emg_rows: Mapping[str, Mapping[str, object]] | None = None,
) -> Figure:
    """Muscle ``signal`` (activation by default) over the cycle, one panel per muscle,
    with the reference EMG envelope scaled to the model's peak and the on/off table's
    bursts (warped to the model's foot-off) as a bar under the curves."""
    fig = _figure(11.0, 9.5)
    axes = fig.subplots(4, 2, squeeze=False).ravel()
    fo = an.metrics.get("foot_off_pct")
    fo = fo if fo is not None and math.isfinite(fo) else None
    what = {"act": "activation", "stim": "stimulation"}.get(signal, signal)
    for ax, m in zip(axes, MUSCLES):
        key = f"{signal}_{m}"
        if not an.has(key):
            ax.set_visible(False)
            continue
        _model_band(ax, an, key, label=f"model {what}")
        peak = float(an.mean(key).max()) or 1.0
        col = EMG_COLUMNS.get(m)
        if ref is not None and col is not None and ref.has(col):
            env = ref.mean(col)
            ax.plot(ref.percent, env / max(float(env.max()), 1e-12) * peak, color=REF_COLOR, linestyle="--",
                    linewidth=1.5, label="EMG envelope (scaled to model peak)")
        code = ONOFF_CODES.get(m)
        if onoff is not None and code is not None and code in onoff.intervals:
            mask = bursts_mask(onoff.bursts(code, fo), len(an.percent))
            y = -0.08 * peak
            ax.fill_between(an.percent, y * 1.6, y * 0.4, where=mask, color="0.45", linewidth=0, step="mid",
                            label="on/off table, warped to model foot-off")
        title = MUSCLE_NAMES.get(m, m)
        row = emg_rows.get(m) if emg_rows else None
        if row is not None and row.get("r") is not None:
            title += f"  (R = {float(row['r']):.2f})"  # type: ignore[arg-type]
        ax.set_title(title, fontsize=9)
        if fo is not None:
            ax.axvline(fo, color=MODEL_COLOR, linewidth=0.8, linestyle=":")
        _finish_cycle_axes(ax, what)
    handles, labels = [], []
    for ax in axes:
        if ax.get_visible():
            for h, lab in zip(*ax.get_legend_handles_labels()):
                if lab not in labels:
                    handles.append(h)
                    labels.append(lab)
    spare = axes[len(MUSCLES)] if len(axes) > len(MUSCLES) else None
    if spare is not None:
        spare.axis("off")
        spare.legend(handles, labels, loc="center", fontsize=9, frameon=False)
    fig.suptitle(f"Muscle {what} over the gait cycle (both legs pooled)", fontsize=11)
    return fig


def fig_trunk(an: GaitAnalysis) -> Figure:
    """Trunk (HAT) pitch over the cycle, forward lean positive."""
    fig = _figure(5.0, 3.4)
    ax = fig.subplots()
    if an.has("trunk_pitch"):
        _model_band(ax, an, "trunk_pitch")
        _foot_off_lines(ax, an, None)
        ax.legend(fontsize=7)
    ax.set_title("Trunk pitch (forward lean positive)", fontsize=10)
    _finish_cycle_axes(ax, "trunk pitch [deg]")
    return fig


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or len(x) < n:
        return x.copy()
    c = np.cumsum(np.concatenate(([0.0], x)))
    out = np.full(len(x), np.nan)
    half = n // 2
    out[half : half + len(x) - n + 1] = (c[n:] - c[:-n]) / n
    return out


def fig_speed(an: GaitAnalysis) -> Figure:
    """Forward speed over time: the hip's instantaneous speed, its 1 s moving average,
    the speed of each steady stride, and the skipped transient shaded."""
    run = an.run
    t = run.time
    fig = _figure(10.0, 3.2)
    ax = fig.subplots()
    if run.has("qd_x_hip"):
        v = run.trajectory["qd_x_hip"]
        ax.plot(t, v, color="0.7", linewidth=0.5, label="hip forward speed")
        dt = float(np.median(np.diff(t)))
        ax.plot(t, _moving_average(v, max(1, int(round(1.0 / dt)))), color=MODEL_COLOR, linewidth=1.5,
                label="1 s moving average")
    for side, marker in (("l", "o"), ("r", "s")):
        pc = an.per_cycle[side]
        if len(pc["start"]):
            mid = pc["start"] + 0.5 * pc["stride_time"]
            ax.plot(mid, pc["stride_length"] / pc["stride_time"], marker, color="#d62728", markersize=3,
                    linestyle="none", label="stride speed" if side == "l" else None)
    ax.axvspan(float(t[0]), an.options.transient, color="0.92", linewidth=0, label="transient (skipped)")
    speed = an.metrics.get("speed")
    if speed is not None and math.isfinite(speed):
        ax.axhline(speed, color="k", linewidth=0.8, linestyle="--", label=f"mean {speed:.2f} m/s")
    ax.set_xlim(float(t[0]), float(t[-1]))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("forward speed [m/s]")
    ax.set_title("Speed over time", fontsize=10)
    ax.grid(True, linewidth=0.3, alpha=0.6)
    ax.legend(fontsize=7, loc="lower right", ncols=3)
    return fig


def all_figures(
    an: GaitAnalysis,
    ref: NormativeData | None = None,
    onoff: OnOffTable | None = None,
    comparison: Mapping[str, Mapping[str, object]] | None = None,
    emg_rows: Mapping[str, Mapping[str, object]] | None = None,
) -> dict[str, Figure]:
    """All report figures by file stem: ``joint_angles``, ``grf``, ``joint_moments`` and
    ``joint_powers`` (where the run has joint torques), ``muscles``, ``trunk``, ``speed``."""
    figs = {"joint_angles": fig_joint_angles(an, ref, comparison), "grf": fig_grf(an, ref, comparison)}
    # an older or trimmed record may lack the torques (or the rates): no empty figures
    if any(an.has(n) for n in MOMENT_VARIABLES):
        figs["joint_moments"] = fig_joint_moments(an, ref, comparison)
    if any(an.has(n) for n in POWER_VARIABLES):
        figs["joint_powers"] = fig_joint_powers(an, ref, comparison)
    figs.update(muscles=fig_muscles(an, ref, onoff, emg_rows=emg_rows), trunk=fig_trunk(an), speed=fig_speed(an))
    return figs


#: Every figure :func:`all_figures` can make, by file stem.
FIGURES = ("joint_angles", "grf", "joint_moments", "joint_powers", "muscles", "trunk", "speed")


def save_figures(figures: Mapping[str, Figure], out_dir: StrPath) -> dict[str, Path]:
    """Write each figure as ``<out_dir>/<name>.png``; returns name -> path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, fig in figures.items():
        path = out / f"{name}.png"
        atomic_write_bytes(path, png_bytes(fig))
        paths[name] = path
    return paths
