"""Headless-Chromium fixtures for checking the built book (run after the build)."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HTML = Path(os.environ.get("LFDTEXT_BOOK_HTML", ROOT / "_build" / "html"))


@pytest.fixture(scope="session")
def html_dir() -> Path:
    if not (HTML / "index.html").is_file():
        pytest.fail(f"no built book at {HTML}: build it first (make book-strict)")
    return HTML


def _chromium(webgl: bool, window: str = "1280,900"):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    driver_path = shutil.which("chromedriver") or "/usr/bin/chromedriver"
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    profile = tempfile.mkdtemp(prefix="lfdtext-chromium-")
    for flag in (
        "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
        "--no-first-run", "--disable-background-networking", "--disable-component-update",
        "--disable-sync", "--disable-dev-shm-usage", f"--window-size={window}",
        "--allow-file-access-from-files", f"--user-data-dir={profile}",
        *(() if webgl else ("--disable-3d-apis",)),
    ):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=opts)
    driver.set_page_load_timeout(120)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="session")
def browser():
    """Chromium for the page checks, with the 3-D APIs off.

    A chapter page embeds its animations, which would otherwise render in
    software WebGL for as long as the page is open and measured (measured on
    the typesetting checks: 108 s of CPU with WebGL, 58 s without, the same
    results); the checks read the page, not the animations.
    """
    yield from _chromium(webgl=False)


@pytest.fixture(scope="session")
def webgl_browser():
    """Chromium with WebGL (software), for the check that the animations play.

    Its window is small: software WebGL costs in proportion to the pixels it
    draws, and the check reads the viewer's scene and clock, not the picture.
    """
    yield from _chromium(webgl=True, window="480,360")
