"""The built site and the tour report, opened in headless Chromium as a reader would.

Needs headless Chromium (see ``tests/browser.py``). Screenshots are kept in ``test-artifacts/``.
"""

import functools
import http.server
import subprocess
import sys
import threading

import pytest

from tests.browser import ARTIFACTS, ROOT, chrome, console_errors, needs_chromium

# The site's build runs the notebooks (docs/hooks.py), as tests/docs/test_notebooks.py does: one group,
# so the two never run them at once.
pytestmark = [needs_chromium, pytest.mark.xdist_group("notebooks")]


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
        env={"NO_MKDOCS_2_WARNING": "1", "PATH": "/usr/bin:/bin", "BELLKIT_QUICK": "1"},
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
    with chrome() as driver:
        yield driver


def open_and_check(browser, url, shot):
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get_log("browser")  # discard what earlier pages logged
    browser.get(url)
    # Under load, get() has been seen to return while the previous document was still current
    # (CI: the DQN page's figure was fetched, yet document.images was empty). Wait for this one.
    WebDriverWait(browser, 30).until(
        lambda d: d.execute_script(
            "return location.href === arguments[0] && document.readyState === 'complete'"
            " && Array.from(document.images).every(i => i.complete)",
            url,
        )
    )
    images = browser.execute_script(
        "return Array.from(document.images).map(i => [i.currentSrc.slice(0, 60), i.complete && i.naturalWidth > 0])"
    )
    errors = console_errors(browser)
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
    link = browser.find_element("id", "view-link")  # the report points to the interactive explorer
    assert (
        link.get_attribute("href") == "http://127.0.0.1:8765/"
        and "bellkit view" in link.find_element("xpath", "..").text
    )
    assert errors == [], errors


def test_a_notebook_page_shows_its_outputs_and_figures(served, browser):
    url = f"{served}/site/notebooks/02-robot-line/"
    images, errors = open_and_check(browser, url, "notebook-robot-line.png")
    assert "robot on a line" in browser.title
    assert len(images) >= 1 and all(ok for _, ok in images), images  # plot_solution's figure
    assert all(src.startswith("data:image/png;base64,") for src, _ in images)
    cells = browser.find_elements("css selector", "td.bk-cell")  # the Solution's heat map, rendered
    assert [c.text.split()[0] for c in cells] == ["→", "→", "→", "→", "→", "→", "←"]
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'})", cells[0])
    browser.save_screenshot(str(ARTIFACTS / "notebook-robot-line-solution.png"))
    assert errors == [], errors
