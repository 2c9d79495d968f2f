#!/usr/bin/env python3
"""Opens a gustrig report's index.html in headless Chromium (over the DevTools protocol) as
a reader would, and fails on anything a reader would see broken: a console error or an
uncaught exception, an image that did not load (or loaded empty), a link or image whose file
is missing next to the page, a page without figures. Saves a full-page screenshot.

Usage: python3 tools/report_browser_check.py REPORT_DIR/index.html [--screenshot OUT.png]
       [--chromium /usr/bin/chromium] [--min-figures N]
Exits 1 naming every problem, 2 on usage errors.
"""

import argparse
import asyncio
import base64
import json
import re
import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path

try:
    import websockets
except ImportError:
    sys.exit("report_browser_check: the Python `websockets` package is missing: python3 -m pip install websockets")


class Refs(HTMLParser):
    """Every local file the page points at (img src, a href)."""

    def __init__(self):
        super().__init__()
        self.refs = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            v = a.get(key)
            if v and not re.match(r"^[a-z]+:|^#", v):
                self.refs.append((tag, v))


async def drive(ws_url, page_url, screenshot):
    problems, images = [], None
    async with websockets.connect(ws_url, max_size=64 << 20) as ws:
        ids = iter(range(1, 1 << 30))
        pending = {}
        events = []

        async def call(method, params=None, session=None):
            i = next(ids)
            msg = {"id": i, "method": method, "params": params or {}}
            if session:
                msg["sessionId"] = session
            await ws.send(json.dumps(msg))
            while True:
                m = json.loads(await ws.recv())
                if m.get("id") == i:
                    if "error" in m:
                        raise RuntimeError(f"{method}: {m['error']}")
                    return m.get("result", {})
                events.append(m)

        target = (await call("Target.createTarget", {"url": "about:blank"}))["targetId"]
        session = (await call("Target.attachToTarget", {"targetId": target, "flatten": True}))["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            await call(f"{domain}.enable", session=session)
        await call("Page.navigate", {"url": page_url}, session=session)
        # Wait for the load event (images included), at most 30 s.
        loop = asyncio.get_running_loop()
        deadline = loop.time() + 30
        loaded = any(e.get("method") == "Page.loadEventFired" for e in events)
        while not loaded and loop.time() < deadline:
            m = json.loads(await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - loop.time())))
            events.append(m)
            loaded = m.get("method") == "Page.loadEventFired"
        if not loaded:
            problems.append("the page did not finish loading within 30 s")
        r = await call(
            "Runtime.evaluate",
            {
                "expression": "JSON.stringify(Array.from(document.images).map(i => [i.getAttribute('src'), i.complete, i.naturalWidth, i.naturalHeight]))",
                "returnByValue": True,
            },
            session=session,
        )
        images = json.loads(r["result"]["value"])
        shot = await call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True}, session=session)
        if screenshot:
            Path(screenshot).write_bytes(base64.b64decode(shot["data"]))
        for e in events:
            method, p = e.get("method"), e.get("params", {})
            if method == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                problems.append(f"uncaught exception: {d.get('text')} {d.get('exception', {}).get('description', '')}")
            elif method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                args = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
                problems.append(f"console {p.get('type')}: {args}")
            elif method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                problems.append(f"browser error: {p['entry'].get('text')} {p['entry'].get('url', '')}")
    for src, complete, w, h in images:
        if not complete or w == 0 or h == 0:
            problems.append(f"image {src} did not load ({w}x{h})")
    return images, problems


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path)
    ap.add_argument("--screenshot", type=Path)
    ap.add_argument("--chromium", default="chromium")
    ap.add_argument("--min-figures", type=int, default=1)
    a = ap.parse_args()
    if not a.page.is_file():
        ap.error(f"{a.page}: no such file")
    page = a.page.resolve()
    problems = []
    refs = Refs()
    refs.feed(page.read_text(encoding="utf-8"))
    for tag, ref in refs.refs:
        if not (page.parent / ref.split("#")[0]).is_file():
            problems.append(f"<{tag}> points at {ref}, which is not next to the page")
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen(
            [a.chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--allow-file-access-from-files", f"--user-data-dir={profile}",
             "--remote-debugging-port=0", "--window-size=1400,1000", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        )
        try:
            ws_url = None
            for line in proc.stderr:
                m = re.search(r"DevTools listening on (ws://\S+)", line)
                if m:
                    ws_url = m.group(1)
                    break
            if ws_url is None:
                sys.exit(f"report_browser_check: {a.chromium} did not start its DevTools endpoint")
            images, more = asyncio.run(drive(ws_url, page.as_uri(), a.screenshot))
            problems += more
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
    if len(images) < a.min_figures:
        problems.append(f"{len(images)} images on the page, expected at least {a.min_figures}")
    if problems:
        print(f"report browser check: FAIL for {a.page}", file=sys.stderr)
        for p in problems:
            print(f"  {p}", file=sys.stderr)
        return 1
    print(
        f"report browser check: {a.page}: {len(images)} figures loaded, {len(refs.refs)} local "
        f"links present, no console error" + (f"; screenshot {a.screenshot}" if a.screenshot else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
