"""config.resolved.toml holds every value a run used: a run re-made from it alone is bitwise the run."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

import reflexgait
from reflexgait import ConfigError


def test_a_rerun_from_the_file_alone_is_bitwise_the_run(tmp_path: Path) -> None:
    sc = tmp_path / "sc.toml"
    sc.write_text('format = 1\n[[terrain.step]]\nx = 2.0\nheight = 0.02\n[[push]]\ntime = 1.0\nduration = 0.1\nforce = 90.0\n'
                  '[sensor_noise]\nstd = 0.002\nseed = 3\n')
    ref = tmp_path / "ref.toml"
    ref.write_text('format = 1\ncontroller = "gh2010"\nbase = "opt-1.3"\n[values]\nG_SOL = 1.25\n"init.left.knee_deg" = 172.5\n')
    a = reflexgait.simulate(params=ref, duration=2.5, scenario=sc, dt=0.0001, overrides={"init.forward_speed": 1.25})
    run = tmp_path / "run"
    a.save(run)
    # the inputs change or go: the file alone must carry the run
    sc.write_text("format = 1\n")
    ref.unlink()
    b = reflexgait.rerun(run)
    assert b.summary == a.summary
    assert a.trajectory is not None and b.trajectory is not None
    for k, v in a.trajectory.items():
        np.testing.assert_array_equal(b.trajectory[k], v, err_msg=k)
    assert b.config == a.config
    assert reflexgait.rerun(run / "config.resolved.toml", record=False).trajectory is None


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "reflexgait", *args], capture_output=True, text=True, timeout=120)


def test_cli_rerun_and_its_bad_input(tmp_path: Path) -> None:
    run = tmp_path / "run"
    reflexgait.simulate(duration=0.5).save(run)
    p = cli("rerun", str(run), "--out", str(tmp_path / "again"), "--json")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "again" / "summary.json").read_text() == (run / "summary.json").read_text()
    cfg = run / "config.resolved.toml"
    cfg.write_text(cfg.read_text().replace("G_SOL = ", "G_SOL = 77.0\nG_SOLE = "))
    p = cli("rerun", str(run), "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "config.resolved.toml" in p.stderr and "Traceback" not in p.stderr, p.stderr
    p = cli("rerun", str(tmp_path / "nope"))
    assert p.returncode == 2 and "nope" in p.stderr
    with pytest.raises(ConfigError):
        reflexgait.rerun(3)  # type: ignore[arg-type]


def test_a_resolved_ground_under_the_start_is_refused_by_its_table(tmp_path: Path) -> None:
    # named as a model folder's contact.toml is: the file and its table, not an empty name
    run = tmp_path / "run"
    reflexgait.simulate(duration=0.1).save(run)
    cfg = run / "config.resolved.toml"
    text = cfg.read_text()
    assert "[model.contact.terrain]\npoints = [[0.0, 0.0]]\n" in text
    cfg.write_text(text.replace("[model.contact.terrain]\npoints = [[0.0, 0.0]]\n", "[model.contact.terrain]\npoints = [[0.0, 0.0], [0.1, 0.5]]\n"))
    with pytest.raises(ConfigError, match=r"^.*config\.resolved\.toml \[model\.contact\]: terrain: the walk starts with the stance foot flat"):
        reflexgait.rerun(run)


def test_a_params_files_initial_state_is_refused_by_the_file(tmp_path: Path) -> None:
    # the file the value is in, not the core's placeholder <params>
    f = tmp_path / "pi.toml"
    f.write_text('format = 1\nbase = "paper"\n[values]\n"init.forward_speed" = 9.0\n')
    with pytest.raises(ConfigError, match=r"^.*pi\.toml: values\.init\.forward_speed: must be in \[-5, 5\] m/s, got 9$"):
        reflexgait.simulate(params=str(f), duration=0.1)


def test_a_resolved_runs_provenance_keys_must_agree_with_what_runs(tmp_path: Path) -> None:
    # [run] dt repeats [model.simulation] dt: an edited one that says another step was kept in
    # the rerun's copy, which then contradicted itself; [run]'s sources are text
    run = tmp_path / "run"
    reflexgait.simulate(duration=0.1).save(run)
    cfg = run / "config.resolved.toml"
    text = cfg.read_text()
    before, after = text.split("\n[run]\n", 1)
    assert "\ndt = 0.000125\n" in "\n" + after.split("\n[", 1)[0] + "\n"
    for edit, message in ((("dt = 0.000125\n", "dt = 0.0\n"), r"run\.dt: says 0 s, but the run steps at 0\.000125 s"),
                          (('params = "opt-1.3"', "params = 5"), r"run\.params: must be a string")):
        cfg.write_text(before + "\n[run]\n" + after.replace(*edit, 1))
        with pytest.raises(ConfigError, match=message):
            reflexgait.rerun(run)
    cfg.write_text(text)
    assert reflexgait.rerun(run, record=False).summary["distance"] == reflexgait.simulate(duration=0.1, record=False).summary["distance"]


def test_rerun_of_an_optimizations_folder_says_what_it_holds(tmp_path: Path) -> None:
    from reflexgait import optimize as opt

    exp = tmp_path / "exp.toml"
    exp.write_text('format = 1\n[controller]\nparams = "paper"\n[simulation]\nduration = 0.5\n[[objective.term]]\nkind = "speed"\ntarget = 1.2\n'
                   '[optimizer]\npopsize = 4\nmax_generations = 1\nfree = ["G_SOL"]\n')
    out = tmp_path / "o"
    opt.optimize(opt.load_config(exp), out)
    with pytest.raises(ConfigError, match=r"config.resolved.toml: run: this is an optimization's resolved experiment, not a run's"):
        reflexgait.rerun(out)


def test_a_record_of_another_build_is_walked_and_said_so(tmp_path: Path) -> None:
    # a walk is bitwise its record on the build that wrote it; another build (changed code, or
    # another libm) may move its last digits, so a rerun there says so, and its record is its own
    run = tmp_path / "run"
    reflexgait.simulate(duration=0.5).save(run)
    text = (run / "config.resolved.toml").read_text()
    assert f'build = "{reflexgait.BUILD}"' in text and reflexgait.BUILD.startswith(reflexgait.__version__ + "-")
    (run / "config.resolved.toml").write_text(text.replace(reflexgait.BUILD, "0.0.1-0123456789abcdef"))
    with pytest.warns(reflexgait.BuildWarning, match="written by build 0.0.1-0123456789abcdef, and this is " + re.escape(reflexgait.BUILD)):
        again = reflexgait.rerun(run)
    assert again.config == text
    # a record from before builds were recorded walks without a word
    (run / "config.resolved.toml").write_text(text.replace(f'build = "{reflexgait.BUILD}"\n', ""))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        old = reflexgait.rerun(run)
    # and its new record names this build, in [run]
    assert old.summary == again.summary and old.config.replace(f'build = "{reflexgait.BUILD}"\n', "") == text.replace(f'build = "{reflexgait.BUILD}"\n', "")
    assert tomllib.loads(old.config)["run"]["build"] == reflexgait.BUILD
