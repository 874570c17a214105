"""``palpate report``: a self-contained HTML file, checked in a real headless Chromium."""
import base64
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = next((p for p in ("/usr/bin/chromium", shutil.which("chromium") or "",
                             shutil.which("chromium-browser") or "") if p and os.path.exists(p)),
                None)
DRIVER = next((p for p in ("/usr/bin/chromedriver", shutil.which("chromedriver") or "")
               if p and os.path.exists(p)), None)


def _palpate(*args, check=True):
    return subprocess.run([sys.executable, "-m", "palpate", *args], capture_output=True,
                          text=True, check=check)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("report")
    run = d / "run.parquet"
    _palpate("simulate", "hc-7.4.3", "--set", "simulation.steps=25000", "-o", str(run))
    out = d / "report.html"
    res = _palpate("report", str(run), "-o", str(out))
    assert res.stdout.strip() == str(out)
    return out


def test_report_is_self_contained(report):
    text = report.read_text()
    assert text.startswith("<!DOCTYPE html>")
    # nothing fetched from outside: no http(s) URL in src/href, no script, no link tag
    assert not re.search(r'(src|href)\s*=\s*"(https?:|//)', text)
    assert "<script" not in text and "<link" not in text
    imgs = re.findall(r'src="data:image/png;base64,([^"]+)"', text)
    assert len(imgs) >= 8
    for b in imgs:
        assert base64.b64decode(b)[:8] == b"\x89PNG\r\n\x1a\n"
    # scenario echoed, summary and estimates present
    assert "environment.stiffness" in text and "estimator.method" in text
    assert "Estimates" in text and "truth" in text and "contact.time" in text
    # the estimates table carries the standard deviations of the library estimator
    est = text[text.index("<h2>Estimates</h2>"):text.index("<h2>Summary</h2>")]
    rows = re.findall(r"<tr><td>(stiffness|damping|exponent)</td>(.*?)</tr>", est)
    assert [r[0] for r in rows] == ["stiffness", "damping", "exponent"]
    for _, cells in rows:
        est_v, std_v, _truth = re.findall(r'<td class="num">([^<]*)</td>', cells)
        assert float(std_v) > 0 and float(std_v) < abs(float(est_v))


def test_report_of_a_csv_and_of_generic_columns(tmp_path):
    p = tmp_path / "ident.csv"
    t = np.linspace(0, 1, 200)
    np.savetxt(p, np.column_stack([t, 1e-3 * t, 5 * t]), delimiter=",",
               header="time,position,force", comments="")
    out = tmp_path / "ident.html"
    _palpate("report", str(p), "-o", str(out))
    text = out.read_text()
    assert "<td>position</td>" not in text and "ident.csv" in text
    assert len(re.findall(r"data:image/png;base64,", text)) == 2


def test_report_bad_input(tmp_path):
    res = _palpate("report", str(tmp_path / "missing.parquet"), "-o",
                   str(tmp_path / "r.html"), check=False)
    assert res.returncode == 2 and "missing.parquet" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"not parquet")
    res = _palpate("report", str(bad), "-o", str(tmp_path / "r.html"), check=False)
    assert res.returncode == 2 and "bad.parquet" in res.stderr
    assert not (tmp_path / "r.html").exists()
    assert not list(tmp_path.glob(".r.html*"))


@pytest.mark.extra("selenium")
@pytest.mark.skipif(CHROMIUM is None or DRIVER is None,
                    reason="no chromium/chromedriver installed (Debian: apt-get install "
                           "chromium chromium-driver)")
def test_report_renders_in_headless_chromium(report):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    profile = tempfile.mkdtemp(prefix="palpate-chromium-")
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
              "--disable-background-networking", "--disable-component-update",
              "--disable-sync", "--disable-dev-shm-usage", f"--user-data-dir={profile}",
              "--window-size=1200,900"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        driver.set_page_load_timeout(60)
        driver.get(report.resolve().as_uri())
        n, decoded = driver.execute_script(
            "const im = Array.from(document.images);"
            "return [im.length, im.filter(i => i.complete && i.naturalWidth > 0).length];")
        assert n >= 8 and decoded == n
        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert errors == []
        metrics = driver.execute_cdp_cmd("Page.getLayoutMetrics", {})
        size = metrics["cssContentSize"]
        shot = driver.execute_cdp_cmd("Page.captureScreenshot", {
            "format": "png", "captureBeyondViewport": True,
            "clip": {"x": 0, "y": 0, "width": size["width"], "height": size["height"],
                     "scale": 1}})
        png = base64.b64decode(shot["data"])
        from matplotlib.image import imread
        img = imread(io.BytesIO(png))
        assert img.shape[0] > 900                   # the full page, beyond one viewport
        assert float(np.std(img[..., :3])) > 0.05   # not a blank page
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
