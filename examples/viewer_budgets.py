"""Measure the web viewer's budgets in headless Chromium (docs/performance.md, "Web viewer").

    python examples/viewer_budgets.py [--repeats 3] [--chromium /usr/bin/chromium]

- size of the WebAssembly, gzipped (budget 300 KB);
- first frame after load, from navigation start (budget 1 s);
- fast-forward: simulated seconds per wall second of the page at "fastest", drawing included
  (budget 200x), and the bare stepping speed of a 10 s walk in the page without drawing;
- frame rate at 1x: median and 95th percentile of the frame intervals over 8 s (budget a
  steady 60 frames/s, 16.7 ms).

Each figure is the median over --repeats fresh pages. Only 127.0.0.1 is used.
"""

from __future__ import annotations

import argparse
import gzip
import json
import statistics
import sys
from pathlib import Path

from reflexgait import view

FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--disable-default-apps"]


def measure(page, url: str) -> dict:  # type: ignore[no-untyped-def]
    page.goto(url)
    page.wait_for_function("() => window.reflexgait && window.reflexgait.state.firstFrameMs !== null", timeout=30_000)
    out = {"first_frame_ms": page.evaluate("window.reflexgait.state.firstFrameMs")}
    # 1x: frame intervals over 8 s
    page.evaluate("window.reflexgait.state.intervals.length = 0")
    page.wait_for_timeout(8000)
    fps = page.evaluate("window.reflexgait.fps()")
    out["frame_median_ms"], out["frame_p95_ms"] = fps["median_ms"], fps["p95_ms"]
    # fastest: simulated time over wall time across 8 s of the page running, drawing included
    page.click("#reset")
    page.select_option("#speed", "max")
    page.wait_for_timeout(500)
    a = page.evaluate("[window.reflexgait.state.walker.time(), performance.now()]")
    page.wait_for_timeout(8000)
    b = page.evaluate("[window.reflexgait.state.walker.time(), performance.now(), window.reflexgait.state.walker.status()]")
    out["fast_forward_x"] = (b[0] - a[0]) / ((b[1] - a[1]) / 1000.0)
    out["fast_forward_status"] = b[2]
    # bare stepping of a fresh 10 s walk, no drawing
    page.click("#play")
    out["bare_x"] = page.evaluate(
        """() => { const w = new window.reflexgait.Walker('gh2010', '');
                   const t0 = performance.now(); w.run_until(10.0); const dt = performance.now() - t0; w.free();
                   return 10.0 / (dt / 1000); }"""
    )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"--repeats must be at least 1, got {args.repeats}")
    if not Path(args.chromium).is_file():
        ap.error(f"--chromium {args.chromium}: no such file (Debian's package: apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    wasm = view.web_root() / "pkg" / "reflexgait_wasm_bg.wasm"
    raw = wasm.read_bytes()
    results = []
    with view.ViewerServer(port=0) as srv, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=args.chromium, headless=True, args=FLAGS)
        version = browser.version
        for _ in range(args.repeats):
            ctx = browser.new_context(viewport={"width": 1440, "height": 900})
            ctx.route("**/*", lambda r: r.continue_() if r.request.url.startswith("http://127.0.0.1") else r.abort())
            results.append(measure(ctx.new_page(), srv.url))
            ctx.close()
        browser.close()
    med = {k: statistics.median(r[k] for r in results) for k in results[0] if isinstance(results[0][k], float | int)}
    summary = {
        "chromium": version,
        "wasm_bytes": len(raw),
        "wasm_gzip_bytes": len(gzip.compress(raw, 9)),
        "repeats": args.repeats,
        "median": med,
        "runs": results,
    }
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
