"""Ctrl-C and SIGTERM stop a walk inside the compiled loop quickly, with one line and 130 / 143."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_stops_a_long_walk_within_a_fraction_of_a_second(tmp_path: Path, sig: int, status: int) -> None:
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "reflexgait", "simulate", "--duration", "2000", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)  # past start-up, inside the core's loop
    assert p.poll() is None, p.communicate()
    t0 = time.monotonic()
    p.send_signal(sig)
    _, err = p.communicate(timeout=30)
    waited = time.monotonic() - t0
    assert p.returncode == status, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    # 0.2 s is the promise; the margin covers a loaded test machine
    assert waited < 1.0, waited
    assert not (out / "summary.json").exists()
