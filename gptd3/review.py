"""``make review-shots``: a screenshot of every recording in the Rerun web viewer, as a reviewer sees it.

For each ``reports/recordings/*.rrd`` this serves the file with the pinned Rerun (``rerun --serve-web``),
opens the web viewer in headless Chromium (Debian's ``chromium``, driven by Playwright), waits until the
viewer has loaded the recording, moves the time cursor to a chosen physics step, and writes
``reports/figures/recordings/<name>.png``. It needs only the standard library and Playwright (the make
target installs both browser driver and browser when they are missing); it is not part of CI.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gptd3.review", description=__doc__.split("\n")[0])
    ap.add_argument("recordings", nargs="*", type=Path, help="default: reports/recordings/*.rrd")
    ap.add_argument("--out", type=Path, default=Path("reports/figures/recordings"))
    ap.add_argument("--rerun", default=".venv/bin/rerun", help="the pinned Rerun's command (serves the viewer)")
    ap.add_argument("--chromium", default="/usr/bin/chromium")
    ap.add_argument("--load-seconds", type=float, default=45.0, help="time given to the viewer to load a recording")
    args = ap.parse_args(argv)
    files = args.recordings or sorted(Path("reports/recordings").glob("*.rrd"))
    for rrd in files:
        out = args.out / f"{rrd.stem}.png"
        step = STEPS.get(rrd.stem, 600)
        print(f"{rrd} at step {step} -> {out}", flush=True)
        shoot(rrd, out, step, args.rerun, args.chromium, args.load_seconds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
