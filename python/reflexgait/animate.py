"""Animation of a run: the stick figure with its muscles colored by activation, the ground
reaction force vectors, the ground profile and a time stamp, as MP4 and GIF.

Frames are sampled from the recorded trajectory (1 kHz) at ``fps`` frames per second of video;
``speed`` is simulated seconds per second of video (1 = real time). One matplotlib figure
(Agg) is reused for all frames: only the artists' data change between frames.

``reflexgait animate RUN`` writes ``RUN/animation.mp4`` and ``RUN/animation.gif``.
"""

from __future__ import annotations

import errno
import math
import os
import secrets
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reflexgait import _core
from reflexgait.analysis import MUSCLES, AnalysisError, Run, as_run, ground_height, model_config, model_facts
from reflexgait.io import check_own_file, file_in_the_way, is_real, remove_stale

__all__ = ["AnimationResult", "frame_times", "body_points", "muscle_paths", "render_animation",
           "MP4_FILE", "GIF_FILE", "FPS_MAX", "FRAMES_MAX"]

StrPath = str | os.PathLike[str]

MP4_FILE = "animation.mp4"
GIF_FILE = "animation.gif"
#: Length of a GRF arrow of one body weight [m].
GRF_SCALE = 0.4
#: Radius of the drawn head [m]. The HAT's top end is the top of the head (the hip's height and
#: the HAT's 0.8 m make a person's, about 1.8 m), so the head is drawn inside it, below that end.
HEAD_RADIUS = 0.1
#: Colormap of the muscle activation.
CMAP = "plasma"
#: The most video frames per second: far above it ffmpeg's MP4 muxer writes a frame rate of 0.
FPS_MAX = 240.0
#: The most frames per second a GIF keeps: it counts delays in 10 ms, and players show a frame
#: of less than 20 ms for about 100 ms, so a faster GIF would play in slow motion.
GIF_FPS_MAX = 50.0
#: The most frames one animation draws: 20 minutes of video at 25 frames/s, about a quarter of an
#: hour of drawing. A slow motion of a long span asks for more than memory and patience hold.
FRAMES_MAX = 30_000


def frame_times(t_first: float, t_last: float, fps: float, speed: float, start: float, duration: float | None) -> np.ndarray:
    """Simulation times of the frames: ``start + k * speed / fps`` for ``k = 0 .. n-1``,
    ``n = round(duration * fps / speed)`` (at least 1), with ``duration`` cut at the end
    of the run (None: to the end).

    Raises:
        AnalysisError: If a value is out of range or ``start`` lies outside the run.
    """
    for name, v in (("fps", fps), ("speed", speed)):
        if not (is_real(v) and math.isfinite(v) and v > 0.0):
            raise AnalysisError(f"<arguments>: {name}: must be a finite number > 0, got {v!r}")
    if fps > FPS_MAX:
        raise AnalysisError(f"<arguments>: fps: must be at most {FPS_MAX:g}, got {fps!r}")
    if not (is_real(start) and math.isfinite(start) and t_first <= start < t_last):
        raise AnalysisError(f"<arguments>: start: must lie in [{t_first:g}, {t_last:g}) s (the run), got {start!r}")
    if duration is not None and not (is_real(duration) and math.isfinite(duration) and duration > 0.0):
        raise AnalysisError(f"<arguments>: duration: must be a finite number > 0 [s], got {duration!r}")
    span = t_last - start if duration is None else min(duration, t_last - start)
    frames = span * fps / speed
    # the least speed as the message prints it (10 digits) is taken
    if frames > FRAMES_MAX * (1.0 + 1e-9):
        raise AnalysisError(
            f"<arguments>: speed: {speed!r} makes {frames:.10g} frames of {span:g} s at {fps:g} fps, at most "
            f"{FRAMES_MAX}: the speed must be at least {span * fps / FRAMES_MAX:.10g} for this span (or shorten the duration)"
        )
    n = max(1, int(round(frames + 1e-9)))
    return start + np.arange(n) * (speed / fps)


def _dirs(psi: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """Down-pointing limb axis (sin, -cos) and its anterior normal (cos, sin)."""
    s, c = np.sin(psi), np.cos(psi)
    return np.array([s, -c]), np.array([c, s])


#: The pose channels, in the core's coordinate order.
Q_CHANNELS = [f"q_{n}" for n in _core.coordinate_names()]


def body_points(q: dict[str, float], run: Run | None = None) -> dict[str, np.ndarray]:
    """Joint and end points of the figure for one pose ``q`` (the ``q_*`` channels at one
    instant): ``hip``, ``head`` (top of the HAT) and per leg ``knee_l``, ``ankle_l``,
    ``ball_l``, ``heel_l`` (and ``_r``), from the core's kinematics of the run's model (the
    built-in one without a run)."""
    pts = _core.pose_points(np.array([[q[n] for n in Q_CHANNELS]], dtype=np.float64), model_config(run))
    return {k: v[0] for k, v in pts.items()}


def muscle_paths(q: dict[str, float], side: str, points: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """Schematic muscle paths of leg ``side``: muscle -> ``(k, 2)`` polyline. Each runs
    from a point on one segment, past the joint(s) it crosses at roughly its moment arm
    (front or back as it flexes or extends), to a point on the next segment."""
    p = body_points(q) if points is None else points
    hip, knee, ankle, heel = p["hip"], p[f"knee_{side}"], p[f"ankle_{side}"], p[f"heel_{side}"]
    ph = q["q_psi_hat"]
    up = np.array([-math.sin(ph), math.cos(ph)])     # along the trunk
    nh = np.array([math.cos(ph), math.sin(ph)])      # trunk anterior
    ut, nt = _dirs(q[f"q_psi_thigh_{side}"])
    us, ns = _dirs(q[f"q_psi_shank_{side}"])
    pf = q[f"q_psi_foot_{side}"]
    f = np.array([math.cos(pf), math.sin(pf)])
    uf = np.array([-math.sin(pf), math.cos(pf)])
    return {
        "sol": np.array([ankle - 0.25 * us - 0.03 * ns, ankle - 0.05 * ns + 0.03 * us, heel + 0.02 * uf]),
        "ta": np.array([ankle - 0.30 * us + 0.03 * ns, ankle + 0.04 * ns - 0.02 * us, ankle + 0.08 * f + 0.02 * uf]),
        "gas": np.array([knee - 0.06 * ut - 0.03 * nt, knee - 0.05 * ns + 0.06 * us, ankle - 0.06 * ns - 0.05 * us,
                         heel + 0.02 * uf]),
        "vas": np.array([hip + 0.20 * ut + 0.05 * nt, knee - 0.04 * ut + 0.06 * nt, knee + 0.08 * us + 0.04 * ns]),
        "ham": np.array([hip - 0.06 * nh - 0.02 * up, hip + 0.10 * ut - 0.08 * nt, knee - 0.03 * ut - 0.05 * nt,
                         knee + 0.07 * us - 0.04 * ns]),
        "glu": np.array([hip + 0.14 * up - 0.07 * nh, hip - 0.10 * (nh + nt) / 2, hip + 0.18 * ut - 0.04 * nt]),
        "hfl": np.array([hip + 0.14 * up + 0.07 * nh, hip + 0.10 * (nh + nt) / 2, hip + 0.18 * ut + 0.04 * nt]),
    }


@dataclass
class AnimationResult:
    """Files written by :func:`render_animation` and the number of frames in each."""

    frames: int
    fps: float
    mp4: Path | None
    gif: Path | None
    times: np.ndarray


class _Scene:
    """The figure and its artists; :meth:`draw` updates them for one sample and renders."""

    def __init__(self, run: Run, width: int, height: int, x_span: tuple[float, float]) -> None:
        from matplotlib import colormaps
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.colors import Normalize
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle

        self.run = run
        self.bw = model_facts(run)["body_weight"]
        self.cmap = colormaps[CMAP]
        self.terrain = run.terrain_points
        dpi = 100
        self.fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_axis_off()
        ax.set_aspect("equal", adjustable="box")
        self.ax = ax
        self.view_h = 2.2
        self.view_w = self.view_h * width / height

        # ground over the whole clip, drawn once; the camera moves over it
        x0, x1 = x_span[0] - self.view_w, x_span[1] + self.view_w
        inner = self.terrain[(self.terrain[:, 0] > x0) & (self.terrain[:, 0] < x1), 0]
        gx = np.unique(np.concatenate([np.linspace(x0, x1, 400), inner]))
        gy = ground_height(self.terrain, gx)
        ax.fill_between(gx, gy, gy - 5.0, color="#d9cfc1", linewidth=0, zorder=0)
        ax.plot(gx, gy, color="#6b5b45", linewidth=1.5, zorder=1)
        ticks = np.arange(math.floor(x0), math.ceil(x1) + 0.5, 0.5)
        th = ground_height(self.terrain, ticks)
        ax.add_collection(LineCollection([np.array([[x, y], [x, y - 0.05]]) for x, y in zip(ticks, th)],
                                         colors="#6b5b45", linewidths=0.8, zorder=1))

        self.legs = {}
        self.muscles = {}
        self.grf = {}
        for side, color, z, alpha in (("r", "0.55", 2, 0.55), ("l", "0.1", 4, 1.0)):
            (line,) = ax.plot([], [], color=color, linewidth=4, solid_capstyle="round", zorder=z)
            self.legs[side] = line
            mc = LineCollection([], linewidths=2.5, zorder=z + 0.5, alpha=alpha, capstyle="round")
            ax.add_collection(mc)
            self.muscles[side] = mc
            (g,) = ax.plot([], [], color="#2ca02c", linewidth=2.0, zorder=6)
            (gh,) = ax.plot([], [], marker="o", color="#2ca02c", markersize=3, zorder=6)
            self.grf[side] = (g, gh)
        (self.trunk,) = ax.plot([], [], color="0.1", linewidth=6, solid_capstyle="round", zorder=3)
        self.head = Circle((0.0, 0.0), HEAD_RADIUS, color="0.1", zorder=3)
        ax.add_patch(self.head)
        self.stamp = ax.text(0.015, 0.97, "", transform=ax.transAxes, ha="left", va="top", fontsize=11,
                             family="monospace", zorder=10)
        self.overlay = self._render_overlay(width, height, dpi, Normalize)

        self.q_names = Q_CHANNELS
        # every frame's points at once, from the core's kinematics of the run's own model (this
        # also fails early on a trajectory without the pose channels)
        self.points = _core.pose_points(np.column_stack([run.channel(n) for n in self.q_names]), model_config(run))

    def draw(self, i: int) -> np.ndarray:
        tr = self.run.trajectory
        q = {n: float(tr[n][i]) for n in self.q_names}
        p = {k: v[i] for k, v in self.points.items()}
        for side in ("l", "r"):
            self.legs[side].set_data(
                *np.array([p["hip"], p[f"knee_{side}"], p[f"ankle_{side}"], p[f"heel_{side}"], p[f"ball_{side}"],
                           p[f"ankle_{side}"]]).T
            )
            paths = muscle_paths(q, side, p)
            acts = [float(tr[f"act_{m}_{side}"][i]) if f"act_{m}_{side}" in tr else 0.0 for m in MUSCLES]
            self.muscles[side].set_segments([paths[m] for m in MUSCLES])
            self.muscles[side].set_color(self.cmap(np.clip(acts, 0.0, 1.0)))
            fx = float(tr[f"grf_x_{side}"][i]) if f"grf_x_{side}" in tr else 0.0
            fy = float(tr[f"grf_y_{side}"][i]) if f"grf_y_{side}" in tr else 0.0
            line, head = self.grf[side]
            if fy > 0.01 * self.bw:
                heel, ball = p[f"heel_{side}"], p[f"ball_{side}"]
                hh = heel[1] - float(ground_height(self.terrain, heel[0]))
                hb = ball[1] - float(ground_height(self.terrain, ball[0]))
                if abs(hh - hb) < 0.01:
                    x = 0.5 * (heel[0] + ball[0])
                else:
                    x = heel[0] if hh < hb else ball[0]
                y = float(ground_height(self.terrain, x))
                tip = (x + GRF_SCALE * fx / self.bw, y + GRF_SCALE * fy / self.bw)
                line.set_data([x, tip[0]], [y, tip[1]])
                head.set_data([tip[0]], [tip[1]])
            else:
                line.set_data([], [])
                head.set_data([], [])
        hip, top = np.asarray(p["hip"]), np.asarray(p["head"])
        centre = top - HEAD_RADIUS * (top - hip) / max(float(np.hypot(*(top - hip))), 1e-9)
        self.trunk.set_data(*np.array([hip, centre]).T)
        self.head.set_center((float(centre[0]), float(centre[1])))
        xc = q["q_x_hip"]
        yg = float(ground_height(self.terrain, xc))
        self.ax.set_xlim(xc - 0.5 * self.view_w, xc + 0.5 * self.view_w)
        self.ax.set_ylim(yg - 0.25, yg - 0.25 + self.view_h)
        t = float(tr["time"][i])
        self.stamp.set_text(f"t = {t:6.2f} s   x = {xc:6.2f} m")
        self.canvas.draw()
        frame = np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
        (r0, r1, c0, c1), rgb, alpha = self.overlay
        if r1 > r0:
            part = frame[r0:r1, c0:c1].astype(np.float32)
            frame[r0:r1, c0:c1] = (part + alpha * (rgb - part)).astype(np.uint8)
        return frame

    def _render_overlay(
        self, width: int, height: int, dpi: int, normalize: Any
    ) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray]:
        """The static legend (activation colorbar, GRF scale), rendered once on a
        transparent figure: its bounding box, RGB and alpha, composited onto each frame."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.cm import ScalarMappable
        from matplotlib.figure import Figure

        fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        fig.patch.set_alpha(0.0)
        canvas = FigureCanvasAgg(fig)
        fig.text(0.985, 0.97, "muscle activation", ha="right", va="top", fontsize=8)
        cax = fig.add_axes((0.80, 0.86, 0.185, 0.025))
        cb = fig.colorbar(ScalarMappable(norm=normalize(0, 1), cmap=self.cmap), cax=cax, orientation="horizontal")
        cb.ax.tick_params(labelsize=7)
        fig.text(0.985, 0.04, f"green: ground reaction force ({GRF_SCALE:g} m = 1 body weight)", ha="right",
                 va="bottom", fontsize=7, color="#2ca02c")
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba()).astype(np.float32) / 255.0
        alpha = rgba[..., 3]
        rows, cols = np.flatnonzero(alpha.any(axis=1)), np.flatnonzero(alpha.any(axis=0))
        if not len(rows):
            return (0, 0, 0, 0), np.zeros((0, 0, 3), np.float32), np.zeros((0, 0, 1), np.float32)
        r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
        a = alpha[r0:r1, c0:c1, None]
        # matplotlib's Agg buffer holds straight (not premultiplied) RGBA
        rgb = rgba[r0:r1, c0:c1, :3] * 255.0
        return (r0, r1, c0, c1), rgb, a


def _tmp_path(path: Path) -> Path:
    # the name io.stale_siblings knows (a later run removes what a killed one left), with the
    # suffix ffmpeg picks the container by
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp{path.suffix}")


#: Written into every MP4 (its comment, at the file's start) and GIF (a comment block) this
#: module makes: a file at an output's name without it is not replaced.
MARKER = b"written by reflexgait animate"


class _GifWriter:
    """GIF output through Pillow with one fixed palette (from the first frame and the
    activation colormap), mapped without dithering: fast and free of palette flicker."""

    def __init__(self, path: Path, fps: float, cmap_name: str = CMAP) -> None:
        self.path = path
        # above GIF_FPS_MAX every k-th frame, each shown k times as long: the same speed
        self.keep = max(1, math.ceil(fps / GIF_FPS_MAX - 1e-9))
        self.duration_ms = 1000.0 * self.keep / fps
        self.cmap_name = cmap_name
        self.frames: list[Any] = []
        self.palette: Any = None
        self.seen = 0

    def append_data(self, frame: np.ndarray) -> None:
        from PIL import Image

        self.seen += 1
        if (self.seen - 1) % self.keep:
            return
        if self.palette is None:
            from matplotlib import colormaps

            ramp = (colormaps[self.cmap_name](np.linspace(0.0, 1.0, 64))[:, :3] * 255).astype(np.uint8)
            strip = np.full((8, frame.shape[1], 3), 255, dtype=np.uint8)
            strip[:, : min(64, frame.shape[1])] = ramp[None, : frame.shape[1]]
            sample = Image.fromarray(np.concatenate([frame, strip], axis=0))
            self.palette = sample.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        self.frames.append(Image.fromarray(frame).quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        if not self.frames:
            return
        first, rest = self.frames[0], self.frames[1:]
        first.save(self.path, format="GIF", save_all=True, append_images=rest, duration=self.duration_ms, loop=0, comment=MARKER)
        self.frames = []


def _downsample(frame: np.ndarray, factor: int) -> np.ndarray:
    """Shrink ``frame`` by an integer ``factor`` (box filter)."""
    if factor <= 1:
        return frame
    from PIL import Image

    return np.asarray(Image.fromarray(frame).reduce(factor))


def iter_frames(run: Run, times: np.ndarray, width: int = 800, height: int = 450) -> Iterator[np.ndarray]:
    """Render the frames at simulation ``times`` as ``(height, width, 3)`` uint8 arrays."""
    t = run.time
    idx = np.clip(np.searchsorted(t, times - 0.5 * float(np.median(np.diff(t)))), 0, len(t) - 1)
    x = run.channel("q_x_hip")
    scene = _Scene(run, width, height, (float(x[idx].min()), float(x[idx].max())))
    for i in idx.tolist():
        yield scene.draw(int(i))


def _into_folder(path: StrPath) -> Path:
    """``path``, whose folder must be there: one that is not is taken for a typo, not made."""
    dst = Path(path)
    blocker = file_in_the_way(dst)
    if blocker is not None:
        raise NotADirectoryError(errno.ENOTDIR, f"{blocker} is a file, not a folder", str(dst))
    if not dst.parent.is_dir():
        raise FileNotFoundError(errno.ENOENT, f"no folder {dst.parent} to write it in", str(dst))
    if dst.is_dir():
        # the rename over it would fail only at the end, and name the hidden temporary file
        raise IsADirectoryError(errno.EISDIR, "a folder is there, not a file (give a file name in it)", str(dst))
    return dst


def render_animation(
    source: Run | StrPath | Any,
    mp4: StrPath | None = None,
    gif: StrPath | None = None,
    *,
    fps: float = 25.0,
    speed: float = 1.0,
    start: float = 0.0,
    duration: float | None = 10.0,
    width: int = 800,
    height: int = 450,
    gif_scale: int = 2,
    progress: Any = None,
) -> AnimationResult:
    """Render the run as MP4 and/or GIF.

    Args:
        source: A run folder, :class:`~reflexgait.analysis.Run` or SimResult.
        mp4: MP4 output file (H.264), or None for none; its folder must be there.
        gif: GIF output file, or None for none; its folder must be there.
        fps: Video frames per second.
        speed: Simulated seconds per video second (1 = real time, 0.5 = slow motion).
        start: Simulation time of the first frame [s].
        duration: Simulated time to show [s], cut at the end of the run; None for all.
        width, height: MP4 frame size in pixels (even numbers).
        gif_scale: The GIF is ``gif_scale`` times smaller than the MP4 in each direction.
        progress: Optional object with ``update(fraction)`` and ``done()``.

    Returns:
        The :class:`AnimationResult`.

    Raises:
        AnalysisError: If an option is out of range or the trajectory lacks pose channels.
        FileNotFoundError: If the folder of ``mp4`` or ``gif`` is not there.
    """
    import imageio.v2 as iio

    run = as_run(source)
    if mp4 is None and gif is None:
        raise AnalysisError("nothing to write: give an MP4 or a GIF file")
    if not all(is_real(v) and math.isfinite(v) and v == int(v) for v in (width, height)) or width < 16 or height < 16 or width % 2 or height % 2:
        raise AnalysisError(f"frame size must be even and at least 16 x 16 pixels, got {width} x {height}")
    if int(gif_scale) < 1:
        raise AnalysisError(f"gif_scale must be an integer >= 1, got {gif_scale!r}")
    t = run.time
    times = frame_times(float(t[0]), float(t[-1]), fps, speed, start, duration)

    # both places checked before either writer starts (the MP4's is an ffmpeg process)
    mp4_dst = None if mp4 is None else _into_folder(mp4)
    gif_dst = None if gif is None else _into_folder(gif)
    for dst in (mp4_dst, gif_dst):
        if dst is not None:
            # the MP4's moov, which holds the comment, comes first (faststart)
            check_own_file(dst, "animation", MARKER.decode(), "", "choose another name", within=1 << 20)
            remove_stale(dst)
    outs: list[tuple[Path, Path]] = []
    writers: list[tuple[Any, int]] = []
    try:
        if mp4_dst is not None:
            dst = mp4_dst
            tmp = _tmp_path(dst)
            outs.append((tmp, dst))
            writers.append((iio.get_writer(tmp, format="FFMPEG", mode="I", fps=fps, codec="libx264", quality=7,
                                           pixelformat="yuv420p", macro_block_size=2, ffmpeg_log_level="error",
                                           output_params=["-metadata", f"comment={MARKER.decode()}", "-movflags", "+faststart"]), 1))
        if gif_dst is not None:
            dst = gif_dst
            tmp = _tmp_path(dst)
            outs.append((tmp, dst))
            writers.append((_GifWriter(tmp, fps), int(gif_scale)))
        for k, frame in enumerate(iter_frames(run, times, width, height)):
            for w, scale in writers:
                w.append_data(_downsample(frame, scale))
            if progress is not None:
                progress.update((k + 1) / len(times))
        for w, _ in writers:
            w.close()
        writers = []
        for tmp, dst in outs:
            os.replace(tmp, dst)
    finally:
        for w, _ in writers:
            try:
                w.close()
            except Exception:
                pass
        for tmp, _ in outs:
            tmp.unlink(missing_ok=True)
    if progress is not None:
        progress.done()
    return AnimationResult(
        frames=len(times),
        fps=fps,
        mp4=Path(mp4) if mp4 is not None else None,
        gif=Path(gif) if gif is not None else None,
        times=times,
    )
