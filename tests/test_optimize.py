"""CMA-ES optimization: determinism, thread independence, staging, divergence, resume after SIGKILL, Ray."""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import pickle
import shutil
import signal
import subprocess
import time
import tomllib
import sys
from pathlib import Path

import pytest

from reflexgait import _core
from reflexgait import optimize as opt

TINY = """
format = 1
[controller]
name = "gh2010"
params = "paper"
[simulation]
duration = {duration}
[[objective.term]]
kind = "speed"
target = 1.2
weight = 100.0
[[objective.term]]
kind = "grf_excess"
weight = 1.0
[optimizer]
popsize = {popsize}
sigma0 = 0.1
max_generations = {gens}
seed = 7
free = ["G_SOL", "G_VAS", "k_bw", "G_HFL"]
"""


def _cfg(tmp_path: Path, duration: float = 3.0, popsize: int = 8, gens: int = 3) -> opt.Config:
    p = tmp_path / "exp.toml"
    p.write_text(TINY.format(duration=duration, popsize=popsize, gens=gens))
    return opt.load_config(p)


def _history(d: Path) -> list[dict[str, str]]:
    with open(d / "history.csv") as f:
        return list(csv.DictReader(f))


def test_evaluation_is_bitwise_independent_of_thread_count() -> None:
    names = ["G_SOL", "G_VAS"]
    rows = [[2.0 + 0.1 * i, 1.15 + 0.2 * i] for i in range(6)]
    one = _core.evaluate_batch(None, "gh2010", None, names, rows, 5.0, True, 1)
    two = _core.evaluate_batch(None, "gh2010", None, names, rows, 5.0, True, 2)
    assert one == two
    for a, b in zip(one, two):
        assert math.copysign(1, a["distance"]) == math.copysign(1, b["distance"])
        assert a["distance"].hex() == b["distance"].hex()
        assert a["metabolic_energy"].hex() == b["metabolic_energy"].hex()


def test_same_seed_same_run(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path)
    a = opt.optimize(cfg, tmp_path / "a")
    b = opt.optimize(cfg, tmp_path / "b")
    assert a.best_x == b.best_x and a.best_cost == b.best_cost
    ha, hb = _history(tmp_path / "a"), _history(tmp_path / "b")
    assert [r["best"] for r in ha] == [r["best"] for r in hb]
    assert [r["mean"] for r in ha] == [r["mean"] for r in hb]
    out = tmp_path / "a"
    for f in ["config.resolved.toml", "history.csv", "best_params.toml", "convergence.png", "best/summary.json", "best/trajectory.npz"]:
        assert (out / f).exists(), f
    assert len(ha) == 3 and set(ha[0]) >= {"generation", "best", "mean", "sigma", "evaluations", "seconds"}
    # the experiment names no step: the resolved one records the step its walks took
    resolved = tomllib.loads((out / "config.resolved.toml").read_text())
    assert "dt" not in tomllib.loads((tmp_path / "exp.toml").read_text()).get("simulation", {})
    assert resolved["simulation"]["dt"] == tomllib.loads((out / "best" / "config.resolved.toml").read_text())["run"]["dt"]


def test_the_resolved_experiment_repeats_the_limit_the_run_took(tmp_path: Path) -> None:
    # a limit given to optimize (--max-generations) overrides the experiment's: the resolved
    # experiment records it, fresh and resumed, so that running that file repeats the run
    cfg = _cfg(tmp_path, duration=2.0, popsize=4, gens=1)
    out = tmp_path / "o"
    opt.optimize(cfg, out, max_generations=2)
    assert tomllib.loads((out / "config.resolved.toml").read_text())["optimizer"]["max_generations"] == 2
    r = opt.optimize(cfg, out, resume=True, max_generations=3)
    resolved = out / "config.resolved.toml"
    assert tomllib.loads(resolved.read_text())["optimizer"]["max_generations"] == 3
    again = opt.optimize(opt.load_config(resolved), tmp_path / "again")
    assert (again.best_x, again.best_cost) == (r.best_x, r.best_cost)


def test_a_run_resumes_from_its_own_resolved_experiment_and_from_an_earlier_checkpoint(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the resolved file is the experiment with its defaults filled in and its paths absolute: the
    # same run, so it resumes it (a start set named by a relative path, read from elsewhere)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "start.toml").write_text('format = 1\ncontroller = "gh2010"\nbase = "paper"\n[values]\nG_SOL = 1.2\n')
    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=4, gens=3).replace('params = "paper"', 'params = "start.toml"'))
    ref = opt.optimize(opt.load_config(exp), tmp_path / "ref")
    out = tmp_path / "o"
    opt.optimize(opt.load_config(exp), out, max_generations=1)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    r = opt.optimize(opt.load_config(out / "config.resolved.toml"), out, resume=True, max_generations=2)
    assert r.generations == 2
    # a checkpoint written before the resolved values were its fingerprint resumes as before
    monkeypatch.chdir(tmp_path)
    cfg = opt.load_config(exp)
    with open(out / opt.CHECKPOINT, "rb") as f:
        state = pickle.load(f)
    legacy = opt._legacy_fingerprint(cfg, opt.make_space(cfg))
    # ... whose controller text is as the shipped one was then: without the ranges its fixed
    # parameters have now, which move no walk
    text = legacy["run"]["controller"]["text"]
    legacy["run"]["controller"]["text"] = text.replace("min = 0.0, max = 1.0, source", "source").replace("min = 0.0, max = 5.0, source", "source")
    assert legacy["run"]["controller"]["text"] != text
    state["fingerprint"] = legacy
    with open(out / opt.CHECKPOINT, "wb") as f:
        pickle.dump(state, f)
    r = opt.optimize(cfg, out, resume=True)
    assert (r.best_x, r.best_cost, _trace(out)) == (ref.best_x, ref.best_cost, _trace(tmp_path / "ref"))
    # and an edited value is still another experiment, by either fingerprint
    changed = opt.load_config(exp)
    changed = dataclasses.replace(changed, seed=8)
    with pytest.raises(opt.ConfigError, match=r"belongs to a different experiment \(the experiment's values \(optimizer.seed\)"):
        opt.optimize(changed, out, resume=True, max_generations=4)


def test_the_resolved_experiment_of_a_local_run_names_no_cluster(tmp_path: Path) -> None:
    # an experiment for a Ray cluster run on the local backend (--backend local) used no address:
    # its resolved experiment records the local run, which a rerun then repeats without a cluster
    p = tmp_path / "exp.toml"
    p.write_text(TINY.format(duration=2.0, popsize=4, gens=1) + '[backend]\nkind = "ray"\naddress = "10.0.0.1:6379"\n')
    cfg = opt.load_config(p)
    assert (cfg.backend, cfg.address) == ("ray", "10.0.0.1:6379")
    out = tmp_path / "o"
    opt.optimize(cfg, out, backend="local")
    resolved = tomllib.loads((out / "config.resolved.toml").read_text())
    assert resolved["backend"]["kind"] == "local" and "address" not in resolved["backend"], resolved["backend"]


def test_best_params_file_is_accepted_by_simulate(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path, gens=2)
    r = opt.optimize(cfg, tmp_path / "o")
    s, _, _ = _core.simulate(None, "gh2010", str(tmp_path / "o" / "best_params.toml"), None, 3.0, False)
    assert s["distance"] == pytest.approx(r.best_summary["distance"], rel=0, abs=0)
    text = (tmp_path / "o" / "best_params.toml").read_text()
    assert "[provenance]" in text and "seed = 7" in text


def test_a_set_found_with_a_controller_file_runs_with_that_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the set records the name inside the file, which the core matches, and the file as provenance
    monkeypatch.chdir(tmp_path)
    (tmp_path / "myctrl.toml").write_text(_core.builtin_file("controllers/gh2010.toml").replace('name = "gh2010"', 'name = "mine"', 1))
    p = tmp_path / "exp.toml"
    p.write_text(TINY.format(duration=2.0, popsize=4, gens=1).replace('name = "gh2010"', 'name = "myctrl.toml"').replace('params = "paper"\n', ""))
    r = opt.optimize(opt.load_config(p), tmp_path / "o")
    best = tmp_path / "o" / "best_params.toml"
    text = best.read_text()
    assert 'controller = "mine"' in text and 'controller_file = "myctrl.toml"' in text
    s, _, _ = _core.simulate(None, "myctrl.toml", str(best), None, 2.0, False)
    assert s["distance"] == r.best_summary["distance"]


def test_resume_clears_what_a_kill_left_and_force_never_takes_the_working_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = _cfg(tmp_path, duration=1.0, popsize=4, gens=1)
    out = tmp_path / "o"
    opt.optimize(cfg, out)
    # a kill while best/ was written leaves its hidden temporary folder beside it
    (out / ".best.999999999.abcd1234.tmp").mkdir()
    (out / ".best.999999999.abcd1234.tmp" / "summary.json").write_text("{}")
    r = opt.optimize(cfg, out, resume=True, max_generations=2)
    assert r.generations == 2 and not list(out.glob(".*.tmp"))
    monkeypatch.chdir(out)
    with pytest.raises(FileExistsError, match="is the working directory"):
        opt.optimize(cfg, out, force=True)
    assert (out / "checkpoint.pkl").is_file()


def test_staging_ranks_walkers_above_fallers_and_fallers_by_time() -> None:
    cfg = opt.config_from_dict({"format": 1, "objective": {"term": [{"kind": "speed", "target": 1.3, "weight": 1e6}]}})
    walker_bad_speed = {"walked": True, "fall_reason": None, "sim_time": 20.0, "distance": 1.0, "mean_speed": 0.05, "limit_torque": 0, "grf_excess": 0, "trunk_excursion": 0}
    fell_late = {"walked": False, "fall_reason": "hip_below_threshold", "sim_time": 19.0, "distance": 19.0, "mean_speed": 1.3}
    fell_early = {**fell_late, "sim_time": 2.0}
    diverged = {**fell_late, "fall_reason": "diverged"}
    c = [opt.cost(x, cfg) for x in (walker_bad_speed, fell_late, fell_early, diverged)]
    assert c[0] < c[1] < c[2] < c[3]


class _Injecting(opt.LocalBackend):
    """Real evaluations, except that the first candidate of every generation diverges."""

    def evaluate(self, names, rows, energy):  # type: ignore[no-untyped-def]
        out = super().evaluate(names, rows, energy)
        out[0] = [{**out[0][0], "walked": False, "fall_reason": "diverged"}]
        return out


def test_diverged_candidates_are_counted_and_the_run_goes_on(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(opt, "LocalBackend", _Injecting)
    events: list[dict] = []
    r = opt.optimize(_cfg(tmp_path), tmp_path / "d", callback=events.append)
    assert r.generations == 3 and r.diverged == 3
    assert [e["diverged"] for e in events if e["event"] == "generation"] == [1, 1, 1]
    assert [int(row["diverged"]) for row in _history(tmp_path / "d")] == [1, 1, 1]


def _run_cli(*args: str, **kw) -> subprocess.Popen:  # type: ignore[no-untyped-def]
    return subprocess.Popen([sys.executable, "-m", "reflexgait", "optimize", *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)


def test_resume_after_sigkill_reaches_the_uninterrupted_result(tmp_path: Path) -> None:
    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=4.0, popsize=8, gens=6))
    ref = tmp_path / "ref"
    assert _run_cli(str(exp), "--out", str(ref), "--quiet").wait(timeout=300) == 0

    out = tmp_path / "killed"
    # killed by SIGKILL right after the checkpoint of generation 3 is written (optimize.FAULT_ENV)
    p = _run_cli(str(exp), "--out", str(out), "--quiet", env={**os.environ, opt.FAULT_ENV: "checkpoint:3"})
    assert p.wait(timeout=300) == -signal.SIGKILL
    assert len(_history(out)) == 3, "the run must be killed in the middle"
    # a comment is no other experiment
    exp.write_text("# resumed after a kill\n" + exp.read_text())
    assert _run_cli(str(exp), "--out", str(out), "--resume", "--quiet").wait(timeout=300) == 0
    a, b = _history(ref), _history(out)
    assert [(r["generation"], r["best"], r["mean"], r["sigma"]) for r in a] == [(r["generation"], r["best"], r["mean"], r["sigma"]) for r in b]
    assert (ref / "best_params.toml").read_text().split("[values]")[1] == (out / "best_params.toml").read_text().split("[values]")[1]



def _trace(d: Path) -> list[tuple[str, str, str, str]]:
    return [(r["generation"], r["best"], r["mean"], r["sigma"]) for r in _history(d)]


def test_code_that_draws_from_numpy_moves_neither_a_run_nor_its_resume(tmp_path: Path) -> None:
    import numpy as np

    def draws(e: dict) -> None:  # a user's callback (or Python term) with randomness of its own
        np.random.random(5)

    cfg = _cfg(tmp_path, duration=2.0, popsize=6, gens=4)
    opt.optimize(cfg, tmp_path / "plain")
    opt.optimize(cfg, tmp_path / "drawn", callback=draws)
    # stopped after two generations and resumed, with the callback drawing throughout
    opt.optimize(cfg, tmp_path / "resumed", callback=draws, max_generations=2)
    state = np.random.get_state()
    opt.optimize(cfg, tmp_path / "resumed", resume=True, callback=draws)
    assert _trace(tmp_path / "plain") == _trace(tmp_path / "drawn") == _trace(tmp_path / "resumed")
    assert len(_trace(tmp_path / "plain")) == 4
    del state
    # a fresh run seeds numpy's generator with the experiment's seed, as pycma did: code that draws
    # from it draws the same from run to run, whatever the process drew before
    seen: list[list[float]] = [[], []]
    for k in (0, 1):
        np.random.random(17 * (k + 1))
        opt.optimize(cfg, tmp_path / f"seen{k}", max_generations=2, callback=lambda e, k=k: seen[k].append(float(np.random.random())))
    assert len(seen[0]) >= 4 and seen[0] == seen[1]


def test_a_kill_before_the_first_checkpoint_leaves_what_the_same_command_takes(tmp_path: Path) -> None:
    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=2))
    out = tmp_path / "o"
    killed = {**os.environ, opt.FAULT_ENV: "generation:1"}  # SIGKILL as the first generation starts
    for again in ([], ["--resume"]):
        assert _run_cli(str(exp), "--out", str(out), "--quiet", env=killed).wait(timeout=300) == -signal.SIGKILL
        assert out.is_dir() and not [p.name for p in out.iterdir()]
        assert _run_cli(str(exp), "--out", str(out), "--quiet", *again).wait(timeout=300) == 0
        assert len(_history(out)) == 2
        shutil.rmtree(out)


def test_a_force_killed_before_its_first_checkpoint_brings_the_old_run_back(tmp_path: Path) -> None:
    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=2))
    out = tmp_path / "o"
    assert _run_cli(str(exp), "--out", str(out), "--quiet").wait(timeout=300) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    p = _run_cli(str(exp), "--out", str(out), "--force", "--quiet", env={**os.environ, opt.FAULT_ENV: "generation:1"})
    assert p.wait(timeout=300) == -signal.SIGKILL
    assert len(list(tmp_path.glob(".o.*.old"))) == 1  # the old run, set aside
    # the next optimize into the folder puts it back, and says so; a resume of it adds nothing
    r = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(exp), "--out", str(out), "--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "the run it was to replace is back" in r.stdout + r.stderr
    assert "the run has 2 generations, as many as the limit of 2 or more: nothing to add" in r.stdout + r.stderr
    assert not list(tmp_path.glob(".o.*.old"))
    assert {n: (out / n).read_bytes() for n in before if n != "best_params.toml"} == {n: b for n, b in before.items() if n != "best_params.toml"}
    # a resume with a lower limit leaves the record of the run as it was
    record = (out / "config.resolved.toml").read_text()
    assert _run_cli(str(exp), "--out", str(out), "--resume", "--max-generations", "1", "--quiet").wait(timeout=300) == 0
    assert (out / "config.resolved.toml").read_text() == record and "max_generations = 2" in record


def test_a_checkpoint_with_counts_no_run_writes_is_named(tmp_path: Path) -> None:
    import pickle

    cfg = _cfg(tmp_path, duration=1.0, popsize=4, gens=1)
    out = tmp_path / "o"
    opt.optimize(cfg, out)
    state = pickle.loads((out / "checkpoint.pkl").read_bytes())
    (out / "checkpoint.pkl").write_bytes(pickle.dumps({**state, "generation": "x"}))
    with pytest.raises(opt.ConfigError, match=r"checkpoint.pkl: not a usable checkpoint \(its counts, names or history"):
        opt.optimize(cfg, out, resume=True, max_generations=2)


@pytest.mark.xdist_group("ray")  # one Ray at a time on the machine's two cores
def test_ray_backend_gives_the_local_result(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    ray = pytest.importorskip("ray") if os.environ.get("REFLEXGAIT_ALLOW_NO_RAY") else __import__("ray")
    monkeypatch.setenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    cfg = _cfg(tmp_path, gens=2)
    local = opt.optimize(cfg, tmp_path / "local")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
    try:
        distributed = opt.optimize(cfg, tmp_path / "ray", backend="ray")
    finally:
        ray.shutdown()
    assert distributed.best_x == local.best_x
    assert [r["best"] for r in _history(tmp_path / "ray")] == [r["best"] for r in _history(tmp_path / "local")]


@pytest.mark.xdist_group("ray")
def test_no_ray_process_outlives_a_sigkilled_optimizer(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray") if os.environ.get("REFLEXGAIT_ALLOW_NO_RAY") else __import__("ray")
    import psutil

    del ray

    # every process this optimizer's Ray starts inherits its environment: a tag there tells
    # them from another run's Ray on the same machine
    tag = f"{os.getpid()}-{time.monotonic_ns()}"

    def ray_processes() -> set[tuple[int, float]]:
        # raylet, gcs_server, workers, and the agents (ray::DashboardAgent, ray::RuntimeEnvAgent)
        # that outlived a killed driver before the watchdog
        out = set()
        for p in psutil.process_iter(["pid", "cmdline", "create_time"]):
            cmd = " ".join(p.info["cmdline"] or [])
            # Ray's binaries and scripts live in its package folder; workers rename themselves ray::
            if "/ray/" in cmd or cmd.startswith("ray::") or " ray::" in cmd:
                try:
                    ours = p.environ().get("REFLEXGAIT_TEST_TAG") == tag
                except (psutil.AccessDenied, psutil.NoSuchProcess, psutil.ZombieProcess):
                    ours = False
                if ours:
                    out.add((p.info["pid"], p.info["create_time"]))
        return out

    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=4, gens=5))
    env = {**os.environ, "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", opt.FAULT_ENV: "checkpoint:1", "REFLEXGAIT_TEST_TAG": tag}
    p = _run_cli(str(exp), "--out", str(tmp_path / "run"), "--backend", "ray", "--quiet", env=env)
    # the optimizer kills itself with SIGKILL after its first checkpoint, with Ray up; its Ray's
    # processes are seen by their tag while it runs (else the check after the kill proves nothing)
    seen, deadline = False, time.monotonic() + 300
    while p.poll() is None and time.monotonic() < deadline:
        seen = seen or bool(ray_processes())
        time.sleep(0.2)
    assert p.wait(timeout=10) == -signal.SIGKILL
    assert seen, "no process of this optimizer's Ray was found by its tag"
    assert (tmp_path / "run" / "history.csv").exists()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and ray_processes():
        time.sleep(0.5)
    assert not ray_processes(), "Ray processes outlived the optimizer"


def test_bad_experiment_files_name_file_key_and_range(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text('format = 1\n[optimizer]\nsigma0 = -1\n')
    with pytest.raises(_core.ConfigError, match=r"bad.toml: optimizer.sigma0: must be a number in \[1e-06, 10.0\]"):
        opt.load_config(p)
    p.write_text('format = 1\n[optimizer]\nfree = ["no_such_gain"]\n')
    with pytest.raises(_core.ConfigError, match="no_such_gain"):
        opt.make_space(opt.load_config(p))
    p.write_text('format = 1\n[optimizer]\nfree = []\n')
    with pytest.raises(_core.ConfigError, match=r"bad.toml: optimizer.free: nothing to optimize"):
        opt.make_space(opt.load_config(p))
    p.write_text('format = 1\n[optimizer]\nfree = ["G_SOL", "G_VAS", "G_SOL"]\n')
    with pytest.raises(_core.ConfigError, match=r"bad.toml: optimizer.free: names G_SOL more than once"):
        opt.load_config(p)
    p.write_text('format = 1\n[optimizer]\nseed = 1.5\n')
    with pytest.raises(_core.ConfigError, match=r"bad.toml: optimizer.seed: must be a whole number in \[1, 2147483647\], got 1.5"):
        opt.load_config(p)
    p.write_text('format = 1\n[objective]\nbogus = 1\n')
    with pytest.raises(_core.ConfigError, match="objective.bogus: unknown key"):
        opt.load_config(p)
    r = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(p)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.count("\n") == 1


def test_user_python_terms(tmp_path: Path) -> None:
    seen: list[float] = []

    def prefer_short_steps(summary: dict) -> float:
        seen.append(summary["step_length"])
        return summary["step_length"]

    text = TINY.format(duration=3.0, popsize=8, gens=1)
    head, _, tail = text.partition("[optimizer]")
    p = tmp_path / "u.toml"
    p.write_text(head + '[[objective.term]]\nkind = "python"\nfunction = "short"\nweight = 1.0\n[optimizer]' + tail)
    cfg = opt.load_config(p, user_terms={"short": prefer_short_steps})
    assert [t.kind for t in cfg.terms] == ["speed", "grf_excess", "python"]
    opt.optimize(cfg, None)
    assert seen, "the user term must be called for walking candidates"
    # and it enters the cost with its weight: the same walk costs its step length more than
    # without the term
    s = _core.simulate(None, "gh2010", "paper", None, 3.0, False)[0]
    without = opt.load_config(tmp_path / "u.toml", user_terms={"short": lambda summary: 0.0})
    assert opt.cost(s, cfg) - opt.cost(s, without) == pytest.approx(s["step_length"], rel=1e-12)


def test_also_dt_scores_every_candidate_at_each_step(tmp_path: Path) -> None:
    text = TINY.format(duration=3.0, popsize=8, gens=1).replace("duration = 3.0", "duration = 3.0\nalso_dt = [0.00025]")
    p = tmp_path / "a.toml"
    p.write_text(text)
    cfg = opt.load_config(p)
    assert cfg.also_dt == [0.00025]
    groups = opt.LocalBackend(cfg).evaluate(["G_SOL"], [[2.0], [2.2]], False)
    assert [len(g) for g in groups] == [2, 2]
    # 3 s at the model's step (0.125 ms) and at 0.25 ms
    assert groups[0][0]["n_steps"] == 24000 and groups[0][1]["n_steps"] == 12000
    p.write_text(text.replace("0.00025", "0.0003"))
    with pytest.raises(_core.ConfigError, match="whole number of time steps"):
        opt.LocalBackend(opt.load_config(p)).evaluate(["G_SOL"], [[2.0]], False)


def test_initial_state_values_are_optimized_and_travel_with_the_params_file(tmp_path: Path) -> None:
    text = TINY.format(duration=3.0, popsize=8, gens=2) + '\n[[optimizer.extra]]\nname = "init.forward_speed"\nmin = 1.0\nmax = 1.6\n'
    p = tmp_path / "x.toml"
    p.write_text(text)
    r = opt.optimize(opt.load_config(p), tmp_path / "o")
    assert "init.forward_speed" in r.best_x and 1.0 <= r.best_x["init.forward_speed"] <= 1.6
    params = tmp_path / "o" / "best_params.toml"
    assert '"init.forward_speed" =' in params.read_text().split("[values]")[1]
    s, _, _ = _core.simulate(None, "gh2010", str(params), None, 3.0, False)
    assert s["distance"] == r.best_summary["distance"]


def test_cadence_term_counts_steps_per_minute_beyond_its_band() -> None:
    cfg = opt.config_from_dict({"format": 1, "objective": {"term": [{"kind": "cadence", "target": 108.0, "band": 2.0, "weight": 0.5}]}})
    walker = {"walked": True, "fall_reason": None, "sim_time": 20.0, "distance": 26.0, "mean_speed": 1.3, "cadence": 98.0}
    assert opt.cost(walker, cfg) == pytest.approx(0.5 * (10.0 - 2.0))
    assert opt.cost({**walker, "cadence": 109.0}, cfg) == 0.0
    with pytest.raises(_core.ConfigError, match=r"objective.term\[0\].target"):
        opt.config_from_dict({"format": 1, "objective": {"term": [{"kind": "cadence", "target": 1.0}]}})


def test_a_limit_raised_in_the_file_goes_on_as_one_raised_on_the_command_line(tmp_path: Path) -> None:
    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=2))
    opt.optimize(opt.load_config(exp), tmp_path / "o")
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=3))
    r = opt.optimize(opt.load_config(exp), tmp_path / "o", resume=True)
    assert r.generations == 3
    straight = opt.optimize(opt.load_config(exp), tmp_path / "straight")
    assert _trace(tmp_path / "o") == _trace(tmp_path / "straight") and r.best_x == straight.best_x
    # anything else changed in the file is still another experiment
    exp.write_text(TINY.format(duration=2.5, popsize=6, gens=4))
    with pytest.raises(opt.ConfigError, match="belongs to a different experiment"):
        opt.optimize(opt.load_config(exp), tmp_path / "o", resume=True)


def _held_folder(tmp_path: Path, name: str, content: bytes) -> tuple[Path, Path, int]:
    """An experiment, and a folder holding one file that a running optimization holds (its flock)."""
    import fcntl

    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=1))
    out = tmp_path / "o"
    out.mkdir()
    (out / name).write_bytes(content)
    fd = os.open(out, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    return exp, out, fd


def test_a_second_optimize_into_a_folder_in_use_is_refused_and_leaves_it_alone(tmp_path: Path) -> None:
    exp, out, fd = _held_folder(tmp_path, ".checkpoint.pkl.123.abcd.tmp", b"a write of the run that holds the folder")
    try:
        for extra in ([], ["--resume"], ["--force"]):
            r = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(exp), "--out", str(out), *extra], capture_output=True, text=True, timeout=120)
            assert r.returncode == 2 and "another optimization is running in this folder" in r.stderr, (extra, r.stderr)
            assert [p.name for p in out.iterdir()] == [".checkpoint.pkl.123.abcd.tmp"]
    finally:
        os.close(fd)
    assert _run_cli(str(exp), "--out", str(out), "--quiet").wait(timeout=120) == 0


def test_a_force_into_a_run_going_on_does_not_set_it_aside(tmp_path: Path) -> None:
    import fcntl

    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=1))
    out = tmp_path / "o"
    assert _run_cli(str(exp), "--out", str(out), "--quiet").wait(timeout=120) == 0
    before = sorted(p.name for p in out.iterdir())
    fd = os.open(out, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        r = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(exp), "--out", str(out), "--force"], capture_output=True, text=True, timeout=120)
    finally:
        os.close(fd)
    assert r.returncode == 2 and "another optimization is running in this folder" in r.stderr, r.stderr
    assert sorted(p.name for p in out.iterdir()) == before and not list(tmp_path.glob(".o.*.old"))


def test_a_python_term_that_draws_from_numpy_repeats_and_resumes(tmp_path: Path) -> None:
    # its draws are part of the costs: seeded at a fresh start and carried by the checkpoint, they
    # are the same in a run, its repeat and its resume after a kill
    (tmp_path / "terms.py").write_text("import numpy as np\n\ndef noisy(s):\n    return float(np.random.random())\n")
    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=4) + '\n[[objective.term]]\nkind = "python"\nfunction = "terms:noisy"\nweight = 10.0\n')
    for d in ("a", "b"):
        assert _run_cli(str(exp), "--out", str(tmp_path / d), "--quiet").wait(timeout=300) == 0
    assert _trace(tmp_path / "a") == _trace(tmp_path / "b")
    p = _run_cli(str(exp), "--out", str(tmp_path / "k"), "--quiet", env={**os.environ, opt.FAULT_ENV: "checkpoint:2"})
    assert p.wait(timeout=300) == -signal.SIGKILL
    assert _run_cli(str(exp), "--out", str(tmp_path / "k"), "--resume", "--quiet").wait(timeout=300) == 0
    assert _trace(tmp_path / "k") == _trace(tmp_path / "a")


def test_a_kill_between_the_checkpoint_and_its_history_is_mended_by_the_resume(tmp_path: Path) -> None:
    exp = tmp_path / "exp.toml"
    exp.write_text(TINY.format(duration=2.0, popsize=6, gens=2))
    assert _run_cli(str(exp), "--out", str(tmp_path / "ref"), "--quiet").wait(timeout=300) == 0
    for n in (1, 2):  # the first generation's (no history, no record yet) and the last one's
        out = tmp_path / f"k{n}"
        p = _run_cli(str(exp), "--out", str(out), "--quiet", env={**os.environ, opt.FAULT_ENV: f"checkpoint-only:{n}"})
        assert p.wait(timeout=300) == -signal.SIGKILL
        assert len(_history(out)) == n - 1 if n > 1 else not (out / "history.csv").exists()
        r = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(exp), "--out", str(out), "--resume"], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert _trace(out) == _trace(tmp_path / "ref")
        assert (out / "config.resolved.toml").read_text() == (tmp_path / "ref" / "config.resolved.toml").read_text()
        assert (out / "best_params.toml").is_file() and (out / "convergence.png").is_file()
    assert "nothing to add" in r.stdout + r.stderr  # the last one's resume ran no generation


def test_a_resume_into_a_folder_in_use_is_told_so_before_its_checkpoint_is_read(tmp_path: Path) -> None:
    exp, out, fd = _held_folder(tmp_path, "checkpoint.pkl", b"half written by the run that holds the folder")
    try:
        r = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(exp), "--out", str(out), "--resume"], capture_output=True, text=True, timeout=120)
    finally:
        os.close(fd)
    # not "not a readable checkpoint ... remove it", which would have a user delete a live run's
    assert r.returncode == 2 and "another optimization is running in this folder" in r.stderr, r.stderr
