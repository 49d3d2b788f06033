"""Gait analysis of a simulated walk: events, cycles, normalized curves and gait metrics.

The input is a run folder written by ``reflexgait simulate --out DIR`` (or a
:class:`~reflexgait.SimResult`, or a plain mapping of channel arrays). The analysis

1. detects ground contact per leg from the vertical ground reaction force
   (``grf_y > threshold``, default 1 % body weight), debounced so that a contact or a
   flight shorter than ``debounce`` (default 20 ms) is ignored; heel strike and toe off
   are the threshold crossings, interpolated linearly between samples. The rule is the one
   the simulator's own gait events follow (the core's ``events.rs``);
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

The package's modules, each with one job (every public name is also here):

- ``run``: :class:`Run`, :func:`load_run`, :func:`as_run`, the body's constants (:func:`model_facts`, :func:`body_height`) and whose model they are (:func:`model_config`);
- ``signal``: :func:`lowpass`, :func:`debounce`, :func:`clinical_angles`, :func:`derived_channels`, :func:`joint_rates`;
- ``events``: :func:`detect_events`, :func:`gait_cycles`, :func:`normalize_cycles`;
- ``compare``: :func:`pearson_r`, :func:`stance_pearson_r` (over stance, with :func:`stance_end`), :func:`rmse`, :func:`fraction_within`, :func:`symmetry_index`, :func:`grf_peaks`;
- ``energetics``: :func:`cost_of_transport`, :func:`basal_rate_of`;
- ``gait``: :func:`analyze` (options, per-cycle measures, metrics), :class:`GaitAnalysis`, :func:`save_analysis`.
"""

from __future__ import annotations

from reflexgait.analysis.compare import fraction_within, grf_peaks, pearson_r, rmse, stance_end, stance_pearson_r, symmetry_index
from reflexgait.analysis.energetics import EnergyModel, basal_rate_of, cost_of_transport
from reflexgait.analysis.events import EVENT_DEBOUNCE, N_POINTS, Events, detect_events, gait_cycles, normalize_cycles
from reflexgait.analysis.gait import (
    CYCLE_MEASURES,
    IMPACT_LOWPASS_HZ,
    IMPACT_WINDOW,
    AnalysisOptions,
    GaitAnalysis,
    analyze,
    save_analysis,
)
from reflexgait.analysis.run import (
    ANALYSIS_FILE,
    BASAL_RATE,
    BODY_MASS,
    CONFIG_FILE,
    GRAVITY,
    MUSCLES,
    SIDES,
    SUMMARY_FILE,
    TRAJECTORY_CSV,
    TRAJECTORY_NPZ,
    AnalysisError,
    Run,
    StrPath,
    as_run,
    body_height,
    body_mass_of,
    ground_height,
    load_run,
    model_config,
    model_facts,
)
from reflexgait.analysis.signal import (
    CLINICAL_OFFSETS_DEG,
    DERIVED_UNITS,
    clinical_angles,
    debounce,
    derived_channels,
    interior_angles,
    joint_rates,
    lowpass,
)

__all__ = [
    "AnalysisError",
    "AnalysisOptions",
    "Events",
    "GaitAnalysis",
    "Run",
    "analyze",
    "basal_rate_of",
    "body_height",
    "body_mass_of",
    "model_config",
    "model_facts",
    "clinical_angles",
    "cost_of_transport",
    "debounce",
    "derived_channels",
    "joint_rates",
    "detect_events",
    "gait_cycles",
    "ground_height",
    "interior_angles",
    "load_run",
    "lowpass",
    "normalize_cycles",
    "pearson_r",
    "stance_end",
    "stance_pearson_r",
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
    "EVENT_DEBOUNCE",
]
