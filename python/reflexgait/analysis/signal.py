"""Signals of a walk: joint angles in the clinical convention, the channels derived per leg, a
zero-lag low-pass filter and the debouncing of a flag."""

from __future__ import annotations

import math

import numpy as np

from reflexgait import _core
from reflexgait.analysis.run import MUSCLES, SIDES, AnalysisError, Run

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
    "hip_moment": "N m/kg",
    "knee_moment": "N m/kg",
    "ankle_moment": "N m/kg",
    "hip_power": "W/kg",
    "knee_power": "W/kg",
    "ankle_power": "W/kg",
    **{f"stim_{m}": "" for m in MUSCLES},
    **{f"act_{m}": "" for m in MUSCLES},
    **{f"force_{m}": "N" for m in MUSCLES},
    **{f"lce_{m}": "m" for m in MUSCLES},
}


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


def joint_rates(run: Run, side: str) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None] | None:
    """Rates of the interior angles ``(phi_ankle, phi_knee, phi_hip)`` of leg ``side`` [rad/s].

    From the recorded segment angular velocities (``qd_psi_*``) where the trajectory has
    them: the interior angles are linear in the segment angles (:func:`interior_angles`), so
    their rates are exact differences, ``phi_ankle' = psi_shank' - psi_foot'``, ``phi_knee' =
    psi_shank' - psi_thigh'``, ``phi_hip' = psi_hat' - psi_thigh'``. Else the angle channels
    are differentiated (central differences), a joint without its angle getting None; None when
    neither is recorded.
    """
    tr = run.trajectory
    names = ("hat", f"thigh_{side}", f"shank_{side}", f"foot_{side}")
    if all(f"qd_psi_{n}" in tr for n in names):
        h, th, sh, ft = (np.asarray(tr[f"qd_psi_{n}"], dtype=np.float64) for n in names)
        return sh - ft, sh - th, h - th
    phis = [f"phi_{j}_{side}" for j in ("ankle", "knee", "hip")]
    if any(p in tr for p in phis) and len(run.time) > 1:
        # a joint whose angle is not recorded has no rate (None in its place)
        return tuple(np.gradient(np.asarray(tr[p], dtype=np.float64), run.time) if p in tr else None for p in phis)  # type: ignore[return-value]
    return None


def derived_channels(
    run: Run, side: str, body_weight: float, grf_lowpass_hz: float | None = None, mass: float | None = None
) -> dict[str, np.ndarray]:
    """Side-neutral channels of leg ``side`` (``"l"`` or ``"r"``), see :data:`DERIVED_UNITS`.

    Joint angles in clinical degrees (:func:`clinical_angles`), ground reaction force of
    that foot in body weights (fore-aft positive forward, i.e. braking negative), trunk
    pitch [deg, forward lean positive], joint torques, and each muscle's stimulation,
    activation, force and fiber length. Channels the trajectory lacks are skipped.

    With the body ``mass`` [kg], also the joint moments and powers as gait laboratories
    report them, per kg of body mass: ``{hip,knee,ankle}_moment`` [N m/kg] is the net
    internal moment at the joint (the muscles' torque and the soft joint limit's, the
    ``tau_*`` channels), flexor and dorsiflexor positive as the clinical angles are, so
    ``-tau / mass`` since a positive ``tau`` extends the interior angle; and
    ``{hip,knee,ankle}_power`` [W/kg] is ``tau * phi' / mass`` (:func:`joint_rates`), positive
    where the joint's moment generates energy.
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
    if mass is not None and any(f"tau_{j}_{side}" in tr for j in ("ankle", "knee", "hip")):
        if not (math.isfinite(mass) and mass > 0):
            raise AnalysisError(f"body mass must be a finite number > 0 [kg], got {mass!r}")
        rates = joint_rates(run, side)
        for j, rate in zip(("ankle", "knee", "hip"), rates if rates is not None else (None, None, None)):
            if f"tau_{j}_{side}" not in tr:
                continue
            tau = np.asarray(tr[f"tau_{j}_{side}"], dtype=np.float64)
            out[f"{j}_moment"] = -tau / mass
            if rate is not None:
                out[f"{j}_power"] = tau * rate / mass
    for kind in ("stim", "act", "force", "lce"):
        for m in MUSCLES:
            key = f"{kind}_{m}_{side}"
            if key in tr:
                out[f"{kind}_{m}"] = tr[key]
    return out


# --- signal helpers


#: The lowest low-pass cutoff [Hz]: a 0.1 Hz filter already averages over about nine strides,
#: and below about 1e-6 Hz the filter's design is singular.
LOWPASS_MIN_HZ = 0.1


def lowpass(x: np.ndarray, fs: float, cutoff: float) -> np.ndarray:
    """Zero-lag low-pass filter: a 2nd-order Butterworth run forward and backward
    (4th order overall, -3 dB at ``cutoff`` Hz at sampling rate ``fs`` Hz), the usual
    filtering of force-plate and marker data (scipy.signal ``butter`` and ``sosfiltfilt``).
    The ends are padded by odd reflection over 3 cutoff periods."""
    from scipy import signal

    x = np.asarray(x, dtype=np.float64)
    if not (math.isfinite(cutoff) and LOWPASS_MIN_HZ <= cutoff < fs / 2):
        raise AnalysisError(f"low-pass cutoff must lie in [{LOWPASS_MIN_HZ:g}, {fs / 2:g}) Hz, got {cutoff!r}")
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

    This is the rule of gait events (:func:`~reflexgait.analysis.detect_events`, the core's
    ``events.rs``) counted in samples: a run of ``min_samples`` samples lasts ``min_samples - 1``
    sample intervals from its first sample to its last.
    """
    mask = np.asarray(mask, dtype=bool)
    if len(mask) == 0 or min_samples <= 1:
        return mask.copy()
    index = np.arange(len(mask), dtype=np.float64)
    contact, _, _ = _core.gait_events(index, mask.astype(np.float64), 0.5, float(min_samples - 1))
    return contact
