"""A replay page in headless Chromium (Debian's ``chromium``, driven by Playwright's Python
API, the ``test`` extra), offline: every request that is not for a ``file://`` address is
aborted. WebGL renders through SwiftShader, so no GPU or display is needed.

:func:`open_page` yields a Playwright page with the replay loaded and ready, and the list
of console errors seen; :func:`screenshot` writes a PNG of a replay at a time
(``flapmav replay --screenshot``)."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

#: Where Debian's chromium is, and the flags that make it render WebGL headless on the CPU.
CHROMIUM = "/usr/bin/chromium"
FLAGS = ("--headless=new", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader")
VIEWPORT = {"width": 1200, "height": 720}
READY_TIMEOUT_MS = 30_000


def missing() -> str | None:
    """Why a replay cannot be opened here (no chromium, no Playwright), or None."""
    if not Path(CHROMIUM).exists() and shutil.which("chromium") is None:
        return "Debian's chromium is not installed (apt-get install chromium; make build-all does it as root)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright is not installed (pip install playwright: the test extra)"
    return None


@contextmanager
def open_page(path: str | Path, viewport: dict[str, int] | None = None) -> Iterator[tuple[Any, list[str]]]:
    """The replay at ``path`` opened from ``file://`` with the network blocked, once it says it
    is ready (``window.replayReady``): (the Playwright page, the console errors so far and to come)."""
    reason = missing()
    if reason:
        raise RuntimeError(reason)
    from playwright.sync_api import sync_playwright

    executable = CHROMIUM if Path(CHROMIUM).exists() else shutil.which("chromium")
    errors: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=executable, args=list(FLAGS))
        try:
            size = viewport or VIEWPORT
            page = browser.new_page(viewport={"width": size["width"], "height": size["height"]})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.route(
                "**/*", lambda route: route.continue_() if route.request.url.startswith("file://") else route.abort()
            )
            page.goto(Path(path).resolve().as_uri())
            page.wait_for_function("window.replayReady === true", timeout=READY_TIMEOUT_MS)
            yield page, errors
        finally:
            browser.close()


def screenshot(path: str | Path, png: str | Path, time_s: float | None = None, follow: bool = False) -> Path:
    """A PNG of the replay at ``path``, at ``time_s`` (default: the middle of the clock), from
    the overview or following the first run."""
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    with open_page(path) as (page, errors):
        if follow:
            page.click("#follow")
        t = page.evaluate("window.replay.data.end_s / 2") if time_s is None else time_s
        page.evaluate(f"window.replay.setTime({float(t)!r})")
        page.screenshot(path=str(png))
        if errors:
            raise RuntimeError(f"the page logged errors: {'; '.join(errors)}")
    return png
