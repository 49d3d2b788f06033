"""Gait analysis (reflexgait.analysis): events, cycles, normalization, metrics, angle mapping."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import reflexgait
from reflexgait import _core
from reflexgait import analysis as ga
from reflexgait import cli
from reflexgait.animate import body_points

BW = ga.BODY_MASS * ga.GRAVITY  # 784.8 N
DT = 0.001


# --- synthetic walks with known events


def half_sine_grf(t: np.ndarray, strikes: list[float], stance: float, amplitude: float = BW) -> np.ndarray:
    """Vertical GRF: one half-sine bump of ``stance`` seconds from each strike time."""
    g = np.zeros_like(t)
    for s in strikes:
        sel = (t >= s) & (t <= s + stance)
        g[sel] = amplitude * np.sin(np.pi * (t[sel] - s) / stance)
    return g


def crossing_offset(stance: float, amplitude: float = BW, threshold: float = 0.01 * BW) -> float:
    """Time from a bump's start to its threshold crossing."""
    return stance * math.asin(threshold / amplitude) / math.pi


def synthetic_walk(
    duration: float = 12.0,
    stride: float = 1.2,
    stance: float = 0.72,
    speed: float = 1.25,
    stance_r: float | None = None,
    first: float = 0.3,
) -> dict[str, np.ndarray]:
    """A walk with exact, known events: left strikes at first + k * stride, right half a
    stride later; hip moving at constant ``speed``; joint angles following the phase."""
    t = np.round(np.arange(0.0, duration + DT / 2, DT), 9)
    left = [first + k * stride for k in range(int(duration / stride) + 1)]
    right = [s + stride / 2 for s in left]
    traj = {
        "time": t,
        "grf_y_l": half_sine_grf(t, left, stance),
        "grf_y_r": half_sine_grf(t, right, stance if stance_r is None else stance_r),
        "grf_x_l": np.zeros_like(t),
        "grf_x_r": np.zeros_like(t),
        "q_x_hip": speed * t,
    }
    for side, offset in (("l", 0.0), ("r", stride / 2)):
        phase = ((t - first - offset) % stride) / stride
        traj[f"phi_hip_{side}"] = np.radians(180.0 - 30.0 * np.cos(2 * np.pi * phase))
        traj[f"phi_knee_{side}"] = np.radians(180.0 - 30.0 * (1 - np.cos(2 * np.pi * phase)))
        traj[f"phi_ankle_{side}"] = np.radians(90.0 + 10.0 * np.sin(2 * np.pi * phase))
    return traj


# --- debounce and events


def test_debounce_drops_short_runs_only() -> None:
    m = np.array([0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 1, 1, 1, 0, 1, 1, 1, 1, 1, 0], dtype=bool)
    out = ga.debounce(m, 3)
    expected = np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1], dtype=bool)
    # the 2-sample contact at 3..4 and the 1-sample gap at 13 are absorbed; the final
    # 1-sample flight cannot be confirmed and is absorbed too
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(ga.debounce(m, 1), m)


def test_events_at_threshold_crossings() -> None:
    tr = synthetic_walk()
    ev = ga.detect_events(tr["time"], tr["grf_y_l"], 0.01 * BW, 0.02)
    d = crossing_offset(0.72)
    strikes = 0.3 + 1.2 * np.arange(10)
    np.testing.assert_allclose(ev.heel_strikes, strikes + d, atol=1e-6)
    np.testing.assert_allclose(ev.toe_offs, strikes + 0.72 - d, atol=1e-6)


def test_initial_contact_is_not_a_heel_strike() -> None:
    tr = synthetic_walk(first=-0.2)  # the record starts in the middle of a stance
    ev = ga.detect_events(tr["time"], tr["grf_y_l"], 0.01 * BW, 0.02)
    assert ev.contact[0]
    assert ev.heel_strikes[0] > 0.9  # the first real strike is at 1.0 s
    assert ev.toe_offs[0] == pytest.approx(-0.2 + 0.72 - crossing_offset(0.72), abs=1e-6)
    assert ev.contact_intervals()[0][0] == 0.0


def test_debounce_ignores_bounces_but_keeps_real_gaps() -> None:
    tr = synthetic_walk(duration=5.0)
    t, g = tr["time"], tr["grf_y_l"].copy()
    g[(t > 1.8) & (t < 1.81)] = 0.0  # 10 ms drop-out during the second stance: a bounce
    g[(t > 2.4) & (t < 2.41)] = BW   # 10 ms blip during swing: noise
    ev = ga.detect_events(t, g, 0.01 * BW, 0.02)
    assert len(ev.heel_strikes) == len(ga.detect_events(t, tr["grf_y_l"], 0.01 * BW, 0.02).heel_strikes)
    g[(t > 1.8) & (t < 1.83)] = 0.0  # a 30 ms flight is longer than the debounce: two contacts
    ev2 = ga.detect_events(t, g, 0.01 * BW, 0.02)
    assert len(ev2.heel_strikes) == len(ev.heel_strikes) + 1
    # without debouncing even the blip counts
    assert len(ga.detect_events(t, g, 0.01 * BW, 0.0).heel_strikes) == len(ev2.heel_strikes) + 1


def test_a_change_counts_once_it_has_lasted_the_debounce() -> None:
    # the rule of the simulator's own events (core events.rs): a flight counts when a sample at
    # least the debounce after its first is still in flight
    t = np.round(np.arange(0.0, 1.0 + DT / 2, DT), 9)
    for flight_samples, counts in ((20, False), (21, True)):
        g = np.full_like(t, BW)
        g[500 : 500 + flight_samples] = 0.0  # spans (flight_samples - 1) ms, first to last sample
        ev = ga.detect_events(t, g, 0.01 * BW, 0.02)
        assert len(ev.toe_offs) == int(counts), flight_samples
        assert not counts or ev.toe_offs[0] == pytest.approx(0.5 - 0.01 * DT)
    assert ga.AnalysisOptions().debounce == ga.EVENT_DEBOUNCE == _core.EVENT_DEBOUNCE == 0.02


def test_gait_cycles_selection() -> None:
    hs = np.array([0.5, 1.5, 2.5, 3.5, 6.5, 7.5, 8.5])  # 3.5 -> 6.5 is an outlier (a stumble)
    to = hs + 0.6
    cyc = ga.gait_cycles(hs, start=1.0, end=8.0, toe_offs=to)
    np.testing.assert_allclose(cyc, [[1.5, 2.5], [2.5, 3.5], [6.5, 7.5]])
    assert len(ga.gait_cycles(hs, start=1.0, end=8.0, toe_offs=to, max_deviation=None)) == 4
    # cycles without a toe off (the foot never left the ground) are dropped
    assert len(ga.gait_cycles(hs, start=1.0, end=8.0, toe_offs=np.array([2.0]))) == 1


# --- normalization


def test_normalize_cycles_exact_mean_and_sd() -> None:
    t = np.arange(0.0, 10.0 + DT / 2, DT)
    cycles = np.array([[1.0, 2.0], [2.0, 3.5], [3.5, 4.7]])  # three durations
    amp = np.array([1.0, 2.0, 4.0])
    x = np.zeros_like(t)
    for (a, b), k in zip(cycles, amp):
        sel = (t >= a) & (t < b)
        x[sel] = k * (t[sel] - a) / (b - a)  # a ramp 0 -> k over each cycle
    x[t >= 4.7] = 0.0
    # continuous at the cycle ends except for the jump back to 0: evaluate up to 99 %
    curves = ga.normalize_cycles(t, x, cycles)
    assert curves.shape == (3, 101)
    pct = np.linspace(0, 1, 101)
    np.testing.assert_allclose(curves[:, :100], amp[:, None] * pct[None, :100], atol=1e-9)
    an_mean = curves[:, :100].mean(axis=0)
    np.testing.assert_allclose(an_mean, 7.0 / 3.0 * pct[:100], atol=1e-9)
    np.testing.assert_allclose(curves[:, :100].std(axis=0, ddof=1), np.std(amp, ddof=1) * pct[:100], atol=1e-9)


def test_analyze_synthetic_walk_metrics() -> None:
    tr = synthetic_walk(duration=12.0)
    an = ga.analyze(tr, transient=1.0)
    m = an.metrics
    d = crossing_offset(0.72)
    # left strikes at 0.3 + 1.2 k (+d): cycles starting at 1.5, 2.7, ..., ending by 12 s
    assert an.n_cycles("l") == 8 and an.n_cycles("r") == 8
    assert m["stride_time"] == pytest.approx(1.2, abs=1e-9)
    assert m["cadence"] == pytest.approx(100.0, abs=1e-6)
    assert m["speed"] == pytest.approx(1.25, abs=1e-9)
    assert m["stride_length"] == pytest.approx(1.5, abs=1e-9)
    assert m["step_length"] == pytest.approx(0.75, abs=1e-9)
    assert m["stance_fraction"] == pytest.approx((0.72 - 2 * d) / 1.2, abs=1e-6)
    assert m["foot_off_pct"] == pytest.approx(100 * (0.72 - 2 * d) / 1.2, abs=1e-4)
    assert m["contra_foot_strike_pct"] == pytest.approx(50.0, abs=1e-4)
    assert m["contra_foot_off_pct"] == pytest.approx(100 * (0.12 - 2 * d) / 1.2, abs=1e-4)
    assert m["first_double_support_fraction"] == pytest.approx((0.12 - 2 * d) / 1.2, abs=1e-6)
    assert m["double_support_fraction"] == pytest.approx(2 * (0.12 - 2 * d) / 1.2, abs=1e-6)
    assert m["symmetry"]["stride_time_si_pct"] == pytest.approx(0.0, abs=1e-6)
    assert m["symmetry"]["stance_fraction_si_pct"] == pytest.approx(0.0, abs=1e-6)
    # the normalized hip follows its phase exactly: 30 deg flexion at heel strike, -30 at 50 %
    hip = an.mean("hip_flexion")
    assert hip[0] == pytest.approx(30.0 * math.cos(2 * math.pi * d / 1.2), abs=1e-3)
    assert hip[50] == pytest.approx(-30.0 * math.cos(2 * math.pi * d / 1.2), abs=1e-3)
    assert an.sd("hip_flexion").max() < 1e-6
    # the GRF is zero in swing and the vertical GRF peaks at 1 BW in mid stance
    g = an.mean("grf_vertical")
    assert g[80] == 0.0 and g.max() == pytest.approx(1.0, abs=1e-4)
    # JSON export is complete and strict
    import json

    json.dumps(an.to_dict(), allow_nan=False)


def test_the_transient_counts_from_the_first_sample() -> None:
    # a recording whose clock started at 100 s: the same cycles as from 0, the same metrics
    tr = synthetic_walk(duration=12.0)
    late = {**tr, "time": tr["time"] + 100.0}
    a, b = ga.analyze(tr, transient=1.0), ga.analyze(late, transient=1.0)
    assert b.n_cycles("l") == a.n_cycles("l") == 8
    assert b.metrics["cadence"] == pytest.approx(a.metrics["cadence"], rel=1e-9)
    assert np.allclose(b.mean("hip_flexion"), a.mean("hip_flexion"), atol=1e-6)


def test_asymmetric_walk_symmetry_index() -> None:
    an = ga.analyze(synthetic_walk(stance_r=0.84), transient=1.0)
    sl, sr = an.metrics["per_side"]["l"]["stance_fraction"], an.metrics["per_side"]["r"]["stance_fraction"]
    assert sr > sl
    assert an.metrics["symmetry"]["stance_fraction_si_pct"] == pytest.approx(200 * (sr - sl) / (sl + sr), rel=1e-9)
    assert ga.symmetry_index(1.0, 1.2) == pytest.approx(100 * 0.2 / 1.1)
    assert math.isnan(ga.symmetry_index(0.0, 0.0))


def test_no_steady_cycles_is_an_error() -> None:
    with pytest.raises(ga.AnalysisError, match="no complete gait cycle"):
        ga.analyze(synthetic_walk(duration=6.0), transient=5.5)


def test_grf_peaks_of_a_known_curve() -> None:
    p = np.linspace(0, 100, 101)
    v = np.where(p <= 60, 0.8 + 0.3 * np.exp(-((p - 15) / 5) ** 2) + 0.4 * np.exp(-((p - 45) / 5) ** 2), 0.0)
    v[:3] = [0.0, 3.0, 0.5]  # an impact spike at 1 %
    fa = np.where(p <= 60, -0.2 * np.sin(np.pi * p / 60), 0.0)
    fa += np.where((p > 30) & (p <= 60), 0.5 * np.sin(np.pi * (p - 30) / 30), 0.0)
    peaks = ga.grf_peaks(v, fa, 60.0, skip_pct=3.0)
    assert peaks["first_peak_pct"] == 15.0 and peaks["first_peak_bw"] == pytest.approx(v[15])
    assert peaks["second_peak_pct"] == 45.0 and peaks["second_peak_bw"] == pytest.approx(v[45])
    assert peaks["midstance_min_bw"] == pytest.approx(v[15:46].min())
    assert peaks["braking_peak_bw"] == pytest.approx(fa[:61].min())
    assert peaks["propulsion_peak_bw"] == pytest.approx(fa[:61].max())
    assert ga.grf_peaks(v, None, 60.0)["first_peak_bw"] == 3.0  # without the skip the spike wins


# --- cost of transport


def test_cost_of_transport_absent_and_from_channel() -> None:
    tr = synthetic_walk()
    an = ga.analyze(tr, transient=1.0)
    assert an.metrics["cost_of_transport"] is None
    assert "metabolic_power" in an.metrics["cost_of_transport_note"]

    tr["metabolic_power"] = np.full_like(tr["time"], 300.0)
    an = ga.analyze(tr, transient=1.0)
    expected = (300.0 + ga.BASAL_RATE * 80.0) / (80.0 * ga.GRAVITY * 1.25)
    assert an.metrics["cost_of_transport"] == pytest.approx(expected, rel=1e-9)
    assert an.metrics["cost_of_transport_j_per_kg_m"] == pytest.approx(expected * ga.GRAVITY, rel=1e-9)
    assert an.metrics["cost_of_transport_muscles"] == pytest.approx(300.0 / (80.0 * ga.GRAVITY * 1.25), rel=1e-9)

    # a plugged-in energy model takes precedence over the channel
    an = ga.analyze(tr, transient=1.0, energy_model=lambda traj: np.full_like(traj["time"], 100.0))
    assert an.metrics["cost_of_transport_muscles"] == pytest.approx(100.0 / (80.0 * ga.GRAVITY * 1.25), rel=1e-9)


def test_cost_of_transport_is_the_summarys_formula() -> None:
    # one formula (core energy::cost_of_transport): the summary's over the whole walk, the
    # analysis's over its window with the mean power and the speed
    s = reflexgait.simulate(duration=3.0, record=False).summary
    f = ga.model_facts()
    cot = _core.cost_of_transport(s["metabolic_energy"], f["basal_rate"], f["total_mass"], f["gravity"], s["sim_time"], s["distance"])
    assert cot == s["cost_of_transport"]
    run = ga.as_run({"time": np.array([0.0, 1.0, 2.0]), "metabolic_power": np.array([200.0, 300.0, 400.0])})
    c = ga.cost_of_transport(run, (0.0, 2.0), 1.25, 80.0)
    assert c["cot"] == _core.cost_of_transport(2.0 * 300.0, ga.BASAL_RATE, 80.0, ga.GRAVITY, 2.0, 2.0 * 1.25)
    assert c["cot_muscles"] == pytest.approx(300.0 / (80.0 * ga.GRAVITY * 1.25), rel=1e-15)


def test_a_dragging_swing_toe_is_no_step_in_the_summary_or_the_analysis(tmp_path: Path) -> None:
    # a weak TA (F_max x 0.4): the swing toe drags with about 5 N (0.6 % of body weight) for 30 ms
    # after each lift-off. The summary counted each drag as a step (185 steps/min) where the
    # analysis, at 1 % of body weight, counts 99; both now read contact by the same threshold
    from modelcopy import edited_model

    model = edited_model(tmp_path / "m", {"muscles.toml": ("[ta]\nf_max = 800.0", "[ta]\nf_max = 320.0")})
    sim = reflexgait.simulate(model=str(model), params="opt-1.3-tolerant", duration=25.0)
    s = sim.summary
    assert s["walked"], s
    sim.save(tmp_path / "run")
    m = ga.analyze(tmp_path / "run").metrics
    # the summary counts the transient too (docs/analysis.md): within 3 %, where it was 87 % off
    assert s["cadence"] == pytest.approx(m["cadence"], rel=0.03), (s["cadence"], m["cadence"])
    assert s["stance_fraction"] == pytest.approx(m["stance_fraction"], abs=0.02), (s["stance_fraction"], m["stance_fraction"])
    # as many steps as the distance walked holds at the step length
    assert s["steps"] * s["step_length"] == pytest.approx(s["distance"], rel=0.05), s
    # a drag is there: contact under 1 % of body weight, in the swing the controller has
    bw = ga.model_facts()["total_mass"] * ga.model_facts()["gravity"]
    f, stance = sim.trajectory["grf_y_l"], sim.trajectory["stance_l"]
    assert np.any((f > 0) & (f < 0.01 * bw) & (stance == 0)), "the drag this test is about is gone"


# --- statistics against hand-computed values


def test_pearson_rmse_within() -> None:
    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([2.0, 4.0, 5.0, 9.0])
    # deviations (-1.5, -0.5, 0.5, 1.5) and (-3, -1, 0, 4): sum of products 11, squares 5 and 26
    assert ga.pearson_r(a, b) == pytest.approx(11.0 / math.sqrt(5.0 * 26.0), rel=1e-12)
    assert ga.rmse(a, b) == pytest.approx(math.sqrt((1 + 4 + 4 + 25) / 4), rel=1e-12)
    assert ga.fraction_within(a, b, np.array([1.0, 1.0, 2.0, 1.0])) == 0.5
    assert math.isnan(ga.pearson_r(a, np.ones(4)))


def test_lowpass_passes_slow_and_removes_fast() -> None:
    fs = 1000.0
    t = np.arange(0.0, 2.0, 1.0 / fs)
    slow = np.sin(2 * np.pi * 2.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 200.0 * t)
    y = ga.lowpass(slow + fast + 3.0, fs, 20.0)
    core = slice(200, -200)
    np.testing.assert_allclose(y[core], (slow + 3.0)[core], atol=0.01)  # zero lag, no gain change
    with pytest.raises(ga.AnalysisError):
        ga.lowpass(slow, fs, 600.0)
    # the forward-backward pair is -3 dB at its cutoff (Winter's correction), and steeper beyond
    for fc in (20.0, 50.0):
        at = ga.lowpass(np.sin(2 * np.pi * fc * t), fs, fc)[core]
        np.testing.assert_allclose(np.abs(at).max(), 1 / np.sqrt(2), rtol=0.01)
        beyond = ga.lowpass(np.sin(2 * np.pi * 4 * fc * t), fs, fc)[core]
        assert np.abs(beyond).max() < 0.01


# --- angle convention


def test_clinical_angles_of_known_poses() -> None:
    deg = np.radians
    a, k, h = ga.clinical_angles(deg(90.0), deg(180.0), deg(180.0))
    assert (float(a), float(k), float(h)) == pytest.approx((0.0, 0.0, 0.0))  # upright standing
    a, k, h = ga.clinical_angles(deg(110.0), deg(120.0), deg(150.0))
    assert float(a) == pytest.approx(-20.0)  # 20 deg plantarflexion
    assert float(k) == pytest.approx(60.0)   # 60 deg knee flexion
    assert float(h) == pytest.approx(30.0)   # 30 deg hip flexion
    _, _, h = ga.clinical_angles(deg(90.0), deg(180.0), deg(195.0))
    assert float(h) == pytest.approx(-15.0)  # hip extension


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    """Unsigned angle between two vectors [rad]."""
    return math.acos(max(-1.0, min(1.0, float(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v))))))


@pytest.mark.parametrize(
    ("pose", "expected"),
    [
        # (psi_hat, psi_thigh, psi_shank, psi_foot) in degrees -> (dorsiflexion, knee flexion, hip flexion)
        ((0, 0, 0, 0), (0, 0, 0)),
        ((0, 30, 30, 30), (0, 0, 30)),      # leg swung forward, straight: hip flexion
        ((0, 0, -40, -40), (0, 40, 0)),     # shank folded back: knee flexion
        ((0, 0, 0, 15), (15, 0, 0)),        # toes up: dorsiflexion
        ((0, 0, -10, 0), (10, 10, 0)),      # shank leaning forward over a flat foot: dorsiflexion
        ((-10, 0, 0, 0), (0, 0, 10)),       # trunk leaning forward over a vertical thigh: hip flexion
        ((0, -15, -15, -35), (-20, 0, -15)),  # leg behind, toes down: hip extension, plantarflexion
    ],
)
def test_interior_angles_match_the_geometry(pose: tuple[float, ...], expected: tuple[float, float, float]) -> None:
    ph, pt, ps, pf = np.radians(pose)
    phi_a, phi_k, phi_h = ga.interior_angles(ph, pt, ps, pf)
    dors, knee, hip = ga.clinical_angles(phi_a, phi_k, phi_h)
    assert (float(dors), float(knee), float(hip)) == pytest.approx(expected, abs=1e-9)
    # independent check from the stick figure's points: knee and hip interior angles are the
    # angles at the joint between the two segments (for poses within 0..180 deg)
    q = {"q_x_hip": 0.0, "q_y_hip": 1.0, "q_psi_hat": ph}
    for s in ("l", "r"):
        q.update({f"q_psi_thigh_{s}": pt, f"q_psi_shank_{s}": ps, f"q_psi_foot_{s}": pf})
    p = body_points(q)
    assert _angle(p["hip"] - p["knee_l"], p["ankle_l"] - p["knee_l"]) == pytest.approx(min(phi_k, 2 * np.pi - phi_k), abs=1e-9)
    assert _angle(p["head"] - p["hip"], p["knee_l"] - p["hip"]) == pytest.approx(min(phi_h, 2 * np.pi - phi_h), abs=1e-9)
    assert _angle(p["knee_l"] - p["ankle_l"], p["ball_l"] - p["ankle_l"]) == pytest.approx(phi_a, abs=1e-9)


def test_interior_angles_reproduce_the_core_channels() -> None:
    tr = reflexgait.simulate(duration=0.5).trajectory
    assert tr is not None
    for s in ("l", "r"):
        a, k, h = ga.interior_angles(tr["q_psi_hat"], tr[f"q_psi_thigh_{s}"], tr[f"q_psi_shank_{s}"], tr[f"q_psi_foot_{s}"])
        np.testing.assert_allclose(a, tr[f"phi_ankle_{s}"], atol=1e-12)
        np.testing.assert_allclose(k, tr[f"phi_knee_{s}"], atol=1e-12)
        np.testing.assert_allclose(h, tr[f"phi_hip_{s}"], atol=1e-12)
    np.testing.assert_allclose(tr["theta_trunk"], -tr["q_psi_hat"], atol=1e-12)


# --- runs on disk


def test_load_run_and_terrain(tmp_path) -> None:  # type: ignore[no-untyped-def]
    result = reflexgait.simulate(duration=0.3)
    result.save(tmp_path / "run")
    run = ga.load_run(tmp_path / "run")
    # the run reads back as it was simulated: summary, and every channel bitwise (npz)
    assert run.summary == result.summary and run.summary["walked"] and run.summary["sim_time"] == 0.3
    np.testing.assert_array_equal(run.terrain_points, [[0.0, 0.0]])
    assert set(result.trajectory or {}) == set(run.trajectory)
    for k, v in (result.trajectory or {}).items():
        np.testing.assert_array_equal(run.trajectory[k], v, err_msg=k)
    pts = np.array([[0.0, 0.0], [1.0, 0.1], [2.0, 0.1]])
    np.testing.assert_allclose(ga.ground_height(pts, [-1.0, 0.5, 1.5, 3.0]), [0.0, 0.05, 0.1, 0.1])
    (tmp_path / "run" / "trajectory.npz").unlink()
    run_csv = ga.load_run(tmp_path / "run")  # falls back to the CSV
    np.testing.assert_allclose(run_csv.time, run.time)
    with pytest.raises(FileNotFoundError):
        ga.load_run(tmp_path / "missing")


def test_a_summary_that_is_no_summary_and_a_trajectory_cut_at_a_row_are_named(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import shutil

    run = tmp_path / "run"
    reflexgait.simulate(duration=1.0).save(run)
    s = run / "summary.json"
    good = s.read_text()
    for text, message in (("[1, 2, 3]", "not a run summary reflexgait wrote (a JSON object of its keys), got a JSON list"),
                          ("null", "got a JSON NoneType"),
                          ('{"walked": "banana"}', "walked: must be true or false, got 'banana'"),
                          ('{"walked": true, "sim_time": -1}', "sim_time: must be at least 0, got -1"),
                          ('{"sim_time": "8"}', "sim_time: must be a finite number, got '8'"),
                          ('{"fall_reason": 3}', "fall_reason: must be null or a reason, got 3")):
        s.write_text(text)
        with pytest.raises(ga.AnalysisError, match=re.escape(f"{s}") + ".*" + re.escape(message)):
            ga.load_run(run)
    s.write_text(good)
    # a CSV cut at a row's end parses, and would read as a shorter walk: the summary's length tells
    (run / "trajectory.npz").unlink()
    lines = (run / "trajectory.csv").read_text().splitlines(keepends=True)
    (run / "trajectory.csv").write_text("".join(lines[:501]))
    with pytest.raises(ga.AnalysisError, match=re.escape(f"{run / 'trajectory.csv'}: ends at t = 0.499 s, but {s} says the walk lasted 1 s: the file is cut short")):
        ga.load_run(run)
    # the whole file, less its last sample's row, is within one sample of the end: read
    (run / "trajectory.csv").write_text("".join(lines[:-1]))
    assert ga.load_run(run).time[-1] == pytest.approx(0.999)
    shutil.rmtree(run)


def test_a_corrupt_or_truncated_trajectory_is_named_without_numpys_advice(tmp_path) -> None:  # type: ignore[no-untyped-def]
    reflexgait.simulate(duration=0.3).save(tmp_path / "run")
    npz, csv = tmp_path / "run" / "trajectory.npz", tmp_path / "run" / "trajectory.csv"
    npz.write_bytes(b"garbage" * 10)
    with pytest.raises(ga.AnalysisError, match=r"trajectory.npz: not a trajectory archive reflexgait wrote, or a truncated one") as e:
        ga.load_run(tmp_path / "run")
    assert "pickle" not in str(e.value)
    npz.unlink()
    text = csv.read_text()
    csv.write_text(text[: len(text) // 2 + 7])  # cut inside a row
    with pytest.raises(ga.AnalysisError, match=r"trajectory.csv: not a trajectory table reflexgait wrote, or a truncated one") as e:
        ga.load_run(tmp_path / "run")
    assert "usecols" not in str(e.value)


def test_a_value_that_is_not_finite_is_named_by_channel_and_time(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # a walk writes finite values only: a NaN put in by hand would pass into every mean and R
    reflexgait.simulate(duration=0.3).save(tmp_path / "run")
    npz = tmp_path / "run" / "trajectory.npz"
    traj = dict(np.load(npz))
    assert all(np.isfinite(v).all() for v in traj.values())
    t = traj["time"]
    traj["phi_knee_l"] = traj["phi_knee_l"].copy()
    traj["phi_knee_l"][[120, 130]] = [np.nan, np.inf]
    np.savez(npz, **traj)
    with pytest.raises(ga.AnalysisError, match=rf"run: channel 'phi_knee_l' holds 2 value\(s\) that are not finite, the first nan at sample 120, t = {t[120]:.6g} s") as e:
        ga.load_run(tmp_path / "run")
    assert cli.main(["analyze", str(tmp_path / "run")]) == 2
    # arrays in memory are checked as a folder's are, without a folder to name
    mem = {k: v.copy() for k, v in traj.items()}
    mem["phi_knee_l"][130] = 0.0
    with pytest.raises(ga.AnalysisError, match=r"^channel 'phi_knee_l' holds 1 value\(s\)"):
        ga.as_run(mem)
    assert "run:" in str(e.value)


def test_model_facts_come_from_the_runs_own_model(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from modelcopy import edited_model

    model = edited_model(tmp_path / "heavy", {"segments.toml": ("mass = 53.5", "mass = 60.0")})
    result = reflexgait.simulate(duration=0.3, model=model)
    result.save(tmp_path / "run")
    run = ga.load_run(tmp_path / "run")
    assert ga.model_facts(run)["total_mass"] == pytest.approx(86.5)
    assert ga.body_mass_of(ga.as_run(result)) == pytest.approx(86.5)
    # the built-in model when a run has no configuration at all
    assert ga.model_facts(ga.as_run(dict(result.trajectory)))["total_mass"] == ga.BODY_MASS == 80.0
    # a configuration without the embedded model is not guessed at
    cfg = tmp_path / "run" / "config.resolved.toml"
    cfg.write_text('format = 1\n[run]\nmodel = "builtin:gh2010"\n[terrain]\npoints = [[0.0, 0.0]]\n')
    with pytest.raises(ga.AnalysisError, match=r"no \[model\] tables"):
        ga.model_facts(ga.load_run(tmp_path / "run"))
    # nor is the model of a run folder that lost its configuration, or of a damaged result
    cfg.unlink()
    with pytest.raises(ga.AnalysisError, match=r"config.resolved.toml: not found; the run's model is unknown"):
        ga.model_facts(ga.load_run(tmp_path / "run"))
    with pytest.raises(ga.AnalysisError, match=r"not valid TOML"):
        ga.as_run(reflexgait.SimResult(result.summary, result.trajectory, "[run\n"))


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"transient": "1"}, r"^<options>: transient: must be a finite number >= 0 \[s\], got '1'$"),
        ({"n_points": 50.5}, r"^<options>: n_points: must be an integer in \[3, 1001\], got 50.5$"),
        # an upper bound: 10^7 points took the whole memory of the machine
        ({"n_points": 1002}, r"^<options>: n_points: must be an integer in \[3, 1001\], got 1002$"),
        # below about 1e-6 Hz the filter's design is singular (numpy's LinAlgError reached the user)
        ({"grf_lowpass_hz": 1e-8}, r"^<options>: grf_lowpass_hz: must be a frequency >= 0.1 \[Hz\] or None, got 1e-08$"),
        ({"max_cycle_deviation": -1.0}, r"^<options>: max_cycle_deviation: must be a fraction > 0"),
        ({"grf_lowpass_hz": math.nan}, r"^<options>: grf_lowpass_hz: must be a frequency >= 0.1 \[Hz\]"),
        ({"threshold": True}, r"^<options>: threshold: must be a number in \(0, 1\)"),
    ],
)
def test_analysis_options_of_the_wrong_type_or_range_are_named(kw: dict, message: str) -> None:
    with pytest.raises(ga.AnalysisError, match=message):
        ga.AnalysisOptions(**kw).validate()


def test_no_human_data_folder_is_said_so_not_a_type_error() -> None:
    from reflexgait import humandata as hd

    for load in (hd.load_normative, hd.load_onoff, hd.load_gait_parameters):
        with pytest.raises(ga.AnalysisError, match=r"no human data folder found: set \$REFLEXGAIT_HUMANDATA"):
            load(None)


def test_speed_and_stride_per_body_height_are_at_the_models_own_size() -> None:
    m = ga.analyze(synthetic_walk(), transient=1.0).metrics
    facts = ga.model_facts()
    h = facts["shank_length"] + facts["thigh_length"] + facts["hat_length"]
    assert m["body_height"] == ga.body_height(facts) == pytest.approx(1.8)
    assert m["speed_per_height"] == pytest.approx(m["speed"] / h)
    assert m["stride_length_per_height"] == pytest.approx(m["stride_length"] / h)
    # arrays carry no model: their body's height is given, as its mass is
    m2 = ga.analyze(synthetic_walk(), transient=1.0, body_height=1.72).metrics
    assert m2["body_height"] == 1.72 and m2["speed_per_height"] == pytest.approx(m["speed"] / 1.72)
    with pytest.raises(ga.AnalysisError, match=r"<options>: body_height: must be a finite number > 0 \[m\]"):
        ga.analyze(synthetic_walk(), transient=1.0, body_height=-1.0)
