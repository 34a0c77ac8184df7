"""Open a report page in headless Chromium and say whether it loads cleanly.

A small Chrome DevTools Protocol client (over tornado's websocket client, which Dask already
brings): start ``chromium --headless --remote-debugging-port=0`` with a throw-away profile,
navigate to the page, wait for the load event, collect console errors, uncaught exceptions and
log errors, and evaluate, for every ``<img>``, whether it decoded (``complete`` and
``naturalWidth > 0``). Used by the report tests and by ``demcal report DIR --check``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path

from demcal.errors import DemcalError

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--remote-debugging-port=0",
)


class BrowserUnavailable(DemcalError, RuntimeError):
    """No Chromium executable was found or it did not start."""


@dataclass
class PageCheck:
    """What Chromium saw: console errors (text), images (alt, natural width, height)."""

    url: str
    console_errors: list[str] = field(default_factory=list)
    images: list[dict[str, object]] = field(default_factory=list)
    title: str = ""

    @property
    def ok(self) -> bool:
        return not self.console_errors and all(
            bool(i["complete"]) and int(i["naturalWidth"]) > 0 for i in self.images
        )


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable, or None."""
    for name in CHROMIUM_NAMES:
        p = shutil.which(name)
        if p:
            return p
    return None


def check_page(path: str | Path, timeout_s: float = 60.0) -> PageCheck:
    """Load ``path`` (an HTML file) in headless Chromium and report what it saw."""
    exe = find_chromium()
    if exe is None:
        raise BrowserUnavailable("no chromium executable (apt-get install chromium)")
    url = Path(path).resolve().as_uri()
    # Chromium's helper processes may still write to the profile after the browser exits:
    # they share its process group, which is killed as a whole; a file they leave behind must
    # not turn a finished check into an error (ignore_cleanup_errors).
    with tempfile.TemporaryDirectory(prefix="demcal-chromium-", ignore_cleanup_errors=True) as prof:
        proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={prof}", "about:blank"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        try:
            port = _devtools_port(proc, timeout_s)
            ws_url = _page_ws(port, timeout_s)
            return asyncio.run(_drive(ws_url, url, timeout_s))
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def _devtools_port(proc: subprocess.Popen, timeout_s: float) -> int:
    t0 = time.monotonic()
    assert proc.stderr is not None
    while time.monotonic() - t0 < timeout_s:
        line = proc.stderr.readline()
        if not line:
            if proc.poll() is not None:
                raise BrowserUnavailable(f"chromium exited with code {proc.returncode}")
            continue
        m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
        if m:
            return int(m.group(1))
    raise BrowserUnavailable("chromium did not open its DevTools port in time")


def _page_ws(port: int, timeout_s: float) -> str:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            targets = json.loads(r.read())
        pages = [t for t in targets if t.get("type") == "page"]
        if pages:
            return pages[0]["webSocketDebuggerUrl"]
        time.sleep(0.1)
    raise BrowserUnavailable("chromium has no page target")


async def _drive(ws_url: str, url: str, timeout_s: float) -> PageCheck:
    from tornado.websocket import websocket_connect

    conn = await websocket_connect(ws_url, max_message_size=64 * 1024 * 1024)
    check = PageCheck(url=url)
    ids = iter(range(1, 1_000_000))
    results: dict[int, dict] = {}
    loaded = asyncio.Event()

    async def send(method: str, params: dict | None = None) -> int:
        i = next(ids)
        await conn.write_message(json.dumps({"id": i, "method": method, "params": params or {}}))
        return i

    async def reader() -> None:
        while True:
            msg = await conn.read_message()
            if msg is None:
                return
            m = json.loads(msg)
            if "id" in m:
                results[m["id"]] = m
                continue
            meth, p = m.get("method"), m.get("params", {})
            if meth == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                args = " ".join(str(a.get("value", a.get("description", ""))) for a in p["args"])
                check.console_errors.append(f"console.{p['type']}: {args}")
            elif meth == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                check.console_errors.append(
                    "exception: " + str(d.get("exception", {}).get("description", d.get("text")))
                )
            elif meth == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                e = p["entry"]
                check.console_errors.append(f"log ({e.get('source')}): {e.get('text')}")
            elif meth == "Page.loadEventFired":
                loaded.set()

    async def call(method: str, params: dict | None = None) -> dict:
        i = await send(method, params)
        t0 = time.monotonic()
        while i not in results:
            if time.monotonic() - t0 > timeout_s:
                raise BrowserUnavailable(f"no answer to {method}")
            await asyncio.sleep(0.02)
        return results.pop(i)

    task = asyncio.create_task(reader())
    try:
        for m in ("Runtime.enable", "Log.enable", "Page.enable"):
            await call(m)
        await call("Page.navigate", {"url": url})
        await asyncio.wait_for(loaded.wait(), timeout_s)
        await asyncio.sleep(0.3)  # late console messages
        expr = (
            "JSON.stringify({title: document.title, images: Array.from(document.images).map("
            "i => ({alt: i.alt, complete: i.complete, naturalWidth: i.naturalWidth, "
            "naturalHeight: i.naturalHeight}))})"
        )
        r = await call("Runtime.evaluate", {"expression": expr, "returnByValue": True})
        val = json.loads(r["result"]["result"]["value"])
        check.title = val["title"]
        check.images = val["images"]
    finally:
        conn.close()
        task.cancel()
    return check
