#!/usr/bin/env python3
"""Interactive speed of `pyroclast serve`, measured in a real browser (Playwright driving
Debian's chromium): from a change in the page to the first image of its render, and to the
last pass (the scene's own settings). Medians of TRIALS changes, each a new value of the first
puff's radius typed into its control; an animated scene moves its frame slider instead.

Usage: build/venv/bin/python bench/serve_latency.py [TRIALS=7]
The test of the page's timing is here, not in the tests: on a shared machine it is a figure to
record, not a bound to assert.
  (from the repository root, after `make python`; the scenes: the demo at 640×360, the cloud
  bank of bench/cloud_bank.py with 3000 puffs at 640×360, and scenes/burst.toml's frames)
"""

import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

from pyroclast import serve

REPO = Path(__file__).resolve().parents[1]


def measure(page, trials, change):
    first, full = [], []
    for i in range(trials):
        page.evaluate("delete document.querySelector('#numbers').dataset.fullMs")
        change(page, i)
        page.wait_for_function("document.querySelector('#numbers').dataset.fullMs !== undefined", timeout=3600000)
        page.wait_for_timeout(100)
        numbers = page.locator("#numbers")
        first.append(float(numbers.get_attribute("data-first-ms")))
        full.append(float(numbers.get_attribute("data-full-ms")))
    return statistics.median(first), statistics.median(full)


def radius_change(path, radius):
    """Sets the radius at `path` to within 10% of `radius`, a new value each trial."""
    def change(page, i):
        box = page.locator(f'.key[data-path="{path}"] input[type=number]')
        box.fill(f"{radius * (0.9 + 0.05 * (i % 4)):.4g}")
        box.dispatch_event("change")
    return change


def frame_change(page, i):
    page.locator("#frameSlider").fill(str(2 + i))


def run(scene: Path, trials: int, change, label: str):
    running = serve.Running(scene).start()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1280, "height": 800})
            page.goto(running.url)
            page.wait_for_function("document.querySelector('#numbers').dataset.done === 'true'",
                                   timeout=3600000)
            first, full = measure(page, trials, change)
            browser.close()
    finally:
        running.stop()
    print(f"| {label} | {first:.0f} ms | {full:.0f} ms |", flush=True)


def main():
    trials = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    work = Path(tempfile.mkdtemp(prefix="serve-latency-"))
    try:
        print("| scene | first image after the change | the last pass (the scene's settings) |")
        print("|---|---|---|")
        demo = work / "demo.toml"
        shutil.copy(REPO / "scenes" / "demo.toml", demo)
        run(demo, trials, radius_change("puff.1.radius", 1.0), "demo, 640×360")
        subprocess.run([sys.executable, str(REPO / "bench" / "cloud_bank.py"), "3000", str(work)], check=True,
                       stdout=subprocess.DEVNULL)
        bank = work / "bank_3000.toml"
        doc = serve.SceneDocument(bank)
        doc.set([("image.width", 640), ("image.height", 360)])
        doc.save()
        # Its full pass takes minutes (issue 12's exact shadows): two changes.
        run(bank, min(trials, 2), radius_change("points.1.radius", 0.1), "cloud bank, 3000 puffs, 640×360")
        # The burst's particles beside its scene (the server reads the scene's folder alone).
        subprocess.run([sys.executable, str(REPO / "python" / "examples" / "burst.py"), str(work / "burst")],
                       check=True, stdout=subprocess.DEVNULL)
        burst = work / "burst.toml"
        burst.write_text((REPO / "scenes" / "burst.toml").read_text().replace("../out/burst/", "burst/"))
        run(burst, trials, frame_change, "burst.toml (400 particles, 192×144), a new frame")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
