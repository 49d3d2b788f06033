"""Comparing curves and measures: correlation, RMS difference, share inside a band, left/right
symmetry, and the peaks of a normalized ground reaction force."""

from __future__ import annotations

import math

import numpy as np


def pearson_r(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson correlation coefficient of two curves; NaN if either is constant."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    da, db = a - a.mean(), b - b.mean()
    den = math.sqrt(float(np.dot(da, da)) * float(np.dot(db, db)))
    return float(np.dot(da, db) / den) if den > 0.0 else math.nan


def stance_end(vertical: np.ndarray, threshold: float = 0.01) -> int:
    """Index of the point where a mean vertical GRF curve [BW] ends its stance: where it falls
    below ``threshold`` [BW] above its swing baseline after its peak (the analysis's contact
    threshold, with which its events were found). The baseline is the least value after the
    peak where that is above zero: a force plate's offset (a table whose swing reads 0.02 BW)
    would otherwise never end its stance, and a sample zeroed at heel strike does not undo that;
    a curve that is zero in swing is thresholded as it is."""
    v = np.asarray(vertical, dtype=np.float64)
    k = int(np.argmax(v))
    below = np.nonzero(v[k:] < max(float(v[k:].min()), 0.0) + threshold)[0]
    return k + int(below[0]) if len(below) else len(v) - 1


def stance_pearson_r(a: np.ndarray, b: np.ndarray, end_a: int, end_b: int) -> float:
    """Pearson R of two curves over their own stance phases (points 0..``end_a`` and
    0..``end_b``), each resampled to as many points over its stance. Over the whole cycle the
    zeros of swing, which every GRF curve shares, lift R; over stance only its shape counts."""
    n = len(a)
    s = np.linspace(0.0, 1.0, n)
    ra = np.interp(s * end_a, np.arange(end_a + 1), np.asarray(a, dtype=np.float64)[: end_a + 1])
    rb = np.interp(s * end_b, np.arange(end_b + 1), np.asarray(b, dtype=np.float64)[: end_b + 1])
    return pearson_r(ra, rb)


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
