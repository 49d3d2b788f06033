"""Bad input: one error type, one short line, no panic, no unbounded allocation.

The first half is a corpus of reproducers found by a fuzzing campaign; the second half fuzzes
the API and every kind of input file with hypothesis.
"""

from __future__ import annotations

import math
import os
import re
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import reflexgait
from reflexgait import ConfigError, simulate
from reflexgait import optimize as opt

from modelcopy import edited_model

ROOT = Path(__file__).resolve().parents[1]
MAX_LINE = 700  # every message is capped (core: 300 characters per part)


def _rejects(match: str | None = None, **kw: object) -> ConfigError:
    with pytest.raises(ConfigError, match=match) as e:
        simulate(**kw)  # type: ignore[arg-type]
    assert len(str(e.value)) < MAX_LINE and "\n" not in str(e.value)
    return e.value


# --- reproducers


@pytest.mark.parametrize("dt", [1e-300, 5e-324, 1e-10, 2e-7])
def test_tiny_steps_are_refused_before_allocating(dt: float) -> None:
    e = _rejects("dt: must be in \\[1e-6, 0.01\\] s", duration=0.1, dt=dt, record=False)
    assert "e-" in str(e)  # the value is shown with an exponent, not as hundreds of digits


def test_a_recording_over_the_memory_budget_is_refused_with_its_estimate() -> None:
    e = _rejects("GiB", duration=1e5)
    assert "record at most" in str(e)
    r = simulate(duration=0.01, record=False)  # the same duration unrecorded is only bounded by time
    assert r.summary["sim_time"] > 0


def test_nan_in_the_muscles_ends_the_run_as_diverged(tmp_path: Path) -> None:
    # gravity 1e-320 is denormal: the body state stays finite while the muscle chain makes NaN
    model = edited_model(tmp_path / "m", {"segments.toml": ("gravity = 9.81", "gravity = 1e-320")})
    r = simulate(model=model, duration=1.0)
    assert r.summary["walked"] is False and r.summary["fall_reason"] == "diverged"
    traj = r.trajectory
    assert traj is not None
    assert all(math.isfinite(x) for name, col in traj.items() if name.startswith(("stim_", "act_")) for x in col)


def test_an_unstable_step_ends_as_diverged_while_still_finite(tmp_path: Path) -> None:
    # a contact a thousand times stiffer at forty times the step: the hip reaches 190 m/s within
    # 25 ms while every value is finite, which ended as a fall (hip_below_threshold at 40 m/s)
    model = edited_model(tmp_path / "m", {"contact.toml": [("stiffness_y = 78480.0", "stiffness_y = 1e8"), ("max_relax_speed_y = 0.03", "max_relax_speed_y = 100")],
                                          "simulation.toml": ("dt = 0.000125", "dt = 0.005")})
    r = simulate(model=model, params="paper", duration=2.0)
    assert r.summary["walked"] is False and r.summary["fall_reason"] == "diverged", r.summary
    assert r.summary["sim_time"] < 0.05
    # the speed ended it, not a NaN: every recorded value is finite to the last sample
    assert r.trajectory is not None and all(np.isfinite(col).all() for col in r.trajectory.values())
    # a walk stays far below the bound of 128 m/s or rad/s (sim::SPEED_DIVERGED): its coordinates'
    # rates, from the 1 kHz recording, stay under a quarter of it
    ok = simulate(duration=4.0)
    assert ok.summary["walked"] is True and ok.trajectory is not None
    t = ok.trajectory["time"]
    speeds = [float(np.abs(np.diff(ok.trajectory[k]) / np.diff(t)).max()) for k in ok.trajectory if k.startswith("q_")]
    assert len(speeds) == 9 and max(speeds) < 32.0, speeds


@pytest.mark.parametrize(
    "kw",
    [
        {"duration": "x"},
        {"duration": True},
        {"duration": 10**400},
        {"dt": "0.001"},
        {"record": "yes"},
        {"params": 5},
        {"params": {"G_SOL": "a"}},
        {"params": {1: 1.0}},
        {"overrides": [1, 2]},
        {"overrides": {"G_SOL": [0.0] * 100_000}},
        {"controller": 5},
        {"model": 5},
        {"terrain": 1.5},
    ],
)
def test_wrong_types_raise_config_error_which_is_also_a_type_error(kw: dict[str, object]) -> None:
    e = _rejects(**{"duration": 0.01, **kw})
    assert isinstance(e, TypeError) and isinstance(e, ValueError)


def test_directories_and_unknown_names(tmp_path: Path) -> None:
    _rejects("must be a file", params=tmp_path, duration=0.01)
    (tmp_path / "f.toml").write_text("")
    _rejects("must be a directory", model=tmp_path / "f.toml", duration=0.01)
    with pytest.raises(FileNotFoundError):
        simulate(params=tmp_path / "missing.toml", duration=0.01)
    for f in (reflexgait.list_params, reflexgait.default_params):
        with pytest.raises(ConfigError, match="unknown controller 'nosuch'"):
            f("nosuch")


@pytest.mark.parametrize(
    "body, key",
    [
        ('[controller]\nparams = 1\n', "controller.params"),
        ('controller = 5\n', "controller"),
        ('[model]\ndir = 5\n', "model.dir"),
        ('[model]\ndir = "nosuch"\n', "model.dir: no such model directory: .*nosuch"),
        ('[model]\ndir = "exp.toml"\n', "model.dir: is a file, not a model directory: .*exp.toml"),
        ('[optimizer]\nextra = [1]\n', "optimizer.extra\\[0\\]"),
        ('[[optimizer.extra]]\nname = "init.foo"\nmin = 0.8\nmax = 1.8\n',
         "optimizer.extra\\[0\\].name: must be an initial-state value: init.forward_speed or init.<left\\|right>.<ankle\\|knee\\|hip>_deg, got 'init.foo'"),
        ('[objective]\nterm = [1]\n', "objective.term\\[0\\]"),
        ('[objective]\nterm = "speed"\n', "objective.term: must be an array of tables"),
        ('[backend]\naddress = 7\n', "backend.address"),
    ],
)
def test_the_experiment_loader_names_file_and_key(tmp_path: Path, body: str, key: str) -> None:
    p = tmp_path / "exp.toml"
    p.write_text("format = 1\n" + body)
    with pytest.raises(ConfigError, match=f"exp.toml: {key}"):
        opt.load_config(p)


EXPERIMENT = """
format = 1
[controller]
params = "paper"
[simulation]
duration = 0.5
[[objective.term]]
kind = "speed"
target = 1.2
[optimizer]
popsize = 4
max_generations = 1
free = ["G_SOL"]
"""


@pytest.mark.parametrize("content", [b"", b"garbage", pickle.dumps({"es": 1})[:-3], pickle.dumps([1, 2])])
def test_a_bad_checkpoint_is_a_config_error_naming_it(tmp_path: Path, content: bytes) -> None:
    p = tmp_path / "exp.toml"
    p.write_text(EXPERIMENT)
    out = tmp_path / "o"
    out.mkdir()
    (out / opt.CHECKPOINT).write_bytes(content)
    with pytest.raises(ConfigError, match="checkpoint.pkl: not a"):
        opt.optimize(opt.load_config(p), out, resume=True)


def test_resume_with_nothing_to_resume_says_so_and_cleans_temporaries(tmp_path: Path) -> None:
    p = tmp_path / "exp.toml"
    p.write_text(EXPERIMENT)
    out = tmp_path / "o"
    out.mkdir()
    (out / ".checkpoint.pkl.123.abcd.tmp").write_bytes(b"half")
    events: list[dict[str, object]] = []
    opt.optimize(opt.load_config(p), out, resume=True, callback=events.append)
    assert any(e["event"] == "note" and "nothing to resume" in str(e["message"]) for e in events)
    assert not list(out.glob(".*.tmp"))


def test_resume_into_a_folder_without_a_checkpoint_keeps_what_it_holds(tmp_path: Path) -> None:
    p = tmp_path / "exp.toml"
    p.write_text(EXPERIMENT)
    run = tmp_path / "walk"
    simulate(duration=0.5).save(run)
    before = {f.name: f.read_bytes() for f in run.iterdir()}
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "notes.txt").write_text("mine")
    for out, keep in ((run, before), (notes, {"notes.txt": b"mine"})):
        with pytest.raises(FileExistsError, match="holds files but no checkpoint.pkl to resume"):
            opt.optimize(opt.load_config(p), out, resume=True, max_generations=1)
        assert {f.name: f.read_bytes() for f in out.iterdir()} == keep
    r = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(p), "--out", str(run), "--resume", "--quiet"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no checkpoint.pkl to resume" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert {f.name: f.read_bytes() for f in run.iterdir()} == before


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('params = "paper"', 'params = "papr"', 'exp.toml: controller.params: "papr" is neither a parameter set shipped for gh2010'),
        ('params = "paper"', 'name = "nope"', 'exp.toml: controller.name: "nope" is neither a shipped controller'),
    ],
)
def test_an_experiments_unknown_start_is_named_by_its_key(tmp_path: Path, old: str, new: str, message: str) -> None:
    p = tmp_path / "exp.toml"
    p.write_text(EXPERIMENT.replace(old, new))
    with pytest.raises(ConfigError, match=re.escape(message)):
        opt.load_config(p)


def test_optimize_cli_keeps_a_finished_run_unless_told(tmp_path: Path) -> None:
    p = tmp_path / "exp.toml"
    p.write_text(EXPERIMENT)
    out = tmp_path / "o"
    run = lambda *a: subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(p), "--out", str(out), "--quiet", *a], capture_output=True, text=True, timeout=300)  # noqa: E731
    assert run().returncode == 0
    history = (out / "history.csv").read_text()
    again = run()
    assert again.returncode == 2 and "already holds files; give --resume to continue it, --force to replace it" in again.stderr
    assert (out / "history.csv").read_text() == history
    both = run("--resume", "--force")
    assert both.returncode == 2 and "give one of them" in both.stderr
    (out / "stale.txt").write_text("from before")
    assert run("--force").returncode == 0
    # the same seed gives the same run, but for its wall time
    costs = lambda text: [r.split(",")[:5] for r in text.splitlines()]  # noqa: E731
    assert not (out / "stale.txt").exists() and costs((out / "history.csv").read_text()) == costs(history)
    # --force replaces a run, not any folder
    other = tmp_path / "notes"
    other.mkdir()
    (other / "mine.txt").write_text("keep")
    p2 = subprocess.run([sys.executable, "-m", "reflexgait", "optimize", str(p), "--out", str(other), "--force", "--quiet"], capture_output=True, text=True, timeout=300)
    assert p2.returncode == 2 and "no optimization run" in p2.stderr and (other / "mine.txt").read_text() == "keep"


def test_optimize_force_keeps_the_old_run_when_the_new_one_fails_to_start(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from reflexgait import cli

    p = tmp_path / "exp.toml"
    p.write_text(EXPERIMENT)
    out = tmp_path / "o"
    out.mkdir()
    (out / "history.csv").write_text("the old run")

    def fails(cfg):  # type: ignore[no-untyped-def]
        raise ConfigError("<backend>: cannot start the evaluation")

    # the new run has made its folder when its backend fails to start
    monkeypatch.setattr(opt, "LocalBackend", fails)
    assert cli.main(["optimize", str(p), "--out", str(out), "--force", "--quiet"]) == 2
    assert sorted(f.name for f in tmp_path.iterdir()) == ["exp.toml", "o"]
    assert [f.name for f in out.iterdir()] == ["history.csv"] and (out / "history.csv").read_text() == "the old run"
    # the API keeps to the same rules
    with pytest.raises(FileExistsError, match="already holds files; give --force"):
        opt.optimize(opt.load_config(p), out)
    with pytest.raises(ConfigError, match="cannot start the evaluation"):
        opt.optimize(opt.load_config(p), out, force=True)
    assert (out / "history.csv").read_text() == "the old run"


def test_best_params_records_the_step_and_simulate_uses_it(tmp_path: Path) -> None:
    p = tmp_path / "exp.toml"
    p.write_text(EXPERIMENT.replace("duration = 0.5", "duration = 0.5\ndt = 0.00025"))
    out = tmp_path / "o"
    res = opt.optimize(opt.load_config(p), out)
    best = out / "best_params.toml"
    assert "dt = 0.00025" in best.read_text()
    r = simulate(params=best, duration=0.5, record=False)
    assert "dt = 0.00025" in r.config
    assert r.summary["distance"] == res.best_summary["distance"]
    r2 = simulate(params=best, duration=0.5, record=False, dt=0.000125)
    assert "dt = 0.000125" in r2.config


def test_the_cli_gives_one_line_and_exit_2_for_a_tiny_step() -> None:
    r = subprocess.run([sys.executable, "-m", "reflexgait", "simulate", "--dt", "1e-300", "--duration", "0.1"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.strip().count("\n") == 0 and "dt" in r.stderr


@pytest.mark.parametrize(("args", "message"), [
    (["--duration", "1e9"], "reflexgait: error: --duration: must be in [1e-06, 100000] s, got 1e+09"),
    (["--duration=1e9"], "reflexgait: error: --duration: must be in [1e-06, 100000] s, got 1e+09"),
    (["--dt", "1"], "reflexgait: error: --dt: must be in [1e-6, 0.01] s, got 1"),
    (["--params", "nosuch"], 'reflexgait: error: --params: "nosuch" is neither a parameter set shipped for gh2010'),
    (["--controller", "nosuch"], "reflexgait: error: --controller: unknown controller 'nosuch'"),
    # as argparse takes an abbreviation, so does the name
    (["--dur", "1e9"], "reflexgait: error: --duration: must be in [1e-06, 100000] s"),
    (["--params", str(Path(__file__).parent)], "reflexgait: error: --params: must be a file, got the directory"),
])
def test_the_cli_names_the_option_a_refused_value_came_in(args: list[str], message: str) -> None:
    r = subprocess.run([sys.executable, "-m", "reflexgait", "simulate", *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.startswith(message) and r.stderr.count("\n") == 1, r.stderr


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "run"
    simulate(duration=7.0).save(out)
    return out


@pytest.mark.parametrize(("args", "message"), [
    (["bench", "--threads", "100000"], "reflexgait: error: argument --threads: must be an integer in [1, 1024], got '100000'"),
    (["animate", "{run}", "--no-mp4", "--mp4", "{tmp}/a.mp4"], "reflexgait: error: --no-mp4 writes no MP4 and --mp4 names one"),
    (["animate", "{run}", "--no-mp4", "--gif", "{tmp}/nofolder/a.gif"], "reflexgait: error: {tmp}/nofolder/a.gif: no folder {tmp}/nofolder to write it in"),
    (["animate", "{run}", "--start", "1e4"], "reflexgait: error: --start: must lie in [0, "),
    # an empty path would read as none and write the default place unasked
    (["animate", "{run}", "--mp4", ""], "reflexgait: error: argument --mp4: must be a path, got ''"),
    (["animate", "{run}", "--no-mp4", "--gif", ""], "reflexgait: error: argument --gif: must be a path, got ''"),
    (["view", "--export", ""], "reflexgait: error: argument --export: must be a path, got ''"),
    # half of a 1 kHz recording is 500 Hz, however the sample times round
    (["analyze", "{run}", "--transient", "1", "--grf-lowpass", "500"], "reflexgait: error: --grf-lowpass: must be below half the run's recorded 1000 Hz"),
    (["export", "{run}", "--out", "{tmp}/afile"], "reflexgait: error: --out {tmp}/afile: a file is there, not a folder"),
    (["export", "{run}", "--out", "{tmp}/afile/sub"], "reflexgait: error: --out {tmp}/afile/sub: {tmp}/afile is a file, not a folder"),
    (["simulate", "--duration", "0.1", "--out", "{tmp}/notes", "--force"],
     "reflexgait: error: --out {tmp}/notes holds files that no reflexgait command wrote"),
    (["simulate", "--duration", "0.1", "--out", "{tmp}/afile/run"], "reflexgait: error: --out {tmp}/afile/run: {tmp}/afile is a file, not a folder"),
    (["analyze", "{run}", "--transient", "1", "--debounce", "100"], "reflexgait: error: --debounce: must be a number in [0, 1] s"),
    (["robustness", "--controller", "nosuch"], "reflexgait: error: --controller: unknown controller 'nosuch'"),
    (["view", "--force", "--no-open"], "reflexgait: error: --force replaces an --export folder; serving the page writes nothing"),
    # an unknown option is told by its command, whose --help lists what it takes
    (["robustness", "--bogus"], "reflexgait: error: unrecognized arguments: --bogus (see 'reflexgait robustness --help')"),
    (["params", "show", "opt-1.3", "--bogus"], "reflexgait: error: unrecognized arguments: --bogus (see 'reflexgait params show --help')"),
])
def test_the_cli_refuses_before_the_work_naming_what_is_wrong(args: list[str], message: str, short_run: Path, tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "thesis.tex").write_text("mine")
    fill = lambda a: a.format(run=short_run, tmp=tmp_path)  # noqa: E731
    r = subprocess.run([sys.executable, "-m", "reflexgait", *map(fill, args)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.startswith(fill(message)) and r.stderr.count("\n") == 1, r.stderr
    # a folder of the user's own is never emptied
    assert (tmp_path / "notes" / "thesis.tex").read_text() == "mine"


def test_an_unwritable_output_is_refused_before_the_walks(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    # an immutable folder refuses root too, where permission bits do not; for anyone else the bits do
    root = os.geteuid() == 0
    if root and subprocess.run(["chattr", "+i", str(ro)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available here, and root passes permission bits")
    if not root:
        ro.chmod(0o500)
    try:
        rows = tmp_path / "rows.csv"
        rows.write_text("G_SOL\n1.2\n")
        exp = tmp_path / "exp.toml"
        exp.write_text('format = 1\n[simulation]\nduration = 1.0\n[[objective.term]]\nkind = "speed"\ntarget = 1.2\nweight = 1.0\n'
                       '[optimizer]\npopsize = 4\nmax_generations = 1\nfree = ["G_SOL"]\n')
        # the optimizer writes into its folder: the folder itself must take files, and is probed
        # before the first generation (it ran one and failed at its checkpoint)
        for args in (["batch", str(rows), "--out", f"{ro}/x.csv"], ["simulate", "--duration", "0.1", "--out", f"{ro}/run"],
                     ["optimize", str(exp), "--out", str(ro), "--json"]):
            r = subprocess.run([sys.executable, "-m", "reflexgait", *args], capture_output=True, text=True, timeout=60)
            assert r.returncode == 2 and "cannot write there" in r.stderr and r.stderr.count("\n") == 1, r.stderr
            assert '"generation"' not in r.stdout, r.stdout
    finally:
        if root:
            subprocess.run(["chattr", "-i", str(ro)])
        else:
            ro.chmod(0o700)


# --- fuzzing

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.booleans(),
    st.text(max_size=20),
    st.lists(st.integers(), max_size=3),
    st.none(),
)


def _toml_value(v: object) -> str:
    if v is None:
        return "{}"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else ("-inf" if v == -math.inf else repr(v)))
    if isinstance(v, str):
        return '"' + v.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def _mutate(text: str, line_no: int, value: object, mode: int) -> str:
    """One mutation of a TOML file: a value replaced, a line dropped, or a line cut short."""
    lines = text.splitlines()
    i = line_no % max(len(lines), 1)
    if mode == 0 and "=" in lines[i]:
        key = lines[i].split("=", 1)[0]
        lines[i] = f"{key}= {_toml_value(value)}"
    elif mode == 1:
        del lines[i]
    else:
        lines[i] = lines[i][: len(lines[i]) // 2]
    return "\n".join(lines) + "\n"


FILES = {
    "params": ROOT / "controllers" / "params" / "gh2010" / "paper.toml",
    "controller": ROOT / "controllers" / "gh2010.toml",
    "scenario": ROOT / "scenarios" / "combined.toml",
    "segments": ROOT / "models" / "gh2010" / "segments.toml",
    "muscles": ROOT / "models" / "gh2010" / "muscles.toml",
    "contact": ROOT / "models" / "gh2010" / "contact.toml",
    "simulation": ROOT / "models" / "gh2010" / "simulation.toml",
    "initial_state": ROOT / "models" / "gh2010" / "initial_state.toml",
    "experiment": ROOT / "experiments" / "opt_gh2010_1p3.toml",
    "energy": ROOT / "models" / "gh2010" / "energy.toml",
    # a run's resolved configuration, which `rerun` reads (written at collection, below)
    "resolved": Path("config.resolved.toml"),
}
# the same examples every run and no example database in the working folder, so that a run of the
# suite is reproducible (a new mutation is found by raising max_examples locally, not by CI's luck)
FUZZ = settings(max_examples=70, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _base_text(kind: str) -> str:
    if kind == "resolved":
        return simulate(duration=0.02, record=False, scenario=ROOT / "scenarios" / "combined.toml").config
    return FILES[kind].read_text()


def _run_file(kind: str, text: str, tmp: Path) -> None:
    """Load (and for a model or parameter file, briefly run) one mutated file."""
    if kind == "resolved":
        # the walk stays short whatever the mutation (the duration's bounds are tested elsewhere)
        text = re.sub(r"(?m)^duration = .*$", "duration = 0.02", text)
        p = tmp / "config.resolved.toml"
        p.write_text(text)
        try:
            r = reflexgait.rerun(p, record=False)
            assert isinstance(r.summary["walked"], bool)
        except (ConfigError, FileNotFoundError) as e:
            assert len(str(e)) < MAX_LINE and "\n" not in str(e), str(e)[:200]
        return
    if kind == "experiment":
        p = tmp / "exp.toml"
        p.write_text(text)
        try:
            opt.make_space(opt.load_config(p))
        except (ConfigError, FileNotFoundError) as e:
            assert len(str(e)) < MAX_LINE
        return
    kw: dict[str, object] = {"duration": 0.02, "record": False}
    if kind in ("params", "controller", "scenario"):
        p = tmp / f"{kind}.toml"
        p.write_text(text)
        kw[kind] = p
        if kind == "controller":
            kw["params"] = {}
    else:
        model = tmp / "model"
        if not model.exists():
            shutil.copytree(ROOT / "models" / "gh2010", model)
        (model / f"{kind}.toml").write_text(text)
        kw["model"] = model
    try:
        r = simulate(**kw)  # type: ignore[arg-type]
        assert isinstance(r.summary["walked"], bool)
    except (ConfigError, FileNotFoundError) as e:
        assert len(str(e)) < MAX_LINE and "\n" not in str(e), str(e)[:200]
    finally:
        if kind not in ("params", "controller", "scenario"):
            shutil.copy(FILES[kind], tmp / "model" / f"{kind}.toml")


@pytest.mark.parametrize("kind", sorted(FILES))
@pytest.mark.filterwarnings("ignore::reflexgait.PartialSetWarning")  # a set with a line cut out
@pytest.mark.filterwarnings("ignore::reflexgait.OwnValuesWarning")  # a controller with a line changed
def test_fuzz_mutated_files_never_panic(kind: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    tmp = tmp_path_factory.mktemp(kind)
    base = _base_text(kind)

    @FUZZ
    @given(line_no=st.integers(min_value=0, max_value=10_000), value=VALUES, mode=st.integers(0, 2))
    def case(line_no: int, value: object, mode: int) -> None:
        # a PanicException derives from BaseException: it fails this test instead of being caught
        _run_file(kind, _mutate(base, line_no, value, mode), tmp)

    case()


API_VALUES = st.one_of(VALUES, st.dictionaries(st.text(max_size=8), VALUES, max_size=3), st.just(Path("/")))


#: A valid call, from which each fuzzed example replaces one argument (drawing every argument at
#: once made almost every example fail in the first check, so none reached the core).
VALID_CALL = {"duration": 0.02, "dt": None, "record": True, "params": None, "overrides": None, "controller": "gh2010"}
#: Values a user might give each argument, most of them valid, drawn beside the invalid ones.
PLAUSIBLE = {
    "duration": st.floats(min_value=1e-6, max_value=0.02),
    "dt": st.sampled_from([None, 0.000125, 0.00025, 0.0003]),
    "record": st.booleans(),
    "params": st.one_of(st.sampled_from([None, "paper", "opt-1.3", "robust"]), st.dictionaries(st.sampled_from(["G_SOL", "k_bw", "G_XX"]), VALUES, max_size=2)),
    "overrides": st.dictionaries(st.sampled_from(["G_SOL", "G_VAS", "k_bw", "S0", "nope"]), VALUES, max_size=3),
    "controller": st.sampled_from(["gh2010", "appendix_d", None]),
}
WALKED: list[bool] = []


# the same examples every run, so that the share that reaches the core is a fixed number
@settings(FUZZ)
@given(data=st.data(), name=st.sampled_from(sorted(VALID_CALL)))
def test_fuzz_api_arguments_never_panic(data: st.DataObject, name: str) -> None:
    kw = dict(VALID_CALL)
    kw[name] = data.draw(st.one_of(PLAUSIBLE[name], PLAUSIBLE[name], API_VALUES), label=name)
    if name == "duration" and isinstance(kw[name], (int, float)) and not isinstance(kw[name], bool) and kw[name] == kw[name] and kw[name] > 0:
        kw[name] = min(kw[name], 0.02)  # accepted walks stay short
    try:
        r = simulate(**kw)  # type: ignore[arg-type]
        assert isinstance(r.summary["walked"], bool)
        WALKED.append(True)
    except (ConfigError, FileNotFoundError) as e:
        assert len(str(e)) < MAX_LINE and "\n" not in str(e), str(e)[:200]
        WALKED.append(False)


def test_the_api_fuzz_reaches_the_core() -> None:
    # run after the fuzz in this module: a fuzz whose every example stops in the Python checks
    # would test none of the core's
    if not WALKED:
        test_fuzz_api_arguments_never_panic()
    assert 0.1 * len(WALKED) <= sum(WALKED) < len(WALKED), f"{sum(WALKED)} of {len(WALKED)} examples walked"


def test_a_run_folder_is_replaced_whole_and_only_with_force(tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "reflexgait", "simulate", "--duration", "0.2", "--quiet", "--out", str(out)]
    assert subprocess.run(cmd, capture_output=True, text=True, timeout=60).returncode == 0
    (out / "report.html").write_text("made from the first run")
    first = (out / "summary.json").read_text()
    r = subprocess.run(cmd + ["--duration", "0.3"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--force" in r.stderr and r.stderr.count("\n") == 1
    assert (out / "summary.json").read_text() == first and (out / "report.html").exists()
    r = subprocess.run(cmd + ["--duration", "0.3", "--force"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert (out / "summary.json").read_text() != first and not (out / "report.html").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary sibling left


def test_an_unreachable_ray_head_fails_within_its_timeout(monkeypatch: pytest.MonkeyPatch) -> None:
    import socket

    # a port just freed, so nothing listens there and the connection is refused
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    timeouts: list[float | None] = []
    connect = socket.create_connection
    monkeypatch.setattr(socket, "create_connection", lambda addr, timeout=None, **kw: timeouts.append(timeout) or connect(addr, timeout=timeout, **kw))
    with pytest.raises(ConfigError, match=f"no Ray head answers at 127.0.0.1:{port} within 5 s"):
        opt._probe_ray_head(f"127.0.0.1:{port}")
    # a head that does not answer at all is given up on after the timeout, not the system's minutes
    assert timeouts == [opt.RAY_CONNECT_TIMEOUT_S] == [5.0]


def test_a_value_that_is_not_a_number_is_told_its_range() -> None:
    # as the core words a value out of range, so both mistakes read alike
    _rejects(r"^<params>: G_SOL: must be a finite number in \[0, 5\], got 'abc'$", params={"G_SOL": "abc"})
    _rejects(r"^<overrides>: G_SOL: must be in \[0, 5\], got 7$", overrides={"G_SOL": 7.0})
    _rejects(r"^<overrides>: 'init.vx': must be a finite number, got None$", overrides={"init.vx": None})
    # large values in the short notation, fixed values by the range their controller declares,
    # names not empty
    _rejects(r"^<overrides>: G_SOL: must be in \[0, 5\], got 1e300$", overrides={"G_SOL": 1e300})
    _rejects(r"^<overrides>: S0: must be a finite number in \[0, 1\], got -inf$", overrides={"S0": -math.inf})
    _rejects(r"^<overrides>: S0: must be in \[0, 1\], got -5$", overrides={"S0": -5.0})
    _rejects(r"^<overrides>: parameter names must be non-empty strings, got ''$", overrides={"": 1.0})


def test_a_multi_line_value_is_echoed_on_one_line(tmp_path: Path) -> None:
    # found by the fuzzing below: the core echoed the value with its line breaks
    p = tmp_path / "params.toml"
    p.write_text('format = """\n\n"""\ncontroller = "gh2010"\n[values]\n')
    e = _rejects(r'format: must be 1, got """\\n\\n"""', params=p)
    assert "\n" not in str(e)


def test_a_terrain_profile_under_the_start_is_refused(tmp_path: Path) -> None:
    # the start is A.5's, on level ground: a step under the stance foot would hold its ball 5 cm
    # deep from the first step, and a walk that falls from it says nothing of the terrain
    p = tmp_path / "under.csv"
    p.write_text("x,y\n-1,0\n0.1,0\n0.101,0.05\n20,0.05\n")
    _rejects(r"under.csv: the walk starts with the stance foot flat on level ground from x = -0.040 to 0.160 m, "
             r"where this ground runs from 0.0 to 50.0 mm .*; begin terrain features after x = 0.160 m, the ball$", terrain=p, duration=0.1)
    p.write_text("x,y\n-1,0\n0.3,0\n0.301,0.05\n20,0.05\n")
    assert simulate(terrain=p, duration=0.1, record=False).summary["sim_time"] > 0


def test_a_bad_value_is_named_by_the_argument_it_came_in() -> None:
    _rejects(r"^<params>: G_SOL: must be in \[0, 5\], got 9$", params={"G_SOL": 9.0}, duration=0.01)
    _rejects(r"^<params>: G_XX: unknown parameter of controller gh2010", params={"G_XX": 1.0}, duration=0.01)
    _rejects(r"^<overrides>: G_SOL: must be in \[0, 5\], got 9$", params={"G_SOL": 1.0}, overrides={"G_SOL": 9.0}, duration=0.01)


def test_a_model_folders_own_terrain_under_the_start_names_its_file(tmp_path: Path) -> None:
    m = edited_model(tmp_path / "m", {"contact.toml": ("points = [[0.0, 0.0]]", 'file = "p.csv"')})
    (m / "p.csv").write_text("x,y\n0,0\n0.1,0.05\n")
    _rejects(str(m / "contact.toml").replace(".", r"\.") + r": terrain: the walk starts with the stance foot flat", model=m, duration=0.1)


def test_a_missing_key_next_to_a_misspelled_one_asks_about_it(tmp_path: Path) -> None:
    m = edited_model(tmp_path / "m", {"segments.toml": ("\nmass = 1.25", "\nmas = 1.25")})
    _rejects(r"segments\.toml: foot\.mass: missing required key; the table has \"mas\", is that it misspelled\?$", model=m, duration=0.1)


@pytest.mark.parametrize(("file", "old", "new", "message"), [
    ("muscles.toml",
     '  { joint = "hip", lever = "constant", r0 = 0.08, phi_ref_deg = 155.0, rho = 0.7, increases_angle = true },\n]',
     '  { joint = "hip", lever = "constant", r0 = 0.08, phi_ref_deg = 155.0, rho = 0.7, increases_angle = true },\n'
     '  { joint = "ankle", lever = "constant", r0 = 0.05, phi_ref_deg = 90.0, rho = 0.7, increases_angle = true },\n]',
     r"muscles\.toml: ham\.joints: must list one or two joints \(a muscle crosses at most two\), got 3$"),
    ("muscles.toml",
     '  { joint = "knee", lever = "variable", r0 = 0.05, phi_max_deg = 180.0, phi_ref_deg = 180.0, rho = 0.7, increases_angle = false },\n',
     '  { joint = "hip", lever = "constant", r0 = 0.08, phi_ref_deg = 155.0, rho = 0.7, increases_angle = true },\n',
     r"muscles\.toml: ham\.joints: lists the hip twice"),
    ("contact.toml", "mu_slide = 0.8", "mu_slide = 1.5", r"contact\.toml: mu_slide: must be at most mu_stick \(0\.9\)"),
])
def test_a_model_the_muscle_and_contact_stages_cannot_take_is_refused(tmp_path: Path, file: str, old: str, new: str, message: str) -> None:
    m = edited_model(tmp_path / "m", {file: (old, new)})
    _rejects(message, model=m, duration=0.1)  # a configuration error, not a panic of the muscle stage


def test_a_terrain_csv_without_a_point_says_so(tmp_path: Path) -> None:
    p = tmp_path / "empty.csv"
    p.write_text("x,y\n# nothing yet\n")
    _rejects(r"empty\.csv: holds no point: give two numbers x,y a line$", terrain=p, duration=0.1)


def test_a_missing_key_next_to_a_valid_sibling_is_not_called_a_misspelling(tmp_path: Path) -> None:
    m = edited_model(tmp_path / "m", {"muscles.toml": ("[sol]\nf_max = ", "[sol]\nunused_f_max = ")})
    # v_max is one letter from f_max and a key of its own
    with pytest.raises(reflexgait.ConfigError) as e:
        simulate(model=m, duration=0.1)
    assert "sol.f_max: missing required key" in str(e.value) and "misspelled" not in str(e.value)


def _cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "reflexgait", *args], capture_output=True, text=True, timeout=timeout)


def _one_error(r: subprocess.CompletedProcess[str], *parts: str) -> None:
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.count("\n") == 1, r.stderr
    for p in parts:
        assert p in r.stderr, r.stderr


def test_toml_nested_past_the_parsers_recursion_is_one_line_everywhere(tmp_path: Path) -> None:
    # the Python reader raised RecursionError (a traceback) where the core's says "invalid TOML"
    deep = tmp_path / "deep.toml"
    deep.write_text("format = 1\nx = " + "[" * 3000 + "]" * 3000 + "\n")
    _one_error(_cli("simulate", "--params", str(deep), "--duration", "0.1", "--out", str(tmp_path / "o")), "deep.toml", "invalid TOML")
    _one_error(_cli("params", "show", str(deep)), "deep.toml")
    _one_error(_cli("optimize", str(deep), "--out", str(tmp_path / "opt")), "deep.toml: invalid TOML: nested too deeply")
    with pytest.raises(ConfigError, match="deep.toml"):
        simulate(params=deep, duration=0.1)


def test_a_batch_larger_than_bench_takes_is_refused_before_allocating() -> None:
    _one_error(_cli("bench", "--batch", "100000000", "--no-step-check"), "--batch: must be an integer in [0, 100000]")


def test_a_controller_file_given_as_the_set_is_told_where_it_goes(tmp_path: Path) -> None:
    _one_error(_cli("simulate", "--params", str(Path(reflexgait.__file__).parents[2] / "controllers" / "gh2010.toml"), "--duration", "0.1", "--out", str(tmp_path / "o")),
               "this is a controller file", "--controller FILE")


def test_the_initial_state_in_a_set_may_be_a_dotted_key(tmp_path: Path) -> None:
    quoted, dotted = tmp_path / "quoted.toml", tmp_path / "dotted.toml"
    quoted.write_text('format = 1\ncontroller = "gh2010"\nbase = "opt-1.3"\n[values]\n"init.forward_speed" = 1.25\n"init.left.knee_deg" = 172.0\n')
    dotted.write_text('format = 1\ncontroller = "gh2010"\nbase = "opt-1.3"\n[values]\ninit.forward_speed = 1.25\ninit.left.knee_deg = 172.0\n')
    a, b = simulate(params=quoted, duration=0.5, record=False), simulate(params=dotted, duration=0.5, record=False)
    assert a.summary == b.summary and a.summary != simulate(params="opt-1.3", duration=0.5, record=False).summary
    dotted.write_text('format = 1\ncontroller = "gh2010"\nbase = "opt-1.3"\n[values]\ninit.forward_speed = "fast"\n')
    with pytest.raises(ConfigError, match=r"values\.init\.forward_speed: must be a number, got a string"):
        simulate(params=dotted, duration=0.1)


@pytest.fixture(scope="module")
def scenario_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("scen")
    sc = d / "step.toml"
    sc.write_text("format = 1\n[[terrain.step]]\nx = 3.0\nheight = 0.02\n")
    out = d / "run"
    r = _cli("simulate", "--scenario", str(sc), "--duration", "0.5", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.parametrize(("edit", "message"), [
    # the record of the ground, edited, was walked past as if it were not there
    (lambda t: t.replace("[terrain]\npoints = [", "[terrain]\npoints = [[0.6, 0.3], [0.61, 0.3], "), "terrain.points: differ from the ground the run's model and scenario make"),
    (lambda t: t.replace("[terrain]\npoints = [", "[terrain]\npoints = [[nan, 0.0], "), "terrain.points: must be a list of [x, y] pairs of finite numbers"),
    # a value deleted from [params] was taken silently from the controller's text
    (lambda t: re.sub(r"\nG_SOL = [^\n]*", "", t, count=1), "[params]: G_SOL: missing required key: [params] lists every value the run used"),
])
def test_rerun_refuses_a_resolved_file_edited_out_of_agreement(scenario_run: Path, tmp_path: Path, edit, message: str) -> None:  # type: ignore[no-untyped-def]
    from reflexgait.analysis import load_run

    text = (scenario_run / "config.resolved.toml").read_text()
    edited = edit(text)
    assert edited != text
    f = tmp_path / "config.resolved.toml"
    f.write_text(edited)
    _one_error(_cli("rerun", str(f), "--out", str(tmp_path / "again")), message)
    # a walked run's values are still read (analysis, report, animation): only walking it again is refused
    from reflexgait.analysis import model_facts

    run = tmp_path / "walked"
    shutil.copytree(scenario_run, run)
    (run / "config.resolved.toml").write_text(edited)
    assert model_facts(load_run(run))["body_weight"] == model_facts(load_run(scenario_run))["body_weight"]
    # unedited, it walks again
    f.write_text(text)
    assert _cli("rerun", str(f), "--out", str(tmp_path / "again"), "--quiet").returncode == 0


def test_an_animation_onto_a_folder_names_the_folder(short_run: Path, tmp_path: Path) -> None:
    (tmp_path / "x.mp4").mkdir()
    _one_error(_cli("animate", str(short_run), "--mp4", str(tmp_path / "x.mp4"), "--no-gif"), f"{tmp_path / 'x.mp4'}: a folder is there, not a file")


def test_params_show_names_its_argument() -> None:
    _one_error(_cli("params", "show", "nosuch"), 'reflexgait: error: SET: "nosuch" is neither a parameter set')


@pytest.mark.parametrize(("old", "new", "message"), [
    ('name = "gh2010"', 'name = ""', "name: must be letters, digits, '_', '-' or '.'"),
    ('name = "gh2010"', 'name = "../../etc/passwd"', "name: must be letters, digits"),
    ("S0_BAL   = {", '"a b,c" = { value = 0.1 }\nS0_BAL   = {', "params.a b,c: a parameter's name must be letters, digits and '_'"),
    ("S0_BAL   = {", "dt = { value = 0.1 }\nS0_BAL   = {", "params.dt: a parameter's name must be letters, digits and '_', not starting with a digit, and not dt or init"),
])
def test_a_controllers_names_are_those_its_files_and_columns_can_carry(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = (Path(reflexgait.__file__).parents[2] / "controllers" / "gh2010.toml").read_text()
    assert old in text
    f = tmp_path / "c.toml"
    f.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=re.escape(message)):
        simulate(controller=f, duration=0.1)


def test_a_scenario_of_more_features_than_it_can_walk_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "many.toml"
    f.write_text("format = 1\n" + "".join(f"[[terrain.step]]\nx = {2.0 + 0.01 * i:.2f}\nheight = 0.001\n" for i in range(10_001)))
    with pytest.raises(ConfigError, match=r"many.toml: terrain.step: at most 10000 of them, got 10001"):
        simulate(scenario=f, duration=0.1)


def test_a_model_terrain_file_that_is_not_there_is_named_by_its_key(tmp_path: Path) -> None:
    m = edited_model(tmp_path / "m", {"contact.toml": ("points = [[0.0, 0.0]]", 'file = "nope.csv"')})
    with pytest.raises(ConfigError, match=r"contact.toml: terrain.file: .*nope.csv is not there \(a relative path is taken from the file's folder\)"):
        simulate(model=m, duration=0.1)
    (m / "nope.csv").mkdir()
    with pytest.raises(ConfigError, match=r"terrain.file: .*nope.csv is a folder, not a CSV file"):
        simulate(model=m, duration=0.1)
    with pytest.raises(ConfigError, match=r"model: must be a model folder .* got ''"):
        simulate(model="", duration=0.1)


def test_the_suite_refuses_what_the_command_line_would(tmp_path: Path) -> None:
    from reflexgait import robustness

    for kw, message in [({"families": "x"}, "families: must be a list of robustness.Family"), ({"seeds": 10**9}, r"seeds: must be an integer in \[1, 1000\]"),
                        ({"grid_points": 10**9}, r"grid_points: must be an integer in \[1, 10000\]"), ({"rough_levels": (5.0,)}, r"rough_levels: must be amplitudes in \(0, 0.5\] m")]:
        with pytest.raises(ConfigError, match=message):
            robustness.Suite(**kw)  # type: ignore[arg-type]
    rows = reflexgait.simulate_batch([{}], duration=0.2)
    with pytest.raises(KeyError, match=r"'nope': no such column; the columns are .*walked"):
        rows["nope"]


def test_a_trajectory_table_saved_again_by_a_spreadsheet_is_read(short_run: Path, tmp_path: Path) -> None:
    from reflexgait.analysis import AnalysisError, load_run

    run = tmp_path / "run"
    shutil.copytree(short_run, run)
    (run / "trajectory.npz").unlink()
    text = (run / "trajectory.csv").read_text()
    plain = load_run(run).trajectory
    (run / "trajectory.csv").write_text("\ufeff" + text, encoding="utf-8")  # a byte-order mark
    bom = load_run(run).trajectory
    assert list(bom) == list(plain) and all(np.array_equal(bom[k], plain[k]) for k in plain)
    lines = text.splitlines()
    lines[4] = lines[4].replace(",", ",oops", 1)
    (run / "trajectory.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(AnalysisError, match=r"line 5, column 2 \(\w+\): 'oops"):
        load_run(run)


@pytest.mark.parametrize("address", ["not a host", "127.0.0.1", "host:port", "host:70000", ":6379"])
def test_a_ray_address_of_no_form_ray_takes_is_named(address: str) -> None:
    with pytest.raises(ConfigError, match=r"address: must be HOST:PORT of a Ray head"):
        opt._probe_ray_head(address)
    for fine in ("auto", "ray://head:10001"):
        opt._probe_ray_head(fine)  # left to Ray


def test_an_empty_experiment_file_says_what_it_lacks(tmp_path: Path) -> None:
    f = tmp_path / "exp.toml"
    f.write_text("")
    with pytest.raises(ConfigError, match=r"exp.toml: format: missing required key \(format = 1\); the file is empty"):
        opt.load_config(f)


def test_a_terrain_record_with_other_keys_or_no_table_is_refused_for_a_rerun(scenario_run: Path, tmp_path: Path) -> None:
    text = (scenario_run / "config.resolved.toml").read_text()
    f = tmp_path / "config.resolved.toml"
    f.write_text(text.replace("[terrain]\npoints = [", "[terrain]\nfoo = 1\npoints = [", 1))
    _one_error(_cli("rerun", str(f), "--out", str(tmp_path / "a")), "terrain.foo: unknown key; [terrain] takes points")


def test_an_initial_value_given_quoted_and_dotted_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "twice.toml"
    f.write_text('format = 1\ncontroller = "gh2010"\nbase = "opt-1.3"\n[values]\n"init.forward_speed" = 1.0\ninit.forward_speed = 2.0\n')
    with pytest.raises(ConfigError, match=r"values\.init\.forward_speed: given twice \(quoted and as a dotted key\)"):
        simulate(params=f, duration=0.1)
