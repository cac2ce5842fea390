"""Headless Chromium for the browser tests (Debian's chromium and chromedriver through selenium),
and the check that a page's video plays.

Where the browser is missing the tests skip, except as root: ``make test`` installs Debian's
chromium and chromium-driver when it runs as root (as CI does), so there a missing browser is a
failure, not a skip.
"""

from __future__ import annotations

import math
import os
import shutil
import time
from pathlib import Path

import pytest

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


def browser_missing() -> str | None:
    """Why the browser checks cannot run here (None when they can); as root, a failure: make test
    installs Chromium there, so CI always runs them."""
    missing = [name for name, ok in (("chromium", CHROMIUM), ("chromedriver", DRIVER)) if not ok]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium (pip install -e '.[dev]')")
    if not missing:
        return None
    why = "missing for the browser test: " + ", ".join(missing) + " (make browser installs them as root)"
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        pytest.fail(why + "; running as root, make test should have installed them")
    return why


def require_browser() -> None:
    """Skip (or, as root, fail) unless Chromium, ChromeDriver and selenium are all here."""
    why = browser_missing()
    if why:
        pytest.skip(why)


def browser():
    """A headless Chromium driven by selenium (autoplay allowed, no network chatter)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--autoplay-policy=no-user-gesture-required", "--window-size=1400,1500"):
        opts.add_argument(flag)
    return webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)


STATE = ("var v = arguments[0]; return {ready: v.readyState, width: v.videoWidth, height: v.videoHeight, "
         "time: v.currentTime, duration: v.duration, paused: v.paused, error: v.error ? v.error.code : null, src: (v.currentSrc || '').slice(0, 80)};")


def assert_video_plays(driver, video, timeout: float = 30.0) -> dict:
    """``video`` (a <video> element) decodes (readyState >= 2, a frame of non-zero width, no error)
    and plays (currentTime advances after play()); left paused on a frame after the first.
    Returns its final state."""
    deadline = time.time() + timeout
    state = driver.execute_script(STATE, video)
    while time.time() < deadline and not (state["ready"] >= 2 and state["width"] > 0) and state["error"] is None:
        time.sleep(0.25)
        state = driver.execute_script(STATE, video)
    assert state["error"] is None and state["ready"] >= 2 and state["width"] > 0, f"the video does not decode: {state}"
    duration = state["duration"]
    assert duration is not None and math.isfinite(duration) and duration > 0, f"the video has no duration: {state}"
    driver.execute_script("arguments[0].muted = true; arguments[0].loop = false; arguments[0].currentTime = 0;"
                          "arguments[0].play();", video)
    # a short path is a fraction of a second long: a quarter of it (at most 0.2 s) played is playing;
    # decoding had its own time, playing gets its own
    step = min(0.2, 0.25 * duration)
    play_deadline = time.time() + timeout
    played = 0.0
    while time.time() < play_deadline and played <= step:
        time.sleep(0.05)
        now = driver.execute_script(STATE, video)
        assert now["error"] is None, f"the video failed while playing: {now}"
        played = now["time"]
    driver.execute_script("arguments[0].pause();", video)
    state = driver.execute_script(STATE, video)
    assert state["error"] is None, f"the video failed while playing: {state}"
    assert played > step and state["time"] > 0, f"the video does not play: {state} (needs {step:.3f} s)"
    return state


def assert_report_video_plays(driver, report, category: str, subcategory: str, row: str,
                               toggles: tuple[str, ...] = (), screenshot: str | Path | None = None) -> dict:
    """Open Snakemake's self-contained ``report`` (HTML) and go where a reader goes: the
    ``category`` (a scene), its ``subcategory``, the label ``toggles`` (e.g. the ``rgb`` video), the
    eye of the result in ``row`` (its label, or the end of its path); the report shows the result (a video's page) in a frame; check
    that the video there plays, and optionally save a ``screenshot``. Returns the video's state."""
    from selenium.webdriver.common.by import By

    driver.get(Path(report).resolve().as_uri())
    deadline = time.time() + 60

    def find(how, what, within=None):
        while time.time() < deadline:
            found = (within or driver).find_elements(how, what)
            if found:
                return found
            time.sleep(0.25)
        raise AssertionError(f"{report}: nothing matches {what!r}")

    find(By.LINK_TEXT, category)[0].click()
    find(By.LINK_TEXT, subcategory)[0].click()
    for label in toggles:
        find(By.XPATH, f"//label[normalize-space()='{label}']")[0].click()
    rows = [r for r in find(By.CSS_SELECTOR, "table tbody tr") if r.text.strip() == row  # a label's value
            or r.text.strip().endswith("/" + row)]  # or, where the results have no labels, a file's path
    assert rows, f"{report}: no result row {row!r} in {category} / {subcategory}"
    find(By.CSS_SELECTOR, "a[iconname=eye]", rows[0])[0].click()
    frame = find(By.TAG_NAME, "iframe")[0]
    assert frame.get_attribute("src").startswith("data:text/html"), frame.get_attribute("src")[:80]
    driver.switch_to.frame(frame)
    try:
        state = assert_video_plays(driver, find(By.TAG_NAME, "video")[0])
    finally:
        driver.switch_to.default_content()
    if screenshot:
        driver.save_screenshot(str(screenshot))
    return state
