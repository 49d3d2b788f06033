"""OpenSim Storage export (reflexgait.export)."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest

import reflexgait
from reflexgait import cli
from reflexgait.analysis import load_run
from reflexgait.export import OSIM_MUSCLES, export_run, read_sto, write_sto


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("export") / "walk1"
    reflexgait.simulate(duration=1.0).save(out)
    return out


def test_sto_header_and_columns(run_dir: Path, tmp_path: Path) -> None:
    paths = export_run(run_dir, tmp_path)
    assert [p.name for p in paths] == ["coordinates.sto", "muscle_states.sto", "controls.sto"]
    traj = np.load(run_dir / "trajectory.npz")
    n = len(traj["time"])
    expected_cols = {"coordinates.sto": 1 + 3 + 6, "muscle_states.sto": 1 + 2 * 14, "controls.sto": 1 + 14}
    for p in paths:
        lines = p.read_text().splitlines()
        # the header as OpenSim writes it
        assert lines[0] == p.stem
        assert lines[1] == "version=1"
        assert lines[2] == "source=reflexgait export"  # a key=value line, kept by OpenSim as metadata
        assert lines[3] == f"nRows={n}"
        assert lines[4] == f"nColumns={expected_cols[p.name]}"
        assert lines[5] == ("inDegrees=yes" if p.name == "coordinates.sto" else "inDegrees=no")
        assert lines[6] == "endheader"
        labels = lines[7].split("\t")
        assert labels[0] == "time" and len(labels) == expected_cols[p.name]
        assert all(len(row.split("\t")) == len(labels) for row in lines[8:])
        header, labels2, data = read_sto(p)
        assert labels2 == labels and data.shape == (n, len(labels))
        np.testing.assert_allclose(data[:, 0], traj["time"], atol=1e-9)


def test_sto_values_follow_opensim_conventions(run_dir: Path, tmp_path: Path) -> None:
    export_run(run_dir, tmp_path)
    traj = np.load(run_dir / "trajectory.npz")
    _, labels, data = read_sto(tmp_path / "coordinates.sto")
    col = {name: data[:, j] for j, name in enumerate(labels)}
    np.testing.assert_allclose(col["hip_flexion_l"], 180.0 - np.degrees(traj["phi_hip_l"]), atol=1e-5)
    np.testing.assert_allclose(col["knee_angle_r"], -(180.0 - np.degrees(traj["phi_knee_r"])), atol=1e-5)  # flexion negative
    np.testing.assert_allclose(col["ankle_angle_r"], 90.0 - np.degrees(traj["phi_ankle_r"]), atol=1e-5)
    np.testing.assert_allclose(col["pelvis_tilt"], np.degrees(traj["q_psi_hat"]), atol=1e-5)
    np.testing.assert_allclose(col["pelvis_tx"], traj["q_x_hip"], rtol=1e-7, atol=1e-7)
    _, labels, data = read_sto(tmp_path / "muscle_states.sto")
    j = labels.index(f"/forceset/{OSIM_MUSCLES['sol']}_l/activation")
    np.testing.assert_allclose(data[:, j], traj["act_sol_l"], rtol=1e-7, atol=1e-9)
    _, labels, data = read_sto(tmp_path / "controls.sto")
    np.testing.assert_allclose(data[:, labels.index("/forceset/iliopsoas_r")], traj["stim_hfl_r"], rtol=1e-7, atol=1e-9)


def test_decimation_and_cli(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["export", str(run_dir), "--out", str(tmp_path), "--rate", "100"])
    out = capsys.readouterr().out
    assert code == 0 and out.splitlines()[0] == str(tmp_path / "coordinates.sto")
    header, _, data = read_sto(tmp_path / "coordinates.sto")
    assert header["nRows"] == str(len(data)) == "101"  # 1 s at 100 Hz, both ends
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.01, atol=1e-9)
    code = cli.main(["export", str(run_dir), "--rate", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "--rate" in err and len(err.strip().splitlines()) == 1
    # decimation only: above the recorded 1 kHz there are no samples to write
    code = cli.main(["export", str(run_dir), "--out", str(tmp_path / "hi"), "--rate", "3000"])
    err = capsys.readouterr().err
    assert code == 2 and "error: --rate: must be at most the run's recorded 1000 Hz, got 3000" in err and not (tmp_path / "hi").exists()
    # every n-th sample, or nothing: 700 Hz would have been 1000 Hz, 400 Hz 333 Hz
    for rate, near in (("700", "1000 and 500 Hz"), ("400", "500 and 333.3333333 Hz")):
        code = cli.main(["export", str(run_dir), "--out", str(tmp_path / rate), "--rate", rate])
        err = capsys.readouterr().err
        assert code == 2 and f"divided by a whole number, got {rate}; the nearest are {near}" in err, err
        assert not (tmp_path / rate).exists()
    # the nearest rate as the message prints it is taken; one that gives a single sample is not
    assert cli.main(["export", str(run_dir), "--out", str(tmp_path / "third"), "--rate", "333.3333333"]) == 0
    assert cli.main(["export", str(run_dir), "--out", str(tmp_path / "none"), "--rate", "1e-300"]) == 2
    err = capsys.readouterr().err
    assert "at least two samples" in err
    # and the least rate, as that message prints it, gives its two samples
    least = re.search(r"at least ([0-9.e+-]+) Hz", err).group(1)
    assert cli.main(["export", str(run_dir), "--out", str(tmp_path / "two"), "--rate", least]) == 0
    assert read_sto(tmp_path / "two" / "coordinates.sto")[0]["nRows"] == "2"


def test_write_sto_rejects_bad_tables(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="time"):
        write_sto(tmp_path / "x.sto", "x", {"a": np.zeros(2)}, True)
    with pytest.raises(ValueError, match="label"):
        write_sto(tmp_path / "x.sto", "x", {"time": np.zeros(2), "a\tb": np.zeros(2)}, True)


def test_a_value_that_is_not_finite_is_refused_by_name(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # OpenSim's Storage reader cannot read "nan" and would misread every value after it
    with pytest.raises(ValueError, match=r"column a: .* got nan at time 0.001 s \(row 2\)"):
        write_sto(tmp_path / "x.sto", "x", {"time": np.array([0.0, 0.001]), "a": np.array([1.0, np.nan])}, True)
    assert not (tmp_path / "x.sto").exists()
    # a run folder whose recording holds a NaN: the command's one-line error, exit status 2,
    # from reading the run (no walk writes one)
    bad = tmp_path / "bad"
    reflexgait.simulate(duration=0.1).save(bad)
    with open(bad / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    rows[5][rows[0].index("phi_knee_l")] = "nan"
    with open(bad / "trajectory.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    (bad / "trajectory.npz").unlink()
    assert cli.main(["export", str(bad), "--out", str(tmp_path / "ex")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("reflexgait: error: ") and "channel 'phi_knee_l' holds 1 value(s) that are not finite" in err[0], err
    assert not (tmp_path / "ex").exists()
    # a Run changed in memory after it was read: export's own check of each table, all of them
    # before the first is written (no partial export)
    run = load_run(run_dir)
    run.trajectory["act_sol_l"] = run.trajectory["act_sol_l"].copy()
    run.trajectory["act_sol_l"][7] = np.inf
    with pytest.raises(ValueError, match=r"muscle_states.sto: column /forceset/soleus_l/activation: "):
        export_run(run, tmp_path / "ex")
    assert not (tmp_path / "ex").exists()


def test_a_file_of_an_export_name_is_replaced_only_if_an_export_wrote_it(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a user's own table in the folder --out names is kept, and nothing is written beside it
    out = tmp_path / "mine"
    out.mkdir()
    (out / "muscle_states.sto").write_text("my table\n")
    # an OpenSim file of the same name begins as an export's does, but for its source line
    (out / "controls.sto").write_text("controls\nversion=1\nnRows=1\nnColumns=2\ninDegrees=no\nendheader\ntime\tx\n0\t1\n")
    assert cli.main(["export", str(run_dir), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "muscle_states.sto: the file is there and is not an earlier export" in err[0], err
    # the way out is another folder: export's file names are fixed
    assert "give another folder (--out DIR)" in err[0] and "another name" not in err[0], err
    assert (out / "muscle_states.sto").read_text() == "my table\n"
    assert sorted(p.name for p in out.iterdir()) == ["controls.sto", "muscle_states.sto"]
    (out / "muscle_states.sto").unlink()
    assert cli.main(["export", str(run_dir), "--out", str(out)]) == 2
    assert "controls.sto: the file is there and is not an earlier export" in capsys.readouterr().err
    # an earlier export is replaced, as a rerun of the command expects
    again = tmp_path / "again"
    for _ in range(2):
        assert cli.main(["export", str(run_dir), "--out", str(again)]) == 0
    assert sorted(p.name for p in again.iterdir()) == ["controls.sto", "coordinates.sto", "muscle_states.sto"]
