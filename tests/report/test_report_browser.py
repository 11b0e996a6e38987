"""report.html in a real browser (Debian's chromium, headless, through Playwright; one launch for all checks):
no console errors, every image decoded, the paper route's six rows, a page that is not blank, and a phone
width without sideways scrolling."""

from io import BytesIO

import numpy as np
from PIL import Image

from samples import PAPER_ROUTE


def open_page(browser, path, width=1280, height=900):
    page = browser.new_page(viewport={"width": width, "height": height})
    problems = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type in ("error", "warning")
            else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: problems.append(f"request failed: {r.url}"))
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(path.resolve().as_uri(), wait_until="load")
    return page, problems, requests


def test_the_report_in_chromium(browser, paper_run):
    page, problems, requests = open_page(browser, paper_run / "report" / "report.html")
    try:
        images = page.eval_on_selector_all("img", "els => els.map(e => [e.complete, e.naturalWidth, e.naturalHeight])")
        assert len(images) == 3 and all(ok and w > 0 and h > 0 for ok, w, h in images), images
        rows = page.eval_on_selector_all("#route tbody tr", "rs => rs.map(r => r.cells[1].textContent.trim())")
        assert rows == PAPER_ROUTE
        shot = np.asarray(Image.open(BytesIO(page.screenshot(full_page=True))).convert("L"), dtype=float)
        assert shot.shape[0] > 2000 and shot.std() > 20, f"screenshot {shot.shape}, std {shot.std():.1f}"
        # nothing but the page itself was loaded (pictures are data: URIs)
        assert all(u.startswith(("file:", "data:")) for u in requests), requests
        assert problems == []
    finally:
        page.close()


def test_the_report_fits_a_phone(browser, paper_run):
    page, problems, _ = open_page(browser, paper_run / "report" / "report.html", width=390, height=844)
    try:
        widths = page.evaluate("() => [document.documentElement.scrollWidth, window.innerWidth]")
        assert widths[0] <= widths[1], f"the page scrolls sideways on a phone: {widths}"
        img_right = page.eval_on_selector_all("img", "els => els.map(e => e.getBoundingClientRect().right)")
        assert max(img_right) <= 390
        assert problems == []
    finally:
        page.close()
