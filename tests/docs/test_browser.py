"""The built site and the tour report, opened in headless Chromium as a reader would.

Needs Debian's ``chromium`` and ``chromium-driver`` (``make browser-deps``, which ``make test`` runs,
installs them with apt-get when they are missing). Screenshots are kept in ``test-artifacts/``.
"""

import functools
import http.server
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")

pytestmark = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="headless Chromium is not installed: run `make browser-deps` (Debian's chromium and chromium-driver)",
)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """Build the site and a quick tour report into one folder and serve it on localhost."""
    from bellkit.tour import run_tour

    root = tmp_path_factory.mktemp("served")
    site = root / "site"
    build = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--quiet", "--site-dir", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin"},
    )
    assert build.returncode == 0, build.stderr
    run_tour(root / "tour", sections=[1, 3, 4], quick=True, progress=False)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1280,2000"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    yield driver
    driver.quit()


def open_and_check(browser, url, shot):
    browser.get_log("browser")  # discard what earlier pages logged
    browser.get(url)
    images = browser.execute_script(
        "return Array.from(document.images).map(i => [i.currentSrc.slice(0, 60), i.complete && i.naturalWidth > 0])"
    )
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    ARTIFACTS.mkdir(exist_ok=True)
    browser.save_screenshot(str(ARTIFACTS / shot))
    return images, errors


def test_tutorial_page_loads_without_console_errors(served, browser):
    images, errors = open_and_check(browser, f"{served}/site/tutorial/", "tutorial.png")
    assert "Tutorial" in browser.title
    assert browser.find_element("css selector", "h1").text.startswith("Tutorial")
    assert all(ok for _, ok in images), images
    assert errors == [], errors


def test_dqn_page_figure_loads(served, browser):
    images, errors = open_and_check(browser, f"{served}/site/dqn/", "dqn.png")
    assert any("dqn-ablation" in src and ok for src, ok in images), images
    assert errors == [], errors


def test_tour_report_figures_load(served, browser):
    images, errors = open_and_check(browser, f"{served}/tour/report.html", "tour-report.png")
    assert len(images) >= 3 and all(ok for _, ok in images), images
    assert all(src.startswith("data:image/png;base64,") for src, _ in images)
    assert errors == [], errors
