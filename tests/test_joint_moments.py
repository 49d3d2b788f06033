"""Joint moments and powers: the model's torques in the laboratory's convention.

A gait laboratory reports net internal joint moments per kg of body mass, flexor and
dorsiflexor positive, and joint power as moment times angular velocity. The model's ``tau_*``
channels are torques that extend the interior angle when positive, so the sign flips; a wrong
sign would turn the ankle's R against Bovi's inverse dynamics from about +0.99 to -0.99.
"""

from __future__ import annotations

import numpy as np
import pytest

import reflexgait
from reflexgait import humandata as hd
from reflexgait.analysis import analyze, as_run, derived_channels, joint_rates


def _run(n: int = 200, with_qd: bool = True):  # type: ignore[no-untyped-def]
    t = np.arange(n) * 1e-3
    w = 2 * np.pi * 1.5
    ch = {"time": t, "grf_y_l": np.zeros(n), "grf_y_r": np.zeros(n)}
    # segment angles moving smoothly; each interior angle is linear in them
    psi = {"hat": 0.1 * np.sin(w * t), "thigh_l": 0.4 * np.sin(w * t + 0.3), "shank_l": 0.2 * np.cos(w * t),
           "foot_l": 0.3 * np.sin(2 * w * t)}
    dpsi = {"hat": 0.1 * w * np.cos(w * t), "thigh_l": 0.4 * w * np.cos(w * t + 0.3), "shank_l": -0.2 * w * np.sin(w * t),
            "foot_l": 0.6 * w * np.cos(2 * w * t)}
    ch["phi_ankle_l"] = np.pi / 2 + psi["shank_l"] - psi["foot_l"]
    ch["phi_knee_l"] = np.pi + psi["shank_l"] - psi["thigh_l"]
    ch["phi_hip_l"] = np.pi + psi["hat"] - psi["thigh_l"]
    if with_qd:
        for k, v in dpsi.items():
            ch[f"qd_psi_{k}"] = v
    ch["tau_ankle_l"] = np.full(n, 40.0)   # plantarflexing (extends the interior ankle angle)
    ch["tau_knee_l"] = np.full(n, -16.0)   # flexing
    ch["tau_hip_l"] = np.full(n, 8.0)      # extending
    exact = (dpsi["shank_l"] - dpsi["foot_l"], dpsi["shank_l"] - dpsi["thigh_l"], dpsi["hat"] - dpsi["thigh_l"])
    return as_run(ch), exact


def test_moments_are_internal_flexor_positive_per_kg() -> None:
    run, _ = _run()
    d = derived_channels(run, "l", 800.0, mass=80.0)
    assert np.all(d["ankle_moment"] == -0.5)  # a plantarflexor moment is negative dorsiflexor
    assert np.all(d["knee_moment"] == 0.2)    # a flexor moment
    assert np.all(d["hip_moment"] == -0.1)    # an extensor moment
    assert "hip_moment" not in derived_channels(run, "l", 800.0)  # no mass, no per-kg channels


def test_power_is_moment_times_angular_velocity_in_either_convention() -> None:
    run, exact = _run()
    d = derived_channels(run, "l", 800.0, mass=80.0)
    for j, rate in zip(("ankle", "knee", "hip"), exact):
        tau = run.trajectory[f"tau_{j}_l"]
        np.testing.assert_array_equal(d[f"{j}_power"], tau * rate / 80.0)
        # the clinical moment times the clinical angle's rate (its sign flips as well) is the same power
        clinical_rate = -np.degrees(rate)
        np.testing.assert_allclose(d[f"{j}_moment"] * np.radians(clinical_rate), d[f"{j}_power"], rtol=1e-12)


def test_joint_rates_from_velocities_and_from_the_angles_agree() -> None:
    run, exact = _run()
    for got, want in zip(joint_rates(run, "l"), exact):
        np.testing.assert_array_equal(got, want)
    # without the velocity channels the angles are differentiated: second order, so at 1 kHz
    # within 1e-4 of the rate's amplitude inside the record and first order at its two ends
    no_qd, _ = _run(with_qd=False)
    for got, want in zip(joint_rates(no_qd, "l"), exact):
        amp = float(np.abs(want).max())
        assert float(np.abs(got - want)[1:-1].max()) <= 1e-4 * amp
        assert float(np.abs(got - want).max()) <= 2e-2 * amp


def test_a_recorded_walks_rates_match_its_angles() -> None:
    # the channels come from two places in the core, the velocities and the angles: their rates
    # must agree away from the impacts, where a velocity jumps within one 1 ms sample
    r = reflexgait.simulate(duration=3.0)
    run = as_run(r)
    t = run.time
    for s in "lr":
        for j, got in zip(("ankle", "knee", "hip"), joint_rates(run, s)):
            num = np.gradient(run.trajectory[f"phi_{j}_{s}"], t)
            err = np.abs(got - num)
            amp = float(np.abs(got).max())
            assert float(np.median(err)) <= 2e-3 * amp, (s, j)
            assert float(np.quantile(err, 0.95)) <= 5e-2 * amp, (s, j)


@pytest.mark.skipif(hd.default_reference_file() is None, reason="no human data folder")
def test_the_default_walks_moments_and_powers_against_bovi() -> None:
    # measured over this 20 s walk: R moment hip 0.870, knee 0.630, ankle 0.989; power hip 0.775,
    # knee 0.515, ankle 0.970 (docs/validation.md has the 60 s figures; the default's last stages
    # scored the moments, and the former default had knee 0.289). The bounds guard what was
    # reached: the sign and the push-off of the ankle above all, and the knee's loading response.
    r = reflexgait.simulate(duration=20.0)
    an = analyze(r, transient=5.0)
    rows = {row["variable"]: row for row in hd.compare_kinematics(an, hd.load_normative(hd.default_reference_file()))}
    assert rows["ankle_moment"]["r"] >= 0.97
    assert rows["ankle_power"]["r"] >= 0.93
    assert rows["hip_moment"]["r"] >= 0.82
    assert rows["knee_moment"]["r"] >= 0.55
    assert rows["ankle_moment"]["unit"] == "N m/kg" and rows["ankle_power"]["unit"] == "W/kg"
    p = an.percent
    ankle_m, ankle_p = an.mean("ankle_moment"), an.mean("ankle_power")
    # the plantarflexor moment peaks in late stance, as people's does (Bovi: -1.32 N m/kg at 46 %)
    k = int(np.argmin(ankle_m))
    assert 35.0 <= p[k] <= 55.0 and -2.0 <= ankle_m[k] <= -1.0
    # and the push-off burst of ankle power (A2) generates energy just before foot-off
    k = int(np.argmax(ankle_p))
    assert 45.0 <= p[k] <= 62.0 and 2.0 <= ankle_p[k] <= 5.0
    # the knee's extensor moment of the loading response (Bovi: -0.42 N m/kg at 14 %; here -0.32 at 11 %)
    knee_m = an.mean("knee_moment")
    k = int(np.argmin(knee_m[p <= 25.0]))
    assert 5.0 <= p[k] <= 20.0 and knee_m[k] <= -0.2
