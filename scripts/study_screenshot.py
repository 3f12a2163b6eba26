"""docs/study.png: the participant's page of a running study, at its first dance.

Usage: .venv/bin/python scripts/study_screenshot.py STUDY [--out docs/study.png]
(starts `danceanyway study serve STUDY` on a free port, joins as a participant in headless
Chromium, skips demographics and the guidelines, plays the first dance and takes the shot).
"""

from __future__ import annotations

import argparse
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("study")
    parser.add_argument("--out", default="docs/study.png")
    args = parser.parse_args()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([sys.executable, "-m", "danceanyway", "study", "serve", args.study, "--port", str(port)],
                              stdout=subprocess.DEVNULL)
    try:
        time.sleep(3)
        shoot(f"http://127.0.0.1:{port}/", Path(args.out))
    finally:
        server.terminate()
    print(args.out)
    return 0


def shoot(url: str, out: Path) -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for arg in ("--headless=new", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                "--window-size=1000,900", "--autoplay-policy=no-user-gesture-required"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    try:
        driver.get(url)

        def until(js: str) -> None:
            for _ in range(300):
                if driver.execute_script(js):
                    return
                time.sleep(0.1)
            raise RuntimeError(js)

        until("return !!document.getElementById('consent')")
        driver.find_element("id", "consent").click()
        driver.find_element("id", "start").click()
        until("return !!document.getElementById('gender')")
        driver.find_element("id", "go").click()
        until("return !!document.querySelector('table.guide')")
        driver.find_element("id", "go").click()
        until("const f = document.getElementById('viewer'); return !!(f && f.contentWindow.danceViewer)")
        driver.execute_script("document.getElementById('viewer').contentWindow.danceViewer.play()")
        time.sleep(3.0)
        driver.find_element("css selector", "input[name=quality][value='4']").click()
        driver.save_screenshot(str(out))
    finally:
        driver.quit()


if __name__ == "__main__":
    raise SystemExit(main())
