"""The web viewer: the core in WebAssembly walks the native walk, tested in headless Chromium.

The browser part needs Chromium (Debian's package, /usr/bin/chromium) and Playwright's Python
driver (no browser download: it is pointed at that executable). Without them these tests skip,
unless REFLEXGAIT_REQUIRE_BROWSER=1 (as .ci/run sets), when they fail. Only 127.0.0.1 is used.
"""

from __future__ import annotations

import json
import re
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

import reflexgait
from reflexgait import _core, view

# one worker drives the browser (pytest -n): one Chromium, started once for the module
pytestmark = pytest.mark.xdist_group("browser")

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("REFLEXGAIT_CHROMIUM", "/usr/bin/chromium")
REQUIRE = os.environ.get("REFLEXGAIT_REQUIRE_BROWSER") == "1"
# flags for a closed network: without the background-networking ones Chromium keeps calling out
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--disable-default-apps"]
SHOTS = ROOT / "runs" / "viewer"


def _browser_missing() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install playwright)"
    if not Path(CHROMIUM).is_file():
        return f"{CHROMIUM} not found (apt-get install chromium)"
    try:
        view.web_root()
    except FileNotFoundError as exc:
        return str(exc)
    return None


MISSING = _browser_missing()
needs_browser = pytest.mark.skipif(MISSING is not None and not REQUIRE, reason=str(MISSING))


def native(duration: float, **kw: object) -> dict:
    # the user's path: energy on, as simulate() ships
    return reflexgait.simulate(duration=duration, record=False, **kw).summary  # type: ignore[arg-type]


def same(a: dict, b: dict) -> list[str]:
    """Keys whose values differ by even one bit (NaN = None = NaN)."""
    out = []
    for k in a:
        x, y = a[k], b.get(k, "missing")
        if isinstance(x, float) and isinstance(y, float):
            if not (x == y or (math.isnan(x) and math.isnan(y))):
                out.append(f"{k}: {x!r} != {y!r}")
        elif x != y:
            out.append(f"{k}: {x!r} != {y!r}")
    return out


# ---------------------------------------------------------------- without a browser


def test_humandata_bands_come_from_the_reference_and_carry_the_angle_table() -> None:
    b = view.humandata_bands()
    assert b["clinical"]["knee_flexion"] == ["phi_knee", 180.0]
    if not b["available"]:
        pytest.skip(b["reason"])
    for name in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion", "grf_vertical"):
        assert len(b["bands"][name]["mean"]) == 101 and len(b["bands"][name]["sd"]) == 101
    # knee flexion of human walking peaks at 55-70 deg in swing
    assert 55.0 <= max(b["bands"]["knee_flexion"]["mean"]) <= 70.0


def test_viewer_info_of_a_run_names_its_controller_and_ground(tmp_path: Path) -> None:
    run = tmp_path / "run"
    reflexgait.simulate(duration=0.5, scenario=str(ROOT / "scenarios" / "step_up_5cm.toml")).save(run)
    info = view.viewer_info(run)
    assert info["mode"] == "replay" and info["controller"] == "gh2010"
    assert info["outcome"] == {"walked": True, "fall_reason": None, "sim_time": 0.5}
    assert max(y for _, y in info["terrain"]) == pytest.approx(0.05)
    (run / "trajectory.csv").unlink()
    with pytest.raises(FileNotFoundError, match="trajectory.csv"):
        view.viewer_info(run)


def test_cli_view_bad_input_exits_2_with_a_message(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "reflexgait", "view", str(tmp_path / "nope"), "--export", str(tmp_path / "site")]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert "nope: no such run folder" in p.stderr and "Traceback" not in p.stderr
    for bad in ("-1", "65536"):
        # one wording for either side of the range
        p = subprocess.run([sys.executable, "-m", "reflexgait", "view", "--port", bad, "--no-open"], capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and "--port: must be an integer in [0, 65535]" in p.stderr and "Traceback" not in p.stderr, p.stderr
    # a port another server holds: the user's choice, so status 2 like any bad option
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = str(busy.getsockname()[1])
        p = subprocess.run([sys.executable, "-m", "reflexgait", "view", "--port", port, "--no-open"], capture_output=True, text=True, timeout=60)
    if MISSING is not None and "web viewer" in str(MISSING):
        # the rest needs the built page: a failure where it is required, as the browser tests are
        pytest.fail(MISSING) if REQUIRE else pytest.skip(f"the port and export checks: {MISSING}")
    else:
        assert p.returncode == 2 and f"127.0.0.1:{port}: cannot serve the viewer there" in p.stderr, p.stderr
        (tmp_path / "site").mkdir()
        (tmp_path / "site" / "keep").write_text("")
        p = subprocess.run([sys.executable, "-m", "reflexgait", "view", "--export", str(tmp_path / "site")], capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and f"--export {tmp_path / 'site'} already holds files" in p.stderr, p.stderr


@pytest.mark.skipif(MISSING is not None and "web viewer" in str(MISSING), reason=str(MISSING))
@pytest.mark.filterwarnings("ignore::reflexgait.ExportWarning")  # a machine without human data: the note is the CLI's to show
def test_export_writes_a_self_contained_site(tmp_path: Path) -> None:
    run = tmp_path / "run"
    reflexgait.simulate(duration=0.5).save(run)
    out = view.export_site(tmp_path / "site", run)
    for f in view.PAGE_FILES + ("viewer.json", "humandata.json", "run/trajectory.csv"):
        assert (out / f).is_file(), f
    assert json.loads((out / "viewer.json").read_text())["mode"] == "replay"
    with pytest.raises(FileExistsError):
        view.export_site(tmp_path / "site")
    view.export_site(tmp_path / "site", force=True)
    # the site replaces its folder whole: never the run it replays, nor a folder that holds it
    for dest in (run, tmp_path):
        with pytest.raises(FileExistsError, match="would replace the run .* it replays"):
            view.export_site(dest, run, force=True)
    assert (run / "trajectory.npz").is_file()
    # a configuration without the run's controller is an error, not the default controller's replay
    cfg = run / "config.resolved.toml"
    cfg.write_text(cfg.read_text().replace('controller = "gh2010"', ""))
    with pytest.raises(ValueError, match=r"config.resolved.toml: no 'controller' key"):
        view.viewer_info(run)
    assert not (out / "run").exists()


# ---------------------------------------------------------------- in Chromium


@pytest.fixture(scope="module")
def browser():  # type: ignore[no-untyped-def]
    if MISSING is not None:
        pytest.fail(MISSING) if REQUIRE else pytest.skip(MISSING)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


@pytest.fixture()
def page(browser):  # type: ignore[no-untyped-def]
    ctx = browser.new_context(viewport={"width": 1440, "height": 900})
    # nothing leaves 127.0.0.1
    ctx.route("**/*", lambda route: route.continue_() if route.request.url.startswith(("http://127.0.0.1", "file://")) else route.abort())
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.errors = errors  # type: ignore[attr-defined]
    yield pg
    ctx.close()


def wait_time(pg, t: float, timeout_ms: float = 60_000) -> None:  # type: ignore[no-untyped-def]
    pg.wait_for_function(
        f"() => window.reflexgait && window.reflexgait.state.walker && "
        f"(window.reflexgait.state.walker.time() >= {t} - 1e-9 || window.reflexgait.state.walker.status() !== 'running')",
        timeout=timeout_ms,
    )


def summary(pg, duration: float) -> dict:  # type: ignore[no-untyped-def]
    s = json.loads(pg.evaluate(f"window.reflexgait.summary({duration})"))
    # JSON has no NaN: the core writes null where simulate() gives None
    return s


@needs_browser
def test_every_shipped_set_walks_bitwise_the_same_in_the_browser(page) -> None:  # type: ignore[no-untyped-def]
    # the step's bounds are a select in WebAssembly and f64::max natively (math.rs): every set,
    # energy on, agrees in every field of its summary
    sets = [(c, p) for c in _core.builtin_controllers() for p in _core.builtin_params(c)]
    assert len(sets) >= 9, sets
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url)
        page.wait_for_function("() => window.reflexgait && window.reflexgait.Walker")
        # the module make web builds has SIMD, so these walks take the muscle stage's lanes
        assert page.evaluate("window.reflexgait.catalog.simd128") is True
        web = page.evaluate("""(sets) => sets.map(([c, p]) => {
            const w = new window.reflexgait.Walker(c, p); w.set_energy(true); w.run_until(10.0);
            const s = w.summary(10.0); w.free(); return s; })""", sets)
    assert len(web) == len(sets)
    for (c, p), text in zip(sets, web):
        nat = reflexgait.simulate(c, params=p, duration=10.0, record=False).summary
        assert not same(nat, json.loads(text)), (c, p, same(nat, json.loads(text)))


@needs_browser
def test_the_browser_walks_the_native_walk_bitwise_and_the_controls_work(page, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url + "?speed=max&until=10&energy=1")
        wait_time(page, 10.0)
        web = summary(page, 10.0)
        nat = native(10.0)
        assert web["walked"] and web["distance"] > 8.0, web
        # bitwise: the core takes its transcendental functions from the libm crate on both
        assert not same(nat, web), same(nat, web)
        SHOTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(SHOTS / "walker.png"))

        # G_SOL to 0 on its slider, then a reset: the walk the native core walks with G_SOL = 0
        page.locator("#param-G_SOL").fill("0")
        assert page.locator("#param-G_SOL").input_value() == "0"
        page.evaluate("window.reflexgait.state.until = 10")
        page.click("#reset")
        wait_time(page, 10.0)
        web0 = summary(page, 10.0)
        nat0 = native(10.0, overrides={"G_SOL": 0.0})
        assert not same(nat0, web0), same(nat0, web0)
        assert same(web, web0), "G_SOL = 0 left the gait unchanged"
        assert web0["distance"] < web["distance"], (web0, web)
        # the exported params TOML is what `simulate --params` reads: the same walk again
        exported = tmp_path / "exported.toml"
        exported.write_text(page.evaluate("window.reflexgait.state.walker.params_toml()"))
        assert not same(reflexgait.simulate(params=exported, duration=10.0, record=False).summary, web0)

        # back to the set (a fresh walker), pause at 3 s, push, walk on to 10 s: the native
        # walk with the same push in a scenario
        page.evaluate("window.reflexgait.state.until = 3")
        page.select_option("#set", "opt-1.3")
        wait_time(page, 3.0)
        t_push = page.evaluate("window.reflexgait.state.walker.time()")
        page.fill("#push-force", "200")
        page.fill("#push-time", "0.1")
        page.click("#push")
        page.evaluate("window.reflexgait.state.until = 10")
        wait_time(page, 10.0)
        webp = summary(page, 10.0)
        sc = tmp_path / "push.toml"
        sc.write_text(f'format = 1\nname = "push"\n[[push]]\ntime = {t_push!r}\nduration = 0.1\nforce = 200.0\n')
        natp = native(10.0, scenario=str(sc))
        assert not same(natp, webp), same(natp, webp)
        assert same(web, webp), "the push changed nothing"

        # sensor noise draws hundreds of thousands of normal samples per simulated second: the
        # same seed gives the same noise in the browser as in the native extension
        noisy = ROOT / "scenarios" / "combined.toml"
        page.evaluate("([n, t]) => { const s = window.reflexgait.state; s.until = 10; s.walker.set_scenario(n, t); }",
                      [noisy.name, noisy.read_text()])
        wait_time(page, 10.0)
        webn = summary(page, 10.0)
        natn = native(10.0, scenario=str(noisy))
        assert not same(natn, webn), same(natn, webn)
        assert same(natn, native(10.0, scenario=str(noisy), overrides={"S0": 0.0100000001})), "the walk is insensitive"
        assert not page.errors, page.errors  # type: ignore[attr-defined]


@needs_browser
def test_the_plotted_cycle_is_the_same_at_1x_and_fast_forward(page) -> None:  # type: ignore[no-untyped-def]
    # the cycle begins at the walk's own touchdown, not at the first frame that shows a force:
    # frames are 10 ms apart at "fastest" and 2 ms at 1x, and a short contact fell between them
    bounds = []
    with view.ViewerServer(port=0) as srv:
        for speed in ("1", "max"):
            page.goto(srv.url + f"?set=opt-1.3&until=3&speed={speed}")
            page.wait_for_function("() => window.reflexgait && window.reflexgait.state.walker && window.reflexgait.state.walker.time() >= 3 - 1e-9",
                                   timeout=60_000)
            bounds.append(page.evaluate("""() => { const r = window.reflexgait, c = r.state.cycles.last, td = r.state.walker.touchdowns_right();
                return [c[0].t, c[c.length - 1].t, r.state.cycles.cycles, td]; }"""))
    (a0, a1, na, td), (b0, b1, nb, _) = bounds
    assert na == nb >= 1, bounds
    # each begins at the first frame at or after a touchdown of the core's: within one frame of it
    assert any(0 <= a0 - t < 0.002 + 1e-9 for t in td) and any(0 <= b0 - t < 0.01 + 1e-9 for t in td), bounds
    assert abs(a0 - b0) < 0.01 + 1e-9 and abs(a1 - b1) < 0.01 + 1e-9, bounds


def test_live_page_runs_at_1x_and_fast_forward(page) -> None:  # type: ignore[no-untyped-def]
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url)
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.firstFrameMs !== null", timeout=30_000)
        # Speeds are asserted relative to the same page's real-time pace, never as absolute
        # rates: a loaded test machine ran fast-forward at 9x where a quiet one runs 130x. The
        # absolute budgets (first frame, fast-forward rate) are measured by
        # examples/viewer_budgets.py, as a benchmark.
        clock = "() => [window.reflexgait.state.walker.time(), performance.now() / 1000]"
        s0, w0 = page.evaluate(clock)
        page.wait_for_timeout(2000)
        s1, w1 = page.evaluate(clock)
        pace = (s1 - s0) / (w1 - w0)
        # 1x never runs ahead of the wall clock (the worker owes itself at most 0.1 s), and walks
        assert 0.25 < pace < 1.0 + 0.15 / (w1 - w0), (pace, s1 - s0, w1 - w0)
        page.select_option("#speed", "max")
        page.wait_for_timeout(3000)
        rtf = page.evaluate("window.reflexgait.state.rtf")
        # fast-forward is not paced: several times the 1x pace, and the readout shows its rate
        assert rtf is not None and rtf > 3.0 * pace, (rtf, pace)
        assert re.search(r"[0-9]+x real time", page.text_content("#readout")), page.text_content("#readout")
        # the camera keeps up with the walker at this speed (a smoothed one trailed it by metres;
        # its lag is capped at 0.3 m)
        lag = page.evaluate("""() => new Promise(done => { const s = window.reflexgait.scene; let n = 0, worst = 0;
            const tick = () => { worst = Math.max(worst, Math.abs(s.camX - s.lastHipX)); if (++n < 20) requestAnimationFrame(tick); else done(worst); };
            requestAnimationFrame(tick); })""")
        assert lag <= 0.3 + 1e-9, lag
        # the distance in the readout is from the walk's start, though the plots keep only the last
        # 40 s: walked past them on flat ground, however fast this machine steps (paused to read it)
        page.wait_for_function("() => window.reflexgait.state.walker.time() > 45", timeout=180_000)
        page.click("#play")
        page.wait_for_timeout(300)
        shown, now, start, t = page.evaluate("""() => { const r = window.reflexgait, ix = r.IX.x_com;
            const w = new r.Walker('gh2010', ''); const x0 = w.frame()[ix]; w.free();
            return [document.getElementById('readout').textContent, r.state.frame[ix], x0, r.state.frame[r.IX.time]]; }""")
        metres = float(re.search(r"distance ([0-9.]+) m ", shown).group(1))
        assert t > 45.0 and metres == pytest.approx(now - start, abs=0.01), (shown, now, start, t)
        page.click("#play")
        # terrain ahead, and the walk goes on: placed 1.5 m before the hip as the worker has it
        # when the command arrives, so at "fastest" it is still ahead when the page hears of it
        page.select_option("#terrain", "step:0.05")
        page.wait_for_function("() => window.reflexgait.state.lastTerrain")
        placed = page.evaluate("window.reflexgait.state.lastTerrain")
        x = float(re.search(r"\nx = ([0-9.]+)\n", placed["text"]).group(1))
        assert x > placed["hip_x"], placed
        assert page.evaluate("window.reflexgait.state.walker.status()") in ("running", "hip_below_threshold", "trunk_pitch_limit")
        # paused, the page's frame is the worker's: the step lies exactly 1.5 m ahead of it (a
        # walk that ended just before the click walks again from its start: paused by a second)
        page.click("#play")
        page.wait_for_timeout(300)
        if page.evaluate("window.reflexgait.state.playing"):
            page.click("#play")
            page.wait_for_timeout(300)
        if page.evaluate("window.reflexgait.state.walker.status()") != "running":
            # a walker that tripped over the step up takes no more terrain until a reset
            page.select_option("#terrain", "step:-0.05")
            assert page.text_content("#note").startswith("terrain: the walk has ended (fell: ")
            page.click("#reset")
            page.wait_for_timeout(300)
        hip = page.evaluate("window.reflexgait.state.frame[window.reflexgait.IX.hip_x]")
        page.select_option("#terrain", "step:-0.05")
        page.wait_for_function("() => window.reflexgait.state.lastTerrain.text.includes('height = -0.05')")
        x = float(re.search(r"\nx = ([0-9.]+)\n", page.evaluate("window.reflexgait.state.lastTerrain.text")).group(1))
        assert x == pytest.approx(hip + 1.5, abs=6e-4), (x, hip)
        assert page.evaluate(f"window.reflexgait.state.walker.ground({x + 0.01})") == pytest.approx(page.evaluate(f"window.reflexgait.state.walker.ground({x - 0.01})") - 0.05)
        page.screenshot(path=str(SHOTS / "fast-forward.png"))
        # from the keyboard the arrows move through the presets without adding each; Enter adds
        # the one shown (the third: slope up 5 %)
        before = page.evaluate("window.reflexgait.state.lastTerrain.text")
        page.focus("#terrain")
        for _ in range(3):
            page.keyboard.press("ArrowDown")
        page.wait_for_timeout(200)
        assert page.evaluate("window.reflexgait.state.lastTerrain.text") == before
        page.keyboard.press("Enter")
        page.wait_for_function("() => window.reflexgait.state.lastTerrain.text.includes('grade = 0.05')")
        assert page.input_value("#terrain") == ""
        # down a slope, the camera follows the ground under the hip: the walker stays in the picture
        # (a fresh walk on flat ground first: the default set may trip at the 5 cm step down)
        page.select_option("#terrain", "flat")
        page.click("#play")
        page.select_option("#terrain", "slope:-0.05")
        page.wait_for_function("() => { const r = window.reflexgait; return r.state.walker.ground(r.state.frame[r.IX.hip_x]) < -1.0; }", timeout=60_000)
        page.click("#play")
        page.wait_for_timeout(500)
        cam, g, hip_px, h = page.evaluate("""() => { const r = window.reflexgait, f = r.state.frame, c = r.scene.c;
            const g = r.state.walker.ground(f[r.IX.hip_x]);
            return [r.scene.camY, g, c.height - (f[r.IX.hip_y] - (r.scene.camY - 0.2)) * r.scene.scale, c.height]; }""")
        assert cam == pytest.approx(g, abs=0.05) and 0 < hip_px < h, (cam, g, hip_px, h)
        page.screenshot(path=str(SHOTS / "slope.png"))
        assert not page.errors, page.errors  # type: ignore[attr-defined]


@needs_browser
def test_replay_of_a_saved_run(page, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    run = tmp_path / "run"
    reflexgait.simulate(duration=3.0).save(run)
    with view.ViewerServer(run, port=0) as srv:
        page.goto(srv.url + "?speed=max")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.replay && !window.reflexgait.state.playing", timeout=30_000)
        f = page.evaluate("Array.from(window.reflexgait.state.frame)")
        ix = page.evaluate("window.reflexgait.IX")
        # the last frame is the run's last sample, drawn from its pose
        assert f[ix["time"]] == pytest.approx(3.0, abs=1e-3)
        assert "replay" in page.inner_text("#mode")
        # the end is said, and play plays it again from the start
        page.wait_for_function("() => document.getElementById('status').textContent.startsWith('replay ended')")
        assert page.text_content("#status") == "replay ended: walked 3.0 s"
        assert page.text_content("#play") == "play"
        page.screenshot(path=str(SHOTS / "replay.png"))
        page.select_option("#speed", "1")
        page.click("#play")
        assert page.evaluate("window.reflexgait.state.playing") and page.text_content("#play") == "pause"
        assert page.evaluate("window.reflexgait.state.replay.t") < 1.0
        assert not page.errors, page.errors  # type: ignore[attr-defined]
    # a run of the user's own model and controller replays with that body: its segments and weight
    from modelcopy import edited_model

    edited_model(tmp_path / "tall", {"segments.toml": [("length = 0.5         # knee to hip", "length = 0.55        # knee to hip"),
                                                       ("mass = 53.5", "mass = 60.0")]})
    ctl = tmp_path / "mine.toml"
    ctl.write_text((ROOT / "controllers" / "gh2010.toml").read_text().replace('name = "gh2010"', 'name = "mine"', 1))
    own = tmp_path / "own"
    reflexgait.simulate(controller=ctl, model=tmp_path / "tall", duration=1.0).save(own)
    with view.ViewerServer(own, port=0) as srv:
        page.goto(srv.url + "?speed=max")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.replay && !window.reflexgait.state.playing", timeout=30_000)
        f = page.evaluate("Array.from(window.reflexgait.state.frame)")
        thigh = math.hypot(f[ix["knee_l_x"]] - f[ix["hip_x"]], f[ix["knee_l_y"]] - f[ix["hip_y"]])
        assert thigh == pytest.approx(0.55, abs=1e-12)
        assert page.evaluate("window.reflexgait.state.bodyWeight") == pytest.approx(reflexgait._core.model_facts((own / "config.resolved.toml").read_text())["body_weight"], rel=1e-12)
        assert not page.errors, page.errors  # type: ignore[attr-defined]
    # a run that fell says how and when at its end
    fell = tmp_path / "fell"
    walk = reflexgait.simulate(params="paper-literal", duration=5.0)
    walk.save(fell)
    how = {"hip_below_threshold": "hip too low", "trunk_pitch_limit": "trunk pitched over"}[walk.summary["fall_reason"]]
    with view.ViewerServer(fell, port=0) as srv:
        page.goto(srv.url + "?speed=max")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.replay && !window.reflexgait.state.playing", timeout=30_000)
        page.wait_for_function("() => document.getElementById('status').textContent.startsWith('replay ended')")
        badge = page.text_content("#status")
        assert badge == f"replay ended: fell: {how} at {walk.summary['sim_time']:.2f} s", badge
        assert "fell" in (page.get_attribute("#status", "class") or "")
        assert not page.errors, page.errors  # type: ignore[attr-defined]


@needs_browser
@pytest.mark.filterwarnings("ignore::reflexgait.ExportWarning")  # a machine without human data: the note is the CLI's to show
def test_an_exported_site_runs_from_a_plain_static_server(page, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import functools
    import http.server
    import threading

    site = view.export_site(tmp_path / "site")
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        page.goto(f"http://127.0.0.1:{httpd.server_address[1]}/?speed=max&until=2")
        wait_time(page, 2.0)
        assert page.evaluate("window.reflexgait.state.walker.status()") == "running"
        # the bands came with the site, when there were data to make them from
        assert page.evaluate("fetch('humandata.json').then(r => r.json()).then(j => 'clinical' in j)")
        assert not page.errors, page.errors  # type: ignore[attr-defined]
    finally:
        httpd.shutdown()
        httpd.server_close()


@needs_browser
def test_bad_address_options_and_files_are_said_and_cleared(page, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url + "?controller=bogus&set=nope")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.walker")
        assert page.text_content("#note") == "unknown controller=bogus, set=nope in the address; showing gh2010 opt-1.3"
        page.click("#reset")
        assert page.text_content("#note") == ""  # a reset leaves no stale message
        # a file loaded, mended on disk and loaded again is read again
        f = tmp_path / "mine.toml"
        f.write_text("format = 1\ncontroller = \"gh2010\"\n[values]\nG_SOL = 99\n")
        page.set_input_files("#load", str(f))
        page.wait_for_function("() => document.getElementById('note').textContent.includes('G_SOL')")
        f.write_text("format = 1\ncontroller = \"gh2010\"\n[values]\nG_SOL = 1.0\n")
        page.set_input_files("#load", str(f))
        # a file of changes without a base gets the CLI's note on where the other values come from
        page.wait_for_function("() => document.getElementById('note').textContent.startsWith('loaded mine.toml; note: mine.toml: [values] sets 1 of the 22 free values')")
        assert page.text_content("#note").endswith('(the paper\'s); add base = "opt-1.3" to start from the default set')
        assert page.evaluate("JSON.parse(window.reflexgait.state.walker.params()).find(p => p.name === 'G_SOL').value") == 1.0
        # the set picker names the file walking
        assert page.input_value("#set") == "file:mine.toml"
        # a params file for the other controller switches to it
        ad = tmp_path / "ad.toml"
        ad.write_text("format = 1\ncontroller = \"appendix_d\"\nbase = \"opt-1.0\"\n[values]\nG_SOL = 1.0\n")
        page.set_input_files("#load", str(ad))
        page.wait_for_function("() => document.getElementById('note').textContent === 'loaded ad.toml (controller appendix_d)'")
        assert page.input_value("#controller") == "appendix_d"
        page.select_option("#controller", "gh2010")
        # the key as a TOML literal string, as the command line reads it
        ad.write_text("format = 1\ncontroller = 'appendix_d'\nbase = 'opt-1.0'\n[values]\nG_SOL = 1.0\n")
        page.set_input_files("#load", str(ad))
        page.wait_for_function("() => document.getElementById('note').textContent === 'loaded ad.toml (controller appendix_d)'")
        assert page.input_value("#controller") == "appendix_d"
        page.select_option("#controller", "gh2010")
        # a push needs numbers, and says so in words of its own
        page.fill("#push-force", "")
        page.click("#push")
        assert page.text_content("#note") == "push: the force must be a number of newtons, from -10000 to 10000"
        page.fill("#push-force", "20000")  # beyond the range: the same words, not the core's
        page.click("#push")
        assert page.text_content("#note") == "push: the force must be a number of newtons, from -10000 to 10000"
        page.fill("#push-force", "250")
        page.fill("#push-time", "")
        page.click("#push")
        assert page.text_content("#note") == "push: the duration must be a number of seconds, above 0 and at most 100"
        # a fall is said in words, not by the core's identifier
        page.select_option("#speed", "max")
        page.select_option("#set", "paper-literal")
        page.wait_for_function("() => window.reflexgait.state.walker.status() !== 'running'", timeout=60_000)
        page.wait_for_function("() => document.getElementById('status').textContent.startsWith('fell')")
        badge = page.text_content("#status")
        assert badge.startswith("fell: ") and "_" not in badge, badge
        assert "fell" in (page.get_attribute("#status", "class") or "")
        # nothing pushes or builds under a walker that has fallen
        page.click("#push")
        assert page.text_content("#note") == f"push: the walk has ended ({badge}); reset first"
        page.select_option("#terrain", "step:0.05")
        assert page.text_content("#note") == f"terrain: the walk has ended ({badge}); reset first"
        # the button of an ended walk reads play, and walks again from the start (at 1x, so that
        # this set, which falls at 3.1 s, is seen walking before it falls again)
        assert page.text_content("#play") == "play"
        page.select_option("#speed", "1")
        page.click("#play")
        assert page.evaluate("window.reflexgait.state.playing") and page.text_content("#note") == ""
        page.wait_for_function("() => window.reflexgait.state.walker.time() > 0.3", timeout=30_000)
        assert page.evaluate("[window.reflexgait.state.walker.status(), window.reflexgait.state.walker.time() < 2.5]") == ["running", True]
        assert not page.errors, page.errors  # type: ignore[attr-defined]
    # speed and until of the address are checked as the controls are; a stop at until is said
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url + "?speed=abc&until=-1")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.walker")
        assert page.text_content("#note") == ("speed=abc in the address is not 0.1 to 50 or max; walking at 1x; "
                                              "until=-1 in the address is not a time > 0 s; walking on")
        page.goto(srv.url + "?speed=3&until=0.5")
        page.wait_for_function("() => document.getElementById('status').textContent === 'stopped at until=0.5 s (play walks on)'", timeout=30_000)
        assert page.input_value("#speed") == "3" and page.text_content("#note") == ""
        # stopped there, the button says play, and play walks on past it
        page.wait_for_function("() => document.getElementById('play').textContent === 'play'")
        page.click("#play")
        page.wait_for_function("() => window.reflexgait.state.walker.time() > 0.8", timeout=30_000)
        assert page.evaluate("window.reflexgait.state.until") is None and page.text_content("#play") == "pause"
        assert not page.errors, page.errors  # type: ignore[attr-defined]


@needs_browser
def test_the_sets_values_button_undoes_every_slider(page) -> None:  # type: ignore[no-untyped-def]
    # a reset keeps slider edits; the only way back to a set's own values was to pick another set
    # and then this one again
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url + "?set=opt-1.3&speed=1")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.walker && window.reflexgait.state.walker.time() > 1.0", timeout=30_000)
        base = page.evaluate("window.reflexgait.state.base")
        page.fill("#value-G_SOL", "0.5")
        page.dispatch_event("#value-G_SOL", "change")
        page.fill("#value-k_bw", "2.5")
        page.dispatch_event("#value-k_bw", "change")
        assert page.get_attribute("#value-G_SOL", "class") == "changed"
        page.click("#revert")
        now = page.evaluate("Object.fromEntries(JSON.parse(window.reflexgait.state.walker.params()).map(p => [p.name, p.value]))")
        assert now == base
        assert page.get_attribute("#value-G_SOL", "class") in (None, "") and page.text_content("#note").startswith("the set's own values")
        # from its start: at 1x, well under the second it had walked
        assert page.evaluate("window.reflexgait.state.walker.time()") < 0.9
        assert not page.errors, page.errors  # type: ignore[attr-defined]


@needs_browser
def test_a_bouncing_start_reads_no_steps_and_a_reset_no_negative_rate(page, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # appendix_d's opt-1.0 bounces its heels at its start: touchdowns 0.07-0.09 s apart read 849
    # steps/min and drew a 66 ms "cycle"; a bounce is no step and starts no cycle
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url + "?controller=appendix_d&set=opt-1.0&speed=2&until=6")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.walker")
        # every cycle drawn on the way, frame by frame
        spans = page.evaluate("""() => new Promise(done => { const r = window.reflexgait, seen = [];
            const tick = () => { const c = r.state.cycles.last; if (c) seen.push(c[c.length - 1].t - c[0].t);
                if (r.state.walker.time() >= 6 - 1e-9) done(seen); else requestAnimationFrame(tick); };
            requestAnimationFrame(tick); })""")
        assert spans and min(spans) > 0.6, min(spans or [0])
        cads = page.evaluate("window.reflexgait.state.series.map(s => s.cad).filter(c => c !== null)")
        # (before: 229, 849 and 408 steps/min in its first 3 s; after, its first steps are quick ones)
        assert cads and max(cads) < 200, sorted(set(round(c) for c in cads))
        # at "fastest", a reset walks from t = 0 again: the rate read across it is never negative
        page.click("#play")  # walks on past until
        rates = page.evaluate("""() => new Promise(done => { const r = window.reflexgait, seen = []; let n = 0;
            document.getElementById('reset').click();
            const tick = () => { seen.push(r.state.rtf); if (++n < 40) requestAnimationFrame(tick); else done(seen); };
            requestAnimationFrame(tick); })""")
        assert all(x is None or x >= 0 for x in rates), rates
        assert not page.errors, page.errors  # type: ignore[attr-defined]
    # a static site opened from a file says how to open it, instead of loading for ever
    view.export_site(tmp_path / "site")
    page.goto((tmp_path / "site" / "index.html").as_uri())
    page.wait_for_function("() => document.getElementById('status').textContent === 'not served'", timeout=10_000)
    assert "python -m http.server" in page.text_content("#note")


@needs_browser
def test_a_scenario_stays_across_sets_and_its_pushes_are_drawn(page) -> None:  # type: ignore[no-untyped-def]
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url + "?speed=max")
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.walker")
        page.select_option("#scenario", "slope_down_5pct")
        page.select_option("#set", "paper")
        # the new set walks on the same slope
        assert page.evaluate("window.reflexgait.state.walker.ground(20)") == pytest.approx(-0.75, abs=1e-12)
        assert page.input_value("#scenario") == "slope_down_5pct"
        # a scenario's push is drawn as the button's is: the force the walk felt
        page.evaluate("window.reflexgait.state.until = 5.1")
        page.select_option("#scenario", "push_forward")
        wait_time(page, 5.1)
        # the frame the page holds is drawn after the worker's chunk: wait for one past 5.1 s
        page.wait_for_function("() => window.reflexgait.state.frame[window.reflexgait.IX.time] >= 5.1 - 1e-9")
        assert page.evaluate("window.reflexgait.state.frame[window.reflexgait.IX.push_x]") == 100.0
        assert not page.errors, page.errors  # type: ignore[attr-defined]


@needs_browser
def test_a_narrow_window_puts_the_controls_below_the_stage(browser) -> None:  # type: ignore[no-untyped-def]
    ctx = browser.new_context(viewport={"width": 800, "height": 900})
    ctx.route("**/*", lambda route: route.continue_() if route.request.url.startswith(("http://127.0.0.1", "file://")) else route.abort())
    pg = ctx.new_page()
    try:
        with view.ViewerServer(port=0) as srv:
            pg.goto(srv.url)
            pg.wait_for_function("() => window.reflexgait && window.reflexgait.state.firstFrameMs !== null", timeout=30_000)
            controls, stage = pg.locator("#controls").bounding_box(), pg.locator("#scene").bounding_box()
            # within the window's width, below the stage, and the stage scaled down to fit
            assert controls["x"] >= 0 and controls["x"] + controls["width"] <= 800 and controls["y"] > stage["y"] + stage["height"]
            assert stage["x"] + stage["width"] <= 800
            assert pg.evaluate("document.documentElement.scrollWidth") <= 800
            pg.click("#play", timeout=5_000)
            # no plot stretched out of its drawing's shape by its row
            shapes = pg.evaluate("Array.from(document.querySelectorAll('#plots canvas')).map(c => c.clientHeight / c.clientWidth - c.height / c.width)")
            assert max(abs(x) for x in shapes) < 0.02, shapes
    finally:
        ctx.close()


@pytest.mark.skipif(MISSING is not None and "web viewer" in str(MISSING), reason=str(MISSING))
def test_a_replay_of_a_broken_trajectory_is_refused_before_export(tmp_path: Path) -> None:
    run = tmp_path / "run"
    reflexgait.simulate(duration=0.5).save(run)
    csv = run / "trajectory.csv"
    text = csv.read_text()
    csv.write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match=r"trajectory.csv: not a trajectory table reflexgait wrote, or a truncated one"):
        view.export_site(tmp_path / "site", run)
    head, _, body = text.partition("\n")
    cols = head.split(",")
    j = cols.index("grf_y_l")
    csv.write_text("\n".join(",".join(c for k, c in enumerate(line.split(",")) if k != j) for line in [head, *body.splitlines()]) + "\n")
    with pytest.raises(ValueError, match=r"trajectory.csv: no channel grf_y_l; a replay draws every one of them"):
        view.export_site(tmp_path / "site", run)
    assert not (tmp_path / "site").exists()


@needs_browser
def test_why_the_bands_are_missing_stays_said(page, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("REFLEXGAIT_HUMANDATA", str(tmp_path))  # a folder without the reference table
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url)
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.walker")
        said = f"human reference bands not shown: no bovi2011_adult_natural.csv in {tmp_path}"
        assert page.text_content("#note") == said
        # a slider moved and a reset clear their own messages, not this one
        page.evaluate("() => { const r = document.getElementById('param-G_SOL'); r.value = 1.3; r.dispatchEvent(new Event('input')); }")
        page.click("#reset")
        assert page.text_content("#note") == said
        assert not page.errors, page.errors  # type: ignore[attr-defined]


@needs_browser
def test_a_value_typed_beside_its_slider_is_the_value_used(page) -> None:  # type: ignore[no-untyped-def]
    # the slider's grid is a thousandth of the range; the box beside it takes any value in the
    # bounds exactly (k_p = 2.5, not the grid's 2.502), and refuses one outside them
    with view.ViewerServer(port=0) as srv:
        page.goto(srv.url)
        page.wait_for_function("() => window.reflexgait && window.reflexgait.state.firstFrameMs !== null", timeout=30_000)
        page.fill("#value-k_p", "2.5")
        page.dispatch_event("#value-k_p", "change")
        got = page.evaluate("JSON.parse(window.reflexgait.state.walker.params()).find(p => p.name === 'k_p').value")
        assert got == 2.5
        assert float(page.locator("#param-k_p").input_value()) == pytest.approx(2.5, abs=0.01)
        assert "k_p = 2.5\n" in page.evaluate("window.reflexgait.state.walker.params_toml()")
        page.fill("#value-k_p", "1e6")
        page.dispatch_event("#value-k_p", "change")
        assert "k_p" in page.locator("#note").text_content()
        # refused, the box goes back to the value the walk goes on with
        assert page.locator("#value-k_p").input_value() == "2.5"
        assert page.evaluate("JSON.parse(window.reflexgait.state.walker.params()).find(p => p.name === 'k_p').value") == 2.5
        # a slider at its end is the bound itself, not min + 1000 steps, which can miss it by an ulp
        ends = page.evaluate("""() => JSON.parse(window.reflexgait.state.walker.params()).filter(p => p.free).map(p => {
            const r = document.getElementById('param-' + p.name);
            r.value = r.max; r.dispatchEvent(new Event('input'));
            const hi = JSON.parse(window.reflexgait.state.walker.params()).find(q => q.name === p.name).value;
            r.value = r.min; r.dispatchEvent(new Event('input'));
            const lo = JSON.parse(window.reflexgait.state.walker.params()).find(q => q.name === p.name).value;
            return [p.name, hi === p.max && lo === p.min]; })""")
        assert ends and all(ok for _, ok in ends), [n for n, ok in ends if not ok]
        assert not page.errors, page.errors  # type: ignore[attr-defined]
