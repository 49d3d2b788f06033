"""The ``reflexgait`` command line, run as ``python -m reflexgait`` in a subprocess."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reflexgait

SUMMARY_KEYS = {
    "walked",
    "fall_reason",
    "sim_time",
    "distance",
    "mean_speed",
    "steps",
    "step_length",
    "cadence",
    "stance_fraction",
}
OUTPUT_FILES = {"summary.json", "trajectory.csv", "trajectory.npz", "config.resolved.toml"}


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "reflexgait", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


def assert_usage_error(proc: subprocess.CompletedProcess[str], *needles: str) -> None:
    """Exit status 2 and exactly one stderr line ``reflexgait: error: ...`` naming each needle."""
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("reflexgait: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], lines[0]


# --- bad input


def test_missing_controller_file(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--controller", "missing/controller.toml", "--duration", "0.1", cwd=tmp_path)
    assert_usage_error(proc, "controller.toml")


def test_missing_params_file(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--params", "missing_params.toml", "--duration", "0.1", cwd=tmp_path)
    assert_usage_error(proc, "missing_params.toml")


def test_missing_model_dir(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--model", "no_such_model_dir", "--duration", "0.1", cwd=tmp_path)
    assert_usage_error(proc, "no_such_model_dir")


@pytest.mark.parametrize("flag", ["--duration", "--dt"])
@pytest.mark.parametrize("value", ["-1", "0", "nan", "inf", "abc"])
def test_bad_time_values(tmp_path: Path, flag: str, value: str) -> None:
    proc = run_cli("simulate", f"{flag}={value}", cwd=tmp_path)
    assert_usage_error(proc, flag, "> 0")


# a shared option (reflexgait.cliargs) checks its value alike in every subcommand
@pytest.mark.parametrize(
    "argv, flag, allowed",
    [
        (["bench", "--duration", "0"], "--duration", "> 0 [s]"),
        (["batch", "rows.csv", "--duration", "nan"], "--duration", "> 0 [s]"),
        (["robustness", "--duration", "-3"], "--duration", "> 0 [s]"),
        (["animate", "RUN", "--duration", "inf"], "--duration", "> 0 [s]"),
        (["bench", "--threads", "0"], "--threads", "in [1, 1024]"),
        (["batch", "rows.csv", "--threads", "two"], "--threads", "in [1, 1024]"),
        (["analyze", "RUN", "--debounce", "-0.1"], "--debounce", ">= 0 [s]"),
        (["report", "RUN", "--threshold", "1"], "--threshold", "between 0 and 1"),
        # counts and rates that no study needs so large, which would run for days or write a
        # video that says 0 frames/s
        (["robustness", "--phases", "1000000"], "--phases", "in [1, 100]"),
        (["robustness", "--seeds", "5000"], "--seeds", "in [1, 1000]"),
        (["animate", "RUN", "--fps", "10000"], "--fps", "in (0, 240]"),
        # an empty place was taken as none given, and the output went to the default place
        (["simulate", "--out", ""], "--out", "a path, got ''"),
        (["export", "RUN", "--out", " "], "--out", "a path, got ' '"),
    ],
)
def test_shared_options_reject_bad_values_alike(capsys: pytest.CaptureFixture[str], argv: list[str], flag: str, allowed: str) -> None:
    from reflexgait import cli

    assert cli.main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("reflexgait: error: "), lines
    assert f"argument {flag}: must be " in lines[0] and allowed in lines[0], lines[0]


def test_robustness_names_a_too_short_duration_by_its_option(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from reflexgait import cli

    assert cli.main(["robustness", "--duration", "5", "--out", str(tmp_path / "rb")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("reflexgait: error: --duration: 5 s: the suite's pushes"), lines
    # and the walk's reach: the least duration for both
    assert "short of the suite's terrain" in lines[0] and re.search(r"give at least 1[0-9] s", lines[0]), lines[0]
    assert not (tmp_path / "rb").exists()


def test_shared_options_read_the_same_in_every_subcommand() -> None:
    import argparse

    from reflexgait import cliargs
    from reflexgait.cli import build_parser

    def actions(parser: argparse.ArgumentParser, path: str) -> list[tuple[str, argparse.Action]]:
        out = []
        for a in parser._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sp in a.choices.items():
                    out += actions(sp, f"{path} {name}".strip())
            else:
                out.append((path, a))
        return out

    seen: dict[str, set[tuple[object, ...]]] = {}
    for path, a in actions(build_parser(), ""):
        key = a.option_strings[0] if a.option_strings else a.dest
        seen.setdefault(key, set()).add((a.metavar, getattr(a.type, "__qualname__", a.type), a.help))
        if key == "--duration":
            assert a.type is cliargs.positive_seconds and a.help.endswith(f"(default: {a.default:g})"), (path, a.help)
        if key == "--quiet":
            assert a.help.startswith("print nothing but errors"), (path, a.help)
        if key == "--json":
            assert a.help.startswith("print ") and a.help.endswith(" as one JSON line"), (path, a.help)
    for key in ("--model", "--dt", "--scenario", "--threads", "--reference"):
        assert len(seen[key]) == 1, (key, seen[key])


def test_an_out_folder_that_cannot_be_made_is_named_not_its_temporary(tmp_path: Path) -> None:
    (tmp_path / "a_file").write_text("")
    proc = run_cli("simulate", "--duration", "0.1", "--out", "a_file/run", cwd=tmp_path)
    # said before the walk, naming the file in the way
    assert proc.returncode == 2 and "--out a_file/run: a_file is a file, not a folder" in proc.stderr and ".tmp" not in proc.stderr, proc.stderr
    proc = run_cli("simulate", "--duration", "0.1", "--params", str(tmp_path), cwd=tmp_path)
    assert_usage_error(proc, f"must be a file, got the directory {tmp_path}")


def test_params_file_with_unknown_key(tmp_path: Path) -> None:
    params = tmp_path / "bad_key.toml"
    params.write_text('format = 1\ncontroller = "gh2010"\n\n[values]\nno_such_parameter = 1.0\n')
    proc = run_cli("simulate", "--params", str(params), "--duration", "0.1", cwd=tmp_path)
    assert_usage_error(proc, "no_such_parameter")


def test_malformed_params_file(tmp_path: Path) -> None:
    params = tmp_path / "malformed.toml"
    params.write_text("format = 1\ngain = = 2\n")
    proc = run_cli("simulate", "--params", str(params), "--duration", "0.1", cwd=tmp_path)
    assert_usage_error(proc)


def test_unknown_subcommand(tmp_path: Path) -> None:
    assert_usage_error(run_cli("no_such_command", cwd=tmp_path))


# --- simulate


def test_simulate_writes_outputs(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = run_cli("simulate", "--duration", "2", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert str(out) in proc.stdout
    assert OUTPUT_FILES <= {p.name for p in out.iterdir()}
    assert not [p.name for p in out.iterdir() if p.name.endswith(".tmp")]

    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["walked"] is True and summary["sim_time"] == 2.0

    # csv header and npz members name the same channels in the same order
    with open(out / "trajectory.csv") as f:
        header = f.readline().strip().split(",")
    with np.load(out / "trajectory.npz") as npz:
        assert header == list(npz.files)
        n = len(npz["time"])
        table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
        assert table.shape == (n, len(header))
        np.testing.assert_allclose(table[:, 0], npz["time"], rtol=1e-8, atol=1e-12)
        # the summary's distance is the trunk's travel the recording shows
        assert summary["distance"] == pytest.approx(float(npz["x_com"][-1] - npz["x_com"][0]), abs=1e-12)

    assert (out / "config.resolved.toml").read_text().strip()


def test_simulate_json_and_default_out_dir(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--duration", "0.5", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    assert SUMMARY_KEYS <= json.loads(lines[0]).keys()

    runs = list((tmp_path / "runs").glob("simulate-*"))
    assert len(runs) == 1
    assert OUTPUT_FILES <= {p.name for p in runs[0].iterdir()}


def test_simulate_walks_on_a_terrain_file_as_the_api_does(tmp_path: Path) -> None:
    ground = tmp_path / "ground.csv"
    ground.write_text("x,y\n0,0\n3,0\n8,0.1\n20,0.1\n")  # 2 % uphill from 3 m
    proc = run_cli("simulate", "--terrain", "ground.csv", "--duration", "6", "--json", "--out", "t", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    api = reflexgait.simulate(duration=6.0, terrain=str(ground), record=False).summary
    flat = reflexgait.simulate(duration=6.0, record=False).summary
    assert json.loads(proc.stdout)["distance"] == api["distance"] != flat["distance"]
    # the run replays from its folder, the ground with it
    proc = run_cli("rerun", "t", "--json", "--out", "r", cwd=tmp_path)
    assert proc.returncode == 0 and json.loads(proc.stdout)["distance"] == api["distance"], proc.stderr
    (tmp_path / "bad.csv").write_text("x,y\n0,0\n0,1\n")
    assert_usage_error(run_cli("simulate", "--terrain", "bad.csv", "--duration", "1", "--out", "b", cwd=tmp_path), "bad.csv: line 3", "x must increase")
    assert_usage_error(run_cli("simulate", "--terrain", "none.csv", "--duration", "1", "--out", "b", cwd=tmp_path), "terrain file not found", "none.csv")


def test_simulate_quiet(tmp_path: Path) -> None:
    proc = run_cli("simulate", "--duration", "0.2", "--quiet", "--out", str(tmp_path / "q"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == ""


# --- params, bench, help


def test_params_list(tmp_path: Path) -> None:
    proc = run_cli("params", "list", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    names = [line.removesuffix(" (default)") for line in lines]
    assert "paper" in names
    assert sum(line.endswith(" (default)") for line in lines) == 1


def test_params_list_unknown_controller(tmp_path: Path) -> None:
    assert_usage_error(run_cli("params", "list", "--controller", "no_such_controller", cwd=tmp_path))


def test_bench_json(tmp_path: Path) -> None:
    proc = run_cli(
        "bench", "--duration", "0.2", "--repeats", "1", "--batch", "2", "--threads", "1", "--json", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    record = json.loads(proc.stdout)
    assert {"rtf_median", "rtf_all", "steps_per_s"} <= record["single"].keys()
    # the recording's cost from the walks timed in pairs, recorded and not
    u, nr = record["user"]["rtf_all"], record["no_record"]["rtf_all"]
    assert len(u) == len(nr) == 1 and record["recording_cost"] == pytest.approx(nr[0] / u[0] - 1.0, rel=1e-9)
    assert {"walks_per_s", "sim_s_per_wall_s", "threads"} <= record["batch"].keys()
    assert record["machine"]["nproc"] >= 1


@pytest.mark.parametrize("command", [[], ["simulate"], ["params"], ["params", "list"], ["params", "show"], ["bench"]])
def test_help_has_example(tmp_path: Path, command: list[str]) -> None:
    proc = run_cli(*command, "--help", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "Example:" in proc.stdout


def test_a_reader_that_goes_away_stops_the_command_with_sigpipes_status(tmp_path: Path) -> None:
    # `reflexgait optimize X --json | head -1`: the run stops early, which is no success
    exp = tmp_path / "exp.toml"
    exp.write_text('format = 1\n[controller]\nparams = "paper"\n[simulation]\nduration = 1.0\n[[objective.term]]\nkind = "speed"\n'
                   'target = 1.2\nweight = 1.0\n[optimizer]\npopsize = 4\nmax_generations = 50\nfree = ["G_SOL", "G_VAS"]\n')
    with subprocess.Popen([sys.executable, "-m", "reflexgait", "optimize", str(exp), "--out", str(tmp_path / "o"), "--json"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE) as p:
        assert p.stdout is not None and p.stdout.readline()
        p.stdout.close()
        assert p.wait(timeout=120) == 141
        assert p.stderr is not None and "Traceback" not in p.stderr.read().decode()


def test_a_params_file_names_its_controller(tmp_path: Path) -> None:
    # a set exported for appendix_d (the viewer's export writes controller = "appendix_d") runs as
    # appendix_d without --controller; a --controller that disagrees is still refused
    import reflexgait

    f = tmp_path / "ad.toml"
    f.write_text('format = 1\ncontroller = "appendix_d"\nbase = "opt-1.0"\n[values]\nG_SOL = 1.0\n')
    out = tmp_path / "run"
    proc = run_cli("simulate", "--params", str(f), "--duration", "0.5", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    ours = reflexgait.simulate(params=str(f), duration=0.5, record=False)
    named = reflexgait.simulate(controller="appendix_d", params=str(f), duration=0.5, record=False)
    assert ours.config == named.config and ours.config == (out / "config.resolved.toml").read_text()
    assert_usage_error(run_cli("simulate", "--controller", "gh2010", "--params", str(f), "--duration", "0.5", cwd=tmp_path), "appendix_d")
    # a set tuned on an edited controller file that kept the shipped name needs that file: it is
    # not run on the shipped controller without a word
    tuned = tmp_path / "tuned.toml"
    tuned.write_text(f.read_text() + '[provenance]\ncontroller_file = "mine.toml"\n')
    assert_usage_error(run_cli("simulate", "--params", str(tuned), "--duration", "0.5", cwd=tmp_path), "appendix_d")
    # the same for a set naming the default controller, which would otherwise walk under the
    # shipped rules and not the edited ones it was tuned on; with its file it walks
    mine = tmp_path / "mine.toml"
    mine.write_text(reflexgait._core.builtin_file("controllers/gh2010.toml").replace('delay = "t_l" }', 'delay = "t_m" }', 1))
    tuned_gh = tmp_path / "tuned_gh.toml"
    tuned_gh.write_text('format = 1\ncontroller = "gh2010"\nbase = "opt-1.3"\n[values]\nG_SOL = 1.2\n[provenance]\ncontroller_file = "mine.toml"\n')
    refused = run_cli("simulate", "--params", str(tuned_gh), "--duration", "0.5", cwd=tmp_path)
    assert_usage_error(refused, "mine.toml")
    assert "tuned_gh.toml: provenance: controller_file:" in refused.stderr and "--controller" in refused.stderr
    with pytest.raises(reflexgait.ConfigError, match="tuned on the controller file 'mine.toml'"):
        reflexgait.simulate(params=str(tuned_gh), duration=0.5)
    with pytest.raises(reflexgait.ConfigError, match=r"^<arguments>: rows\[1\]: .*tuned_gh.toml: provenance: controller_file"):
        reflexgait.simulate_batch([{}, {"params": str(tuned_gh)}], duration=0.5)
    edited = reflexgait.simulate(controller=str(mine), params=str(tuned_gh), duration=0.5, record=False)
    shipped = reflexgait.simulate(controller="gh2010", params=str(tuned_gh), duration=0.5, record=False)
    assert edited.summary["distance"] != shipped.summary["distance"]


def test_view_export_says_what_the_site_lacks(tmp_path: Path) -> None:
    # without human data the export works and says so in one note; the site's page does not show
    # this machine's paths; --port belongs to serving, not to an export
    env_dir = tmp_path / "nothing"
    env_dir.mkdir()  # a human data folder without the reference table
    proc = subprocess.run([sys.executable, "-m", "reflexgait", "view", "--export", str(tmp_path / "site")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, env={**__import__("os").environ, "REFLEXGAIT_HUMANDATA": str(env_dir)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.count("reflexgait: note: the site has no human reference bands") == 1, proc.stderr
    bands = json.loads((tmp_path / "site" / "humandata.json").read_text())
    assert bands["available"] is False and str(env_dir) not in bands["reason"]
    assert_usage_error(run_cli("view", "--export", str(tmp_path / "site2"), "--port", "9999", cwd=tmp_path), "--port")


def test_robustness_takes_the_controller_its_params_file_names(tmp_path: Path) -> None:
    # the suite, like simulate, runs an appendix_d set file under appendix_d without --controller
    from reflexgait import robustness as rb

    f = tmp_path / "ad.toml"
    f.write_text('format = 1\ncontroller = "appendix_d"\nbase = "opt-1.0"\n[values]\nG_SOL = 4.4\n')  # near opt-1.0's 4.398
    suite = rb.Suite(duration=14.0, grid_points=2, refine_steps=0, rough_levels=(0.01,), seeds=1, phases=1)
    result = rb.run_suite(None, str(f), suite)
    assert result["controller"] == "appendix_d" and result["nominal_walks"]


def test_bench_says_when_its_recording_cost_is_noise() -> None:
    from reflexgait import bench

    def text(n: int, cost: float) -> str:
        walks = {"rtf_median": 100.0, "rtf_all": [100.0] * n}
        r = {"duration": 10.0, "repeats": n, "user": walks, "no_record": walks, "recording_cost": cost, "step_check": None, "batch": None,
             "batch_size": 0, "single": {"rtf_median": 120.0, "rtf_all": [120.0] * n, "steps_per_s": 1e6, "dt": 1.25e-4}}
        machine = bench.machine_info()
        return next(line for line in bench.format_bench(r, machine).splitlines() if line.startswith("no record"))

    assert text(1, 0.19).endswith("(median of 1 interleaved pairs; within the noise of so few pairs)")
    assert text(5, -0.02).endswith("below zero: the noise of this machine, not a gain)")
    assert text(5, 0.06).endswith("(median of 5 interleaved pairs)")


def test_params_list_long_gives_each_sets_description(tmp_path: Path) -> None:
    import tomllib

    from reflexgait import _core

    proc = run_cli("params", "list", "--long", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    names = _core.builtin_params("gh2010")
    assert len(lines) == len(names)
    for line, name in zip(lines, names):
        described = tomllib.loads(_core.builtin_file(f"controllers/params/gh2010/{name}.toml"))["description"]
        assert line.split()[0] == name and line.endswith(described), line
    assert sum("(default)" in line for line in lines) == 1


def test_params_show_prints_a_sets_free_values_with_their_bounds(tmp_path: Path) -> None:
    import reflexgait

    proc = run_cli("params", "show", "opt-1.3-tolerant", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    head, *rows = proc.stdout.strip().splitlines()
    assert head.startswith("gh2010 / opt-1.3-tolerant: the default's gait")
    free = reflexgait.free_params(params="opt-1.3-tolerant")
    assert [r.split()[0] for r in rows] == list(free)
    for r in rows:
        name, value, bounds = r.split(maxsplit=2)
        v, lo, hi = free[name]
        # the value as stored, to the last digit, and the bounds a file or row must keep
        assert float(value) == v and bounds == f"[{lo:g}, {hi:g}]", r
    # a params file names its controller; a missing file or unknown name is one line and status 2
    (tmp_path / "mine.toml").write_text('format = 1\ncontroller = "appendix_d"\nbase = "opt-1.0"\n[values]\nG_SOL = 1.25\n')
    proc = run_cli("params", "show", "mine.toml", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stdout.startswith("appendix_d / mine.toml") and "  G_SOL" in proc.stdout, proc.stdout
    assert float(next(r for r in proc.stdout.splitlines() if r.split()[0] == "G_SOL").split()[1]) == 1.25
    for bad in ("nope", "missing.toml"):
        proc = run_cli("params", "show", bad, cwd=tmp_path)
        assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr, proc.stderr


def test_files_copies_what_the_library_carries_for_a_user_to_edit(tmp_path: Path) -> None:
    listed = subprocess.run([sys.executable, "-m", "reflexgait", "files"], capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0 and "models/gh2010/segments.toml" in listed.stdout.split()
    out = tmp_path / "mine"
    r = subprocess.run([sys.executable, "-m", "reflexgait", "files", "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    root = Path(__file__).resolve().parents[1]
    for rel in listed.stdout.split():
        assert (out / rel).read_text() == (root / rel).read_text(), rel
    # the copied model walks as the built-in one, and an edit of it is taken
    import reflexgait

    assert reflexgait.simulate(model=out / "models" / "gh2010", duration=1.0, record=False).summary == reflexgait.simulate(duration=1.0, record=False).summary
    # a second copy into the same folder is refused: nothing of the user's is replaced
    again = subprocess.run([sys.executable, "-m", "reflexgait", "files", "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "already holds files; choose a new folder" in again.stderr
