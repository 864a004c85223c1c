"""``make review-shots``: a screenshot of every recording in the Rerun web viewer, as a reviewer sees it, and
one of ``dvc plots show``.

For each ``reports/recordings/*.rrd`` this serves the file with the pinned Rerun (``rerun --serve-web``),
opens the web viewer in headless Chromium (Debian's ``chromium``, driven by Playwright), waits until the
viewer has loaded the recording, moves the time cursor to a chosen physics step, and writes
``reports/figures/recordings/<name>.png``. With ``--plots`` it also renders ``dvc plots show`` (the learning
curves and the main figures of ``dvc.yaml``) to HTML and photographs the whole page
(``reports/figures/recordings/dvc_plots.png``); the page loads Vega from jsdelivr, which this machine cannot
reach, so the same versions are served from npm packages (:data:`VEGA`). It needs only the standard
library, Playwright and npm (the make target installs browser driver and browser when they are missing);
it is not part of CI.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tarfile
import tempfile
import time
import urllib.request
from pathlib import Path

STEPS = {"stage1": 600, "stage2": 960, "evaluate": 900, "adapt": 900}
"""The physics step each recording's screenshot shows (mid-transient: the robots are still converging)."""
VIEWPORT = {"width": 1600, "height": 1000}
TIME_FIELD_XY = (437, 864)
"""Where the time panel's current-time field sits in the viewer at this viewport size (clicked, then typed)."""
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, timeout_s: float) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        try:
            with urllib.request.urlopen(url, timeout=2):
                return
        except OSError:
            time.sleep(0.5)
    raise TimeoutError(f"{url}: the Rerun web viewer did not answer within {timeout_s:.0f} s")


def shoot(rrd: Path, out: Path, step: int, rerun: str, chromium: str, load_s: float) -> None:
    """Serve ``rrd``, open it in the web viewer, set the time cursor to ``step`` and save a PNG to ``out``."""
    # lazy: Playwright is an optional tool (the screenshot review only), not needed to import this module
    from playwright.sync_api import sync_playwright

    web, grpc = _free_port(), _free_port()
    server = subprocess.Popen(
        [rerun, "--serve-web", str(rrd), "--web-viewer-port", str(web), "--port", str(grpc)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # `rerun` starts the viewer binary as a child: stop the whole group afterwards
    )
    try:
        page_url = f"http://127.0.0.1:{web}/"
        _wait_http(page_url, 30)
        url = f"{page_url}?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(url)
            page.wait_for_selector("canvas", timeout=60_000)
            time.sleep(load_s)  # the wasm viewer streams the recording in; no DOM event says it is done
            page.mouse.click(*TIME_FIELD_XY)
            page.keyboard.press("Control+A")
            page.keyboard.type(str(step))
            page.keyboard.press("Enter")
            time.sleep(3)
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out))
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)


VEGA = {"vega": "5.20.2", "vega-lite": "5.2.0", "vega-embed": "6.18.2"}
"""The Vega libraries the page of ``dvc plots show`` loads from jsdelivr (dvc-render's versions)."""


def vega_scripts(cache: Path) -> dict[str, Path]:
    """``{package: its build/<package>.min.js}`` for :data:`VEGA`, unpacked from ``npm pack`` into ``cache`` once."""
    out = {}
    for name, version in VEGA.items():
        js = cache / f"{name}@{version}.min.js"
        if not js.is_file():
            cache.mkdir(parents=True, exist_ok=True)
            packed = subprocess.run(
                ["npm", "pack", f"{name}@{version}", "--silent"], cwd=cache, check=True, capture_output=True, text=True
            )
            with tarfile.open(cache / packed.stdout.strip().splitlines()[-1]) as archive:
                js.write_bytes(archive.extractfile(f"package/build/{name}.min.js").read())
        out[name] = js
    return out


def shoot_dvc_plots(out: Path, chromium: str, dvc: str, cache: Path) -> None:
    """``dvc plots show`` rendered to HTML and photographed as one full-page PNG at ``out``."""
    # lazy: Playwright is an optional tool (the screenshot review only), not needed to import this module
    from playwright.sync_api import sync_playwright

    scripts = vega_scripts(cache)
    with tempfile.TemporaryDirectory() as tmp:
        env = os.environ | {"DVC_NO_ANALYTICS": "1"}
        subprocess.run([dvc, "plots", "show", "-o", tmp], check=True, env=env, capture_output=True)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 900})

            def serve(route) -> None:  # https://cdn.jsdelivr.net/npm/<name>@<version>
                name = route.request.url.split("/npm/", 1)[1].rsplit("@", 1)[0]
                route.fulfill(path=str(scripts[name]), content_type="application/javascript")

            page.route("https://cdn.jsdelivr.net/npm/**", serve)
            page.goto((Path(tmp) / "index.html").as_uri())
            page.wait_for_selector(".vega-embed canvas, .vega-embed svg", timeout=60_000)
            time.sleep(3)  # the plots draw after the embed element appears
            out.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(out), full_page=True)
            browser.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gptd3.review", description=__doc__.split("\n")[0])
    ap.add_argument("recordings", nargs="*", type=Path, help="default: reports/recordings/*.rrd")
    ap.add_argument("--out", type=Path, default=Path("reports/figures/recordings"))
    ap.add_argument("--rerun", default=".venv/bin/rerun", help="the pinned Rerun's command (serves the viewer)")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--load-seconds", type=float, default=45.0, help="time given to the viewer to load a recording")
    ap.add_argument("--plots", action="store_true", help="also photograph `dvc plots show` (dvc_plots.png)")
    ap.add_argument("--dvc", default=".venv/bin/dvc", help="the pinned DVC's command")
    ap.add_argument("--vega-cache", type=Path, default=Path(".venv-review/vega"), help="where npm packs Vega once")
    args = ap.parse_args(argv)
    files = args.recordings or sorted(Path("reports/recordings").glob("*.rrd"))
    for rrd in files:
        out = args.out / f"{rrd.stem}.png"
        step = STEPS.get(rrd.stem, 600)
        print(f"{rrd} at step {step} -> {out}", flush=True)
        shoot(rrd, out, step, args.rerun, args.chromium, args.load_seconds)
    if args.plots:
        out = args.out / "dvc_plots.png"
        print(f"dvc plots show -> {out}", flush=True)
        shoot_dvc_plots(out, args.chromium, args.dvc, args.vega_cache)
    return 0


if __name__ == "__main__":
    sys.exit(main())
