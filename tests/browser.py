"""Headless Chromium for the browser tests (Debian's ``chromium`` and ``chromium-driver``).

``make browser-deps``, which ``make test`` runs, installs them with apt-get when they are missing;
where that is impossible the tests that need them are skipped with :data:`needs_chromium`'s reason.
"""

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")

needs_chromium = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="headless Chromium is not installed: run `make browser-deps` (Debian's chromium and chromium-driver)",
)


@contextmanager
def chrome(width: int = 1280, height: int = 2000) -> Iterator[object]:
    """A headless Chromium driven by selenium, logging the page's console."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", f"--window-size={width},{height}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def console_errors(driver) -> list[dict]:
    """The SEVERE entries the page logged since the last call."""
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
