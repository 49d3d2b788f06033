"""experiments/rederive.py, the script that derives the shipped sets: it writes a set that loads, and
--minutes bounds a search by wall time."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

import reflexgait
from reflexgait import humandata as hd

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "experiments" / "rederive.py"
pytestmark = pytest.mark.skipif(hd.default_reference_file() is None, reason="no human data folder")


def _run(out: Path, *extra: str) -> dict:
    cmd = [sys.executable, str(SCRIPT), "--start", "paper", "--speed", "1.3", "--duration", "3",
           "--popsize", "4", "--seed", "3", "--out", str(out), *extra]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return tomllib.loads((out / "best_params.toml").read_text())


def test_a_search_writes_a_set_that_simulate_accepts(tmp_path: Path) -> None:
    params = _run(tmp_path / "two", "--generations", "2")
    assert params["controller"] == "gh2010" and params["provenance"]["generations"] == 2
    assert params["provenance"]["start_params"] == "paper"
    r = reflexgait.simulate(params=str(tmp_path / "two" / "best_params.toml"), duration=1.0, record=False)
    assert r.summary["sim_time"] > 0.5


def test_minutes_stops_the_search(tmp_path: Path) -> None:
    # a budget already spent: no generation runs, and the start is the best set
    params = _run(tmp_path / "none", "--generations", "50", "--minutes", "0")
    assert params["provenance"]["generations"] == 0
    paper = {p["name"]: p["value"] for p in reflexgait._core.controller_params("gh2010", "paper") if p["free"]}
    assert all(params["values"][k] == v for k, v in paper.items())


def test_minutes_stops_a_running_search(tmp_path: Path) -> None:
    # a budget of 6 s: the search stops after the generation that crosses it, well before the 200
    # it was given (each takes about 0.1 s here, and the start's walks take under a second)
    params = _run(tmp_path / "short", "--generations", "200", "--minutes", "0.1")
    assert 1 <= params["provenance"]["generations"] < 200


def _module() -> ModuleType:
    import importlib.util

    spec = importlib.util.spec_from_file_location("rederive", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(mod)
    return mod


# a scored walk inside every band, with the R of the four curves against the reference
WALK = {"walked": True, "r_hip": 0.95, "r_knee": 0.99, "r_ankle": 0.93, "r_grf": 0.97, "cadence": 110.0, "stance": 0.62,
        "peak1": 1.1, "impact50": 1.4, "impact_raw": 2.0, "knee_max_deg": 178.0, "short_phases": 0, "heel_strike": 1.0,
        "ball_off": 1.0, "speed": 1.2}


def test_the_moment_weight_costs_one_minus_r_of_each_joint_moment() -> None:
    mod = _module()
    w = {**WALK, "r_hip_moment": 0.8, "r_knee_moment": 0.3, "r_ankle_moment": 0.99}
    costs = [mod.Scorer("gh2010", "opt-1.3", ["G_SOL"], 1.2, 3.0, [], moment_weight=k).cost(w, 0) for k in (0.0, 10.0)]
    assert costs[1] - costs[0] == pytest.approx(10.0 * ((1 - 0.8) + (1 - 0.3) + (1 - 0.99)))


def test_a_second_reference_costs_one_minus_r_against_it() -> None:
    mod = _module()
    w = {**WALK, "r_hip_also": 0.97, "r_knee_also": 0.96, "r_ankle_also": 0.9, "r_grf_also": 0.98}
    one = mod.Scorer("gh2010", "opt-1.3", ["G_SOL"], 1.2, 3.0, []).cost(w, 0)
    two = mod.Scorer("gh2010", "opt-1.3", ["G_SOL"], 1.2, 3.0, [], also_reference="winter2009_appendixA_subject.csv", also_weight=5.0)
    assert two.ref2 is not None and two.cost(w, 0) - one == pytest.approx(5.0 * (0.03 + 0.04 + 0.1 + 0.02))
    # a walk it cannot compare costs as an R of -1
    assert two.cost({**w, "r_knee_also": None}, 0) - one == pytest.approx(5.0 * (0.03 + 2.0 + 0.1 + 0.02))

    # and a walk reads the second data set's R as the analysis of the same walk gives them
    from reflexgait.analysis import AnalysisOptions, analyze

    sc = mod.Scorer("gh2010", "opt-1.3", ["G_SOL"], 1.2, 10.0, [], also_reference="winter2009_appendixA_subject.csv")
    got = sc.walk([1.3])
    r = reflexgait.simulate("gh2010", params="opt-1.3", duration=10.0, overrides={"G_SOL": 1.3})
    rows = {x["variable"]: x["r"] for x in hd.compare_kinematics(analyze(r, AnalysisOptions(transient=sc.transient)), sc.ref2)}
    assert {k: got[f"{k}_also"] for k in mod.R_KEYS} == {k: rows[v] for k, v in mod.R_KEYS.items()}
    assert all(0.5 < got[f"{k}_also"] <= 1.0 for k in mod.R_KEYS), got


def test_a_stopped_search_keeps_its_best_set(tmp_path: Path) -> None:
    # killed mid-run (SIGKILL: no handler runs), the best set so far is already on disk, and it
    # loads; the checkpoint resumes the same command
    import signal
    import time

    out = tmp_path / "killed"
    cmd = [sys.executable, str(SCRIPT), "--start", "paper", "--speed", "1.3", "--duration", "3",
           "--popsize", "4", "--seed", "3", "--generations", "100000", "--out", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120.0
        while not (out / "checkpoint.pkl").exists() and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.1)
        time.sleep(0.5)
        assert p.poll() is None, p.communicate()[1][-2000:]
    finally:
        p.send_signal(signal.SIGKILL)
        p.communicate()
    params = tomllib.loads((out / "best_params.toml").read_text())
    # the start until a generation beats it, then that generation's best
    assert isinstance(params["provenance"]["generations"], int) and (out / "best.json").exists()
    r = reflexgait.simulate(params=str(out / "best_params.toml"), duration=1.0, record=False)
    assert r.summary["sim_time"] > 0.5


def _feasible_search() -> ModuleType:
    import importlib.util

    spec = importlib.util.spec_from_file_location("feasible_search", ROOT / "experiments" / "feasible_search.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_feasible_search_keeps_only_sets_that_meet_every_target() -> None:
    fs = _feasible_search()
    good = {"walked": True, "short_phases": 0, "r_hip": 0.975, "r_knee": 0.99, "r_ankle": 0.95, "r_grf": 0.97,
            "cadence": 108.0, "stance": 0.61, "peak1": 1.1, "impact50": 1.4, "impact_raw": 2.0}
    assert fs.meets_targets(good)
    for key, bad in (("r_hip", 0.971), ("r_knee", 0.95), ("r_ankle", 0.924), ("r_grf", None), ("cadence", 120.0), ("stance", 0.58),
                     ("peak1", 1.4), ("impact50", 1.6), ("impact_raw", 3.1), ("short_phases", 1), ("walked", False)):
        assert not fs.meets_targets({**good, key: bad}), key


def test_the_feasible_search_writes_its_rounds_and_continues_them(tmp_path: Path) -> None:
    out = tmp_path / "s.pkl"
    cmd = [sys.executable, str(ROOT / "experiments" / "feasible_search.py"), "--duration", "10", "--per-round", "2", "--scenarios", "robust",
           "--seed", "2", "--out", str(out)]
    for rounds in ("1", "2"):
        p = subprocess.run([*cmd, "--rounds", rounds], capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr[-2000:]
        # the second command continues the first's search: round 1 only
        assert f"round {int(rounds) - 1}: " in p.stdout
        assert ("round 0: " in p.stdout) == (rounds == "1")
    import pickle

    state = pickle.loads(out.read_bytes())
    assert len(state["walked"]) == 2 and state["names"][0] == "G_GAS" and all(0 <= n <= 2 for n in state["walked"])
    # a search continues as it began: another seed is refused, naming it
    p = subprocess.run([*cmd[:-4], "--seed", "3", "--out", str(out), "--rounds", "3"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and f"--out {out} holds a search with --seed 2" in p.stderr, p.stderr
    assert len(pickle.loads(out.read_bytes())["walked"]) == 2


def test_the_feasible_search_start_targets_keep_what_the_start_meets() -> None:
    fs = _feasible_search()
    start = {"walked": True, "r_hip": 0.960, "r_knee": 0.993, "r_ankle": 0.956, "r_grf": 0.971}
    floors = fs.start_targets(start, 0.004)
    # a target the start meets stays the target's floor; one it misses becomes the start's R less the slack
    assert floors == {"r_hip": pytest.approx(0.956), "r_knee": fs.R_MIN["r_knee"], "r_ankle": fs.R_MIN["r_ankle"], "r_grf": fs.R_MIN["r_grf"]}
    good = {"walked": True, "short_phases": 0, "r_hip": 0.957, "r_knee": 0.98, "r_ankle": 0.93, "r_grf": 0.96,
            "cadence": 108.0, "stance": 0.61, "peak1": 1.1, "impact50": 1.4, "impact_raw": 2.0}
    assert fs.meets_targets(good, floors) and not fs.meets_targets(good)
    assert not fs.meets_targets({**good, "r_hip": 0.955}, floors)
    # a target the start meets by less than the slack keeps the target as its floor
    assert fs.start_targets({**start, "r_knee": 0.973}, 0.004)["r_knee"] == fs.R_MIN["r_knee"]
    with pytest.raises(SystemExit):
        fs.start_targets({"walked": False}, 0.004)


def test_the_feasible_search_moves_every_candidate_by_the_same_draws() -> None:
    fs = _feasible_search()
    a, b = fs.perturbations(50, 40, 0.02, 8), fs.perturbations(50, 40, 0.02, 8)
    assert a.shape == (50, 40) and np.array_equal(a, b)
    assert abs(a.std() - 0.02) < 0.002 and not np.array_equal(a, fs.perturbations(50, 40, 0.02, 9))


def test_the_feasible_search_counts_the_starts_falls_when_moved(tmp_path: Path) -> None:
    cmd = [sys.executable, str(ROOT / "experiments" / "feasible_search.py"), "--duration", "10", "--per-round", "2", "--scenarios", "robust",
           "--targets", "start", "--fragility", "3", "--fragility-sigma", "0.3", "--rounds", "1", "--out", str(tmp_path / "f.pkl")]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    # values moved by 30 % make the default fall: the count comes from walks, not from the start's own
    m = re.search(r"and on (\d) of 3 moved by 0.3", p.stdout)
    assert m is not None and int(m.group(1)) >= 1, p.stdout
    assert re.search(r"R floors .*r_hip 0\.9\d\d", p.stdout), p.stdout


def test_a_reference_without_a_scored_curve_is_refused(tmp_path: Path) -> None:
    # Bovi's table without its GRF columns: the cost would score no GRF R and rank every set alike
    src = hd.default_reference_file()
    assert src is not None
    lines = [ln for ln in src.read_text().splitlines() if not ln.startswith("#")]
    header = lines[0].split(",")
    keep = [j for j, h in enumerate(header) if not h.startswith("grf_")]
    (tmp_path / "angles.csv").write_text("\n".join(",".join(ln.split(",")[j] for j in keep) for ln in lines) + "\n")
    p = subprocess.run([sys.executable, str(ROOT / "experiments" / "rederive.py"), "--duration", "6", "--popsize", "4", "--generations", "1",
                        "--reference", str(tmp_path / "angles.csv"), "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and p.stderr.strip().endswith("angles.csv: no column for a curve the cost scores (grf_vertical: one of grf_vertical_bw)"), p.stderr
    assert not (tmp_path / "out").exists()


def test_the_feasible_search_refuses_bad_input_in_one_line(tmp_path: Path) -> None:
    script = str(ROOT / "experiments" / "feasible_search.py")
    for args, message in (
        (["--start", "nope", "--out", str(tmp_path / "a.pkl")], 'params: "nope" is neither a parameter set shipped for gh2010'),
        (["--duration", "5", "--out", str(tmp_path / "a.pkl")], "--duration must be at least 10 s"),
        (["--out", str(tmp_path / "no" / "a.pkl")], f"--out {tmp_path / 'no' / 'a.pkl'}: no folder {tmp_path / 'no'} to write it in"),
    ):
        p = subprocess.run([sys.executable, script, *args], capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr, p.stderr
