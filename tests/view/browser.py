"""Headless Chromium driven over the DevTools protocol, loopback only: open a page, take screenshots."""

from __future__ import annotations

import base64
import io
import json
import shutil
import subprocess
import tempfile
import threading
import time
import urllib.request

import numpy as np

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
FLAGS = ("--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0", "--no-first-run",
         "--window-size=800,600", "--hide-scrollbars")


def chromium() -> str | None:
    return next((path for name in CHROMIUM_NAMES if (path := shutil.which(name))), None)


class Browser:
    """One headless Chromium with one page; ``screenshot()`` returns RGB [H, W, 3] uint8."""

    def __init__(self, executable: str, timeout_s: float = 30.0):
        from websockets.sync.client import connect

        # Chromium's helper processes can still write into the profile while it is removed (seen under load)
        self._profile = tempfile.TemporaryDirectory(ignore_cleanup_errors=True)
        self._proc = subprocess.Popen([executable, *FLAGS, f"--user-data-dir={self._profile.name}", "about:blank"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        port = self._devtools_port(timeout_s)
        deadline = time.monotonic() + timeout_s
        while True:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as r:
                pages = [t for t in json.load(r) if t["type"] == "page"]
            if pages or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        self._ws = connect(pages[0]["webSocketDebuggerUrl"], max_size=None, open_timeout=timeout_s)
        self._id = 0
        # without an enabled, front page some Chromium builds refuse screenshots ("Not attached to an
        # active page")
        self.call("Page.enable")
        self.call("Page.bringToFront")

    def _devtools_port(self, timeout_s: float) -> int:
        deadline = time.monotonic() + timeout_s
        for line in self._proc.stderr:  # Chromium prints where DevTools listens, then keeps logging
            if "DevTools listening on ws://" in line:
                threading.Thread(target=self._proc.stderr.read, daemon=True).start()  # drain: a full pipe blocks it
                return int(line.split("ws://127.0.0.1:")[1].split("/")[0])
            if time.monotonic() > deadline:
                break
        raise RuntimeError("chromium did not start its DevTools server")

    def call(self, method: str, **params) -> dict:
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self._ws.recv(timeout=30))
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]

    def open(self, url: str, timeout_s: float = 30.0) -> None:
        """Navigate and wait for the page's load event (a screenshot before it fails: no active page)."""
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            message = json.loads(self._ws.recv(timeout=max(deadline - time.monotonic(), 0.1)))
            if message.get("method") == "Page.loadEventFired":
                return
        raise RuntimeError(f"{url}: the page did not load within {timeout_s:.0f} s")

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def close(self) -> None:
        self._ws.close()
        self._proc.terminate()
        try:
            self._proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self._profile.cleanup()
