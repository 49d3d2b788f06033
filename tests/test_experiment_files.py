"""Experiment files as a user writes them: paths beside the file, resumes only of the same run,
a resolved file that repeats the run, and errors found before the output folder is made."""

from __future__ import annotations

import pickle
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from reflexgait import _core
from reflexgait import optimize as opt

from modelcopy import edited_model

BASE = """
format = 1
[controller]
name = "gh2010"
params = "{params}"
[simulation]
duration = 2.0
[[objective.term]]
kind = "speed"
target = 1.2
weight = 100.0
[optimizer]
popsize = 4
sigma0 = 0.05
max_generations = {gens}
seed = 3
free = ["G_SOL", "G_VAS"]
"""

START = 'format = 1\ncontroller = "gh2010"\nbase = "paper"\n[values]\nG_SOL = {g_sol}\n'


def _write(d: Path, gens: int = 2, params: str = "start.toml", extra: str = "", g_sol: float = 1.2) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "start.toml").write_text(START.format(g_sol=g_sol))
    p = d / "exp.toml"
    p.write_text(BASE.format(params=params, gens=gens) + extra)
    return p


def test_paths_are_found_beside_the_experiment_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    p = _write(tmp_path / "sub")
    edited_model(tmp_path / "sub" / "m")
    p.write_text(p.read_text() + '[model]\ndir = "m"\n')
    monkeypatch.chdir(tmp_path)  # not the experiment's folder
    cfg = opt.load_config(p)
    assert cfg.params == str(tmp_path / "sub" / "start.toml") and cfg.model == str(tmp_path / "sub" / "m")
    assert opt.make_space(cfg).x0[0] == 1.2  # the start file's G_SOL
    # an experiment given as a dict keeps the working directory
    d = opt.config_from_dict({"format": 1, "controller": {"params": "sub/start.toml"}})
    assert d.params == "sub/start.toml"


def test_a_resume_after_an_input_file_changed_is_refused(tmp_path: Path) -> None:
    p = _write(tmp_path, gens=1)
    out = tmp_path / "o"
    opt.optimize(opt.load_config(p), out)
    (tmp_path / "start.toml").write_text(START.format(g_sol=0.9))
    # named down to the value that changed
    with pytest.raises(opt.ConfigError, match=r"different experiment \(the start values \(G_SOL\), the model, controller or start set \(.*G_SOL.*\)"):
        opt.optimize(opt.load_config(p), out, resume=True, max_generations=2)
    (tmp_path / "start.toml").write_text(START.format(g_sol=1.2))
    p.write_text(p.read_text().replace("popsize = ", "popsize = 1", 1))
    with pytest.raises(opt.ConfigError, match=r"different experiment \(the experiment's values \(optimizer.popsize\) changed since it was written\)"):
        opt.optimize(opt.load_config(p), out, resume=True, max_generations=2)
    p.write_text(p.read_text().replace("popsize = 1", "popsize = ", 1))
    # a backend setting changes no number: a resume goes on
    (tmp_path / "start.toml").write_text(START.format(g_sol=1.2))
    p.write_text(p.read_text() + "[backend]\nthreads = 1\n")
    r = opt.optimize(opt.load_config(p), out, resume=True, max_generations=2)
    assert r.generations == 2


def test_a_dict_experiment_resumes_only_itself(tmp_path: Path) -> None:
    raw = {"format": 1, "controller": {"params": "paper"}, "simulation": {"duration": 1.0},
           "objective": {"term": [{"kind": "speed", "target": 1.2}]}, "optimizer": {"popsize": 4, "seed": 2, "free": ["G_SOL", "G_VAS"]}}
    out = tmp_path / "o"
    opt.optimize(opt.config_from_dict(raw), out, max_generations=1)
    raw["optimizer"]["seed"] = 3
    with pytest.raises(opt.ConfigError, match="the experiment's values"):
        opt.optimize(opt.config_from_dict(raw), out, resume=True, max_generations=2)


def test_the_resolved_file_repeats_the_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = tmp_path / "e"
    (d / "sc").mkdir(parents=True)
    (d / "sc" / "push.toml").write_text("format = 1\n[[push]]\ntime = 0.5\nduration = 0.1\nforce = 30.0\n")
    (d / "terms_wide.py").write_text("def wide(s):\n    return abs(s['step_length'] - 0.7)\n")
    extra = textwrap.dedent("""
        [[objective.term]]
        kind = "python"
        function = "terms_wide:wide"
        name = "step"
        weight = 5.0
        [[optimizer.extra]]
        name = "init.forward_speed"
        min = 1.0
        max = 1.5
        value = 1.25
    """)
    p = _write(d, gens=1, extra=extra)
    p.write_text(p.read_text().replace("duration = 2.0\n", "duration = 2.0\nalso_dt = [0.0000625]\n")
                 .replace("[optimizer]", '[objective]\nscenarios = ["sc/push.toml"]\n\n[optimizer]', 1))
    first = opt.optimize(opt.load_config(p), tmp_path / "o1")
    monkeypatch.chdir(tmp_path / "o1")
    # as a new process would: the term's module is found again by the resolved file alone
    monkeypatch.delitem(sys.modules, "terms_wide")
    again = opt.optimize(opt.load_config(tmp_path / "o1" / "config.resolved.toml"), tmp_path / "o2")
    assert f'function = "{d / "terms_wide.py"}:wide"' in (tmp_path / "o1" / "config.resolved.toml").read_text()
    assert again.best_cost == first.best_cost and again.best_x == first.best_x


def test_one_free_value_with_a_step_wider_than_its_range_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, params="paper")
    p.write_text(p.read_text().replace('free = ["G_SOL", "G_VAS"]', 'free = ["phi_k_off"]').replace("sigma0 = 0.05", "sigma0 = 0.1"))
    with pytest.raises(opt.ConfigError, match=r"optimizer.sigma0: must be at most .* with one free value: phi_k_off"):
        opt.optimize(opt.load_config(p), tmp_path / "o")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("body", "message"), [
    ("def f(s):\n    raise KeyError('x')\n", r"objective.term\[1\].function: terms:f raised KeyError"),
    ("def f(s):\n    return None\n", r"objective.term\[1\].function: terms:f must return a number .* returned None"),
    ("def f(s):\n    return 'abc'\n", r"objective.term\[1\].function: terms:f must return a number .* returned 'abc'"),
])
def test_a_python_term_that_fails_is_named(tmp_path: Path, body: str, message: str) -> None:
    # a module of its own per case: Python imports a module name once
    mod = f"terms_{abs(hash(body))}"
    (tmp_path / f"{mod}.py").write_text(body)
    p = _write(tmp_path, params="paper", extra=f'[[objective.term]]\nkind = "python"\nfunction = "{mod}:f"\n')
    with pytest.raises(opt.ConfigError, match=str(p).replace(".", r"\.") + ": " + message.replace("terms:", f"{mod}:")):
        opt.optimize(opt.load_config(p), tmp_path / "o")


def test_a_python_term_that_is_no_function_is_refused_at_load(tmp_path: Path) -> None:
    p = _write(tmp_path, params="paper", extra='[[objective.term]]\nkind = "python"\nfunction = "math:pi"\n')
    with pytest.raises(opt.ConfigError, match=r"objective.term\[1\].function: 'math:pi' is not a function"):
        opt.load_config(p)


def test_falls_rank_by_distance_however_far() -> None:
    cfg = opt.config_from_dict({"format": 1, "simulation": {"duration": 20.0}, "objective": {"stage": "distance"}})
    costs = [opt.cost({"walked": False, "distance": d, "sim_time": 5.0, "fall_reason": "fell"}, cfg) for d in (0.0, 5.0, 21.0, 26.0, 400.0)]
    assert all(a > b for a, b in zip(costs, costs[1:])) and all(opt.FALL_BASE < c <= opt.FALL_BASE + 1000 for c in costs)


def test_an_extra_twice_is_refused(tmp_path: Path) -> None:
    x = '[[optimizer.extra]]\nname = "init.forward_speed"\nmin = 1.0\nmax = 1.5\n'
    p = _write(tmp_path, params="paper", extra=x + x)
    with pytest.raises(opt.ConfigError, match=r"optimizer.extra\[1\].name: init.forward_speed is an extra already"):
        opt.load_config(p)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t + '[[optimizer.extra]]\nname = "init.forward_speed"\nmin = 0.5\nmax = 9.0\n',
     r"optimizer.extra\[0\]: \[0.5, 9\]: init.forward_speed: must be in"),
    (lambda t: t + '[[optimizer.extra]]\nname = "init.bogus"\nmin = 0.5\nmax = 1.0\nvalue = 0.7\n', r"optimizer.extra\[0\]\.name: .*init.bogus"),
    (lambda t: t.replace("duration = 2.0\n", "duration = 2.0\ndt = 0.0003\n"), r"simulation.dt: .*must divide every delay"),
    (lambda t: t.replace("duration = 2.0\n", "duration = 2.0\nalso_dt = [0.0003]\n"), r"simulation.also_dt\[0\]: .*must divide"),
    (lambda t: t.replace("[optimizer]", '[objective]\nscenarios = ["bad.toml"]\n\n[optimizer]', 1), r"bad.toml: push\[0\].time: missing"),
])
def test_what_a_first_generation_would_refuse_is_refused_before_the_folder(tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    p = _write(tmp_path, params="paper")
    (tmp_path / "bad.toml").write_text("format = 1\n[[push]]\nduration = 0.1\nforce = 30.0\n")
    p.write_text(edit(p.read_text()))
    with pytest.raises(opt.ConfigError, match=message):
        opt.optimize(opt.load_config(p), tmp_path / "o")
    assert not (tmp_path / "o").exists()


def test_an_extra_without_a_value_starts_where_the_start_set_does(tmp_path: Path) -> None:
    (tmp_path / "fast.toml").write_text('format = 1\ncontroller = "gh2010"\nbase = "opt-1.3"\n[values]\n"init.forward_speed" = 0.8\n')
    p = _write(tmp_path, params="fast.toml", extra='[[optimizer.extra]]\nname = "init.forward_speed"\nmin = 0.5\nmax = 1.5\n')
    assert opt.make_space(opt.load_config(p)).x0[-1] == 0.8


def test_a_checkpoint_with_a_foreign_strategy_is_named(tmp_path: Path) -> None:
    p = _write(tmp_path, params="paper", gens=1)
    out = tmp_path / "o"
    opt.optimize(opt.load_config(p), out)
    ck = out / opt.CHECKPOINT
    state = pickle.loads(ck.read_bytes())
    state["es"] = 2
    ck.write_bytes(pickle.dumps(state))
    resolved = (out / "config.resolved.toml").read_text()
    with pytest.raises(opt.ConfigError, match=r"not a usable checkpoint \(its strategy is a int\)"):
        opt.optimize(opt.load_config(p), out, resume=True, max_generations=2)
    # the refused resume leaves the run's record as the run left it (its limit was 1, not 2)
    assert (out / "config.resolved.toml").read_text() == resolved


def test_a_ray_address_without_the_ray_backend_is_refused(tmp_path: Path) -> None:
    p = _write(tmp_path, params="paper", gens=1)
    with pytest.raises(opt.ConfigError, match="needs the Ray backend"):
        opt.optimize(opt.load_config(p), tmp_path / "o", address="127.0.0.1:6399")


def test_a_resume_from_another_working_directory_is_the_same_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = tmp_path / "e"
    p = _write(d, gens=1)
    (d / "ctrl.toml").write_text(_core.builtin_file("controllers/gh2010.toml").replace('name = "gh2010"', 'name = "mine"', 1))
    p.write_text(p.read_text().replace('name = "gh2010"', 'name = "ctrl.toml"', 1).replace('params = "start.toml"\n', ""))
    monkeypatch.chdir(d)
    opt.optimize(opt.load_config("exp.toml"), Path("o"))
    monkeypatch.chdir(tmp_path)
    assert opt.optimize(opt.load_config("e/exp.toml"), Path("e/o"), resume=True, max_generations=2).generations == 2


def test_a_missing_measure_ranks_a_walker_last_and_does_not_stop_the_run() -> None:
    cfg = opt.config_from_dict({"format": 1, "objective": {"term": [{"kind": "cadence", "target": 110.0, "weight": 1.0}]}})
    s = {"walked": True, "fall_reason": None, "sim_time": 0.4, "distance": 0.5, "mean_speed": 1.2, "cadence": None}
    assert opt.cost(s, cfg) == opt.FALL_BASE - 0.5


def test_an_extra_without_a_value_reads_the_start_at_the_experiments_step(tmp_path: Path) -> None:
    edited_model(tmp_path / "m", {"simulation.toml": ("dt = 0.000125", "dt = 0.0003")})
    p = _write(tmp_path, params="paper", extra='[model]\ndir = "m"\n[[optimizer.extra]]\nname = "init.forward_speed"\nmin = 1.0\nmax = 1.5\n')
    p.write_text(p.read_text().replace("duration = 2.0\n", "duration = 2.0\ndt = 0.0001\n"))
    assert opt.make_space(opt.load_config(p)).x0[-1] == 1.3  # the model's A.5 start, at 0.1 ms


def test_one_free_value_may_step_a_third_of_its_range(tmp_path: Path) -> None:
    p = _write(tmp_path, params="paper", gens=1)
    p.write_text(p.read_text().replace('free = ["G_SOL", "G_VAS"]', 'free = ["phi_k_off"]'))
    cfg = opt.load_config(p)
    space = opt.make_space(cfg)
    width = space.bounds_u()[1][0] - space.bounds_u()[0][0]
    cfg.sigma0 = 0.32 * width  # a numpy value, as set through the API
    assert opt.optimize(cfg, tmp_path / "o").generations == 1
    # and its record is TOML that repeats the run (a numpy scalar's repr is none)
    assert tomllib.loads((tmp_path / "o" / "config.resolved.toml").read_text())["optimizer"]["sigma0"] == float(cfg.sigma0)
