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
    # a suite started in the background hands its xdist workers, and so this walk, SIGINT ignored,
    # and Python keeps an ignored SIGINT ignored: the walk gets the default, as at a terminal
    p = subprocess.Popen([sys.executable, "-m", "reflexgait", "simulate", "--duration", "2000", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _stops(p, out, tmp_path, sig, status)
    finally:
        if p.poll() is None:  # a failed check leaves no 2000 s walk behind
            p.kill()
        p.communicate()


def _stops(p: subprocess.Popen[str], out: Path, tmp_path: Path, sig: int, status: int) -> None:
    # inside the core's loop once the walk's recording has reached its temporary run folder
    def recording() -> bool:
        try:
            return any(f.is_file() and f.stat().st_size > 0 for d in tmp_path.glob(".run.*.tmp") for f in d.rglob("*"))
        except OSError:  # a file that went away between listing and stat
            return False

    deadline = time.monotonic() + 60.0
    while not recording():
        assert p.poll() is None and time.monotonic() < deadline, p.communicate()
        time.sleep(0.05)
    time.sleep(0.2)
    assert p.poll() is None, p.communicate()
    t0 = time.monotonic()
    p.send_signal(sig)
    _, err = p.communicate(timeout=30)
    waited = time.monotonic() - t0
    assert p.returncode == status, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    # the signal is looked at every 20 ms and the walk then winds down; this bound tells a stop
    # inside the loop from a walk run to its end (2000 s of walking, 10 s of wall time and more),
    # with room for a machine loaded by the browser tests beside it
    assert waited < 5.0, waited
    assert not (out / "summary.json").exists()


def test_a_ctrl_c_that_an_extension_turns_into_its_own_error_is_still_an_interrupt(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import os

    from reflexgait import cli

    def render(args: object) -> int:
        # as matplotlib's C code does while an animation renders: the interrupt comes back as a ValueError
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except KeyboardInterrupt:
            raise ValueError("Invalid bounding box") from None
        return 0

    monkeypatch.setattr(cli, "_cmd_animate", render)
    assert cli.main(["animate", "somewhere"]) == 130
    assert capsys.readouterr().err == "reflexgait: interrupted\n"
    # a ValueError with no Ctrl-C before it stays an error of the input, and the handler is put back
    monkeypatch.setattr(cli, "_cmd_animate", lambda args: (_ for _ in ()).throw(ValueError("bad value")))
    assert cli.main(["animate", "somewhere"]) == 2
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_ctrl_c_while_the_command_line_is_built_is_an_interrupt(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from reflexgait import cli

    def build() -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", build)
    assert cli.main(["simulate"]) == 130
    assert capsys.readouterr().err == "reflexgait: interrupted\n"
