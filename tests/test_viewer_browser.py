"""The mission viewer in a real headless browser: Debian's chromium driven by selenium.

A short mission writes its page (``skytwin mission --html``); chromium opens it from a
``file://`` address (offline: the page holds plotly.js). The page loads with no console
error, moving the slider (a click on its rail, and ``Plotly.animate``) moves the drawn
UAV to that slot's position, and a screenshot of the 3-D scene is not blank.

Skips, saying what is missing, without chromium, chromedriver or selenium: ``.ci/run``
installs the browser (``apt-get install chromium chromium-driver``), ``pip install -e
'.[test]'`` selenium.
"""

import importlib.util
import io
import json
import os
import shutil

import pytest
from typer.testing import CliRunner

from skytwin.jobs.cli import app

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
DIV = "skytwin-mission"  # skytwin.viewer.DIV_ID (a test of the page as a browser reads it)
LOAD_TIMEOUT_S = 120  # a 5 MB page with WebGL in software, on a busy 2-core machine: ~20 s


def _missing() -> str | None:
    if importlib.util.find_spec("selenium") is None:
        return "selenium is not installed (pip install -e '.[test]')"
    for name, path in (("chromium", CHROMIUM), ("chromedriver", CHROMEDRIVER)):
        if not os.access(path, os.X_OK):
            return f"{name} not found at {path} (apt-get install chromium chromium-driver)"
    return None


pytestmark = pytest.mark.skipif(_missing() is not None, reason=f"no browser: {_missing()}")


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """A 24-slot mission on city 3 (2 of 3 GUs served) with its page and replay."""
    from skytwin.replay import load_replay

    out = tmp_path_factory.mktemp("browser") / "run"
    args = ["mission", "--method", "scripted-ego-safe", "--seed", "3", "--out", str(out),
            "--html", "--set", "slot.max_slots=24", "--set", "mission.n_users=3"]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    metrics = json.loads((out / "metrics.json").read_text())["metrics"]
    return out / "mission.html", load_replay(out / "replay.npz"), metrics


@pytest.fixture(scope="module")
def browser(page):
    """Headless chromium on the page, once its frames are in (console log kept)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.support.ui import WebDriverWait

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
                "--window-size=1280,900", "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader"):  # fmt: skip
        options.add_argument(arg)  # no sandbox: CI runs as root; WebGL in software
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(LOAD_TIMEOUT_S)
    driver.set_script_timeout(60)
    try:
        driver.get(page[0].resolve().as_uri())
        ready = f"return document.getElementById('{DIV}').dataset.framesReady === 'true';"
        WebDriverWait(driver, LOAD_TIMEOUT_S).until(lambda d: d.execute_script(ready))
        driver.console = []  # every entry read so far (get_log drains the browser's)
        yield driver
    finally:
        driver.quit()


DRAWN = f"""
const gd = document.getElementById('{DIV}');
const uav = gd.data.findIndex(t => t.name === 'UAV');
return {{x: Array.from(gd.data[uav].x), y: Array.from(gd.data[uav].y),
        z: Array.from(gd.data[uav].z), active: gd._fullLayout.sliders[0].active,
        title: gd._fullLayout.title.text}};
"""
"""The UAV position(s) the page draws now, the slider's step and the title."""

ANIMATE = f"""
const done = arguments[arguments.length - 1];
Plotly.animate('{DIV}', [arguments[0]], {{mode: 'immediate', frame: {{duration: 0,
    redraw: true}}, transition: {{duration: 0}}}}).then(() => done('ok'), e => done(String(e)));
"""


def _severe(driver) -> list[dict]:
    driver.console += driver.get_log("browser")
    return [e for e in driver.console if e["level"] == "SEVERE"]


def _drawn_at(driver, replay, slot: int) -> bool:
    drawn = driver.execute_script(DRAWN)
    want = replay.trail_m[0, slot]
    at = [drawn[a][0] for a in "xyz"]
    return all(abs(a - b) < 1e-6 for a, b in zip(at, want, strict=True)) and (
        f"slot {slot} of {replay.n_slots}" in drawn["title"]
    )


def test_the_page_loads_without_console_errors(browser):
    assert browser.execute_script("return typeof Plotly;") == "object"
    assert browser.execute_script(DRAWN)["active"] == 0
    assert _severe(browser) == []


def test_the_slider_changes_the_drawn_slot(browser, page):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    _, replay, metrics = page
    assert replay.n_slots == metrics["slots"] == 24
    assert browser.execute_async_script(ANIMATE, "0") == "ok"
    assert _drawn_at(browser, replay, 0)
    rail = browser.find_element(By.CSS_SELECTOR, f"#{DIV} .slider-rail-rect")
    end = rail.size["width"] // 2 - 2  # the rail's right end, from its middle
    ActionChains(browser).move_to_element_with_offset(rail, end, 0).click().perform()
    WebDriverWait(browser, 30).until(lambda d: _drawn_at(d, replay, replay.n_slots))
    assert browser.execute_script(DRAWN)["active"] == replay.n_slots
    assert browser.execute_async_script(ANIMATE, "10") == "ok"
    assert _drawn_at(browser, replay, 10)  # (the knob's own redraw after a scripted
    # animate races the transition under load: the click above is the slider's test)
    assert replay.trail_m[0, 10].tolist() != replay.trail_m[0, replay.n_slots].tolist()
    assert _severe(browser) == []


def test_a_screenshot_is_not_blank(browser, page, tmp_path):
    from PIL import Image

    box = browser.execute_script(
        f"const r = document.querySelector('#{DIV} .gl-container canvas')"
        ".getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom, devicePixelRatio];"
    )
    shot = Image.open(io.BytesIO(browser.get_screenshot_as_png())).convert("RGB")
    shot.save(tmp_path / "viewer.png")
    scale = box[4]
    scene = shot.crop(tuple(int(v * scale) for v in box[:4]))
    colours = scene.getcolors(maxcolors=1 << 20)
    assert scene.size[0] > 300 and scene.size[1] > 300, scene.size
    assert len(colours) > 50, len(colours)  # buildings, path, GUs, grid: not one fill
    assert max(n for n, _ in colours) < 0.9 * scene.size[0] * scene.size[1]
    assert _severe(browser) == []
