"""Headless Chromium for the dashboard's tests and its documentation screenshots: Debian's
``chromium`` driven by selenium through Debian's ``chromium-driver`` (nothing downloads a
browser; the Makefile installs both packages when root).

``Browser`` loads a page and waits for its script to have drawn it (``window.roughgas.ready``),
reads the console, emulates a desktop (1280x800) or a phone (390 px wide) and saves the whole
page as a PNG.
"""
from __future__ import annotations

import base64
import shutil
from pathlib import Path
from typing import Any

from support.server import wait_for

#: where the tests save their screenshots (test artifacts)
SCREENSHOTS = Path(__file__).resolve().parents[2] / "build" / "ui-screenshots"
DESKTOP = (1280, 800)
PHONE = (390, 844)


def browser_paths() -> tuple[str, str] | str:
    """(chromium, chromedriver), or why they cannot be used."""
    driver = shutil.which("chromedriver")
    browser = next((p for p in ("/usr/lib/chromium/chromium", shutil.which("chromium"))
                    if p and Path(p).exists()), None)
    if not driver or not browser:
        return ("chromium and chromium-driver are not installed (make test installs Debian's "
                "packages when run as root; or apt-get install chromium chromium-driver)")
    return browser, driver


class Browser:
    """A headless Chromium session on one server: pages, their console, screenshots."""

    def __init__(self, base: str, chromium: str, chromedriver: str):
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        options = webdriver.ChromeOptions()
        options.binary_location = chromium
        for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                    "--hide-scrollbars", "--no-first-run", "--disable-extensions",
                    "--disable-background-networking", "--disable-component-update",
                    f"--window-size={DESKTOP[0]},{DESKTOP[1]}", "--lang=en-US"):
            options.add_argument(arg)
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        self.driver = webdriver.Chrome(service=Service(executable_path=chromedriver),
                                       options=options)
        self.driver.set_page_load_timeout(30)
        self.base = base

    def quit(self) -> None:
        self.driver.quit()

    def open(self, path: str, timeout: float = 30.0) -> None:
        """Load a page and wait until its script has drawn it (window.roughgas.ready)."""
        self.driver.get(self.base + path)
        self.wait_ready(timeout)

    def wait_ready(self, timeout: float = 30.0) -> None:
        wait_for(lambda: self.js("return !!(window.roughgas && window.roughgas.ready)"),
                 timeout, 0.05, f"{self.driver.current_url} to be drawn")

    def js(self, script: str, *args: Any) -> Any:
        return self.driver.execute_script(script, *args)

    def console(self) -> list[dict[str, Any]]:
        """The console entries since the last call, warnings and errors only."""
        return [e for e in self.driver.get_log("browser") if e["level"] in ("WARNING", "SEVERE")]

    def assert_clean(self, allowed_network: tuple[str, ...] = ()) -> None:
        """No JavaScript error or warning in the console, no failed request except those whose
        message contains one of ``allowed_network``, and no error banner on the page."""
        bad = [e for e in self.console()
               if not (e.get("source") == "network" and any(a in e["message"]
                                                              for a in allowed_network))]
        assert bad == [], bad
        banner = self.js("const b = document.getElementById('error'); "
                         "return b.hidden ? '' : b.textContent")
        assert banner == "", banner

    def _viewport(self, width: int, height: int, mobile: bool) -> None:
        self.driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
            "width": width, "height": height, "deviceScaleFactor": 1, "mobile": mobile})

    def desktop(self) -> None:
        self._viewport(*DESKTOP, mobile=False)

    def phone(self) -> None:
        self._viewport(*PHONE, mobile=True)

    def screenshot(self, path: Path, height: int | None = None) -> Path:
        """The whole page, or its top ``height`` CSS pixels, as a PNG at ``path``."""
        path.parent.mkdir(parents=True, exist_ok=True)
        options: dict[str, Any] = {"format": "png", "captureBeyondViewport": True}
        if height is not None:
            width = self.js("return document.documentElement.clientWidth")
            options["clip"] = {"x": 0, "y": 0, "width": width, "height": height, "scale": 1}
        shot = self.driver.execute_cdp_cmd("Page.captureScreenshot", options)
        path.write_bytes(base64.b64decode(shot["data"]))
        return path

    def overflow_x(self) -> int:
        """How many CSS pixels the page is wider than the viewport (0: no sideways scroll)."""
        return self.js("return document.documentElement.scrollWidth - window.innerWidth")
