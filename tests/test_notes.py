"""The library's notes: where a walk takes something from where the user might not expect it,
it says so, once, and --quiet silences it with the rest."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import reflexgait
from reflexgait import _core

from modelcopy import edited_model

def _model(d: Path, dt: str) -> Path:
    return edited_model(d, {"simulation.toml": ("dt = 0.000125", f"dt = {dt}")})


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "reflexgait", *args], capture_output=True, text=True, timeout=300, cwd=cwd)


def test_a_model_folders_own_step_that_the_set_replaces_is_noted(tmp_path: Path) -> None:
    m = _model(tmp_path / "m", "0.00025")
    with pytest.warns(reflexgait.StepWarning, match=r"steps at 0.000125 s, .* not the 0.00025 s of .*simulation.toml"):
        r = reflexgait.simulate(model=m, duration=0.5, record=False)
    assert r.summary["n_steps"] == 4000  # the set's step
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = reflexgait.simulate(model=m, duration=0.5, record=False, dt=0.00025)  # chosen: no note
        assert r.summary["n_steps"] == 2000
        reflexgait.simulate(model=_model(tmp_path / "same", "0.000125"), duration=0.5, record=False)  # the same step: none


def test_the_step_is_read_from_the_run_table_alone(tmp_path: Path) -> None:
    # the note reads [run] without parsing the terrain's points, which may be millions; it must
    # read what the whole file says, whatever the run carried
    import tomllib

    terrain = tmp_path / "ground.csv"
    terrain.write_text("x,y\n" + "".join(f"{0.01 * i:.2f},{0.001 * (i % 7):.3f}\n" for i in range(500, 5000)))
    step = tmp_path / "s.toml"
    step.write_text("format = 1\n[[terrain.step]]\nx = 3.0\nheight = 0.02\n")
    for kw in ({}, {"terrain": str(terrain)}, {"scenario": str(step)}, {"params": "robust", "dt": 0.0000625}):
        config = reflexgait.simulate(duration=0.01, record=False, **kw).config
        assert reflexgait._run_table(config) == tomllib.loads(config)["run"], kw


def test_quiet_silences_the_notes(tmp_path: Path) -> None:
    m = _model(tmp_path / "m", "0.00025")
    loud = cli("simulate", "--model", str(m), "--duration", "0.5", "--out", str(tmp_path / "a"))
    assert loud.returncode == 0 and "reflexgait: note: the walk steps at 0.000125 s" in loud.stderr
    quiet = cli("simulate", "--model", str(m), "--duration", "0.5", "--out", str(tmp_path / "b"), "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout == ""


def test_robustness_names_the_model_and_an_edited_controllers_own_values(tmp_path: Path) -> None:
    from reflexgait import robustness as rb

    m = _model(tmp_path / "heavy", "0.000125")
    ctrl = tmp_path / "mine.toml"
    ctrl.write_text(_core.builtin_file("controllers/gh2010.toml").replace("\n[params]", "\n# edited\n[params]", 1))
    # the note comes before the suite (here refused for its short walks), as simulate gives it
    r = cli("robustness", "--controller", str(ctrl), "--duration", "9", "--out", str(tmp_path / "rob"))
    assert r.returncode == 2 and r.stderr.startswith(f"reflexgait: note: {ctrl}: a controller named gh2010 that is not the shipped one")
    suite = rb.Suite(duration=13.0, grid_points=2, refine_steps=0, seeds=1, phases=1, rough_levels=(0.01,))
    # and from Python, as simulate gives it
    with pytest.warns(reflexgait.OwnValuesWarning, match="a controller named gh2010 that is not the shipped one"):
        res = rb.run_suite(str(ctrl), None, suite, model=str(m))
    md = rb.to_markdown(res)
    assert md.startswith(f"Controller `{ctrl}`, parameters `the controller file's own values`, model `{m}`;")
    assert "1 point of the stride; 1 seed of rough ground" in md
    assert rb.to_csv(res).splitlines()[-2:] == [f"walked,model,{m},,,,,", "walked,ground,0 to 0,m,,,,"]
    assert rb.to_csv(rb.run_suite("gh2010", "opt-1.3", suite)).splitlines()[-1] == "walked,model,built-in gh2010,,,,,"
