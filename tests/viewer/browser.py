"""A headless Chromium for the viewer's tests: Debian's ``chromium`` and
``chromium-driver`` (``.ci/run`` installs them when missing), driven by Selenium with
the driver's path given, so Selenium Manager never downloads a browser. Tests skip,
saying why, only where no browser is installed."""

from __future__ import annotations

import json
import shutil
import time
import warnings
from pathlib import Path

import pytest

CHROMIUM = ("chromium", "chromium-browser", "google-chrome")
DRIVER = "chromedriver"
WINDOW = (1280, 800)
ERRORS = (
    "window.__errors = [];"
    "window.addEventListener('error', function (e) { window.__errors.push(String(e.message)); });"
    "window.addEventListener('unhandledrejection', function (e) {"
    " window.__errors.push('unhandled rejection: ' + String(e.reason)); });"
)


def executables() -> tuple[str, str] | None:
    """Paths of the browser and its driver, or None where either is missing."""
    browser = next((p for p in map(shutil.which, CHROMIUM) if p), None)
    driver = shutil.which(DRIVER) or (
        "/usr/lib/chromium/chromedriver"
        if Path("/usr/lib/chromium/chromedriver").exists()
        else None
    )
    return (browser, driver) if browser and driver else None


def start_browser():
    """A headless Chromium (software WebGL), or a skip that says what is missing."""
    found = executables()
    if found is None:
        reason = (
            "no headless browser: install Debian's chromium and chromium-driver "
            "(apt-get install chromium chromium-driver; .ci/run does) to run the viewer's "
            "browser tests"
        )
        warnings.warn(reason, stacklevel=2)  # in the warnings summary as well as -rs
        pytest.skip(reason)
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:  # pragma: no cover - selenium is in the test extra
        pytest.skip("selenium is not installed: pip install -e '.[test]'")
    browser, driver = found
    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    chrome = webdriver.Chrome(service=Service(executable_path=driver), options=options)
    chrome.execute_cdp_cmd("Page.addScriptToEvaluateOnNewDocument", {"source": ERRORS})
    return chrome


def open_page(chrome, path: Path, timeout: float = 60.0) -> None:
    """Load ``path`` and wait until the viewer's script has run."""
    chrome.get(path.resolve().as_uri())
    deadline = time.monotonic() + timeout
    while not chrome.execute_script("return !!window.reconfigViewer"):
        if time.monotonic() > deadline:
            raise AssertionError(f"the viewer did not start within {timeout} s: {errors(chrome)}")
        time.sleep(0.2)


def errors(chrome) -> list[str]:
    """JavaScript errors: thrown in the page, or logged by the browser as severe."""
    thrown = chrome.execute_script("return window.__errors || []")
    logged = [e["message"] for e in chrome.get_log("browser") if e["level"] == "SEVERE"]
    return list(thrown) + logged


def page_data(chrome) -> dict:
    """The page's embedded data (``<script id="reconfig-plan-data">``)."""
    text = chrome.execute_script("return document.getElementById('reconfig-plan-data').textContent")
    return json.loads(text)


def traces(chrome) -> list[dict]:
    """Every drawn trace (plotly's ``_fullData``): kind, name, and its x, y, z."""
    return chrome.execute_script(
        "var gd = document.getElementById('reconfig-viewer');"
        "return gd._fullData.map(function (t) { return {"
        " kind: t.meta && t.meta.kind, name: t.name, visible: t.visible,"
        " x: t.x ? Array.from(t.x) : [], y: t.y ? Array.from(t.y) : [],"
        " z: t.z ? Array.from(t.z) : [],"
        " colours: t.marker && Array.isArray(t.marker.color) ? t.marker.color : null}; });"
    )


def active_frame(chrome) -> int:
    return chrome.execute_script(
        "return document.getElementById('reconfig-viewer')._fullLayout.sliders[0].active"
    )


def settle(chrome, frame: int, timeout: float = 60.0) -> None:
    """Wait until the slider shows ``frame`` and no animation runs."""
    deadline = time.monotonic() + timeout
    while True:
        done = chrome.execute_script(
            "var gd = document.getElementById('reconfig-viewer');"
            "return !gd._transitionData._animationRaf && !gd._transitioning"
            " && gd._fullLayout.sliders[0].active === arguments[0];",
            frame,
        )
        if done:
            time.sleep(0.3)
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"the slider did not reach frame {frame}: {active_frame(chrome)}")
        time.sleep(0.1)


def click_slider(chrome, fraction: float, timeout: float = 60.0) -> int:
    """Click the slider's rail at ``fraction`` of its length; returns the frame chosen."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    rail = chrome.find_element(By.CSS_SELECTOR, ".slider-container .slider-rail-touch-rect")
    width = rail.size["width"]
    # Plotly runs the slider's step (an animation to the frame clicked) on a later
    # animation frame, after the slider already shows it: wait for that animation to end,
    # or a key pressed meanwhile is undone by it.
    chrome.execute_script(
        "var gd = document.getElementById('reconfig-viewer'); window.__animated = 0;"
        "gd.on('plotly_animated', function () { window.__animated += 1; });"
    )
    ActionChains(chrome).move_to_element_with_offset(
        rail, int((fraction - 0.5) * width), 0
    ).click().perform()
    deadline = time.monotonic() + timeout
    while not chrome.execute_script("return window.__animated > 0"):
        assert time.monotonic() < deadline, "the slider's click drew no frame"
        time.sleep(0.1)
    return active_frame(chrome)


def buttons(chrome) -> list:
    """The page's Play and Pause buttons."""
    from selenium.webdriver.common.by import By

    return chrome.find_elements(By.CSS_SELECTOR, ".updatemenu-button")


def press(chrome, key: str) -> None:
    """Press ``key`` (a Selenium ``Keys`` value) on the page."""
    from selenium.webdriver.common.action_chains import ActionChains

    ActionChains(chrome).send_keys(key).perform()
