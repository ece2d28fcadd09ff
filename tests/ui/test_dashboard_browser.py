"""The dashboard in a real browser: headless Chromium (Debian's package) driven by Playwright,
against ``printprep serve`` on loopback. A mesh is uploaded by dropping it on the page; the
list shows it reach ``succeeded`` without a reload; the job page's viewer draws (its canvas is
not blank and shows the overlay colours) and its tables agree with the report JSON.

Needs /usr/bin/chromium and ui/dist (``make ui``): skipped without them, failed under CI=true
(``.ci/run`` installs chromium and builds the UI). ``PRINTPREP_UI_SCREENSHOTS=dir`` keeps the
two screenshots there (the README's are made so).
"""

from __future__ import annotations

import base64
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from app.core.settings import Settings
from tests.meshes import cracked_cube_stl
from tests.service.conftest import FAST, IN_CI, Proc, free_port, wait_until

REPO = Path(__file__).resolve().parents[2]
UI_DIST = REPO / "ui" / "dist"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# As the machine notes advise for headless runs here: no background traffic, WebGL on SwiftShader.
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


def _missing(what: str) -> None:
    if IN_CI:
        pytest.fail(f"{what} (CI=true: the browser test must run; .ci/run installs chromium and runs make ui)")
    pytest.skip(what)


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    if not Path(CHROMIUM).is_file():
        _missing(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    if not (UI_DIST / "index.html").is_file():
        _missing("ui/dist is not built (make ui)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    tmp = tmp_path_factory.mktemp("ui")
    settings = Settings(data_dir=tmp / "data", port=free_port(), ui_dir=UI_DIST, **FAST)  # type: ignore[arg-type]
    url = f"http://127.0.0.1:{settings.port}"
    proc = Proc(["serve", "--port", str(settings.port), "--data-dir", str(settings.data_dir), "--workers", "1"],
                settings, tmp / "serve.log")

    def ready() -> bool:
        try:
            return httpx.get(f"{url}/readyz", timeout=2).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        wait_until(ready, 120, "printprep serve", proc)
        yield url
    finally:
        proc.stop()


# Pixels of a screenshot (a PNG as base64), counted in the page itself: how many differ from the
# top-left corner (the background), and how many are saturated (only the overlay kinds are).
_PIXELS = """async (b64) => {
  const img = new Image();
  img.src = 'data:image/png;base64,' + b64;
  await img.decode();
  const c = Object.assign(document.createElement('canvas'), { width: img.width, height: img.height });
  const ctx = c.getContext('2d');
  ctx.drawImage(img, 0, 0);
  const d = ctx.getImageData(0, 0, c.width, c.height).data;
  const [r0, g0, b0] = [d[0], d[1], d[2]];
  let drawn = 0, saturated = 0;
  const colours = new Set();
  for (let i = 0; i < d.length; i += 4) {
    const [r, g, b] = [d[i], d[i + 1], d[i + 2]];
    if (Math.abs(r - r0) + Math.abs(g - g0) + Math.abs(b - b0) > 30) drawn++;
    if (Math.max(r, g, b) - Math.min(r, g, b) > 80) saturated++;
    colours.add((r >> 3) << 10 | (g >> 3) << 5 | (b >> 3));
  }
  return { width: c.width, height: c.height, drawn, saturated, colours: colours.size };
}"""


def _keep(name: str, data: bytes) -> None:
    where = os.environ.get("PRINTPREP_UI_SCREENSHOTS")
    if where:
        Path(where).mkdir(parents=True, exist_ok=True)
        (Path(where) / name).write_bytes(data)


def test_upload_by_drop_follow_it_live_and_view_the_repair(browser, served):
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    navigations: list[str] = []
    page.goto(f"{served}/ui/")
    page.wait_for_selector("#jobs")
    page.on("framenavigated", lambda f: navigations.append(f.url) if f == page.main_frame else None)

    data = cracked_cube_stl()
    drop = page.evaluate_handle("""(bytes) => {
      const dt = new DataTransfer();
      dt.items.add(new File([new Uint8Array(bytes)], 'cracked_cube.stl', { type: 'model/stl' }));
      return dt;
    }""", list(data))
    page.dispatch_event("#dropzone", "drop", {"dataTransfer": drop})

    row = page.wait_for_selector("tr.job", timeout=30_000)
    job_id = row.get_attribute("data-job-id")
    page.wait_for_selector(f'tr.job[data-job-id="{job_id}"][data-status="succeeded"]', timeout=120_000)
    assert not [u for u in navigations if "#/jobs/" in u], "the list reloaded or navigated"
    page.wait_for_selector(f'tr.job[data-job-id="{job_id}"] img.thumb[src^="blob:"]', timeout=30_000)
    assert page.inner_text('#totals [data-status="succeeded"] .count') == "1"
    _keep("list.png", page.screenshot())

    page.click(f'tr.job[data-job-id="{job_id}"] td.file a')
    page.wait_for_selector('#viewer[data-state="ready"]', timeout=60_000)
    page.wait_for_function("Number(document.querySelector('#viewer').dataset.rendered) > 1")
    canvas = page.locator("#viewer-canvas").screenshot()
    stats = page.evaluate(_PIXELS, base64.b64encode(canvas).decode())
    total = stats["width"] * stats["height"]
    assert stats["drawn"] > 0.05 * total, stats  # the model covers a good part of the canvas
    assert stats["colours"] > 50, stats  # shaded, not flat
    assert stats["saturated"] > 100, stats  # the added faces in their kind's colour

    report = httpx.get(f"{served}/v1/jobs/{job_id}/report").json()
    page.wait_for_selector("#table-matches")
    matches = page.locator("#table-matches tbody tr:not(.empty)")
    assert matches.count() == len(report["matches"])
    accepted = page.locator('#table-matches tbody tr[data-accepted="true"]').count()
    assert accepted == sum(m["accepted"] for m in report["matches"]) > 0
    assert page.locator("#table-holes tbody tr:not(.empty)").count() == len(report["holes"])
    assert page.locator("#table-removed tbody tr:not(.empty)").count() == len(report["removed"])
    watertight = page.inner_text('#table-verification tr[data-key="watertight"] td:last-child')
    assert watertight == ("yes" if report["verification"]["watertight"] else "no")
    legend = {li.get_attribute("data-kind"): int(li.get_attribute("data-faces"))
              for li in page.query_selector_all("#legend li")}
    assert legend.get("stitch", 0) == sum(m["triangles_added"] for m in report["matches"])
    assert legend.get("hole", 0) == sum(h["triangles_added"] for h in report["holes"])
    _keep("job.png", page.screenshot(full_page=False))
    assert not errors, errors
    page.close()


@pytest.fixture(scope="module")
def served_with_key(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """``printprep api`` alone (no worker: jobs stay queued) with an API key required."""
    tmp = tmp_path_factory.mktemp("ui-key")
    settings = Settings(data_dir=tmp / "data", port=free_port(), ui_dir=UI_DIST, api_keys=["k-ui-test"],
                        **FAST)  # type: ignore[arg-type]
    url = f"http://127.0.0.1:{settings.port}"
    proc = Proc(["api", "--port", str(settings.port), "--data-dir", str(settings.data_dir)], settings,
                tmp / "api.log")

    def up() -> bool:
        try:
            return httpx.get(f"{url}/healthz", timeout=2).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        wait_until(up, 60, "printprep api", proc)
        yield url
    finally:
        proc.stop()


def test_an_api_key_is_asked_for_once_and_sent_on_every_request(browser, served_with_key):
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"{served_with_key}/ui/")
    page.wait_for_selector("#key-dialog[open]")  # the list answered 401
    page.fill("#key-input", "k-ui-test")
    page.click('#key-dialog button[value="save"]')
    page.wait_for_selector("#jobs tr.empty")
    assert page.evaluate("sessionStorage.getItem('printprep.apiKey')") == "k-ui-test"

    drop = page.evaluate_handle("""(bytes) => {
      const dt = new DataTransfer();
      dt.items.add(new File([new Uint8Array(bytes)], 'cube.stl', { type: 'model/stl' }));
      return dt;
    }""", list(cracked_cube_stl()))
    page.dispatch_event("#dropzone", "drop", {"dataTransfer": drop})
    row = page.wait_for_selector('tr.job[data-status="queued"]', timeout=30_000)
    job_id = row.get_attribute("data-job-id")
    headers = {"X-API-Key": "k-ui-test"}
    assert httpx.get(f"{served_with_key}/v1/jobs/{job_id}", headers=headers).json()["upload"]["filename"] == "cube.stl"

    page.reload()  # the key is kept for the tab: no dialog, the job is listed
    page.wait_for_selector(f'tr.job[data-job-id="{job_id}"]')
    assert not page.is_visible("#key-dialog")
    page.click(f'tr.job[data-job-id="{job_id}"] td.file a')
    page.wait_for_selector('.job-status .badge[data-status="queued"]')
    page.wait_for_timeout(1500)  # the events stream is open by now: a 401 on it would bring the dialog back
    assert not page.is_visible("#key-dialog") and not page.query_selector(".error")
    assert not errors, errors
    page.close()
