"""simulate_batch and `reflexgait batch`: one call for many walks, each the walk simulate() gives."""

from __future__ import annotations

import csv
import tomllib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reflexgait
from reflexgait import ConfigError

ROOT = Path(__file__).resolve().parents[1]
STEP = str(ROOT / "scenarios" / "step_up_5cm.toml")
ROWS = [{"G_SOL": 1.3}, {"params": "paper"}, {"scenario": STEP}, {"G_SOL": 0.3, "k_bw": 1.5}]


def alone(row: dict, duration: float) -> dict:
    kw: dict = {"duration": duration, "record": False}
    ov = {k: v for k, v in row.items() if k not in ("params", "scenario")}
    if "params" in row:
        kw["params"] = row["params"]
    if "scenario" in row:
        kw["scenario"] = row["scenario"]
    return reflexgait.simulate(overrides=ov or None, **kw).summary


def test_each_row_is_the_walk_simulate_gives_whatever_the_order_and_threads() -> None:
    t = reflexgait.simulate_batch(ROWS, duration=4.0, threads=2)
    assert t.n_rows == len(ROWS)
    for i, row in enumerate(ROWS):
        assert t.summaries[i] == alone(row, 4.0), row
    rev = reflexgait.simulate_batch(ROWS[::-1], duration=4.0, threads=1, progress=True)
    assert rev.summaries[::-1] == t.summaries
    # the table: a numpy array per field
    assert t["walked"].dtype == bool and t["steps"].dtype == np.int64 and t["mean_speed"].dtype == np.float64
    assert list(t["distance"]) == [s["distance"] for s in t.summaries]
    assert t["fall_reason"][3] == t.summaries[3]["fall_reason"]


def test_a_bad_row_is_named_and_nothing_runs() -> None:
    # every refusal names the row as the caller indexes it, rows[i], whichever check found it
    cases = [
        ([{"G_SOL": 1.0}, {}, {"G_SOL": 7.0}], "<arguments>: rows[2]: G_SOL: must be in [0, 5], got 7"),
        ([{}, {"G_SOL": "high"}], "<arguments>: rows[1]: G_SOL: must be a finite number in [0, 5], got 'high'"),
        ([{}, {"G_SOLL": 1.2}], "<arguments>: rows[1]: G_SOLL: unknown parameter of controller gh2010"),
        ([{"dt": 0.0003}], "<arguments>: rows[0]: dt: 0.0003 s must divide every delay"),
        ([{"dt": -1}], "<arguments>: rows[0]: dt: must be a finite number > 0 [s], got -1"),
        ([{"params": "nosuch"}], '<arguments>: rows[0]: params: "nosuch" is neither a parameter set shipped for gh2010'),
        ([{"params": {"G_SOL": None}}], "<arguments>: rows[0]: params: G_SOL: must be a finite number"),
        ([{"terrain": "ground.csv"}], "<arguments>: rows[0]: terrain: not a key of a row"),
    ]
    for rows, start in cases:
        with pytest.raises(ConfigError) as e:
            reflexgait.simulate_batch(rows, duration=1.0)
        assert str(e.value).startswith(start), (rows, str(e.value))
    # a value every row takes from the call's own arguments is refused as simulate refuses it,
    # before any row: named as that argument, not as the first row that takes it
    shared = [
        {"controller": "nosuch"},
        {"dt": 0.0003},
        {"dt": -1},
        {"params": "nosuch"},
        {"params": {"G_SOL": None}},
        {"params": {"G_XX": 1.0}},
    ]
    for kw in shared:
        with pytest.raises(ConfigError) as batch:
            reflexgait.simulate_batch([{}, {"G_SOL": 1.0}], duration=1.0, **kw)
        with pytest.raises(ConfigError) as alone:
            reflexgait.simulate(duration=1.0, **kw)
        assert str(batch.value) == str(alone.value) and "rows[" not in str(batch.value), (kw, str(batch.value))
    with pytest.raises(FileNotFoundError, match=r"^<arguments>: rows\[1\]: scenario file not found: nope.toml"):
        reflexgait.simulate_batch([{}, {"scenario": "nope.toml"}], duration=1.0)
    with pytest.raises(ConfigError, match=r"rows\[0\]: must be a mapping"):
        reflexgait.simulate_batch([3.0], duration=1.0)
    with pytest.raises(ConfigError, match=r"rows: must be a sequence"):
        reflexgait.simulate_batch({"G_SOL": 1.0}, duration=1.0)  # type: ignore[arg-type]
    # an empty batch is a table of the same columns, each empty, of the same kinds
    empty, one = reflexgait.simulate_batch([], duration=1.0), reflexgait.simulate_batch([{}], duration=0.1)
    assert empty.n_rows == 0 and list(empty) == list(one) and len(empty["walked"]) == 0
    assert {k: empty[k].dtype for k in empty} == {k: one[k].dtype for k in one}


def test_to_pandas_gives_a_frame_or_says_what_is_missing() -> None:
    t = reflexgait.simulate_batch([{}], duration=0.5)
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pandas"):
            t.to_pandas()
    else:
        df = t.to_pandas()
        assert list(df.columns) == list(t) and len(df) == 1


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "reflexgait", *args], capture_output=True, text=True, timeout=300)


def test_cli_batch_writes_a_row_per_input_row(tmp_path: Path) -> None:
    rows = tmp_path / "sweep.csv"
    # a header's names are read as its cells are, without the spaces around them
    rows.write_text(f"G_SOL , params,scenario\n1.3 ,,\n,paper,\n,,{STEP}\n")
    p = cli("batch", str(rows), "--duration", "3", "--quiet")
    assert p.returncode == 0, p.stderr
    with open(tmp_path / "sweep-results.csv", newline="") as f:
        out = list(csv.DictReader(f))
    assert len(out) == 3 and out[1]["params"] == "paper" and out[0]["G_SOL"] == "1.3"  # as read, spaces stripped
    for got, row in zip(out, [{"G_SOL": 1.3}, {"params": "paper"}, {"scenario": STEP}]):
        want = alone(row, 3.0)
        # cells are written with repr: they read back to the same float
        assert float(got["distance"]) == want["distance"] and got["walked"] == str(want["walked"])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("G_SOL\nabc\n", "data row 1 (line 2), column G_SOL: not a number"),
        ("G_SOL\n1_0\n", "data row 1 (line 2), column G_SOL: not a number: '1_0'"),
        ("G_SOL\n1.0\n9\n", "data row 2 (line 3): G_SOL: must be in [0, 5], got 9"),
        ("G_SOL,G_SOL\n1,1\n", "name every column once"),
        ("", "empty"),
        ("G_SOL\n", "no data rows under the header"),
        ("G_SOL\n\n", "no data rows under the header"),
        ("G_SOL\n   \n", "no data rows under the header"),  # a line of spaces is blank, not a row
        ("G_SOL\n  \n9\n", "data row 1 (line 3): G_SOL: must be in [0, 5], got 9"),
        ("G_SOL,G_VAS\n1.2,1.1\n   \n9,1.0\n", "data row 2 (line 4): G_SOL: must be in [0, 5], got 9"),
        ("G_SOL\n1,2\n", "more cells than the header"),
        ("G_XX\n1\n", "data row 1 (line 2): G_XX: unknown parameter"),
        ("G_SOL,G_VAS\n1.0,1.0\n1.1\n", "data row 2 (line 3): has fewer cells than the header has columns (2)"),
        ('G_SOL\n"1.1\n', "not a valid CSV file: unexpected end of data"),
        ("G_SOL\nnan\n", "data row 1 (line 2), column G_SOL: must be a finite number, got 'nan'"),
        ("scenario\nnope.toml\n", "data row 1 (line 2), column scenario: no such file: "),
        ("params\nmy/set.toml\n", "data row 1 (line 2), column params: no such file: "),
        ("dt\n-1\n", "data row 1 (line 2): dt: must be a finite number > 0 [s], got -1.0"),
        # a blank line is no row, but it is a line
        ("G_SOL,G_VAS\n1.2,\n\n1.3,abc\n", "data row 2 (line 4), column G_VAS: not a number: 'abc'"),
        ("G_SOL\n1.0\n\n9\n", "data row 2 (line 4): G_SOL: must be in [0, 5], got 9"),
        # a byte-order mark is not part of the first name
        ("\ufeffG_XX\n1\n", "data row 1 (line 2): G_XX: unknown parameter"),
        # a spreadsheet's other separators are named as such
        ("G_SOL;G_VAS\n1.2;1.1\n", "the header row is separated by semicolons; a batch file is comma-separated (CSV)"),
        ("G_SOL\tG_VAS\n1.2\t1.1\n", "the header row is separated by tabs"),
    ],
)
def test_cli_batch_bad_rows_exit_2_naming_the_row(tmp_path: Path, text: str, message: str) -> None:
    rows = tmp_path / "rows.csv"
    rows.write_text(text)
    p = cli("batch", str(rows), "--quiet")
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert message in p.stderr and "Traceback" not in p.stderr, p.stderr
    assert not (tmp_path / "rows-results.csv").exists()


@pytest.mark.parametrize(("option", "message"), [
    (["--params", "nosuch"], '--params: "nosuch" is neither a parameter set shipped for gh2010'),
    (["--controller", "nosuch"], "--controller: unknown controller 'nosuch'"),  # as simulate says it
    (["--params", "nope.toml"], "params file not found: nope.toml"),
])
def test_cli_batch_blames_a_bad_default_on_its_option_not_the_rows(tmp_path: Path, option: list[str], message: str) -> None:
    rows = tmp_path / "rows.csv"
    rows.write_text("G_SOL\n1.2\n")
    p = cli("batch", str(rows), *option, "--quiet")
    assert p.returncode == 2 and p.stderr.startswith(f"reflexgait: error: {message}"), p.stderr
    # a row's own value is the row's
    rows.write_text("params\nnosuch\n")
    p = cli("batch", str(rows), "--params", "opt-1.3", "--quiet")
    assert p.returncode == 2 and "data row 1 (line 2)" in p.stderr, p.stderr


def test_cli_batch_finds_row_files_beside_the_csv_and_keeps_an_existing_result(tmp_path: Path) -> None:
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "up.toml").write_text(Path(STEP).read_text())
    rows = tmp_path / "study" / "rows.csv"
    rows.write_text("scenario\nup.toml\n")
    p = subprocess.run([sys.executable, "-m", "reflexgait", "batch", str(rows), "--duration", "2", "--quiet"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "study" / "rows-results.csv"
    first = out.read_text()
    assert float(next(csv.DictReader(first.splitlines()))["distance"]) == alone({"scenario": STEP}, 2.0)["distance"]
    again = cli("batch", str(rows), "--duration", "1", "--quiet")
    assert again.returncode == 2 and "exists; give --force" in again.stderr and out.read_text() == first
    assert cli("batch", str(rows), "--duration", "1", "--quiet", "--force").returncode == 0 and out.read_text() != first
    # refused before any walk: a folder as --out; a CSV in a missing folder is named as the CSV
    p = cli("batch", str(rows), "--out", str(tmp_path), "--force", "--quiet")
    assert p.returncode == 2 and f"--out {tmp_path} is a folder" in p.stderr and ".tmp" not in p.stderr
    # --force replaces an earlier result, not any file: a user's notes or params stay
    for name, text in (("notes.csv", "important,data\n"), ("base.toml", 'format = 1\ncontroller = "gh2010"\n')):
        mine = tmp_path / "study" / name
        mine.write_text(text)
        p = cli("batch", str(rows), "--out", str(mine), "--force", "--quiet")
        assert p.returncode == 2 and "is not an earlier batch result a reflexgait command wrote" in p.stderr, p.stderr
        assert mine.read_text() == text
    # nor the rows file itself, even with --force
    before = rows.read_text()
    for spelled in (str(rows), str(rows.parent / "." / rows.name)):
        p = cli("batch", str(rows), "--out", spelled, "--force", "--quiet")
        assert p.returncode == 2 and "is the rows file itself" in p.stderr and rows.read_text() == before, p.stderr
    p = cli("batch", str(tmp_path / "nodir" / "rows.csv"), "--quiet")
    assert p.returncode == 2 and "nodir/rows.csv: No such file" in p.stderr and "--out" not in p.stderr, p.stderr
    # a path written for the working directory is pointed out, not silently taken
    p = subprocess.run([sys.executable, "-m", "reflexgait", "batch", "rows.csv", "--quiet", "--force"], capture_output=True, text=True, timeout=300, cwd=tmp_path / "study")
    assert p.returncode == 0, p.stderr
    rows.write_text("scenario\nstudy/up.toml\n")
    p = subprocess.run([sys.executable, "-m", "reflexgait", "batch", str(rows), "--quiet", "--force"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == 2 and "relative to the CSV's folder; study/up.toml is a file relative to the working directory" in p.stderr, p.stderr
    # a shipped scenario by name, where no file of that name is beside the CSV, as --scenario takes it
    rows.write_text("scenario\nstep_up_5cm\nnot_shipped\n")
    p = cli("batch", str(rows), "--quiet", "--force")
    assert p.returncode == 2 and "data row 2 (line 3), column scenario: no such file" in p.stderr and "nor a shipped scenario: step_up_5cm" in p.stderr, p.stderr
    rows.write_text("scenario\nstep_up_5cm\n")
    assert cli("batch", str(rows), "--duration", "2", "--quiet", "--force").returncode == 0
    got = next(csv.DictReader(out.read_text().splitlines()))
    assert got["scenario"] == "step_up_5cm" and float(got["distance"]) == alone({"scenario": "step_up_5cm"}, 2.0)["distance"]
    # a file or folder of that name in the working directory would be read instead: refused
    (tmp_path / "step_up_5cm").mkdir()
    p = subprocess.run([sys.executable, "-m", "reflexgait", "batch", str(rows), "--quiet", "--force"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == 2 and "step_up_5cm names a shipped scenario, but" in p.stderr and "would be read instead" in p.stderr, p.stderr


def test_bench_times_the_user_path_beside_the_bare_one() -> None:
    p = cli("bench", "--duration", "1", "--repeats", "1", "--batch", "0", "--no-step-check", "--json")
    assert p.returncode == 0, p.stderr
    r = json.loads(p.stdout)
    assert r["user"]["energy"] and r["user"]["record"] and not r["no_record"]["record"]
    for k in ("user", "no_record", "single"):
        assert r[k]["rtf_median"] > 0
    assert r["step_check"] is None


def test_the_step_check_passes_at_the_default_step_and_fails_at_a_coarse_one() -> None:
    from reflexgait import _core

    ok = _core.step_check()
    assert ok["converged"] and ok["dt"] == 0.000125 and max(abs(x) for x in ok["relative"]) < 0.01
    coarse = _core.step_check(params="paper", dt=0.001)
    assert not coarse["converged"], coarse


def test_cli_batch_takes_one_model_for_every_row(tmp_path: Path) -> None:
    from modelcopy import edited_model

    m = edited_model(tmp_path / "heavy", {"segments.toml": ("mass = 1.25", "mass = 2.5")})
    rows = tmp_path / "r.csv"
    rows.write_text("G_SOL\n1.2\n")
    p = cli("batch", str(rows), "--duration", "2", "--quiet", "--model", str(m), "--out", str(tmp_path / "heavy.csv"))
    assert p.returncode == 0, p.stderr
    p = cli("batch", str(rows), "--duration", "2", "--quiet", "--out", str(tmp_path / "plain.csv"))
    assert p.returncode == 0, p.stderr
    heavy, plain = (list(csv.DictReader((tmp_path / f).read_text().splitlines())) for f in ("heavy.csv", "plain.csv"))
    assert heavy[0]["distance"] != plain[0]["distance"]
    rows.write_text(f"model,G_SOL\n{m},1.2\n")
    p = cli("batch", str(rows), "--duration", "2", "--quiet", "--force")
    assert p.returncode == 2 and "column model: not a column of a batch" in p.stderr and "--model DIR" in p.stderr
    with pytest.raises(ConfigError, match=r"rows\[0\]: model: not a key of a row"):
        reflexgait.simulate_batch([{"model": str(m)}], duration=1.0)
    # a bad value in that folder is every row's: named by its file and key, not blamed on a row
    bad = edited_model(tmp_path / "bad", {"segments.toml": ("mass = 1.25", "mass = -1.25")})
    rows.write_text("G_SOL\n1.2\n1.3\n")
    p = cli("batch", str(rows), "--duration", "2", "--quiet", "--force", "--model", str(bad), "--out", str(tmp_path / "bad.csv"))
    assert p.returncode == 2 and p.stderr.startswith(f"reflexgait: error: {bad / 'segments.toml'}: foot.mass: ") and "row" not in p.stderr, p.stderr


def test_a_model_files_value_is_a_column_as_a_parameter_is(tmp_path: Path) -> None:
    # a weakness or mass sweep without a copied model folder per row: model.<file>.<key>
    from modelcopy import edited_model

    weak = edited_model(tmp_path / "weak", {"muscles.toml": ("[ta]\nf_max = 800.0", "[ta]\nf_max = 320.0")})
    rows = tmp_path / "w.csv"
    rows.write_text("model.muscles.ta.f_max,G_SOL\n320,1.2\n800,1.2\n")
    p = cli("batch", str(rows), "--duration", "2", "--quiet", "--out", str(tmp_path / "w-out.csv"))
    assert p.returncode == 0, p.stderr
    got = list(csv.DictReader((tmp_path / "w-out.csv").read_text().splitlines()))
    alone = reflexgait.simulate(model=str(weak), duration=2.0, overrides={"G_SOL": 1.2}, record=False).summary
    assert float(got[0]["distance"]) == alone["distance"] and float(got[1]["distance"]) != alone["distance"]
    # the run's record holds the value in its file: rerun walks it again
    r = reflexgait.simulate(duration=1.0, overrides={"model.muscles.ta.f_max": 320.0})
    r.save(tmp_path / "run")
    assert reflexgait.rerun(tmp_path / "run").summary == r.summary
    assert tomllib.loads((tmp_path / "run" / "config.resolved.toml").read_text())["model"]["muscles"]["ta"]["f_max"] == 320.0
    rows.write_text("model.muscles.ta.fmax\n320\n")
    p = cli("batch", str(rows), "--duration", "2", "--quiet", "--force", "--out", str(tmp_path / "w-out.csv"))
    assert p.returncode == 2 and "data row 1 (line 2): model.muscles.ta.fmax: muscles.toml has no number at ta.fmax" in p.stderr, p.stderr
    # a rule across keys of the batch's model folder that a row's value broke is the row's
    rows.write_text("model.joints.ankle.lower_deg\n140\n")
    p = cli("batch", str(rows), "--model", str(weak), "--duration", "2", "--quiet", "--force", "--out", str(tmp_path / "w-out.csv"))
    assert p.returncode == 2 and f"data row 1 (line 2): model.joints.ankle.lower_deg: with this value, {weak / 'joints.toml'}: ankle.upper_deg" in p.stderr, p.stderr


def test_a_row_takes_the_controller_its_params_file_names(tmp_path: Path) -> None:
    # as simulate does: a row (or the batch's default params) naming an appendix_d set file runs
    # under appendix_d, and bitwise as simulate runs it; a row whose own params name a gh2010 set
    # beside it runs under gh2010
    f = tmp_path / "ad.toml"
    f.write_text('\ufeffformat = 1\ncontroller = "appendix_d"\nbase = "opt-1.0"\n[values]\nG_SOL = 1.0\n')  # with a byte-order mark
    table = reflexgait.simulate_batch([{"params": str(f)}, {"params": "opt-1.3"}, {}], params=str(f), duration=0.5)
    alone = reflexgait.simulate(params=str(f), duration=0.5, record=False).summary
    assert table.summaries[0] == alone and table.summaries[2] == alone
    assert table.summaries[1] == reflexgait.simulate(params="opt-1.3", duration=0.5, record=False).summary


@pytest.mark.parametrize(
    "kw, error, message",
    [
        ({"threads": 2000}, ConfigError, r"threads: must be an integer in \[1, 1024\]"),
        ({"threads": 0}, ConfigError, r"threads: must be an integer in \[1, 1024\]"),
        ({"progress": "no"}, ConfigError, r"progress: must be True or False, got 'no'"),
        ({"model": 3}, ConfigError, r"model: must be a path, got 3"),
        ({"model": "/no/such/model"}, FileNotFoundError, r"model directory not found"),
    ],
)
def test_batch_arguments_are_checked_as_simulate_checks_them(kw: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        reflexgait.simulate_batch([{}], duration=0.1, **kw)


def test_a_numpy_thread_count_is_taken_as_that_count() -> None:
    # (results do not depend on the count, so the walk cannot tell: the checked value does)
    n = reflexgait._threads_arg(np.int64(2))
    assert n == 2 and type(n) is int
    assert reflexgait.simulate_batch([{}], duration=0.2, threads=np.int64(2)).n_rows == 1
