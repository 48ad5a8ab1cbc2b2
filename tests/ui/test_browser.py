"""The web UI in a real headless Chromium (Debian's ``chromium`` + Playwright; no downloads).

Needs ``scripts/ci_ui.sh`` (``apt-get install chromium``, ``pip install playwright``); skipped
with the reason otherwise. Writes a screenshot to ``test-artifacts/ui.png`` (or
``$ARTMAP_TEST_ARTIFACTS/ui.png``).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import time
from pathlib import Path

import pytest

from artmap.io.map_yaml import load_map
from artmap.ui.occupancy import load_occupancy
from artmap.ui.server import ThreadedServer, create_app

from ._fixtures import ARTIFACTS_YAML, EXPECTED_GOALS, write_occupancy

CHROMIUM = os.environ.get("ARTMAP_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip
ARTIFACTS_DIR = Path(
    os.environ.get("ARTMAP_TEST_ARTIFACTS", Path(__file__).resolve().parents[2] / "test-artifacts")
)

sync_api = pytest.importorskip(
    "playwright.sync_api", reason="Playwright is not installed (scripts/ci_ui.sh)"
)
pytestmark = pytest.mark.skipif(
    not (os.path.exists(CHROMIUM) or shutil.which("chromium")),
    reason=f"no Chromium at {CHROMIUM} (apt-get install chromium; scripts/ci_ui.sh)",
)


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory):
    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_api.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(profile), executable_path=CHROMIUM, args=ARGS, headless=True,
            viewport={"width": 1280, "height": 760},
        )  # fmt: skip
        yield ctx
        ctx.close()


@pytest.fixture
def serve():
    servers: list[ThreadedServer] = []

    def start(editor, **kw) -> str:
        s = ThreadedServer(create_app(editor, **kw)).start()
        servers.append(s)
        return s.url

    yield start
    for s in servers:
        s.stop()


def _open(browser, url: str):
    page = browser.new_page()
    page.on("console", lambda m: print("console:", m.type, m.text))
    page.goto(url + "/")
    page.wait_for_function("window.artmap && window.artmap.ready && window.artmap.state")
    return page


def _click_artifact(page, x: float, y: float, button: str = "left") -> None:
    px, py = page.evaluate(f"artmap.worldToScreen({x}, {y})")
    page.mouse.click(px, py, button=button)


def _wait(pred, what: str, timeout: float = 5.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


def test_delete_save_relabel_goto_in_the_browser(browser, serve, make_editor, files) -> None:
    editor = make_editor(autosave=False)
    url = serve(editor, occupancy=load_occupancy(files["map"]))
    page = _open(browser, url)
    assert page.locator("#list li").count() == 3
    page.fill("#operator", "ann")
    page.dispatch_event("#operator", "change")

    # click the chair on the map -> details; Delete; Save
    _click_artifact(page, 2.0, 1.0)
    assert "#1 chair" in page.inner_text("#d-title")
    assert "12" in page.inner_text("#d-table")
    page.fill("#reason", "not a chair")
    page.click("#delete")
    page.wait_for_selector("#list li[data-id='1']", state="detached")
    assert page.inner_text("#save-state") == "unsaved changes"
    assert files["artifacts"].read_text() == ARTIFACTS_YAML  # not yet: autosave is off
    page.click("#save")
    page.wait_for_function("!artmap.state.dirty")
    m = load_map(files["artifacts"])
    assert [a.id for a in m.artifacts] == [2, 3]
    stone = next(t for t in m.tombstones if t.id == 1)
    assert (stone.deleted_by, stone.reason) == ("ann", "not a chair")
    assert page.locator("#tombstones li[data-id='1']").count() == 1

    # relabel the plant (picked from the list) to a new class, then Save
    page.click("#list li[data-id='2']")
    page.fill("#relabel-new", "vase")
    page.click("#relabel")
    page.wait_for_function("artmap.state.artifacts.some(a => a.id === 2 && a.class === 'vase')")
    page.click("#save")
    page.wait_for_function("!artmap.state.dirty")
    assert load_map(files["artifacts"]).get(2).class_name == "vase"

    # Go To: the person via the button, the vase via the right-click menu (as in Rviz)
    _click_artifact(page, 1.0, 4.0)
    page.click("#goto")
    page.wait_for_selector("#banner:has-text('goal for #3 sent')")
    _click_artifact(page, 4.0, 3.0, button="right")
    page.click("#menu div:text-is('Go To')")
    page.wait_for_function("artmap.state.goals.length === 2")
    goals = [json.loads(s) for s in files["goals"].read_text().splitlines()]
    assert [g["artifact_id"] for g in goals] == [3, 2]
    for g in goals:
        assert (g["x"], g["y"], g["yaw"]) == pytest.approx(EXPECTED_GOALS[g["artifact_id"]])
        assert g["requested_by"] == "ann"
    assert goals[0]["yaw"] == pytest.approx(math.pi)
    assert page.locator("#goals li").count() == 2

    # filter by class, then the screenshot
    page.select_option("#class-filter", "person")
    assert page.locator("#list li").count() == 1
    page.select_option("#class-filter", "")
    _click_artifact(page, 1.0, 4.0)
    ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS_DIR / "ui.png"))
    page.close()


def test_stale_tab_and_bad_input_errors_show_on_the_page(
    browser, serve, make_editor, files, tmp_path
) -> None:
    editor = make_editor()
    url = serve(editor)  # no occupancy map: the metric grid
    a = _open(browser, url)
    b = _open(browser, url)
    b.route("**/api/state", lambda route: route.abort())  # tab B stops seeing updates
    # a poll already in flight when the route was set could still bring B the new map; B polls
    # every 2 s and a poll takes milliseconds, so once one has failed, B keeps the old state
    b.wait_for_event("requestfailed", lambda r: "/api/state" in r.url, timeout=30_000)
    _click_artifact(a, 2.0, 1.0)
    a.click("#delete")
    _wait(lambda: load_map(files["artifacts"]).get(1) is None, "the delete on disk")
    saved = files["artifacts"].read_text()

    _click_artifact(b, 4.0, 3.0)  # B still shows the old map: its Delete must not win
    b.click("#delete")
    # the activity log, not the banner: after a conflict the page reloads the state, and
    # here that reload fails (the route), so its message replaces the banner at once
    b.wait_for_selector("#activity li:has-text('changed elsewhere')")
    _click_artifact(b, 2.0, 1.0)  # and Go To on the artifact A deleted: unknown now
    b.click("#goto")
    b.wait_for_selector("#banner:has-text('artifact 1 is deleted')")
    assert "artifact 1 is deleted" in b.inner_text("#activity")
    assert files["artifacts"].read_text() == saved
    assert not files["goals"].exists()
    a.close()
    b.close()

    # an artifacts file of an unknown version, and an occupancy map whose image is missing
    files["artifacts"].write_text(ARTIFACTS_YAML.replace("artmap_map: 1", "artmap_map: 99"))
    bad_map = write_occupancy(tmp_path, image="missing.pgm", write_image=False)
    try:
        load_occupancy(bad_map)
    except Exception as exc:
        occupancy_error = str(exc)
    url = serve(make_editor(), occupancy_error=occupancy_error)
    c = _open(browser, url)
    c.wait_for_selector("#banner:has-text('unsupported schema version 99')")
    assert "missing.pgm" in c.inner_text("#activity")
    assert c.locator("#list li").count() == 0 and c.is_disabled("#goto")
    c.close()
    assert "artmap_map: 99" in files["artifacts"].read_text()
