"""Gait events, gait cycles and the normalization of a channel to 0-100 % of the cycle."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from reflexgait import _core
from reflexgait.analysis.run import AnalysisError

#: Samples per normalized gait cycle (0, 1, ..., 100 %).
N_POINTS = 101
#: The shortest contact or flight that counts as one [s]: the simulator's, from the core.
EVENT_DEBOUNCE: float = _core.EVENT_DEBOUNCE
#: Contact is a vertical GRF above this fraction of body weight: the simulator's, from the core.
EVENT_THRESHOLD: float = _core.EVENT_THRESHOLD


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
    debounce_s: float = EVENT_DEBOUNCE,
    side: str = "l",
) -> Events:
    """Heel strikes and toe offs from the vertical GRF of one foot, by the rule the simulator's
    own gait events follow (the core's ``events.rs``, ``_core.gait_events``).

    Contact is ``grf_y > threshold`` [N]. A change of contact counts once it has lasted
    ``debounce_s`` seconds (at the first sample at least that long after the one that began
    it); shorter contacts and flights are ignored, and so is a change still pending at the end.
    An event's time is the threshold crossing, interpolated linearly between the last sample
    before the change and the first of it. Contact at the first sample is not an event.

    The simulator applies the same rule to the force at every step, at the analysis's default
    threshold of 1 % of body weight (``EVENT_THRESHOLD``; :class:`~reflexgait.analysis.AnalysisOptions`),
    as force plates are thresholded.
    """
    t = np.asarray(time, dtype=np.float64)
    g = np.asarray(grf_y, dtype=np.float64)
    if t.shape != g.shape or t.ndim != 1:
        raise AnalysisError("time and grf_y must be 1-D arrays of the same length")
    if not math.isfinite(threshold):
        raise AnalysisError(f"contact threshold must be finite, got {threshold!r}")
    if not (math.isfinite(debounce_s) and debounce_s >= 0.0):
        raise AnalysisError(f"debounce must be a finite number >= 0 [s], got {debounce_s!r}")
    contact, heel_strikes, toe_offs = _core.gait_events(t, g, float(threshold), float(debounce_s))
    return Events(
        side=side,
        heel_strikes=heel_strikes,
        toe_offs=toe_offs,
        contact=contact,
        t_start=float(t[0]),
        t_end=float(t[-1]),
    )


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


def _overlap(
    intervals_a: Iterable[tuple[float, float]], intervals_b: Iterable[tuple[float, float]], lo: float, hi: float
) -> float:
    """Total time inside [lo, hi] covered by both interval lists."""
    a = [(max(s, lo), min(e, hi)) for s, e in intervals_a if e > lo and s < hi]
    b = [(max(s, lo), min(e, hi)) for s, e in intervals_b if e > lo and s < hi]
    return sum(max(0.0, min(e1, e2) - max(s1, s2)) for s1, e1 in a for s2, e2 in b)


def _covered(intervals: Iterable[tuple[float, float]], lo: float, hi: float) -> float:
    return sum(max(0.0, min(e, hi) - max(s, lo)) for s, e in intervals)
