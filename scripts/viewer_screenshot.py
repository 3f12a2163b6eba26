"""docs/viewer.png: a real dancer and the bundled model side by side in the browser viewer
(``--figure mannequin``: on the glb export's mannequin, docs/viewer_mannequin.png; ``--seeds 0,1``:
one dance per seed, docs/dwm_viewer_seeds.png).

Needs Debian's chromium + chromium-driver and selenium. Usage::

    .venv/bin/python scripts/viewer_screenshot.py --dwm ../shared/datasets/dance-with-melody \\
        [--sequence DANCE_C_7] [--at 8] [--out docs/viewer.png] [--figure mannequin] [--seeds 0,1]
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import tempfile
import time
from pathlib import Path

from danceanyway import generate
from danceanyway.motion import read_motion
from danceanyway.motion.formats.glb import figure_glb, glb_bytes
from danceanyway.viewer import dance_for_viewer, write_page


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--dwm", required=True)
    parser.add_argument("--sequence", default="DANCE_C_7")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--at", type=float, default=8.0, help="time of the screenshot, seconds")
    parser.add_argument("--out", default="docs/viewer.png")
    parser.add_argument("--figure", choices=("sticks", "mannequin"), default="sticks")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds, one dance each (default 0)")
    args = parser.parse_args()
    seeds = [int(k) for k in args.seeds.split(",")]
    folder = Path(args.dwm) / args.sequence
    real = read_motion(folder)
    n = int(args.seconds * real.fps)
    real_view = dance_for_viewer(real, label=f"{args.sequence}: real dancer")
    real_view = real_view.__class__(**{**real_view.__dict__, "joints": real_view.joints[:n]})
    dances = [generate(real.music, start=real.music_start, end=real.music_start + args.seconds, fps=30, seed=k)
              for k in seeds]
    labels = ["bundled model"] if len(seeds) == 1 else [f"bundled model, seed {k}" for k in seeds]
    shown = [real_view, *(dance_for_viewer(d, label=label) for d, label in zip(dances, labels))]
    if args.figure == "mannequin":
        real_cut = dataclasses.replace(real, positions=real.joints[:n])
        shown = [dataclasses.replace(shown[0], figure=figure_glb(real_cut)),
                 *(dataclasses.replace(v, figure=glb_bytes(d)) for v, d in zip(shown[1:], dances))]
    with tempfile.TemporaryDirectory() as tmp:
        page = write_page(Path(tmp) / "viewer.html", shown, figure=args.figure,
                          title=f"{args.sequence}: real dancer vs the bundled model" if len(seeds) == 1
                          else f"{args.sequence}: the real dancer and {len(seeds)} seeds")
        shot = _screenshot(page, at=args.at)
        shutil.copy(shot, args.out)
    print(args.out)
    return 0


def _screenshot(page: Path, *, at: float) -> Path:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for arg in ("--headless=new", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                "--window-size=1200,720"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    try:
        driver.get(page.resolve().as_uri())
        while not driver.execute_script("return document.body.dataset.ready === '1'"):
            time.sleep(0.1)
        driver.execute_script(f"document.getElementById('follow').checked = true; window.danceViewer.seek({at})")
        time.sleep(0.5)
        driver.execute_script(f"window.danceViewer.seek({at})")
        out = page.with_suffix(".png")
        driver.save_screenshot(str(out))
        return out
    finally:
        driver.quit()


if __name__ == "__main__":
    raise SystemExit(main())
