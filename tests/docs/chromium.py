"""Headless Chromium over the DevTools protocol: load a page, collect its errors, screenshot it.

Debian's ``chromium`` (``make test-deps`` installs it) is started with its own profile and a
DevTools port it picks; the protocol is spoken over the WebSocket client of the
requirements (``websockets``). A page's errors are what the console would show in red: an
uncaught exception, a ``console.error`` call, and a failed load of one of its resources.
"""

from __future__ import annotations

import base64
import json
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional

from websockets.sync.client import connect

__all__ = ["Chromium", "PageLoad", "chromium_executable"]


def chromium_executable() -> Optional[str]:
    """The Chromium binary on the PATH, if any."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


@dataclass
class PageLoad:
    """What loading one page gave: its title, the console errors, how many images."""

    url: str
    title: str = ""
    errors: List[str] = field(default_factory=list)
    images: int = 0
    broken_images: List[str] = field(default_factory=list)


class Chromium:
    """One headless Chromium process; use as a context manager (it is killed on exit)."""

    def __init__(self, profile: Path, width: int = 1280, height: int = 900) -> None:
        binary = chromium_executable()
        if binary is None:
            raise RuntimeError(
                "chromium is not installed: `make test-deps` installs Debian's "
                "chromium package (as root), or apt-get install chromium"
            )
        self.width, self.height = width, height
        profile.mkdir(parents=True, exist_ok=True)
        # --no-sandbox: the suite's tests run as root in CI, where Chromium's sandbox refuses.
        self._process = subprocess.Popen(
            [
                binary,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-dev-shm-usage",
                "--hide-scrollbars",
                f"--user-data-dir={profile}",
                "--remote-debugging-port=0",
                "--remote-allow-origins=*",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 60.0
        while not port_file.is_file() or len(port_file.read_text().splitlines()) < 2:
            if self._process.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise RuntimeError(f"chromium did not open its DevTools port ({port_file})")
            time.sleep(0.1)
        self._port = int(port_file.read_text().splitlines()[0])
        self._next_id = 0

    def __enter__(self) -> "Chromium":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        if self._process.poll() is None:
            self._process.kill()
        self._process.wait(timeout=30)

    def _page_socket(self) -> str:
        from urllib.request import urlopen

        with urlopen(f"http://127.0.0.1:{self._port}/json/list", timeout=10) as reply:
            targets = json.load(reply)
        return next(t["webSocketDebuggerUrl"] for t in targets if t.get("type") == "page")

    def load(
        self, url: str, screenshot: Path, settle_s: float = 1.0, timeout_s: float = 60.0, scroll_to: str = ""
    ) -> PageLoad:
        """Load ``url``, wait for its load event and ``settle_s`` more, write a PNG of it.

        ``scroll_to``: a CSS selector whose first element is scrolled to the top of the
        view, below the site's header, first.
        """
        result = PageLoad(url)
        with connect(self._page_socket(), max_size=64 * 2**20, open_timeout=10) as ws:
            pending: Dict[int, Any] = {}

            def send(method: str, **params: Any) -> int:
                self._next_id += 1
                ws.send(json.dumps({"id": self._next_id, "method": method, "params": params}))
                pending[self._next_id] = None
                return self._next_id

            def handle(message: Dict[str, Any]) -> Optional[str]:
                method, params = message.get("method"), message.get("params", {})
                if method == "Runtime.exceptionThrown":
                    details = params["exceptionDetails"]
                    text = details.get("exception", {}).get("description") or details.get("text")
                    result.errors.append(f"exception: {text}")
                elif method == "Runtime.consoleAPICalled" and params.get("type") == "error":
                    args = " ".join(
                        str(a.get("value", a.get("description", ""))) for a in params.get("args", [])
                    )
                    result.errors.append(f"console.error: {args}")
                elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
                    entry = params["entry"]
                    result.errors.append(
                        f"{entry.get('source')}: {entry.get('text')} {entry.get('url', '')}".strip()
                    )
                elif method == "Network.loadingFailed" and not params.get("canceled"):
                    result.errors.append(f"load failed: {params.get('errorText')}")
                return method

            def wait_for(predicate, deadline: float) -> Dict[str, Any]:
                while True:
                    remaining = deadline - time.monotonic()
                    if remaining <= 0:
                        raise TimeoutError(f"{url}: no answer from chromium in time")
                    message = json.loads(ws.recv(timeout=remaining))
                    handle(message)
                    if predicate(message):
                        return message

            deadline = time.monotonic() + timeout_s
            for method in ("Runtime.enable", "Log.enable", "Network.enable", "Page.enable"):
                done = send(method)
                wait_for(lambda m, i=done: m.get("id") == i, deadline)
            send(
                "Emulation.setDeviceMetricsOverride",
                width=self.width,
                height=self.height,
                deviceScaleFactor=1,
                mobile=False,
            )
            send("Page.navigate", url=url)
            wait_for(lambda m: m.get("method") == "Page.loadEventFired", deadline)
            settle = time.monotonic() + settle_s
            try:
                wait_for(lambda m: False, settle)
            except TimeoutError:
                pass
            query = send(
                "Runtime.evaluate",
                returnByValue=True,
                expression=(
                    "JSON.stringify({title: document.title, images: document.images.length, "
                    "broken: Array.from(document.images).filter(i => !(i.complete && "
                    "i.naturalWidth > 0)).map(i => i.src)})"
                ),
            )
            answer = wait_for(lambda m: m.get("id") == query, deadline)
            page = json.loads(answer["result"]["result"]["value"])
            result.title, result.images = page["title"], page["images"]
            result.broken_images = page["broken"]
            if scroll_to:
                scroll = send(
                    "Runtime.evaluate",
                    expression=(
                        f"window.scrollTo(0, document.querySelector({json.dumps(scroll_to)})"
                        ".getBoundingClientRect().top + window.scrollY - 64)"
                    ),
                )
                wait_for(lambda m: m.get("id") == scroll, deadline)
                time.sleep(0.3)
            shot = send("Page.captureScreenshot", format="png")
            answer = wait_for(lambda m: m.get("id") == shot, deadline)
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            screenshot.write_bytes(base64.b64decode(answer["result"]["data"]))
        return result
