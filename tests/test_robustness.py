"""The robustness suite: the scan finds the survival boundary below the first fall and reports
islands above it, runs are deterministic, files are written."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

import reflexgait
from reflexgait import robustness as rb

# what a stand-in walk reports beside "walked": far enough past every disturbance
REACHED = {"distance": 30.0, "mean_speed": 1.2}
SMALL = dict(duration=10.0, at_x=3.0, at_t=3.0, grid_points=10, refine_steps=3, rough_levels=(0.01, 0.05), seeds=2, phases=2)


def test_scan_finds_the_boundary_below_the_first_fall(monkeypatch: pytest.MonkeyPatch) -> None:
    # a stand-in walker: steps up to 6.3 cm, pushes up to 321 N; steps down up to 5.2 cm and again
    # from 10 to 12 cm (an island a bisection could land on); nothing else
    def ok(text: str) -> bool:
        if m := re.search(r"height = (-?[0-9.e-]+)", text):
            h = float(m.group(1))
            return h <= 0.063 if h >= 0 else (-h <= 0.052 or 0.10 <= -h <= 0.121)
        if m := re.search(r"force = ([0-9.e-]+)", text):
            return float(m.group(1)) <= 321.0
        return "nominal" in text or text == "format = 1\n"

    def fake(controller, params, scenarios, suite, model, threads):  # type: ignore[no-untyped-def]
        return [{"walked": ok(text), **REACHED} for _, text in scenarios]

    monkeypatch.setattr(rb, "_walks", fake)
    s = rb.Suite(grid_points=40, refine_steps=6)
    r = rb.run_suite(suite=s)
    fam = {f["family"]: f for f in r["families"]}
    up, down, push = fam["step up"], fam["step down"], fam["forward push"]
    assert up["max_survived"] <= 0.063 < up["max_survived"] + up["resolution"]
    assert up["first_fall"] - up["max_survived"] <= up["resolution"] + 1e-12
    assert up["largest_survived"] == pytest.approx(0.063, abs=up["grid_step"])
    assert down["max_survived"] <= 0.052 < down["max_survived"] + down["resolution"]
    assert down["largest_survived"] == pytest.approx(0.12, abs=1e-9)  # the island is reported, not taken for the tolerance
    assert push["max_survived"] <= 321.0 < push["max_survived"] + push["resolution"]
    assert fam["uphill"]["max_survived"] == 0.0 and fam["uphill"]["largest_survived"] == 0.0
    assert all(x["success_rate"] == 0.0 for x in r["rough"])
    md = rb.to_markdown(r)
    assert "12.0 cm (after a fall)" in md
    phased = {(x["family"], x["magnitude"]): x["successes"] for x in r["phased"]}
    assert phased[("step up", 0.05)] == phased[("forward push", 100.0)] == 12 and phased[("uphill", 0.02)] == 0


def test_the_phase_test_meets_each_magnitude_across_one_stride(monkeypatch: pytest.MonkeyPatch) -> None:
    # a stand-in walker that survives a step only where it meets it in the first 0.5 m, and a push
    # only in the first 0.3 s: of 12 onsets spread over 1.3 m and 1.05 s, 5 and 4
    def ok(text: str) -> bool:
        if m := re.search(r"x = ([0-9.e-]+)\nheight", text):
            return float(m.group(1)) < 5.0 + 0.5
        if m := re.search(r"time = ([0-9.e-]+)", text):
            return float(m.group(1)) < 5.0 + 0.3
        return "terrain.slope" not in text

    monkeypatch.setattr(rb, "_walks", lambda c, p, scenarios, *a: [{"walked": ok(t), **REACHED} for _, t in scenarios])
    r = rb.run_suite(suite=rb.Suite(grid_points=4, refine_steps=1))
    got = {(x["family"], x["magnitude"]): (x["successes"], x["phases"]) for x in r["phased"]}
    assert got[("step up", 0.03)] == got[("step down", 0.05)] == (5, 12)
    assert got[("forward push", 100.0)] == got[("backward push", 100.0)] == (4, 12)
    assert got[("uphill", 0.02)] == (0, 12)
    assert "| step down 5 cm | 5/12 |" in rb.to_markdown(r)
    # the set is named even when the default was walked
    assert "parameters `opt-1.3 (default)`" in rb.to_markdown(r) and "met at 12 points of the stride" in rb.to_markdown(r)


def test_a_walker_that_survives_everything_is_reported_as_or_more(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rb, "_walks", lambda c, p, scenarios, *a: [{"walked": True, **REACHED} for _ in scenarios])
    r = rb.run_suite(suite=rb.Suite(grid_points=8, refine_steps=2))
    assert all(f["max_survived"] == f["searched_up_to"] and f["first_fall"] is None for f in r["families"])
    assert "(or more)" in rb.to_markdown(r)


def test_suite_is_deterministic_and_sane() -> None:
    a = rb.run_suite("gh2010", "opt-1.3", rb.Suite(**SMALL))
    b = rb.run_suite("gh2010", "opt-1.3", rb.Suite(**SMALL))
    assert a == b
    assert a["nominal_walks"]
    fam = {f["family"]: f["max_survived"] for f in a["families"]}
    assert 0.0 < fam["step down"] and 0.0 < fam["forward push"]
    assert a["rough"][0]["success_rate"] >= a["rough"][1]["success_rate"]
    assert len(a["phased"]) == 10 and all(x["phases"] == 2 for x in a["phased"])


def test_the_robust_set_keeps_its_aims() -> None:
    # the aims of the robust set (docs/robustness.md): single steps of +-5 cm and slopes of +-5 %
    # at 90 % or more of the suite's 12 onsets over a stride, and rough ground of +-2 cm in 90 % or
    # more of its 10 seeds; the suite's own walks (20 s, terrain from 5 m). Uphill 5 % is not one
    # of the phase test's magnitudes (4 % is), so it is walked here
    s = rb.Suite()
    fam = {f.name: f for f in s.families}
    cases = [("step up", 0.05), ("step down", 0.05), ("uphill", 0.05), ("downhill", 0.05)]
    scen = [w for n, m in cases for w in rb.phase_test_walks(s, fam[n], m)] + rb.rough_ground_walks(s, 0.02)
    res = rb._walks("gh2010", "robust", scen, s, None, None)
    k = s.phases
    survived = {n: sum(r["walked"] for r in res[i * k : (i + 1) * k]) for i, (n, _) in enumerate(cases)}
    survived["rough 2 cm"] = sum(r["walked"] for r in res[len(cases) * k :])
    need = {n: math.ceil(0.9 * k) for n, _ in cases} | {"rough 2 cm": math.ceil(0.9 * s.seeds)}
    assert all(survived[n] >= need[n] for n in need), (survived, need)


def test_cli_writes_tables_and_plot(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "reflexgait", "robustness", "--params", "opt-1.3", "--duration", "12", "--seeds", "2", "--phases", "2", "--out", str(tmp_path), "--quiet"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    for f in ("robustness.csv", "robustness.md", "robustness.png"):
        assert (tmp_path / f).stat().st_size > 0
    rows = (tmp_path / "robustness.csv").read_text().splitlines()
    assert rows[0].startswith("kind,name,value") and len(rows) == 1 + 6 + 10 + 4 + 5
    assert rows[-5:] == ["walked,duration,12,s,,,,", "walked,nominal_walks,yes,,,,,", "walked,controller,gh2010,,,,,",
                         "walked,params,opt-1.3,,,,,", "walked,model,built-in gh2010,,,,,"]
    assert sum(r.startswith("phased,") for r in rows) == 10 and rows[7].startswith("phased,step up 0.03 m,") and rows[7].endswith(",2,")
    bad = subprocess.run([sys.executable, "-m", "reflexgait", "robustness", "--params", "nope.toml"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_simulate_scenario_cli_and_bad_scenario(tmp_path: Path) -> None:
    sc = tmp_path / "s.toml"
    sc.write_text("format = 1\n[[terrain.step]]\nx = 3.0\nheight = 0.02\n")
    r = subprocess.run([sys.executable, "-m", "reflexgait", "simulate", "--scenario", str(sc), "--duration", "5", "--out", str(tmp_path / "o"), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    sc.write_text("format = 1\n[[terrain.step]]\nx = 3.0\nheight = 7.0\n")
    r = subprocess.run([sys.executable, "-m", "reflexgait", "simulate", "--scenario", str(sc), "--duration", "5", "--out", str(tmp_path / "o"), "--force"], capture_output=True, text=True)
    assert r.returncode == 2 and "terrain.step[0].height" in r.stderr and "[-1, 1]" in r.stderr and "Traceback" not in r.stderr


def test_a_suite_that_ends_before_its_disturbances_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    # pushes at 5-6 s: a 3 s walk meets none of them, and "survived 800 N" would be meaningless
    # nor gets past the terrain: one message, with the least duration that meets both (the walk's
    # reach, at its speed, is the longer here)
    with pytest.raises(ValueError, match=r"duration: 3 s: the suite's pushes .*; the undisturbed walk covers .*; give at least 1[0-9] s \(about, at its speed\)"):
        rb.run_suite(suite=rb.Suite(duration=3.0))
    # long enough in time, but the walk does not get past the terrain (5-6.19 m ahead)
    monkeypatch.setattr(rb, "_walks", lambda c, p, scenarios, *a: [{"walked": True, "distance": 6.0, "mean_speed": 0.6} for _ in scenarios])
    with pytest.raises(ValueError, match=r"covers 6.0 m, short of the suite's terrain at 5-6.19 m"):
        rb.run_suite(suite=rb.Suite(duration=10.0))
    # each rule holds only for the disturbances a suite has: 10 s and 9 m at 0.9 m/s suit terrain
    # 1-2.3 m ahead with no pushes, and 8.5 s pushes with no terrain however far away it would be
    families = rb.Suite().families
    pushes, grounds = [f for f in families if f.by_time], [f for f in families if not f.by_time]
    steps = [f for f in grounds if not f.goes_on]
    monkeypatch.setattr(rb, "_walks", lambda c, p, scenarios, *a: [{"walked": True, "distance": 9.0, "mean_speed": 0.9} for _ in scenarios])
    small = dict(rough_levels=(), grid_points=2, refine_steps=0, phases=1)
    rb.run_suite(suite=rb.Suite(duration=10.0, at_x=1.0, families=grounds, **small))
    rb.run_suite(suite=rb.Suite(duration=8.5, at_x=50.0, families=pushes, **small))
    with pytest.raises(ValueError, match=r"duration: 7 s: the suite's pushes of 0.2 s start at 5 s, .* give at least 7.2 s \(default 20\)$"):
        rb.run_suite(suite=rb.Suite(duration=7.0, at_x=50.0, families=pushes, **small))
    # met at one point of the stride, the onset: a step is left behind after 2 s (5 + 1.8 m), a
    # slope must be walked on for 5 s (5 + 4.5 m); at 12 points the last comes 1.3 11/12 m later
    rb.run_suite(suite=rb.Suite(duration=10.0, at_x=5.0, families=steps, **small))
    with pytest.raises(ValueError, match=r"short of the suite's terrain at 5 m and 5 s of walking on it \(9.5 m\)"):
        rb.run_suite(suite=rb.Suite(duration=10.0, at_x=5.0, families=grounds, **small))
    with pytest.raises(ValueError, match=r"short of the suite's terrain at 5-6.19 m and 5 s of walking on it \(10.7 m\)"):
        rb.run_suite(suite=rb.Suite(duration=10.0, at_x=5.0, families=grounds, **{**small, "phases": 12}))
    r = subprocess.run([sys.executable, "-m", "reflexgait", "robustness", "--duration", "3"], capture_output=True, text=True)
    assert r.returncode == 2 and re.search(r"give at least 1[0-9] s", r.stderr) and "Traceback" not in r.stderr, r.stderr
    # the least duration it names is one the suite takes
    least = float(re.search(r"give at least ([0-9.]+) s", r.stderr).group(1))
    rb._check_duration(rb.Suite(duration=least), {"walked": True, "distance": 1.3 * least, "mean_speed": 1.3})


def test_cli_refuses_an_existing_folder_without_force(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("a run")
    r = subprocess.run([sys.executable, "-m", "reflexgait", "robustness", "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "already holds files; give --force" in r.stderr
    assert (tmp_path / "keep.txt").read_text() == "a run"


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"grid_points": 0}, r"<suite>: grid_points: must be an integer in \[1, 10000\], got 0"),
        ({"phases": 0}, r"<suite>: phases: must be an integer in \[1, 100\], got 0"),
        ({"seeds": 2.5}, r"<suite>: seeds: must be an integer in \[1, 1000\], got 2.5"),
        ({"refine_steps": -1}, r"<suite>: refine_steps: must be an integer in \[0, 60\]"),
        ({"duration": math.nan}, r"<suite>: duration: must be a finite number > 0"),
        ({"at_x": -1.0}, r"<suite>: at_x: must be a finite number >= 0"),
        ({"rough_levels": (0.01, -0.02)}, r"<suite>: rough_levels: must be amplitudes in \(0, 0.5\] m"),
    ],
)
def test_a_suite_out_of_range_is_refused_before_any_walk(kw: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        rb.Suite(**kw)


def test_an_empty_family_list_means_no_families_and_run_suite_checks_its_arguments() -> None:
    assert rb.Suite(families=[]).families == []
    assert len(rb.Suite().families) == 6
    with pytest.raises(reflexgait.ConfigError, match=r"params: must be a set name or a params file path"):
        rb.run_suite(params={"G_SOL": 1.0})  # type: ignore[arg-type]
    with pytest.raises(reflexgait.ConfigError, match=r"threads: must be an integer in \[1, 1024\]"):
        rb.run_suite(threads=0)


def test_the_tolerant_set_tolerates_its_values_moved_together() -> None:
    # every free value times 1 + N(0, 0.02), the same 100 relative draws for both sets, 20 s walks:
    # measured 3 falls of opt-1.3-tolerant against 23 of the default (docs/validation.md, where
    # 200 draws of 30 s walks give 6 against 48)
    import numpy as np

    from reflexgait import _core

    def falls(params: str) -> int:
        decl = [p for p in _core.controller_params("gh2010", params) if p["free"]]
        x0 = np.array([p["value"] for p in decl])
        lo, hi = np.array([p["min"] for p in decl]), np.array([p["max"] for p in decl])
        moves = np.random.default_rng(11).standard_normal((100, len(decl)))
        rows = [{p["name"]: float(v) for p, v in zip(decl, np.clip(x0 * (1 + 0.02 * g), lo, hi))} for g in moves]
        t = reflexgait.simulate_batch(rows, params=params, duration=20.0, progress=False)
        return int((~t["walked"]).sum())

    tolerant, default = falls("opt-1.3-tolerant"), falls("opt-1.3")
    assert tolerant <= 8 and default >= tolerant + 10, (tolerant, default)


def test_the_scenario_helpers_write_toml_a_walk_takes_and_name_a_bad_argument(tmp_path: Path) -> None:
    import numpy as np

    # numpy scalars, as a sweep over np.linspace gives them: their numpy 2 repr is no TOML
    texts = [
        rb.step_scenario(np.float64(0.03), np.float64(2.0)),
        rb.slope_scenario(np.float32(-0.02), 2),
        rb.push_scenario(np.float64(50.0), 0, np.float64(2.0), 0.2),
        rb.rough_scenario(0.01, np.int64(3), 2.0, 4.0, 0.5),
    ]
    for i, text in enumerate(texts):
        assert "np." not in text, text
        (tmp_path / f"{i}.toml").write_text(text)
        r = reflexgait.simulate(duration=3.0, scenario=tmp_path / f"{i}.toml", record=False)
        assert r.summary["walked"], text
    for call, name in [
        (lambda: rb.step_scenario(float("nan"), 5.0), "height"),
        (lambda: rb.slope_scenario(0.02, math.inf), "x"),
        (lambda: rb.push_scenario(100.0, 0.0, "5", 0.2), "t"),
        (lambda: rb.rough_scenario(0.01, 1.5, 5.0, 20.0, 0.5), "seed"),
    ]:
        with pytest.raises(ValueError, match=f"^{name} must be"):
            call()


def test_a_suite_on_a_model_with_its_own_ground_says_so(tmp_path: Path) -> None:
    from modelcopy import edited_model

    # 2 % uphill from 8 m, past the suite's terrain at 5 m: the report must not read as level ground
    m = edited_model(tmp_path / "m", {"contact.toml": ("points = [[0.0, 0.0]]", "points = [[0.0, 0.0], [8.0, 0.0], [58.0, 1.0]]")})
    suite = rb.Suite(families=[], rough_levels=(0.01,), seeds=1, duration=11.0)
    r = rb.run_suite(params="robust", model=str(m), suite=suite)
    assert r["ground"] == {"lowest": 0.0, "highest": 1.0, "points": 3}
    assert "its own ground is not level: 3 points from 0 to 1 m high" in rb.to_markdown(r)
    flat = rb.run_suite(params="robust", model=str(edited_model(tmp_path / "flat")), suite=suite)
    assert flat["ground"]["lowest"] == flat["ground"]["highest"] and "not level" not in rb.to_markdown(flat)
    assert rb.run_suite(params="robust", suite=suite)["ground"] is None
