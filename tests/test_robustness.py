"""The robustness suite: bisection finds the survival boundary, runs are deterministic, files written."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from reflexgait import robustness as rb

SMALL = dict(duration=6.0, at_x=3.0, at_t=3.0, bisection_steps=4, rough_levels=(0.01, 0.05), seeds=2)


def test_bisection_finds_the_boundary(monkeypatch: pytest.MonkeyPatch) -> None:
    # a stand-in walker that survives steps up to 6.3 cm and pushes up to 321 N, nothing else
    limits = {"step": 0.063, "push": 321.0}

    def fake(controller, params, scenarios, suite, model, threads):  # type: ignore[no-untyped-def]
        out = []
        for _, text in scenarios:
            ok = True
            if m := re.search(r"height = (-?[0-9.e-]+)", text):
                ok = float(m.group(1)) <= limits["step"]
            elif m := re.search(r"force = ([0-9.e-]+)", text):
                ok = float(m.group(1)) <= limits["push"]
            elif "grade" in text or "rough" in text:
                ok = False
            out.append({"walked": ok})
        return out

    monkeypatch.setattr(rb, "_walks", fake)
    s = rb.Suite(bisection_steps=10)
    r = rb.run_suite(suite=s)
    fam = {f["family"]: f for f in r["families"]}
    assert fam["step up"]["max_survived"] <= 0.063 < fam["step up"]["max_survived"] + fam["step up"]["resolution"]
    assert fam["step down"]["max_survived"] == 0.2  # every step down passes in the stand-in: "or more"
    assert fam["forward push"]["max_survived"] <= 321.0 < fam["forward push"]["max_survived"] + fam["forward push"]["resolution"]
    assert fam["uphill"]["max_survived"] == 0.0
    assert all(x["success_rate"] == 0.0 for x in r["rough"])
    assert "(or more)" in rb.to_markdown(r)


def test_suite_is_deterministic_and_sane() -> None:
    a = rb.run_suite("gh2010", "opt-1.3", rb.Suite(**SMALL))
    b = rb.run_suite("gh2010", "opt-1.3", rb.Suite(**SMALL))
    assert a == b
    assert a["nominal_walks"]
    fam = {f["family"]: f["max_survived"] for f in a["families"]}
    assert 0.0 < fam["step down"] and 0.0 < fam["forward push"]
    assert a["rough"][0]["success_rate"] >= a["rough"][1]["success_rate"]


def test_cli_writes_tables_and_plot(tmp_path: Path) -> None:
    r = subprocess.run(
        [sys.executable, "-m", "reflexgait", "robustness", "--params", "opt-1.3", "--duration", "5", "--seeds", "2", "--out", str(tmp_path), "--quiet"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr
    for f in ("robustness.csv", "robustness.md", "robustness.png"):
        assert (tmp_path / f).stat().st_size > 0
    rows = (tmp_path / "robustness.csv").read_text().splitlines()
    assert rows[0].startswith("kind,name,value") and len(rows) == 1 + 6 + 4
    bad = subprocess.run([sys.executable, "-m", "reflexgait", "robustness", "--params", "nope.toml"], capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr


def test_simulate_scenario_cli_and_bad_scenario(tmp_path: Path) -> None:
    sc = tmp_path / "s.toml"
    sc.write_text("format = 1\n[[terrain.step]]\nx = 3.0\nheight = 0.02\n")
    r = subprocess.run([sys.executable, "-m", "reflexgait", "simulate", "--scenario", str(sc), "--duration", "5", "--out", str(tmp_path / "o"), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    sc.write_text("format = 1\n[[terrain.step]]\nx = 3.0\nheight = 7.0\n")
    r = subprocess.run([sys.executable, "-m", "reflexgait", "simulate", "--scenario", str(sc), "--duration", "5", "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and "terrain.step[0].height" in r.stderr and "[-1, 1]" in r.stderr and "Traceback" not in r.stderr
