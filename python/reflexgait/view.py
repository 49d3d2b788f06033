"""The web viewer: a live walker in the browser (the core in WebAssembly), or the replay of a run.

:func:`serve` serves the page of ``reflexgait/web`` (``web/`` at the repository's root links to
it) on 127.0.0.1;
:func:`export_site` writes the same files as a static site. Beside the page's own files the
server answers three generated ones:

- ``viewer.json``: the mode (``live`` or ``replay``) and, for a replay, the run's controller and
  ground profile (from its ``config.resolved.toml``);
- ``humandata.json``: the human reference bands of the plots (mean and SD over the gait cycle of
  hip, knee and ankle angles and vertical GRF, from the normative CSV, read when the page is
  served or exported; nothing is copied into the package), with the clinical angle table;
- ``run/trajectory.csv``, ``run/summary.json``, ``run/config.resolved.toml``: the replayed run's files.

The stdlib's http.server is enough for one local user, and no well-kept library does less:
the page needs static files and three JSON answers, nothing more.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import threading
import webbrowser
from pathlib import Path
from typing import Any

from reflexgait._toml import tomllib

from reflexgait import CONFIG_FILE, SUMMARY_FILE, TRAJECTORY_CSV, _core
from reflexgait.analysis import CLINICAL_OFFSETS_DEG
from reflexgait.io import StrPath, atomic_dir

__all__ = ["PortError", "web_root", "viewer_info", "humandata_bands", "serve", "export_site", "ViewerServer"]

#: The page's own files, relative to :func:`web_root`.
PAGE_FILES = ("index.html", "style.css", "app.js", "worker.js", "terrain.js", "draw.js", "plots.js", "pkg/reflexgait_wasm.js", "pkg/reflexgait_wasm_bg.wasm")
#: Files of a run that a replay reads.
RUN_FILES = (TRAJECTORY_CSV, SUMMARY_FILE, CONFIG_FILE)
#: The plots' bands: the angles and the vertical GRF, with the reference columns the analysis
#: compares them with (reflexgait.humandata: the Bovi ankle with its protocol offset added back).
BANDS = ("hip_flexion", "knee_flexion", "ankle_dorsiflexion", "grf_vertical")


class PortError(OSError):
    """The viewer's port cannot be bound (in use, or not ours to take)."""


def web_root() -> Path:
    """The folder of the page, with its built WebAssembly in ``pkg/``.

    Raises:
        FileNotFoundError: If the page or its WebAssembly is missing (``make web`` builds it).
    """
    root = Path(__file__).resolve().parent / "web"
    missing = [f for f in PAGE_FILES if not (root / f).is_file()]
    if missing:
        raise FileNotFoundError(
            f"{root}: the web viewer is incomplete (missing {', '.join(missing)}); "
            "`make web` in the source tree builds its WebAssembly"
        )
    return root


def viewer_info(run_dir: StrPath | None) -> dict[str, Any]:
    """``viewer.json``: live mode, or the replay of ``run_dir``.

    Raises:
        FileNotFoundError: If ``run_dir`` lacks a file the replay needs.
        ValueError: If its ``config.resolved.toml`` is not valid TOML or lacks the run's controller,
            parameters or terrain.
    """
    if run_dir is None:
        return {"mode": "live"}
    run = Path(run_dir)
    if not run.exists():
        raise FileNotFoundError(f"{run}: no such run folder (a folder that `reflexgait simulate --out` wrote)")
    if not run.is_dir():
        raise NotADirectoryError(f"{run}: not a run folder but a file; give the folder that `reflexgait simulate --out` wrote")
    for name in (TRAJECTORY_CSV, CONFIG_FILE):
        if not (run / name).is_file():
            hint = " (`simulate(..., record=False)` writes none)" if name == TRAJECTORY_CSV else ""
            raise FileNotFoundError(f"{run / name}: not found; a replay needs the run's {name}{hint}")
    try:
        cfg = tomllib.loads((run / CONFIG_FILE).read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{run / CONFIG_FILE}: not valid TOML: {exc}") from None
    try:
        r, terrain = cfg["run"], cfg["terrain"]["points"]
        controller, params = r["controller"], r["params"]
    except KeyError as exc:
        raise ValueError(f"{run / CONFIG_FILE}: no {exc} key (written by an older reflexgait); simulate the run again") from None
    except TypeError:
        raise ValueError(f"{run / CONFIG_FILE}: [run] and [terrain] must be tables; simulate the run again") from None
    # the page reads these channels of every sample: a run that lacks one, or whose trajectory is
    # cut short, would replay as a blank page, so it is refused here as analyze refuses it
    from reflexgait.analysis.run import _read_trajectory_csv

    csv = _read_trajectory_csv(run / TRAJECTORY_CSV)  # the file the page reads, not the npz
    from reflexgait.analysis import MUSCLES

    # the pose (every generalized coordinate, as web/app.js reads them) and what is drawn on it
    wanted = ["time", "x_com", "qd_x_hip", "theta_trunk"] + [f"q_{k}" for k in _core.coordinate_names()]
    wanted += [f"{c}_{s}" for s in "lr" for c in [f"act_{m}" for m in MUSCLES] + ["grf_x", "grf_y", "stance", "phi_ankle", "phi_knee", "phi_hip"]]
    missing = [c for c in wanted if c not in csv]
    if missing:
        raise ValueError(f"{run / TRAJECTORY_CSV}: no channel {', '.join(missing[:4])}{' ...' if len(missing) > 4 else ''}; a replay draws every one of them")
    info: dict[str, Any] = {"mode": "replay", "run": run.name, "controller": controller, "params": params, "terrain": terrain}
    # how the run ended, for the replay's badge; a run without a readable summary replays without it
    try:
        sm = json.loads((run / SUMMARY_FILE).read_text(encoding="utf-8"))
        info["outcome"] = {"walked": bool(sm["walked"]), "fall_reason": sm.get("fall_reason"), "sim_time": float(sm["sim_time"])}
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return info


def humandata_bands(reference: StrPath | None = None) -> dict[str, Any]:
    """``humandata.json``: the bands of the plots from ``reference`` (default: Bovi et al.
    2011, natural speed, in the human data folder), or why there are none."""
    from reflexgait.humandata import ANGLE_VARIABLES, GRF_VARIABLES, default_reference_file, load_normative

    out: dict[str, Any] = {"clinical": {k: list(v) for k, v in CLINICAL_OFFSETS_DEG.items()}}
    path = Path(reference) if reference is not None else default_reference_file()
    if path is None:
        from reflexgait.humandata import REFERENCE_FILE, default_humandata_dir

        folder = default_humandata_dir()
        why = f"no {REFERENCE_FILE} in {folder}" if folder is not None else "no human data folder ($REFLEXGAIT_HUMANDATA or ../shared/humandata)"
        return {**out, "available": False, "reason": why}
    data = load_normative(path)
    bands = {}
    for name in BANDS:
        col = data.pick({**ANGLE_VARIABLES, **GRF_VARIABLES}[name])
        sd = data.sd(col) if col is not None else None
        if col is not None and sd is not None:
            bands[name] = {"column": col, "mean": [round(float(x), 5) for x in data.mean(col)], "sd": [round(float(x), 5) for x in sd]}
    return {**out, "available": bool(bands), "source": path.name, "bands": bands}


class _Handler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, ".wasm": "application/wasm", ".js": "text/javascript", ".toml": "text/plain"}

    def __init__(self, *args: Any, generated: dict[str, bytes], run_dir: Path | None, **kw: Any) -> None:
        self.generated = generated
        self.run_dir = run_dir
        super().__init__(*args, **kw)

    def _send(self, body: bytes, ctype: str) -> None:
        self.send_response(200)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(body)

    def do_GET(self) -> None:  # noqa: N802 (http.server's name)
        path = self.path.split("?", 1)[0]
        name = path.lstrip("/")
        if name in self.generated:
            return self._send(self.generated[name], "application/json")
        if name.startswith("run/") and self.run_dir is not None and name[4:] in RUN_FILES:
            f = self.run_dir / name[4:]
            if f.is_file():
                return self._send(f.read_bytes(), "text/plain; charset=utf-8")
            return self.send_error(404)
        return super().do_GET()

    def end_headers(self) -> None:
        # a rebuilt page is seen at once
        self.send_header("Cache-Control", "no-store")
        super().end_headers()

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
        pass


class ViewerServer:
    """The page on ``http://127.0.0.1:<port>/``, served from a background thread until
    :meth:`close` (a context manager)."""

    def __init__(self, run_dir: StrPath | None = None, port: int = 8765, reference: StrPath | None = None) -> None:
        root = web_root()
        run = Path(run_dir) if run_dir is not None else None
        generated = {
            "viewer.json": json.dumps(viewer_info(run)).encode(),
            "humandata.json": json.dumps(humandata_bands(reference)).encode(),
        }
        handler = functools.partial(_Handler, directory=str(root), generated=generated, run_dir=run)
        if not 0 <= port <= 65535:
            raise ValueError(f"--port: must be in [0, 65535], got {port}")
        try:
            self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
        except OSError as exc:
            raise PortError(exc.errno, f"127.0.0.1:{port}: cannot serve the viewer there ({exc.strerror}); try another --port") from None
        self.port = self.httpd.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}/"
        self._thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self._thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def serve(run_dir: StrPath | None = None, port: int = 8765, open_browser: bool = True, reference: StrPath | None = None) -> None:
    """Serve the viewer until Ctrl-C, and open it in the default browser."""
    with ViewerServer(run_dir, port, reference) as srv:
        print(f"reflexgait viewer on {srv.url} (Ctrl-C ends it)", flush=True)
        if open_browser:
            webbrowser.open(srv.url)
        try:
            threading.Event().wait()
        except KeyboardInterrupt:
            pass


def export_site(out: StrPath, run_dir: StrPath | None = None, *, force: bool = False, reference: StrPath | None = None) -> Path:
    """Write the viewer as a static site into ``out`` (replaced whole; any static file server
    can host it). With ``run_dir`` the site replays that run.

    Raises:
        FileExistsError: If ``out`` holds files and ``force`` is false.
    """
    if run_dir is not None:
        o, r = Path(out).resolve(), Path(run_dir).resolve()
        if o == r or o in r.parents:
            # the site replaces its folder whole: the run it is to replay would go with it
            raise FileExistsError(f"--export {out} would replace the run {run_dir} it replays; export the site into a folder of its own")
    root = web_root()
    info = viewer_info(run_dir)
    bands = humandata_bands(reference)
    lacking = None
    if not bands["available"]:
        lacking = bands.get("reason") or f"{bands.get('source', 'the reference')} has none of the plots' columns with an SD"
        # the published page says so without this machine's paths
        bands["reason"] = "no human reference data was found when this site was exported" if "reason" in bands else lacking
    with atomic_dir(out, force=force, flag="--export") as tmp:
        for f in PAGE_FILES:
            (tmp / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(root / f, tmp / f)
        (tmp / "viewer.json").write_text(json.dumps(info), encoding="utf-8")
        (tmp / "humandata.json").write_text(json.dumps(bands), encoding="utf-8")
        if run_dir is not None:
            (tmp / "run").mkdir()
            for f in RUN_FILES:
                if (Path(run_dir) / f).is_file():
                    shutil.copyfile(Path(run_dir) / f, tmp / "run" / f)
    if lacking is not None:
        import warnings

        from reflexgait import ExportWarning

        warnings.warn(f"the site has no human reference bands in its plots: {lacking}", ExportWarning, stacklevel=2)
    return Path(os.fspath(out))
