"""The default sets walk like people: shape against Bovi et al. 2011 and physiological bands.

The bounds are the fidelity targets (docs/validation.md) where the set meets them; where it does
not yet, the bound is the measured value less a small margin, so the test guards what was
reached and the docs say what is missing. A 30 s walk after a 5 s transient; the 60 s figures in
docs/validation.md differ from these by a few thousandths.
"""

from __future__ import annotations

import math

import pytest

import reflexgait
from reflexgait import humandata as hd
from reflexgait.analysis import AnalysisOptions, analyze

REF = hd.default_reference_file()
pytestmark = pytest.mark.skipif(REF is None, reason="no human data folder")

# set -> (minimum R for hip, knee, ankle, vertical GRF)
R_MIN = {
    # measured over this test's 30 s: 0.961 / 0.994 / 0.960 / 0.975 (targets 0.97 / 0.97 / 0.92 / 0.95)
    ("gh2010", None): {"hip_flexion": 0.95, "knee_flexion": 0.97, "ankle_dorsiflexion": 0.92, "grf_vertical": 0.95},
}


@pytest.fixture(scope="module", params=sorted(R_MIN, key=str))
def walk(request: pytest.FixtureRequest) -> tuple[tuple[str, str | None], reflexgait.SimResult, object]:
    controller, params = request.param
    r = reflexgait.simulate(controller=controller, params=params, duration=30.0)
    assert r.summary["walked"], r.summary
    return request.param, r, analyze(r, AnalysisOptions(transient=5.0))


def test_joint_angles_and_vertical_grf_have_the_human_shape(walk) -> None:  # type: ignore[no-untyped-def]
    key, _, an = walk
    rows = {row["variable"]: row["r"] for row in hd.compare_kinematics(an, hd.load_normative(REF))}
    for var, lo in R_MIN[key].items():
        assert rows[var] >= lo, f"{key}: R {var} = {rows[var]:.3f} < {lo}"


def test_gait_measures_lie_in_the_physiological_bands(walk) -> None:  # type: ignore[no-untyped-def]
    key, r, an = walk
    m = an.metrics
    # cadence within Bovi's natural-speed adults' mean +- 1 SD, read from the data (the target's
    # 101-119 rounds it); stance and the first peak in the targets' bands (docs/validation.md),
    # which are wider than 1 SD of people's (62.6 +- 2.0 %, 1.08 +- 0.08 BW): below for stance,
    # above for the peak, which rises with speed; the impact bounds are the targets' own, since
    # the human data give no transient
    people = hd.load_gait_parameters(REF.parent / "gait_parameters.csv")
    mean, sd = people["cadence"]
    assert sd is not None and mean - sd <= m["cadence"] <= mean + sd, (key, m["cadence"], people["cadence"])
    assert 0.59 <= m["stance_fraction"] <= 0.66, (key, m["stance_fraction"])
    assert 1.0 <= m["grf_first_peak_bw"] <= 1.35, (key, m["grf_first_peak_bw"])
    # as a force plate reads it (50 Hz zero-lag Butterworth, -3 dB at 50 Hz); target 1.6: 1.52 over
    # 60 s, 1.53 over the 30 s of this test
    assert m["impact_peak_50hz_bw"] <= 1.60, (key, m["impact_peak_50hz_bw"])
    assert m["impact_peak_bw"] <= 3.0, (key, m["impact_peak_bw"])
    knee_max = max(float(r.trajectory[f"phi_knee_{s}"].max()) for s in "lr")
    # no hyperextension beyond the first degree of the soft limit at 180 deg, which the knee
    # touches at the end of swing (opt-1.3: 179.8 deg, the two sets before it 179.7 and 180.9; the
    # defect-era sets reached 185)
    assert math.degrees(knee_max) <= 182.0, (key, math.degrees(knee_max))
    # every landing on the heel, and no stance-flag chatter
    assert r.summary["short_phases"] == 0 and r.summary["heel_strike_fraction"] == 1.0, r.summary


# muscle -> (largest |onset| and |offset| difference from the EMG on/off table [% cycle], least
# agreement with it): the target's 10 % where it is met; where not, the measured over this test's
# 30 s plus a margin (and the agreement the measured less one) (SOL +14.6 / +4.9, GAS +16.4 / -1.3, VAS +15.1 / +4.6, GLU +7.7 / +10.1:
# docs/validation.md says why the stance muscles start late), agreement measured 0.81 / 0.95 /
# 0.83 / 0.70 / 0.76
EMG_BOUNDS = {
    "sol": ((17.0, 10.0), 0.78),
    "ta": ((10.0, 10.0), 0.92),
    "gas": ((18.0, 10.0), 0.80),
    "vas": ((17.0, 10.0), 0.67),
    "glu": ((10.0, 12.0), 0.72),
}


def test_muscle_timing_against_the_emg_onoff_table(walk) -> None:  # type: ignore[no-untyped-def]
    key, _, an = walk
    onoff = hd.default_onoff_file()
    assert onoff is not None
    rows = {row["muscle"]: row for row in hd.compare_emg(an, None, hd.load_onoff(onoff))}
    for m, ((on_max, off_max), agree_min) in EMG_BOUNDS.items():
        row = rows[m]
        on, off = max(abs(v) for v in row["onoff_onset"]), max(abs(v) for v in row["onoff_offset"])
        assert on <= on_max and off <= off_max and row["onoff_agreement"] >= agree_min, (key, m, on, off, row["onoff_agreement"])
