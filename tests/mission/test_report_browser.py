"""report.html opens in a real browser: headless Debian chromium loads every image, logs no
console error, and shows the survivor count of results.json."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed: run `make gl` as root or "
                    "`sudo apt-get install -y chromium`")  # fmt: skip
def test_report_renders_in_headless_chromium(mission_run, tmp_path):
    out, _ = mission_run
    results = json.loads((out / "results.json").read_text())
    command = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
               "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000", "--dump-dom",
               (out / "report.html").resolve().as_uri()]  # fmt: skip
    run = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    dom = run.stdout
    assert 'data-images-ok="yes"' in dom, "an image did not load"
    count = int(re.search(r'data-image-count="(\d+)"', dom).group(1))
    assert count >= 3
    shown = re.search(r"id=\"survivors-found\">(\d+)<", dom)
    assert shown and int(shown.group(1)) == results["survivors_found"]
    console = [line for line in run.stderr.splitlines() if "CONSOLE" in line and "report.html" in line]
    assert console == [], console
