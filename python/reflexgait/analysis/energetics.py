"""Energetics of a walk: the metabolic cost of transport over the analysis window."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from reflexgait import _core
from reflexgait.analysis.run import AnalysisError, Run, model_facts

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

    The formula is the core's (``energy::cost_of_transport``, which the summary's cost of
    transport is held equal to): energy plus basal energy over a duration, per body weight and
    distance, here the energy and the distance of one second.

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
    cot = _core.cost_of_transport(mean_power, rate, mass, g, 1.0, speed)
    return {
        "cot": cot,
        "cot_j_per_kg_m": cot * g,
        "cot_muscles": _core.cost_of_transport(mean_power, 0.0, mass, g, 1.0, speed),
        "mean_power_w": mean_power,
        "basal_power_w": basal,
        "source": source,
        "note": None,
    }
