"""Open a page in headless Chromium (Debian's ``chromium``) and report what a person would see go wrong.

The browser is driven over the Chrome DevTools Protocol (a websocket on the loopback interface, with tornado's
client): console errors and uncaught exceptions are collected while the page loads and for ``settle_s``
after, every ``<img>`` is checked to have decoded, every link's target is returned for the caller to check, and
a screenshot of the viewport is taken (PNG bytes).
"""

import asyncio
import base64
import json
import shutil
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

from tornado.websocket import websocket_connect

__all__ = ["chromium", "PageReport", "open_page"]

_FLAGS = ["--headless=new", "--no-sandbox", "--no-first-run", "--no-default-browser-check", "--disable-extensions",
          "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--allow-file-access-from-files",
          "--window-size=1200,800", "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0"]


def chromium() -> str | None:
    """The Chromium executable, or None."""
    for name in ("chromium", "chromium-browser"):
        p = shutil.which(name)
        if p:
            return p
    return None


@dataclass
class PageReport:
    """What opening a page showed: ``errors`` (console errors, uncaught exceptions, failed loads),
    ``broken_images`` (src of images that did not decode), ``links`` (resolved href of every ``<a>``),
    ``missing_anchors`` (``#id`` links with no element), ``screenshot_png`` (bytes), ``info`` (JS checks)."""
    errors: list = field(default_factory=list)
    broken_images: list = field(default_factory=list)
    links: list = field(default_factory=list)
    missing_anchors: list = field(default_factory=list)
    screenshot_png: bytes = b""
    info: dict = field(default_factory=dict)


_CHECKS = """(() => {
  const imgs = Array.from(document.images);
  const links = Array.from(document.querySelectorAll('a[href]'));
  const canvas = document.querySelector('canvas');
  return JSON.stringify({
    broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src),
    n_images: imgs.length,
    links: links.map(a => a.href),
    missing: links.map(a => a.getAttribute('href')).filter(h => h.startsWith('#'))
                  .filter(h => !document.getElementById(decodeURIComponent(h.slice(1)))),
    canvas: canvas ? [canvas.width, canvas.height] : null,
    title: document.title,
    texts: Object.fromEntries(Array.from(document.querySelectorAll("[id^='eptest-']"))
                                   .map(e => [e.id, e.getClientRects().length === 0 ? null : e.innerText]))});
})()"""


async def _session(ws_url: str, url: str, settle_s: float, timeout_s: float) -> PageReport:
    rep = PageReport()
    conn = await websocket_connect(ws_url, max_message_size=256 * 2**20)
    ids = iter(range(1, 10**6))
    pending = {}
    loaded = asyncio.Event()

    async def reader():
        while True:
            msg = await conn.read_message()
            if msg is None:
                return
            m = json.loads(msg)
            if "id" in m and m["id"] in pending:
                pending.pop(m["id"]).set_result(m)
                continue
            meth, p = m.get("method"), m.get("params", {})
            if meth == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                rep.errors.append("console: " + " ".join(str(a.get("value", a.get("description", "")))
                                                        for a in p.get("args", [])))
            elif meth == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                rep.errors.append("exception: " + str(d.get("exception", {}).get("description", d.get("text"))))
            elif meth == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                e = p["entry"]
                rep.errors.append(f"log: {e.get('text')} {e.get('url', '')}".strip())
            elif meth == "Page.loadEventFired":
                loaded.set()

    async def call(method, **params):
        i = next(ids)
        fut = asyncio.get_running_loop().create_future()
        pending[i] = fut
        conn.write_message(json.dumps({"id": i, "method": method, "params": params}))
        res = await asyncio.wait_for(fut, timeout_s)
        if "error" in res:
            raise RuntimeError(f"{method}: {res['error']}")
        return res.get("result", {})

    task = asyncio.ensure_future(reader())
    try:
        for dom in ("Runtime", "Log", "Page"):
            await call(f"{dom}.enable")
        await call("Page.navigate", url=url)
        await asyncio.wait_for(loaded.wait(), timeout_s)
        await asyncio.sleep(settle_s)
        r = await call("Runtime.evaluate", expression=_CHECKS, returnByValue=True)
        rep.info = json.loads(r["result"]["value"])
        rep.broken_images, rep.links, rep.missing_anchors = rep.info["broken"], rep.info["links"], rep.info["missing"]
        shot = await call("Page.captureScreenshot", format="png")
        rep.screenshot_png = base64.b64decode(shot["data"])
    finally:
        conn.close()
        task.cancel()
    return rep


def open_page(path, settle_s: float = 1.0, timeout_s: float = 60.0) -> PageReport:
    """Open the local file ``path`` in a fresh headless Chromium (its own profile, closed afterwards)."""
    exe = chromium()
    if exe is None:
        raise FileNotFoundError("chromium is not installed")
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen([exe, *_FLAGS, f"--user-data-dir={profile}", "about:blank"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            port_file = Path(profile) / "DevToolsActivePort"
            t0 = time.monotonic()
            while not (port_file.exists() and len(port_file.read_text().split()) >= 2):
                if time.monotonic() - t0 > timeout_s or proc.poll() is not None:
                    raise RuntimeError("chromium did not start its DevTools endpoint")
                time.sleep(0.1)
            port = port_file.read_text().split()[0]
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=timeout_s) as r:
                targets = json.loads(r.read().decode())
            page = next(t for t in targets if t.get("type") == "page")
            url = Path(path).resolve().as_uri()
            return asyncio.run(_session(page["webSocketDebuggerUrl"], url, settle_s, timeout_s))
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
