"""Headless Chromium for the browser tests (Debian's chromium and chromedriver through selenium),
and the check that a page's video plays.

Where the browser is missing the tests skip, except as root: ``make test`` installs Debian's
chromium and chromium-driver when it runs as root (as CI does), so there a missing browser is a
failure, not a skip.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


def require_browser() -> None:
    """Skip (or, as root, fail) unless Chromium, ChromeDriver and selenium are all here."""
    missing = [name for name, ok in (("chromium", CHROMIUM), ("chromedriver", DRIVER)) if not ok]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append("selenium (pip install -e '.[dev]')")
    if not missing:
        return
    why = "missing for the browser test: " + ", ".join(missing) + " (make browser installs them as root)"
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        pytest.fail(why + "; running as root, make test should have installed them")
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
         "time: v.currentTime, paused: v.paused, error: v.error ? v.error.code : null, src: (v.currentSrc || '').slice(0, 80)};")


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
    driver.execute_script("arguments[0].muted = true; arguments[0].play();", video)
    start = driver.execute_script(STATE, video)["time"]
    played = start
    while time.time() < deadline and played <= start + 0.2:
        time.sleep(0.25)
        played = driver.execute_script(STATE, video)["time"]
    driver.execute_script("arguments[0].pause();", video)
    state = driver.execute_script(STATE, video)
    assert played > start + 0.2 and state["time"] > 0, f"the video does not play: {state} (from {start})"
    return state


def assert_report_video_plays(driver, report, suffix: str) -> dict:
    """Open Snakemake's self-contained ``report`` (HTML), take its result whose path ends with
    ``suffix`` (a video's player page), show it in a frame as the report's viewer does (an HTML
    result is shown in an iframe of its data URI) and check that the video in it plays."""
    from selenium.webdriver.common.by import By

    driver.get(Path(report).resolve().as_uri())
    deadline = time.time() + 60
    keys = None
    while time.time() < deadline and not keys:
        keys = driver.execute_script("return typeof results === 'undefined' ? null : Object.keys(results);")
        time.sleep(0.25)
    assert keys, "the report defines no results"
    match = [k for k in keys if k.endswith(suffix)]
    assert match, f"no result ending in {suffix} among {len(keys)}: {sorted(keys)[:20]}"
    driver.execute_script("var f = document.createElement('iframe'); f.id = 'player-frame'; f.style.width = '600px';"
                          "f.style.height = '500px'; f.src = results[arguments[0]].data_uri;"
                          "document.body.prepend(f);", match[0])
    driver.switch_to.frame(driver.find_element(By.ID, "player-frame"))
    try:
        video = None
        while time.time() < deadline and video is None:
            found = driver.find_elements(By.TAG_NAME, "video")
            video = found[0] if found else None
            time.sleep(0.25)
        assert video is not None, f"{match[0]}: the report's page shows no video"
        return assert_video_plays(driver, video)
    finally:
        driver.switch_to.default_content()
