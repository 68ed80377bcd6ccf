#!/usr/bin/env python3
"""Renders rigscope HTML reports in headless Chromium, as a user opening
the file would see them, and checks what a reader would notice:

- no script error, console error or failed load on the page;
- nothing fetched from the network (the report is one self-contained file);
- every figure drawn: each inline <svg> has data in it (a polyline,
  polygon, circle or path beyond the axes' own lines) and a non-zero size,
  and no "figure not drawn" note;
- nothing wider than the window (a table or figure running off the page).

A full-page screenshot of each report goes to --screens (NAME.png).
Chromium is driven over the DevTools protocol (`websockets` from PyPI)
with .ci/view_check.py's page helper.

Exit 0: every report passed; 1: a check failed (says which and where);
2: the check could not run (says why).
"""

import argparse
import asyncio
import base64
import json
import os
import shutil
import sys

import websockets

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from view_check import Page, start_chromium, stop_group  # noqa: E402

# Per figure: its caption, its size and how many data marks it holds.
# plotters' SVG backend draws axes, mesh and labels in black and grey; the
# series in the report's colours (measured blue, model orange, fitted
# green, residual red, and their shades). A data mark is a coloured
# element outside the legend's box (the rectangles with a black border).
FIGURES_JS = """(() => {
  const grey = c => !c || c === 'none' || /^#([0-9a-f]{2})\\1\\1$/i.test(c);
  const inside = (b, r) => b.x >= r.x - 1 && b.y >= r.y - 1 &&
      b.x + b.width <= r.x + r.width + 1 && b.y + b.height <= r.y + r.height + 1;
  return JSON.stringify([...document.querySelectorAll('svg')].map(s => {
    const r = s.getBoundingClientRect();
    const text = [...s.querySelectorAll('text')].map(t => t.textContent);
    const legends = [...s.querySelectorAll('rect')]
        .filter(e => e.getAttribute('stroke') === '#000000').map(e => e.getBBox());
    const marks = [...s.querySelectorAll('polyline, polygon, circle, path, line, rect')]
        .filter(e => !grey(e.getAttribute('stroke')) || !grey(e.getAttribute('fill')))
        .filter(e => !legends.some(l => inside(e.getBBox(), l))).length;
    return {caption: text[0] || '(no text)', width: r.width, height: r.height, marks};
  }));
})()"""

PAGE_JS = """(() => JSON.stringify({
  scroll_width: document.documentElement.scrollWidth,
  window_width: window.innerWidth,
  height: document.documentElement.scrollHeight,
  not_drawn: [...document.querySelectorAll('.warn')].map(e => e.textContent)
      .filter(t => t.includes('figure not drawn')),
  tables: document.querySelectorAll('table').length,
}))()"""


class EventLog:
    """The page's websocket, keeping the events (messages with a method)
    that arrive between replies, for view_check's Page to talk through."""

    def __init__(self, ws):
        self.ws = ws
        self.events = []

    async def send(self, msg):
        await self.ws.send(msg)

    async def recv(self):
        msg = await self.ws.recv()
        if '"method"' in msg:
            self.events.append(json.loads(msg))
        return msg


async def js(page, expr):
    return json.loads(await page.js(expr) or "null")


def problems_in_events(events):
    out = []
    for e in events:
        m, p = e["method"], e.get("params", {})
        if m == "Runtime.exceptionThrown":
            out.append(f"script error: {p['exceptionDetails'].get('text')}")
        elif m == "Runtime.consoleAPICalled" and p.get("type") == "error":
            out.append(f"console error: {[a.get('value') for a in p.get('args', [])]}")
        elif m == "Log.entryAdded" and p["entry"].get("level") == "error":
            out.append(f"console error: {p['entry'].get('text')}")
        elif m == "Network.requestWillBeSent":
            url = p["request"]["url"]
            if not url.startswith(("file:", "data:", "about:")):
                out.append(f"fetches {url} from the network")
        elif m == "Network.loadingFailed":
            out.append(f"failed to load: {p.get('errorText')}")
    return out


async def check_one(page, log, html, png):
    log.events.clear()
    await page.call("Page.navigate", url="file://" + os.path.abspath(html))
    # The page has no scripts: it is done when the document is complete.
    for _ in range(100):
        if await page.js("document.readyState") == "complete":
            break
        await asyncio.sleep(0.1)
    await asyncio.sleep(0.5)
    problems = []
    figures = await js(page, FIGURES_JS)
    info = await js(page, PAGE_JS)
    if not figures:
        problems.append("no figure at all")
    for k, f in enumerate(figures):
        if f["marks"] == 0:
            problems.append(f"figure {k + 1} ({f['caption']!r}) is empty")
        if f["width"] < 50 or f["height"] < 50:
            problems.append(f"figure {k + 1} ({f['caption']!r}) is {f['width']}x{f['height']} px")
    for t in info["not_drawn"]:
        problems.append(t)
    if info["scroll_width"] > info["window_width"]:
        problems.append(
            f"the page is {info['scroll_width']} px wide in a {info['window_width']} px window"
        )
    r = await page.call(
        "Page.captureScreenshot", format="png", captureBeyondViewport=True,
        clip={"x": 0, "y": 0, "width": info["window_width"], "height": info["height"], "scale": 1},
    )
    with open(png, "wb") as f:
        f.write(base64.b64decode(r["data"]))
    problems += problems_in_events(log.events)
    print(f"report_render: {html}: {len(figures)} figures, {info['tables']} tables, "
          f"{info['height']} px tall, screenshot {png}")
    return problems


async def drive(args):
    chrome, profile, page_ws = start_chromium(args.chromium, args.width)
    failed = 0
    try:
        async with websockets.connect(page_ws, max_size=256 << 20) as ws:
            log = EventLog(ws)
            page = Page(log)
            for domain in ("Page", "Runtime", "Log", "Network"):
                await page.call(f"{domain}.enable")
            for html in args.html:
                name = os.path.splitext(os.path.basename(html))[0]
                png = os.path.join(args.screens, name + ".png")
                problems = await check_one(page, log, html, png)
                for p in problems:
                    print(f"report_render: {html}: {p}", file=sys.stderr)
                failed += bool(problems)
    finally:
        stop_group(chrome)
        shutil.rmtree(profile, ignore_errors=True)
    return failed


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("html", nargs="+")
    p.add_argument("--chromium", default="chromium")
    p.add_argument("--screens", default="/tmp/rigscope-screens")
    p.add_argument("--width", type=int, default=1280)
    args = p.parse_args()
    os.makedirs(args.screens, exist_ok=True)
    try:
        failed = asyncio.run(drive(args))
    except (RuntimeError, OSError) as e:
        print(f"report_render: could not run: {e}", file=sys.stderr)
        return 2
    if failed:
        print(f"report_render: {failed} of {len(args.html)} reports failed", file=sys.stderr)
        return 1
    print(f"report_render: ok ({len(args.html)} reports)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
