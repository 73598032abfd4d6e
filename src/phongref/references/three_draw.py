"""The ``three`` peer's child side: three.js in Debian's headless Chromium, driven by Playwright.

Runs in :mod:`phongref.references.peer_worker`. On the first frame it serves the page
(``three_page/``: ``index.html`` and ``render.mjs``) and three's ES modules from a loopback-only
HTTP server (127.0.0.1, a free port; an import map names ``three``), launches Chromium (WebGL2 on
SwiftShader: ``--use-angle=swiftshader --enable-unsafe-swiftshader``) through Playwright's
``executable_path`` and keeps browser and page for the next frames. Each frame calls the page's
``renderScene(description)``; the answer is the float render target's linear RGBA.

Message: what :func:`phongref.references.three_peer.payload` builds, plus ``three_dir`` (the npm
package folder) and ``chromium`` (the browser's path). Answer: (float32 [H, W, 3], row 0 at the
top; seconds).
"""

from __future__ import annotations

import base64
import functools
import http.server
import threading
import time
from importlib import resources
from pathlib import Path

import numpy as np

__all__ = ["draw", "versions", "close", "ARGS"]

#: Chromium's switches: headless WebGL2 on SwiftShader (no GPU), nothing fetched from outside.
ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--ignore-gpu-blocklist", "--disable-background-networking", "--disable-component-update",
        "--no-first-run", "--disable-extensions"]

_state: dict = {}


class _Handler(http.server.SimpleHTTPRequestHandler):
    """/three/… from three's build folder, /page/… and / from the page's folder."""

    def __init__(self, *a, page: str, three: str, **kw):
        self.page_dir, self.three_dir = page, three
        super().__init__(*a, directory=page, **kw)

    def translate_path(self, path):
        path = path.split("?", 1)[0]
        if path.startswith("/three/"):
            return str(Path(self.three_dir) / "build" / Path(path[len("/three/"):]).name)
        if path.startswith("/page/"):
            return str(Path(self.page_dir) / Path(path[len("/page/"):]).name)
        return str(Path(self.page_dir) / "index.html")

    def log_message(self, *args):  # quiet
        pass


def _page(three_dir: str, chromium: str):
    if "page" in _state:
        return _state["page"]
    from playwright.sync_api import sync_playwright

    page_dir = str(resources.files("phongref.references") / "three_page")
    handler = functools.partial(_Handler, page=page_dir, three=three_dir)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    pw = sync_playwright().start()
    browser = pw.chromium.launch(executable_path=chromium, args=ARGS)
    page = browser.new_page()
    errors: list = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(f"http://127.0.0.1:{server.server_address[1]}/")
    page.wait_for_function("window.peerReady === true", timeout=60000)
    _state.update(server=server, pw=pw, browser=browser, page=page, errors=errors)
    return page


def draw(m: dict):
    t0 = time.perf_counter()
    page = _page(m["three_dir"], m["chromium"])
    got = page.evaluate("d => window.renderScene(d)", m["scene"])
    if _state["errors"]:
        raise RuntimeError("three.js page: " + _state["errors"].pop())
    W, H = m["scene"]["width"], m["scene"]["height"]
    rgba = np.frombuffer(base64.b64decode(got["pixels"]), dtype=np.float32).reshape(H, W, 4)
    return np.ascontiguousarray(rgba[::-1, :, :3]), time.perf_counter() - t0


def versions(m: dict) -> dict:
    page = _page(m["three_dir"], m["chromium"])
    return {**page.evaluate("window.peerVersions()"), "chromium": _state["browser"].version}


def close() -> None:
    for key, stop in (("browser", lambda b: b.close()), ("pw", lambda p: p.stop()),
                      ("server", lambda s: s.shutdown())):
        if key in _state:
            try:
                stop(_state.pop(key))
            except Exception:  # the browser may be gone already
                pass
    _state.clear()
