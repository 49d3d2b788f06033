"""A self-contained HTML report of one run: gait metrics, the comparison with human
reference data, and the plots (PNG embedded as base64 data URIs).

``reflexgait report RUN`` writes ``RUN/report.html`` and the plots as ``RUN/plots/*.png``.
"""

from __future__ import annotations

import base64
import contextlib
import datetime as _dt
import html
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import reflexgait
from reflexgait import humandata as hd
from reflexgait.analysis import AnalysisError, AnalysisOptions, GaitAnalysis, analyze, load_run
from reflexgait.io import atomic_write_bytes, atomic_write_text, check_own_file, check_writable, file_in_the_way, make_dir

__all__ = ["Progress", "ReportInputs", "build_report", "render_html", "REPORT_FILE", "PLOTS_DIR"]

StrPath = str | os.PathLike[str]

REPORT_FILE = "report.html"
#: How every report begins: an existing file at ``out`` is replaced only if it begins so
REPORT_HEAD = '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">\n<title>reflexgait report: '
PLOTS_DIR = "plots"


class _Lines:
    """Off a terminal, tqdm's in-place updates (each starts with a carriage return) become lines
    of their own, as a log file wants them."""

    def __init__(self, stream: IO[str]) -> None:
        self.stream = stream
        self._last = ""

    def write(self, text: str) -> None:
        text = text.replace("\r", "").rstrip("\n")
        # tqdm draws its last state again when it closes
        if text.strip() and text != self._last:
            self.stream.write(text + "\n")
            self._last = text

    def flush(self) -> None:
        self.stream.flush()


class Progress:
    """Progress of a long command (report, animate) on stderr, drawn by tqdm: a bar rewritten in
    place on a terminal; elsewhere (a log file, a pipe) a line at an update once 10 % more is
    done since the last. Disabled, it prints nothing."""

    def __init__(self, label: str, enabled: bool = True, stream: IO[str] | None = None) -> None:
        self.label = label
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        # made at the first update, so that an error found before any work is the only line
        self._bar: Any = None

    def _start(self) -> Any:
        from tqdm import tqdm

        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        return tqdm(
            total=100,
            desc=self.label,
            file=self.stream if tty else _Lines(self.stream),
            bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}" if tty else "{desc}: {percentage:3.0f}% ({elapsed})",
            mininterval=0.1 if tty else 0.0,
            miniters=1 if tty else 10,
            dynamic_ncols=True,
        )

    def update(self, fraction: float) -> None:
        """Show ``fraction`` (0..1) done."""
        if not self.enabled:
            return
        if self._bar is None:
            self._bar = self._start()
        n = int(max(0.0, min(1.0, fraction)) * 100.0)
        if n > self._bar.n:
            self._bar.update(n - self._bar.n)

    def done(self) -> None:
        """Show 100 % and end the line."""
        if not self.enabled or (self._bar is not None and self._bar.disable):
            return
        self.update(1.0)
        self._bar.close()
        self._bar.disable = True


@dataclass
class ReportInputs:
    """The human reference data used by a report (each may be None)."""

    reference: hd.NormativeData | None = None
    onoff: hd.OnOffTable | None = None
    parameters: dict[str, tuple[float, float | None]] | None = None
    parameters_path: Path | None = None
    #: the rows of the gait-parameter table used (those of the reference's people)
    parameters_source: str | None = hd.PARAMETERS_SOURCE


def default_inputs(
    reference: StrPath | None = None,
    onoff: StrPath | None = None,
    parameters: StrPath | None = None,
    use_reference: bool = True,
    parameters_source: str | None = None,
) -> ReportInputs:
    """Load the given reference files, or the defaults from the human data directory
    (:func:`reflexgait.humandata.default_humandata_dir`) where not given; defaults that do
    not exist are skipped, given files that do not exist raise FileNotFoundError.

    The gait parameters are the rows ``parameters_source`` of the table: by default those of
    the people behind the reference (:func:`reflexgait.humandata.parameters_source_for`: for a
    table of one's own, the rows named by its file stem). The table is ``parameters``, else the
    ``gait_parameters.csv`` beside the reference where there is one, else the human data
    folder's."""
    if not use_reference:
        return ReportInputs()
    env = os.environ.get(hd.ENV_VAR)
    if reference is None and env and hd.default_reference_file() is None:
        raise AnalysisError(f"${hd.ENV_VAR} names {env}, which has no {hd.REFERENCE_FILE}; give --reference FILE, or --no-reference")
    ref_path = Path(reference) if reference is not None else hd.default_reference_file()
    onoff_path = Path(onoff) if onoff is not None else hd.default_onoff_file()
    beside = ref_path.parent / hd.PARAMETERS_FILE if ref_path is not None else None
    par_path = Path(parameters) if parameters is not None else (beside if beside is not None and beside.is_file() else hd.default_parameters_file())
    # the spatio-temporal values of the people whose curves the walk is compared with; a table
    # of the user's own has none in the folder's table (the Bovi adults' would be another group's)
    if parameters is not None and not par_path.is_file():  # type: ignore[union-attr]
        raise FileNotFoundError(f"gait-parameter table not found: {par_path}")
    if parameters_source is not None:
        source: str | None = parameters_source
    else:
        source = hd.parameters_source_for(ref_path) if ref_path is not None else hd.PARAMETERS_SOURCE
    ref = hd.load_normative(ref_path) if ref_path is not None else None
    params = hd.load_gait_parameters(par_path, source) if par_path is not None and source is not None else None
    if ref is not None and params and "foot_off_pct" in params:
        ref.foot_off_pct = params["foot_off_pct"][0]
    return ReportInputs(
        reference=ref,
        onoff=hd.load_onoff(onoff_path) if onoff_path is not None else None,
        parameters=params,
        parameters_path=par_path if source is not None else None,
        parameters_source=source,
    )


@dataclass
class RunAnalysis:
    """A run analysed and compared with the reference data: what `reflexgait analyze` writes and
    the report shows, made in one place (:func:`analyze_run`)."""

    analysis: GaitAnalysis
    inputs: ReportInputs
    comparison: list[dict[str, Any]]
    emg: list[dict[str, Any]]

    def record(self) -> dict[str, Any]:
        """The ``analysis.json`` record."""
        rec = self.analysis.to_dict()
        rec["comparison"] = self.comparison
        rec["emg"] = hd.emg_rows_json(self.emg)
        rec["reference"] = str(self.inputs.reference.path) if self.inputs.reference is not None else None
        return rec


def analyze_run(run_dir: Any, options: AnalysisOptions | None = None, inputs: ReportInputs | None = None) -> RunAnalysis:
    """Load and analyse a run folder and compare it with the reference (default:
    :func:`default_inputs`): the kinematics and GRF, and the EMG."""
    an = analyze(load_run(run_dir), options)
    inputs = inputs if inputs is not None else default_inputs()
    comparison = hd.compare_kinematics(an, inputs.reference) if inputs.reference is not None else []
    emg = hd.compare_emg(an, inputs.reference, inputs.onoff) if (inputs.reference or inputs.onoff) else []
    if inputs.reference is not None and not comparison and not any(r.get("emg_column") for r in emg):
        wanted = [c for cs in hd.COMPARED_VARIABLES.values() for c in cs] + [c for c in hd.EMG_COLUMNS.values() if c]
        raise AnalysisError(f"{inputs.reference.path}: none of the columns the comparison reads ({', '.join(wanted[:6])}, ..., {wanted[-1]})")
    return RunAnalysis(an, inputs, comparison, emg)


# --- formatting


def _fmt(value: Any, spec: str = ".3f", unit: str = "") -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        x = float(value)
        if not math.isfinite(x):
            return "–"
        text = format(x, spec)
        return f"{text} {unit}".strip() if unit else text
    return str(value)


def _esc(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>" for row in rows)
    attr = f' class="{cls}"' if cls else ""
    return f"<table{attr}>\n<thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody>\n</table>"


# metric key, label, unit, format, scale for display
METRIC_ROWS: list[tuple[str, str, str, str, float]] = [
    ("speed", "speed", "m/s", ".3f", 1.0),
    ("speed_per_height", "speed per body height", "body heights/s", ".3f", 1.0),
    ("stride_time", "stride time", "s", ".3f", 1.0),
    ("cadence", "cadence", "steps/min", ".1f", 1.0),
    ("stride_length", "stride length", "m", ".3f", 1.0),
    ("stride_length_per_height", "stride length per body height", "body heights", ".3f", 1.0),
    ("step_length", "step length", "m", ".3f", 1.0),
    ("stance_fraction", "stance", "% cycle", ".1f", 100.0),
    ("double_support_fraction", "double support (both)", "% cycle", ".1f", 100.0),
    ("first_double_support_fraction", "first double support", "% cycle", ".1f", 100.0),
    ("contra_foot_off_pct", "contralateral foot off", "% cycle", ".1f", 1.0),
    ("contra_foot_strike_pct", "contralateral foot strike", "% cycle", ".1f", 1.0),
    ("foot_off_pct", "foot off", "% cycle", ".1f", 1.0),
    ("grf_first_peak_bw", "vertical GRF, first peak", "BW", ".3f", 1.0),
    ("grf_second_peak_bw", "vertical GRF, second peak", "BW", ".3f", 1.0),
    ("grf_midstance_min_bw", "vertical GRF, mid-stance minimum", "BW", ".3f", 1.0),
    ("impact_peak_bw", "heel-strike impact peak (raw, first 50 ms)", "BW", ".2f", 1.0),
    ("impact_peak_50hz_bw", "heel-strike impact peak (low-passed at 50 Hz, as a force plate reads it)", "BW", ".2f", 1.0),
    ("grf_braking_peak_bw", "fore-aft GRF, braking peak", "BW", ".3f", 1.0),
    ("grf_propulsion_peak_bw", "fore-aft GRF, propulsion peak", "BW", ".3f", 1.0),
]


def _metrics_table(an: GaitAnalysis, params: Mapping[str, tuple[float, float | None]] | None) -> str:
    m = an.metrics
    ps = m.get("per_side", {})
    header = ["metric", "model (mean ± SD)", "left", "right", "human reference (mean ± SD)"]
    rows = []
    for key, label, unit, spec, scale in METRIC_ROWS:
        if key not in m:
            continue
        v = m.get(key)
        sd = m.get(f"{key}_sd")
        val = _fmt(None if v is None else v * scale, spec)
        if sd is not None and isinstance(sd, float) and math.isfinite(sd):
            val += f" ± {_fmt(sd * scale, spec)}"
        side = [_fmt(None if ps.get(s, {}).get(key) is None else ps[s][key] * scale, spec) for s in ("l", "r")]
        human = "–"
        if params and key in params:
            hm, hs = params[key]
            human = _fmt(hm * scale, spec) + (f" ± {_fmt(hs * scale, spec)}" if hs is not None else "")
        rows.append([_esc(f"{label} [{unit}]"), val, side[0], side[1], human])
    cot = m.get("cost_of_transport")
    if cot is not None:
        text = (f"{_fmt(cot)} ({_fmt(m.get('cost_of_transport_j_per_kg_m'), '.2f')} J/(kg m)); "
                f"muscles alone {_fmt(m.get('cost_of_transport_muscles'))}")
    else:
        text = f"None: {m.get('cost_of_transport_note')}"
    rows.append(["cost of transport, incl. basal rate [–]", _esc(text), "", "", "–"])
    return _table(header, rows, "metrics")


def _symmetry_table(an: GaitAnalysis) -> str:
    sym = an.metrics.get("symmetry", {})
    rows = []
    for key, label in (("stride_time", "stride time"), ("step_length", "step length"), ("stance_fraction", "stance"),
                       ("grf_first_peak_bw", "GRF first peak"), ("grf_second_peak_bw", "GRF second peak")):
        if f"{key}_si_pct" in sym:
            rows.append([_esc(label), _fmt(sym[f"{key}_si_pct"], ".2f", "%"), ""])
    for key, label, unit in (("hip_flexion", "hip flexion", "deg"), ("knee_flexion", "knee flexion", "deg"),
                             ("ankle_dorsiflexion", "ankle dorsiflexion", "deg"), ("grf_vertical", "vertical GRF", "BW")):
        if f"{key}_r" in sym:
            rows.append([_esc(f"{label} curve, left vs right"), f"R = {_fmt(sym[f'{key}_r'], '.4f')}",
                         f"RMSE = {_fmt(sym[f'{key}_rmse'], '.3f', unit)}"])
    if not rows:
        return "<p>Symmetry needs steady cycles of both legs.</p>"
    return _table(["measure", "symmetry index / R", "RMSE"], rows, "symmetry")


def _comparison_table(rows: Sequence[Mapping[str, Any]]) -> str:
    header = ["variable", "R", "target R", "met", "R over stance", "RMSE", "mean offset", "inside mean ± SD",
              "range model / reference", "reference column"]
    out = []
    for r in rows:
        unit = r["unit"]
        met = r["meets_target"]
        met_html = "–" if met is None else ('<span class="ok">yes</span>' if met else '<span class="bad">no</span>')
        out.append([
            _esc(r["label"]),
            _fmt(r["r"], ".3f"),
            _fmt(r["target_r"], ".2f") if r["target_r"] is not None else "–",
            met_html,
            _fmt(r.get("r_stance"), ".3f"),
            _fmt(r["rmse"], ".3f", unit),
            _fmt(r["offset"], "+.3f", unit),
            _fmt(None if r["within_sd"] is None else 100.0 * r["within_sd"], ".0f", "%"),
            f"{_fmt(r['model_range'], '.2f')} / {_fmt(r['reference_range'], '.2f')} {_esc(unit)}",
            f"<code>{_esc(r['reference_column'])}</code>",
        ])
    return _table(header, out, "comparison")


def _delta(values: Sequence[float | None] | None) -> str:
    if not values:
        return "–"
    return ", ".join(_fmt(v, "+.0f") for v in values)


def _emg_table(rows: Sequence[Mapping[str, Any]]) -> str:
    header = ["muscle", "R vs EMG envelope", "model on", "EMG envelope on", "agreement", "on/off table (warped)",
              "agreement", "onset Δ (on/off table)", "offset Δ (on/off table)"]
    out = []
    for r in rows:
        out.append([
            _esc(r["muscle"].upper()) + (f" <small>({_esc(r['emg_column'])})</small>" if r["emg_column"] else ""),
            _fmt(r["r"], ".2f"),
            _esc(hd.format_bursts(r["model_bursts"])),
            _esc(hd.format_bursts(r["emg_bursts"])) if r["emg_bursts"] is not None else "–",
            _fmt(None if r["emg_agreement"] is None else 100.0 * r["emg_agreement"], ".0f", "%"),
            (_esc(hd.format_bursts(r["onoff_bursts"])) + f" <small>({_esc(r['onoff_code'])})</small>")
            if r["onoff_bursts"] is not None else "–",
            _fmt(None if r["onoff_agreement"] is None else 100.0 * r["onoff_agreement"], ".0f", "%"),
            _delta(r["onoff_onset"]),
            _delta(r["onoff_offset"]),
        ])
    return _table(header, out, "emg")


CSS = """p.fell { background: #fbe3e0; border: 1px solid #c43; padding: 6px 10px; }

body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; vertical-align: top; }
th { background: #f2f2f2; } td:not(:first-child) { font-variant-numeric: tabular-nums; }
.ok { color: #17702a; font-weight: 600; } .bad { color: #b00020; font-weight: 600; }
img { max-width: 100%; height: auto; display: block; margin: 0.6em 0 1.2em; }
.note { color: #555; font-size: 0.9em; } code { font-size: 0.9em; }
"""


def scenario_description(config: Mapping[str, Any]) -> str | None:
    """What disturbed a run, in one line, from its ``config.resolved.toml``: the scenario's
    terrain features, pushes, sensor noise and extra delay, and a model's own terrain that is
    not level. None for an undisturbed walk on level ground."""
    from reflexgait._toml import tomllib

    parts: list[str] = []
    sc = config.get("scenario")
    if isinstance(sc, Mapping) and isinstance(sc.get("text"), str):
        try:
            d = tomllib.loads(sc["text"])
        except tomllib.TOMLDecodeError:
            d = {}
        name = d.get("name") or Path(str(sc.get("file", "scenario"))).name
        items = []
        terrain = d.get("terrain", {}) if isinstance(d.get("terrain"), Mapping) else {}
        for kind, word in (("step", "step"), ("slope", "slope"), ("rough", "rough ground"), ("points", "profile")):
            v = terrain.get(kind)
            n = len(v) if isinstance(v, list) and kind != "points" else (1 if v else 0)
            if n:
                items.append(f"{n} {word}" + ("s" if n > 1 and kind in ("step", "slope") else ""))
        pushes = d.get("push", [])
        if isinstance(pushes, list) and pushes:
            items.append(", ".join(f"a {p.get('force', '?')} N push at {p.get('time', '?')} s ({p.get('direction_deg', 0)} deg)"
                                   for p in pushes if isinstance(p, Mapping)))
        noise = d.get("sensor_noise")
        if isinstance(noise, Mapping) and noise.get("std"):
            items.append(f"sensor noise {noise['std']}")
        delay = d.get("neural_delay")
        if isinstance(delay, Mapping) and delay.get("extra"):
            items.append(f"{1000 * float(delay['extra']):g} ms of extra neural delay")
        parts.append(f"{name}: " + ("; ".join(items) if items else "no disturbance"))
    # the ground walked on ([terrain]: the model's with the scenario's features), or with a
    # scenario, the model's own part of it
    ground = config.get("terrain") if not parts else (config.get("model", {}).get("contact", {}) if isinstance(config.get("model"), Mapping) else {}).get("terrain")
    pts = ground.get("points") if isinstance(ground, Mapping) else None
    if isinstance(pts, list) and len(pts) > 1 and any(isinstance(q, list) and len(q) == 2 and q[1] != pts[0][1] for q in pts):
        ys = [float(q[1]) for q in pts if isinstance(q, list) and len(q) == 2]
        what = "the model's own terrain" if parts else "terrain"
        parts.append(f"{what}: {len(pts)} points, heights {min(ys):g} to {max(ys):g} m")
    return "; ".join(parts) or None


_BOVI_NOTE = ("The Bovi hip curve differs from Winter's subject's more in range than in offset (42° against 29°, most "
              "of it near foot strike: 33° against 13°; Bovi's angle is measured against the pelvis of a marker protocol). ")
_OFFSET_NOTE = ("The reference's ankle angle carries a protocol offset (the <code>_offset</code> column compared and plotted "
                "adds it back, about 20° for Bovi's). ")


def render_html(
    an: GaitAnalysis,
    inputs: ReportInputs,
    comparison: Sequence[Mapping[str, Any]],
    emg: Sequence[Mapping[str, Any]],
    images: Mapping[str, bytes],
    title: str | None = None,
) -> str:
    """The report page as HTML text; ``images`` maps figure name -> PNG bytes."""
    run = an.run
    cfg_run = run.config.get("run", {}) if isinstance(run.config.get("run"), Mapping) else {}
    summary = run.summary
    name = title or (run.path.name if run.path is not None else "run")
    o = an.options
    info_rows = [
        ["run folder", _esc(run.path if run.path is not None else "(in memory)")],
        ["controller / parameters", _esc(f"{cfg_run.get('controller', '–')} / {cfg_run.get('params', '–')}")],
        ["model", _esc(cfg_run.get("model", "–"))],
        ["simulated", _esc(f"{_fmt(run.duration, '.2f')} s, walked: {_fmt(summary.get('walked'))}"
                           + (f", fall: {summary.get('fall_reason')}" if summary.get("fall_reason") else ""))],
        ["analysed", _esc(f"{an.n_cycles('l')} left + {an.n_cycles('r')} right cycles from "
                          f"{_fmt(an.metrics['window_start'], '.2f')} s to {_fmt(an.metrics['window_end'], '.2f')} s "
                          f"(transient {o.transient:g} s skipped)")],
        ["events", _esc(f"contact where vertical GRF > {100 * o.threshold:g} % BW ({o.threshold * an.body_weight:.1f} N of {an.body_weight:.1f} N), "
                        f"debounced over {1000 * o.debounce:g} ms; GRF "
                        + ("raw (as recorded)" if o.grf_lowpass_hz is None else f"low-passed at {o.grf_lowpass_hz:g} Hz"))],
    ]
    disturbed = scenario_description(run.config)
    if disturbed:
        info_rows.insert(3, ["scenario", _esc(disturbed)])
    if inputs.reference is not None:
        info_rows.append(["reference band", _esc(inputs.reference.path)])
    if inputs.onoff is not None:
        info_rows.append(["EMG on/off table", _esc(inputs.onoff.path)])
    if inputs.parameters_path is not None and inputs.parameters:
        info_rows.append(["reference gait parameters", _esc(f"{inputs.parameters_path} ({inputs.parameters_source or 'rows given'})")])
    elif inputs.reference is not None:
        why = (f"no gait-parameter table ({hd.PARAMETERS_FILE}) found" if hd.default_parameters_file() is None and inputs.parameters_path is None
               else f"{inputs.parameters_path.name if inputs.parameters_path is not None else hd.PARAMETERS_FILE} has no rows of source "
               f"{inputs.parameters_source} for {inputs.reference.path.name}")
        info_rows.append(["reference gait parameters", _esc(f"none: {why}")])

    parts = [
        f"{REPORT_HEAD}{_esc(name)}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>reflexgait report: {_esc(name)}</h1>",
        f'<p class="note">reflexgait {_esc(reflexgait.__version__)}, '
        f"generated {_esc(_dt.datetime.now().strftime('%Y-%m-%d %H:%M'))}</p>",
        *([f'<p class="fell"><b>This walk fell</b> at {_fmt(summary.get("sim_time"), ".2f")} s '
           f"({_esc(summary.get('fall_reason') or 'fall')}). The {an.n_cycles('l') + an.n_cycles('r')} cycles analysed are "
           "the walk before the fall, not steady walking: their means, SDs, symmetry, cost and target flags "
           "describe those cycles only.</p>"] if summary.get("walked") is False else []),
        *([f'<p class="fell">This walk was disturbed ({_esc(disturbed)}). Its cycles are set against people walking on level '
           "ground, undisturbed: read the comparison as how far the disturbance moved the gait, not as its fidelity.</p>"]
          if disturbed else []),
        _table(["run", ""], info_rows, "info"),
        "<h2>Gait metrics</h2>",
        _metrics_table(an, inputs.parameters),
        '<p class="note">Stride and step length are the forward travel of the hip over a stride and over the '
        "step ending at that leg's heel strike. Peaks are taken from the mean GRF curve; the first peak is searched "
        "after the 50 ms impact window. Speed reference: body heights/s times the group's mean height of "
        f"{hd.BOVI_MEAN_HEIGHT} m.</p>",
        "<h3>Left/right symmetry</h3>",
        _symmetry_table(an),
    ]
    if comparison:
        parts += [
            "<h2>Joint angles, GRF, joint moments and powers against the human reference</h2>",
            _comparison_table(comparison),
            '<p class="note">Model: mean over the steady cycles of both legs. R and RMSE against the reference '
            "mean, offset = mean(model − reference), and the fraction of the 101 points inside the reference "
            "mean ± SD. Angles: hip and knee flexion and ankle dorsiflexion positive (hip flexion = 180° − φ<sub>hip</sub>, "
            "knee flexion = 180° − φ<sub>knee</sub>, dorsiflexion = 90° − φ<sub>ankle</sub>). "
            + (_BOVI_NOTE if inputs.reference is not None and inputs.reference.name.startswith("bovi2011") else "")
            + (_OFFSET_NOTE if any(str(r.get("reference_column", "")).find("_offset") >= 0 for r in comparison) else "")
            + "RMSE, offset and the band fraction depend on such offsets, R does not. Joint moments are the net internal "
            "moments per kg of body mass, flexor and dorsiflexor positive: the model's are its muscles' and soft "
            "joint limits' torques, the reference's come from inverse dynamics. Joint power = moment × angular "
            "velocity per kg, positive where the joint generates energy.</p>",
        ]
    elif inputs.reference is None:
        parts.append("<h2>Human reference</h2><p>No reference data found: the comparison tables are omitted. The human data "
                     "folder is <code>$REFLEXGAIT_HUMANDATA</code>, else <code>../shared/humandata</code> beside the source tree; "
                     "<code>reflexgait report RUN --reference FILE</code> names a table.</p>")
    if emg:
        parts += [
            "<h2>Muscle activity against EMG</h2>",
            _emg_table(emg),
            '<p class="note">Model activation (mean over cycles). "On" is where a curve exceeds '
            f"{100 * hd.ONOFF_THRESHOLD:.0f} % of its range (bursts closer than {hd.ONOFF_MIN_GAP:g} % joined, shorter "
            f"than {hd.ONOFF_MIN_LENGTH:g} % dropped). The on/off table is warped so that its stance "
            "ends at the model's foot-off. Δ = model − reference [% cycle] for each reference burst, matched with "
            "the model burst it overlaps most; agreement = fraction of the cycle where both are on or both off. "
            "HFL has no EMG envelope (iliopsoas is not recorded).</p>",
        ]
    parts.append("<h2>Plots</h2>")
    captions = {
        "joint_angles": "Joint angles over the gait cycle (heel strike to heel strike); dotted lines: model "
        "(blue) and reference (grey) foot-off.",
        "grf": "Ground reaction force of the reference foot in body weights.",
        "joint_moments": "Net internal joint moments per kg of body mass (flexor and dorsiflexor positive).",
        "joint_powers": "Joint powers per kg of body mass (generation positive).",
        "muscles": "Muscle activation, with the EMG envelope scaled to the model's peak and the on/off table.",
        "trunk": "Trunk pitch over the gait cycle.",
        "speed": "Forward speed over the whole run.",
    }
    for key, png in images.items():
        data = base64.b64encode(png).decode("ascii")
        parts.append(f"<h3>{_esc(captions.get(key, key))}</h3>")
        parts.append(f'<img alt="{_esc(key)}" src="data:image/png;base64,{data}">')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _is_report(path: Path) -> bool:
    """Whether ``path`` is a file a report wrote (``REPORT_HEAD``)."""
    want = REPORT_HEAD.encode()
    try:
        with open(path, "rb") as f:
            return f.read(len(want)) == want
    except OSError:
        return False


def build_report(
    run_dir: StrPath,
    out: StrPath | None = None,
    options: AnalysisOptions | None = None,
    inputs: ReportInputs | None = None,
    progress: Progress | None = None,
    save_pngs: bool = True,
) -> Path:
    """Analyse the run in ``run_dir`` and write its HTML report.

    Args:
        run_dir: A run folder (see :func:`reflexgait.analysis.load_run`).
        out: Output file (default ``run_dir/report.html``). A file there is replaced only if
            it is an earlier report.
        options: Analysis options.
        inputs: Reference data (default: :func:`default_inputs`).
        progress: Optional progress display.
        save_pngs: Also write the plots to ``<out's folder>/plots/*.png``.

    Returns:
        The path of the report.

    Raises:
        FileExistsError: If ``out`` is a file that no report wrote (a mistyped name must not
            overwrite a run's trajectory or a script).
        NotADirectoryError: If a file stands where a folder on the way to ``out`` should be.
        PermissionError: If the system refuses to write there.
    """
    from reflexgait import plots  # matplotlib is imported only when a report is made

    prog = progress or Progress("report", enabled=False)
    # everything that can reject the input comes before the first progress line, so that an
    # error is the only thing printed: the place to write to as well as the run
    if out is None and isinstance(run_dir, (str, os.PathLike)) and Path(run_dir).exists() and not Path(run_dir).is_dir():
        raise NotADirectoryError(f"run folder is not a directory: {run_dir}")  # as load_run says it, not as a place to write
    out_path = Path(out) if out is not None else Path(run_dir) / REPORT_FILE
    if out_path.is_dir():
        raise IsADirectoryError(f"{out_path} is a folder; --out names the report's HTML file (its plots go in plots/ beside it)")
    blocker = file_in_the_way(out_path)
    if blocker is not None:
        raise NotADirectoryError(f"cannot write {out_path}: {blocker} is a file, not a folder")
    flag = "--out" if out is not None else ""
    check_own_file(out_path, "report", REPORT_HEAD, flag)
    check_writable(out_path, flag)
    plots_dir = out_path.parent / PLOTS_DIR
    if save_pngs and plots_dir.exists() and not plots_dir.is_dir():
        raise NotADirectoryError(f"cannot write the plots beside {out_path}: {plots_dir} is a file, not a folder")
    # the plots replace a report's only: a file of their names that carries no report's mark
    # (or, from before the mark, has no report beside it) is someone else's
    if save_pngs and plots_dir.is_dir():
        beside = any(_is_report(h) for h in out_path.parent.glob("*.html"))
        theirs = [f for f in (plots_dir / f"{key}.png" for key in plots.FIGURES)
                  if f.exists() and not (beside or (f.is_file() and plots.is_report_png(f)))]
        if theirs:
            raise FileExistsError(f"{flag + ' ' if flag else ''}{out_path}: the report's plots would replace {theirs[0]}, which no report "
                                  f"wrote; choose another place, or remove {plots_dir} first")
    ra = analyze_run(run_dir, options, inputs)
    an, inputs, comparison, emg = ra.analysis, ra.inputs, ra.comparison, ra.emg
    prog.update(0.3)
    by_var = {r["variable"]: r for r in comparison}
    by_muscle = {r["muscle"]: r for r in emg}
    figures = plots.all_figures(an, inputs.reference, inputs.onoff, by_var, by_muscle)
    images: dict[str, bytes] = {}
    for i, (key, fig) in enumerate(figures.items()):
        images[key] = plots.png_bytes(fig)
        prog.update(0.3 + 0.6 * (i + 1) / len(figures))
    make_dir(out_path.parent)
    if save_pngs:
        plots_dir = out_path.parent / PLOTS_DIR
        made = not plots_dir.exists()
        plots_dir.mkdir(exist_ok=True)
        try:
            for key, png in images.items():
                atomic_write_bytes(plots_dir / f"{key}.png", png)
        except BaseException:
            # interrupted (Ctrl-C) or refused: a folder this call made and left empty goes with it
            if made:
                with contextlib.suppress(OSError):
                    plots_dir.rmdir()
            raise
        for key in plots.FIGURES:
            if key not in images:  # an earlier report's figure this run has none of
                (out_path.parent / PLOTS_DIR / f"{key}.png").unlink(missing_ok=True)
    atomic_write_text(out_path, render_html(an, inputs, comparison, emg, images))
    prog.done()
    return out_path
