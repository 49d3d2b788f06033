"""A recorded walk streams into its run folder: the same files as in memory, with flat memory."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reflexgait
from reflexgait import io as rio
from reflexgait.analysis import load_run


def test_a_streamed_run_folder_is_the_in_memory_one(tmp_path: Path) -> None:
    # 9 s at 1 kHz: three chunks of the core's 4096 samples
    a = reflexgait.simulate(duration=9.0, params="paper")
    a.save(tmp_path / "a")
    b = reflexgait.simulate_to(tmp_path / "b", duration=9.0, params="paper")
    assert b.summary == a.summary and b.config == a.config and b.trajectory is None
    for name in ("trajectory.csv", "summary.json", "config.resolved.toml"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    ra, rb = load_run(tmp_path / "a"), load_run(tmp_path / "b")
    assert list(ra.trajectory) == list(rb.trajectory) and len(rb.time) == 9001
    for k, v in ra.trajectory.items():
        np.testing.assert_array_equal(rb.trajectory[k], v, err_msg=k)
    assert sorted(os.listdir(tmp_path / "b")) == ["config.resolved.toml", "summary.json", "trajectory.csv", "trajectory.npz"]
    with pytest.raises(FileExistsError):
        reflexgait.simulate_to(tmp_path / "b", duration=1.0)


def test_a_write_that_fails_mid_walk_leaves_no_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    real = rio.TrajectoryWriter.append

    def failing(self, chunk):  # type: ignore[no-untyped-def]
        calls.append(1)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        real(self, chunk)

    monkeypatch.setattr(rio.TrajectoryWriter, "append", failing)
    with pytest.raises(OSError, match="No space left"):
        reflexgait.simulate_to(tmp_path / "run", duration=20.0)
    # the walk stopped at the failed chunk, not at its end, and nothing is left behind
    assert len(calls) == 2
    assert os.listdir(tmp_path) == []


def test_a_long_recorded_walk_keeps_memory_flat(tmp_path: Path) -> None:
    # 40 s recorded: held in memory it would take 96 channels x 40001 samples x 8 B = 31 MB
    # twice over (the core's columns and the CSV table) beyond what a 4 s walk takes; streamed,
    # the two peaks are within a few MB (47.5 and 48.6 MB here; 53.7 MB at 120 s, and the 600 s
    # walk of docs/reliability.md peaked at 54 MB, 951 MB before streaming). The difference of
    # two walks does not depend on the interpreter's own size.
    # A child's peak RSS includes the parent's at the fork (Linux folds it in at exec), so the
    # walk is started from a small launcher, not from this large test process.
    launcher = (
        "import os, subprocess, sys\n"
        "p = subprocess.Popen(sys.argv[1:])\n"
        "_, status, usage = os.wait4(p.pid, 0)\n"
        "print(usage.ru_maxrss)\n"
        "sys.exit(os.waitstatus_to_exitcode(status))\n"
    )

    def peak_mb(duration: int) -> float:
        cmd = [sys.executable, "-m", "reflexgait", "simulate", "--duration", str(duration), "--out", str(tmp_path / f"run{duration}"), "--quiet"]
        p = subprocess.run([sys.executable, "-c", launcher, *cmd], capture_output=True, text=True, timeout=300)
        assert p.returncode == 0, p.stderr
        return int(p.stdout.split()[-1]) / 1024  # kilobytes on Linux

    short, long = peak_mb(4), peak_mb(40)
    assert long - short < 15, f"peak RSS {short:.0f} MB for 4 s, {long:.0f} MB for 40 s"
    assert len(load_run(tmp_path / "run40").time) == 40001
