"""Animation (reflexgait.animate): frame timing, frame counts of MP4 and GIF, drawing, CLI."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

import reflexgait
from reflexgait import cli
from reflexgait.analysis import AnalysisError, load_run
from reflexgait.animate import frame_times, iter_frames, render_animation


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("anim") / "walk2"
    reflexgait.simulate(duration=2.0).save(out)
    return out


def test_frame_times() -> None:
    np.testing.assert_allclose(frame_times(0.0, 30.0, 25.0, 1.0, 0.0, 10.0), np.arange(250) * 0.04)
    # slow motion: a quarter of the simulated time per video second
    t = frame_times(0.0, 30.0, 25.0, 0.25, 2.0, 1.0)
    assert len(t) == 100 and t[0] == 2.0 and t[1] == pytest.approx(2.01)
    # the duration is cut at the end of the run; None shows everything from start
    assert len(frame_times(0.0, 3.0, 10.0, 1.0, 2.5, 10.0)) == 5
    assert len(frame_times(0.0, 3.0, 10.0, 1.0, 0.0, None)) == 30
    # a slow motion that would draw more frames than FRAMES_MAX is refused before anything is made,
    # with the least speed that fits; at that speed the frames fit
    from reflexgait.animate import FRAMES_MAX

    with pytest.raises(AnalysisError, match=r"^<arguments>: speed: 1e-09 makes 2.5e\+12 frames .* at least 0.0833333333") as e:
        frame_times(0.0, 200.0, 25.0, 1e-9, 0.0, 100.0)
    least = float(re.search(r"at least ([0-9.e+-]+) for", str(e.value)).group(1))
    assert len(frame_times(0.0, 200.0, 25.0, least, 0.0, 100.0)) == FRAMES_MAX
    for bad in ({"fps": 0.0}, {"speed": -1.0}, {"start": 3.0}, {"duration": 0.0}):
        kw = {"fps": 25.0, "speed": 1.0, "start": 0.0, "duration": 1.0, **bad}
        with pytest.raises(AnalysisError, match=rf"^<arguments>: {next(iter(bad))}: must "):
            frame_times(0.0, 3.0, kw["fps"], kw["speed"], kw["start"], kw["duration"])


def mp4_frames(path: Path) -> int:
    import imageio.v2 as iio

    reader = iio.get_reader(path, format="FFMPEG")
    try:
        return int(reader.count_frames())
    finally:
        reader.close()


def test_mp4_and_gif_have_the_expected_frames(run_dir: Path, tmp_path: Path) -> None:
    from PIL import Image

    res = render_animation(run_dir, tmp_path / "a.mp4", tmp_path / "a.gif", fps=10.0, start=0.5, duration=0.4,
                           width=320, height=180)
    assert res.frames == 4
    np.testing.assert_allclose(res.times, [0.5, 0.6, 0.7, 0.8])
    assert mp4_frames(tmp_path / "a.mp4") == 4
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == 4
        assert gif.info["duration"] == 100  # ms per frame at 10 fps
        assert gif.size == (160, 90)        # half the MP4 size
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]


def _near(frame: np.ndarray, rgb: np.ndarray, tol: int = 12) -> int:
    return int(np.sum(np.all(np.abs(frame.astype(int) - rgb[None, None, :]) <= tol, axis=-1)))


def test_muscles_are_colored_by_activation(run_dir: Path) -> None:
    from matplotlib import colormaps

    run = load_run(run_dir)
    hot = (np.array(colormaps["plasma"](1.0)[:3]) * 255).round().astype(int)
    counts = []
    for level in (0.0, 1.0):
        for key in list(run.trajectory):
            if key.startswith("act_"):
                run.trajectory[key] = np.full_like(run.time, level)
        (frame,) = list(iter_frames(run, np.array([1.0]), 400, 226))
        # ignore the colorbar (top right): count fully activated muscle pixels in the scene
        scene = frame[60:, :300]
        counts.append(_near(scene, hot))
    assert counts[0] == 0 and counts[1] > 50


def test_the_head_is_drawn_inside_the_hat(run_dir: Path) -> None:
    # the HAT's top end is the top of the head: the drawn head touches it from below
    from reflexgait import animate

    run = load_run(run_dir)
    scene = animate._Scene(run, 400, 226, (float(run.channel("q_x_hip").min()), float(run.channel("q_x_hip").max())))
    i = len(run.time) // 2
    scene.draw(i)
    hip, top = np.asarray(scene.points["hip"][i]), np.asarray(scene.points["head"][i])
    centre = np.asarray(scene.head.center)
    assert np.hypot(*(top - centre)) == pytest.approx(animate.HEAD_RADIUS, abs=1e-9)
    assert np.hypot(*(centre - hip)) == pytest.approx(np.hypot(*(top - hip)) - animate.HEAD_RADIUS, abs=1e-9)
    assert np.allclose(np.asarray(scene.trunk.get_xydata())[-1], centre)


def test_cli_animate(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["animate", str(run_dir), "--fps", "5", "--duration", "0.6", "--no-gif",
                     "--mp4", str(tmp_path / "c.mp4"), "--quiet"])
    cap = capsys.readouterr()
    assert (code, cap.out, cap.err) == (0, "", "")
    assert mp4_frames(tmp_path / "c.mp4") == 3

    for argv, needle in (
        (["--start", "99"], "start"),
        (["--fps", "0"], "--fps"),
        (["--speed", "1e-9"], "--speed: 1e-09 makes"),
        (["--no-gif", "--no-mp4"], "nothing to write"),
        (["--mp4", "out.gif"], "--mp4 out.gif: the name must end in .mp4"),
        (["--mp4", "out", "--no-gif"], "--mp4 out: the name must end in .mp4"),
        (["--gif", "out.mp4", "--no-mp4"], "--gif out.mp4: the name must end in .gif"),
        (["--mp4", "a.mp4", "--gif", "a.mp4"], "the name must end in .gif"),
    ):
        code = cli.main(["animate", str(run_dir), *argv])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1 and needle in err, err


@pytest.mark.parametrize(("fps", "frames", "ms"), [(25.0, 10, 40), (100.0, 5, 20), (240.0, 2, 20)])
def test_a_gif_keeps_at_most_50_frames_a_second_at_the_same_speed(tmp_path: Path, fps: float, frames: int, ms: int) -> None:
    from PIL import Image

    from reflexgait.animate import _GifWriter

    w = _GifWriter(tmp_path / "a.gif", fps)
    for k in range(10):
        frame = np.zeros((10, 10, 3), dtype=np.uint8)
        frame[k, :] = 255  # each frame its own, or the GIF would merge them
        w.append_data(frame)
    w.close()
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == frames
        assert im.info["duration"] == ms


def test_a_place_that_cannot_hold_the_video_is_refused_before_any_frame(run_dir: Path, tmp_path: Path) -> None:
    (tmp_path / "afile").write_text("x")
    # a folder that is not there is a typo, not one to make; a file where it should be is named;
    # the GIF's place is checked before the MP4's writer starts
    for mp4, gif, err, words in [
        (tmp_path / "nofolder" / "a.mp4", None, FileNotFoundError, f"no folder {tmp_path / 'nofolder'} to write it in"),
        (None, tmp_path / "afile" / "a.gif", NotADirectoryError, f"{tmp_path / 'afile'} is a file, not a folder"),
        (tmp_path / "a.mp4", tmp_path / "nofolder" / "a.gif", FileNotFoundError, "no folder"),
    ]:
        with pytest.raises(err) as e:
            render_animation(run_dir, mp4, gif, fps=10.0, duration=0.2, width=320, height=180)
        assert words in str(e.value)
    assert not (tmp_path / "nofolder").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_a_file_it_did_not_write_is_not_replaced_and_what_a_killed_run_left_is_cleared(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # analyze, report and export refuse to replace a file no such command wrote; so does animate
    # (its files carry a comment that says who wrote them)
    mine = tmp_path / "talk.mp4"
    mine.write_text("my own video")
    gif = tmp_path / "talk.gif"
    code = cli.main(["animate", str(run_dir), "--fps", "5", "--duration", "0.4", "--mp4", str(mine), "--gif", str(gif), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "the file is there and is not an earlier animation a reflexgait command wrote; choose another name" in err and str(mine) in err, err
    assert mine.read_text() == "my own video" and not gif.exists()
    # its own files it replaces; a temporary whose writer is gone (no such process) is removed,
    # one of a process that lives (this one) is left
    mine.unlink()
    dead = [tmp_path / ".talk.mp4.999999999.0123abcd.tmp.mp4", tmp_path / ".talk.gif.999999999.0123abcd.tmp"]
    alive = tmp_path / f".talk.mp4.{os.getpid()}.0123abcd.tmp.mp4"
    for p in (*dead, alive):
        p.write_bytes(b"")
    for _ in range(2):
        assert cli.main(["animate", str(run_dir), "--fps", "5", "--duration", "0.4", "--mp4", str(mine), "--gif", str(gif), "--quiet"]) == 0
    assert mp4_frames(mine) == 2 and not any(p.exists() for p in dead) and alive.exists()
